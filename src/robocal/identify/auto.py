"""One rule for choosing the solver: the paper's linear eq. (7) or the nonlinear fit.

Used by ``robocal identify``, ``robocal calibrate`` and cross-validation alike, so one set of
data and parameters is always solved the same way.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from robocal.identify.identifiability import DeterminabilityRule
from robocal.identify.linear import identify_lengths
from robocal.identify.nonlinear import identify
from robocal.identify.parameters import is_linear_selection, resolve_parameters
from robocal.identify.registration import MappingUncertainty
from robocal.identify.residual_model import planar_groups, split_measurements
from robocal.identify.result import IdentificationResult
from robocal.model.chain import SerialChain
from robocal.observations import DistanceObservations, Observations, PlaneContactObservations

__all__ = ["identify_auto", "uses_linear_solver"]

Measurements = (
    Observations
    | DistanceObservations
    | PlaneContactObservations
    | Sequence[Observations | DistanceObservations | PlaneContactObservations]
)


def uses_linear_solver(
    chain: SerialChain,
    observations: Observations
    | DistanceObservations
    | Sequence[Observations | DistanceObservations],
    params: str | Sequence[str],
    loss: str = "linear",
) -> bool:
    """Whether eq. (7) applies: positions only (no distances or plane contacts), robot lengths
    only, the linear loss."""
    pos, dist, contacts = split_measurements(observations)
    if dist is not None or contacts is not None or loss != "linear":
        return False
    names = resolve_parameters(chain, params, planes=tuple(planar_groups(pos)), distances=False)
    return is_linear_selection(names, chain.n_joints)


def identify_auto(
    chain: SerialChain,
    observations: Observations
    | DistanceObservations
    | Sequence[Observations | DistanceObservations],
    params: str | Sequence[str] = "lengths",
    *,
    loss: str = "linear",
    strict: bool = False,
    rule: DeterminabilityRule | None = None,
    mapping: Mapping[str, MappingUncertainty] | None = None,
    **options: Any,
) -> IdentificationResult:
    """Identify ``params``: eq. (7) (:func:`identify_lengths`) when it applies, else
    :func:`identify` (nonlinear, with ``loss``, ``strict`` and ``options``).

    Parameters
    ----------
    chain : SerialChain
        Nominal robot.
    observations : Observations, DistanceObservations or a sequence of them
    params : str or sequence of str
        Parameter names and groups.
    loss : {"linear", "huber", "soft_l1"}
    strict : bool
        Refuse parameters the data do not determine instead of fixing them at nominal.
    rule : DeterminabilityRule, optional
        Precision bounds and plausible changes, the same for both solvers.
    mapping : mapping of str to MappingUncertainty, optional
        Plane-mapping uncertainty per plane label, propagated into ``std`` by both solvers.
    **options
        More keyword arguments of :func:`identify` (e.g. ``max_nfev``).

    Returns
    -------
    IdentificationResult
    """
    if not options and uses_linear_solver(chain, observations, params, loss):
        pos, _, _ = split_measurements(observations)
        names = resolve_parameters(chain, params, planes=tuple(planar_groups(pos)))
        return identify_lengths(
            chain,
            observations,
            names,
            strict=strict,
            rule=rule,  # type: ignore[arg-type]
            mapping=mapping,
        )
    return identify(
        chain,
        observations,
        params,
        loss=loss,
        strict=strict,
        rule=rule,  # type: ignore[arg-type]
        mapping=mapping,
        **options,
    )
