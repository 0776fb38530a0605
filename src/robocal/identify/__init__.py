"""Identification: parameter selections, eq. (7) least squares, identifiability."""

from robocal.identify.identifiability import DEFAULT_MAX_CONDITION, scaled_svd
from robocal.identify.linear import identify_lengths
from robocal.identify.parameters import GROUPS, resolve_parameters
from robocal.identify.result import IdentificationResult

__all__ = [
    "DEFAULT_MAX_CONDITION",
    "GROUPS",
    "IdentificationResult",
    "identify_lengths",
    "resolve_parameters",
    "scaled_svd",
]
