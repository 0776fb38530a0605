"""Eq. (7) of the paper: link lengths by linear least squares.

For fixed joint angles the tool position is exactly linear in the lengths,
``p = Σ_k L_k u_k(q)`` (:func:`robocal.model.length_regressor`). The lengths to identify are
the unknowns; the others stay at nominal and their (known) contribution moves to the
right-hand side. Only the measured coordinates of each row enter, so XZ and YZ videos stack
naturally. The system is solved by SVD of the weighted, column-equilibrated matrix, after a
rank check that refuses — and names — inseparable combinations.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from robocal.errors import IdentifiabilityError, InputError
from robocal.identify.identifiability import DEFAULT_MAX_CONDITION, scaled_svd
from robocal.identify.parameters import is_length, resolve_parameters
from robocal.identify.result import IdentificationResult
from robocal.model.chain import BASE_TRANSLATION_NAMES, SerialChain
from robocal.model.kinematics import all_length_names, length_regressor
from robocal.observations import Observations, stack_observations

__all__ = ["identify_lengths"]


def identify_lengths(
    chain: SerialChain,
    observations: Observations | Sequence[Observations],
    params: str | Sequence[str] = "lengths",
    *,
    max_condition: float = DEFAULT_MAX_CONDITION,
) -> IdentificationResult:
    """Identify length parameters from measured positions (eq. (7)).

    Parameters
    ----------
    chain : SerialChain
        Nominal robot; parameters not identified keep its values.
    observations : Observations or sequence of Observations
        Measured positions (any of x, y, z per row); several sets are stacked. When they
        carry ``sigma`` (mm) the problem is weighted and ``std`` follows from it; otherwise
        ``std`` follows from the residual scatter.
    params : str or sequence of str
        Length parameters (``d{i}``, ``a{i}``, ``tool_x|y|z``, ``base_x|y|z``) or the group
        ``lengths``.
    max_condition : float
        Largest accepted condition number of the weighted, column-equilibrated matrix.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    InputError
        Unknown or non-length parameter names, or a joint-count mismatch.
    IdentifiabilityError
        When the measurements cannot separate the parameters; the message names the
        combinations.
    """
    obs = (
        observations if isinstance(observations, Observations) else stack_observations(observations)
    )
    if obs.n_joints != chain.n_joints:
        raise InputError(
            f"the robot has {chain.n_joints} joints, the observations {obs.n_joints}",
            source=obs.source,
        )
    names = resolve_parameters(chain, params)
    angles = [n for n in names if not is_length(n, chain.n_joints)]
    if angles:
        raise InputError(
            f"{', '.join(angles)}: the linear model of eq. (7) identifies lengths only "
            "(d{i}, a{i}, tool_x|y|z, base_x|y|z); other parameters go through "
            "robocal.identify.identify",
            source="--params",
        )

    every = (*all_length_names(chain), *BASE_TRANSLATION_NAMES)  # p = A L + t_b: t_b is one too
    regressor = length_regressor(chain, obs.q, every)  # (n_rows, 3, n_lengths)
    sel = np.array([every.index(n) for n in names])
    fixed = np.setdiff1d(np.arange(len(every)), sel)
    lengths = np.array([chain.get(n) for n in every])
    known = regressor[:, :, fixed] @ lengths[fixed]  # (n_rows, 3)

    mask = obs.measured
    a = regressor[:, :, sel][mask]  # (n_equations, n_params)
    b = (obs.position - known)[mask]  # (n_equations,)
    n_eq, n_par = a.shape
    if obs.sigma is not None:
        weight = (1.0 / np.broadcast_to(obs.sigma[:, None], mask.shape))[mask]
    else:
        weight = np.ones(n_eq)
        if n_eq <= n_par:
            raise IdentifiabilityError(
                f"{n_eq} measured coordinates for {n_par} parameters leave no residual to "
                "estimate the noise from: expected more rows, or give --sigma"
            )

    svd = scaled_svd(a * weight[:, None], names, max_condition=max_condition)
    value = svd.solve(b * weight)
    residuals = b - a @ value
    covariance = svd.covariance()
    dof = n_eq - n_par
    if obs.sigma is not None:
        std_from = "sigma"
        reduced_chi2 = float(np.sum((residuals * weight) ** 2) / dof) if dof > 0 else None
    else:
        std_from = "residuals"
        reduced_chi2 = None
        covariance = covariance * (np.sum(residuals**2) / dof)
    nominal = lengths[sel]
    return IdentificationResult(
        names=names,
        nominal=nominal,
        value=value,
        std=np.sqrt(np.diag(covariance)),
        covariance=covariance,
        robot=chain.with_parameters(dict(zip(names, value, strict=True))),
        condition_number=float(np.linalg.cond(a)),
        scaled_condition_number=svd.condition_number,
        residuals=residuals,
        n_equations=n_eq,
        std_from=std_from,
        reduced_chi2=reduced_chi2,
    )
