"""Least squares stopped by criteria tied to the data, shared by every nonlinear fit.

Real data has misfit: tolerances like 1e-12 on the cost never terminate, and weak
directions make a solver crawl. :func:`solve` runs :func:`scipy.optimize.least_squares`
and, with ``trf``, stops as soon as a whole step moves every parameter by less than its
``step_tol`` (callers pass a hundredth of each parameter's predicted std): past that point
the data cannot tell the iterates apart. A cost that changes by less than 1e-10 relative
also ends it. A fit that runs out of evaluations with a cost unchanged to 1e-6 over its last
three iterations has reached a stable cost: a result, not an error.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robocal.errors import ConvergenceError

__all__ = ["Fit", "solve"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Fit:
    """Outcome of :func:`solve`.

    Attributes
    ----------
    x : ndarray of shape (n_params,)
    nfev, njev : int
        Residual and Jacobian evaluations.
    termination : {"converged", "stable cost"}
    """

    x: Array
    nfev: int
    njev: int
    termination: str


def solve(
    fun: Callable[[Array], Array],
    jac: Callable[[Array], Array],
    x0: Array,
    *,
    step_tol: Array,
    x_scale: Array,
    method: str = "trf",
    loss: str = "linear",
    f_scale: float = 1.0,
    max_nfev: int | None = None,
) -> Fit:
    """Minimise ``½ Σ ρ(fun(x)²)`` from ``x0`` (see the module docstring).

    Parameters
    ----------
    fun : callable
        ``x`` → residual vector, shape (n_equations,).
    jac : callable
        ``x`` → Jacobian, shape (n_equations, n_params).
    x0 : ndarray of shape (n_params,)
    step_tol : ndarray of shape (n_params,)
        A step smaller than this in every parameter ends the fit (``trf``).
    x_scale : ndarray of shape (n_params,)
        Characteristic scale of each parameter (``least_squares``'s ``x_scale``).
    method : {"trf", "lm"}
    loss : {"linear", "huber", "soft_l1"}
    f_scale : float
    max_nfev : int, optional

    Returns
    -------
    Fit

    Raises
    ------
    ConvergenceError
        The iterates became non-finite, or the evaluations ran out before the cost settled.

    Examples
    --------
    >>> fit = solve(lambda x: x - 3.0, lambda x: np.eye(1), np.zeros(1),
    ...             step_tol=np.full(1, 1e-6), x_scale=np.ones(1))
    >>> round(float(fit.x[0]), 6), fit.termination
    (3.0, 'converged')
    """
    history: list[tuple[Array, float]] = []

    def small_step(intermediate_result: object) -> None:
        x = np.array(intermediate_result.x)  # type: ignore[attr-defined]
        cost = float(intermediate_result.cost)  # type: ignore[attr-defined]
        done = bool(history) and bool(np.all(np.abs(x - history[-1][0]) <= step_tol))
        history.append((x, cost))
        if done:
            raise StopIteration

    from scipy.optimize import least_squares  # ~0.4 s to import: only when a fit runs

    res = least_squares(
        fun,
        x0,
        jac=jac,
        method=method,
        loss=loss,
        f_scale=f_scale,
        x_scale=x_scale,
        max_nfev=max_nfev,
        ftol=1e-10,
        xtol=1e-10,
        gtol=1e-10,
        callback=small_step if method == "trf" else None,
    )
    njev = int(res.njev or 0)
    if not np.all(np.isfinite(res.x)):
        raise ConvergenceError(
            f"the fit diverged after {res.nfev} residual evaluations: {res.message}. Check the "
            "observations for outliers (try --loss huber) and the robot model (--robot)"
        )
    if res.status == -2 or (res.success and res.status > 0):
        return Fit(np.asarray(res.x), int(res.nfev), njev, "converged")
    costs = [c for _, c in history[-4:]]
    if len(costs) >= 4 and (max(costs) - min(costs)) <= 1e-6 * max(costs[-1], 1e-300):
        return Fit(np.asarray(res.x), int(res.nfev), njev, "stable cost")
    raise ConvergenceError(
        f"the fit did not converge after {res.nfev} residual evaluations"
        + (f" (max_nfev={max_nfev})" if max_nfev is not None else "")
        + f": {res.message}. Check the observations for outliers (try --loss huber), "
        "fix ill-determined parameters, or allow more evaluations"
    )
