"""Identification: parameter selections, eq. (7) least squares, nonlinear fits, identifiability."""

from typing import TYPE_CHECKING

from robocal.lazy import lazy_exports

if TYPE_CHECKING:
    from robocal.identify.identifiability import (
        DEFAULT_MAX_CONDITION,
        DEFAULT_RANK_TOLERANCE,
        FixedParameter,
        ParameterSelection,
        scaled_svd,
        select_identifiable,
    )
    from robocal.identify.linear import identify_lengths
    from robocal.identify.nonlinear import LOSSES, identify, predict_uncertainty
    from robocal.identify.parameters import GROUPS, resolve_parameters
    from robocal.identify.registration import PlaneRegistration
    from robocal.identify.result import IdentificationResult

__all__ = [
    "DEFAULT_MAX_CONDITION",
    "DEFAULT_RANK_TOLERANCE",
    "GROUPS",
    "LOSSES",
    "FixedParameter",
    "IdentificationResult",
    "ParameterSelection",
    "PlaneRegistration",
    "identify",
    "identify_lengths",
    "predict_uncertainty",
    "resolve_parameters",
    "scaled_svd",
    "select_identifiable",
]

# the names load on first use: importing one module of the package loads only that one
__getattr__, __dir__ = lazy_exports(
    globals(),
    {
        "DEFAULT_MAX_CONDITION": "robocal.identify.identifiability",
        "DEFAULT_RANK_TOLERANCE": "robocal.identify.identifiability",
        "FixedParameter": "robocal.identify.identifiability",
        "ParameterSelection": "robocal.identify.identifiability",
        "scaled_svd": "robocal.identify.identifiability",
        "select_identifiable": "robocal.identify.identifiability",
        "identify_lengths": "robocal.identify.linear",
        "LOSSES": "robocal.identify.nonlinear",
        "identify": "robocal.identify.nonlinear",
        "predict_uncertainty": "robocal.identify.nonlinear",
        "GROUPS": "robocal.identify.parameters",
        "resolve_parameters": "robocal.identify.parameters",
        "PlaneRegistration": "robocal.identify.registration",
        "IdentificationResult": "robocal.identify.result",
    },
)
