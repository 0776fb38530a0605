"""Least squares stopped by criteria tied to the data, shared by every nonlinear fit.

Real data has misfit: tolerances like 1e-12 on the cost never terminate, and weak
directions make a solver crawl. :func:`solve` runs :func:`scipy.optimize.least_squares`
and, with ``trf``, stops as soon as a whole step moves every parameter by less than its
``step_tol`` (callers pass a hundredth of each parameter's predicted std): past that point
the data cannot tell the iterates apart. A cost that changes by less than 1e-10 relative
also ends it. A fit that runs out of evaluations with a cost unchanged to 1e-6 over its last
three iterations has reached a stable cost: a result, not an error.

Robust losses (``huber``, ``soft_l1``) reduce the pull of outliers (tracking glitches). Their
scale ``f_scale`` is in units of the weighted residual; :func:`loss_scale` is the default
every fit uses (:data:`DEFAULT_F_SCALE_SIGMAS` times sigma, or times the residuals' robust
scatter). ``f_scale`` may also be given per equation, ``inf`` for equations that keep the
linear loss (a camera fit's calibration points, which are few and fix the gauge).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from robocal.errors import ConvergenceError, InputError
from robocal.identify.uncertainty import robust_std

__all__ = ["DEFAULT_F_SCALE_SIGMAS", "LOSSES", "Fit", "Loss", "check_loss", "loss_scale", "solve"]

Array = NDArray[np.float64]
Loss = Literal["linear", "huber", "soft_l1"]
LOSSES: tuple[str, ...] = ("linear", "huber", "soft_l1")
#: Default robust-loss scale in units of the weighted residual (multiples of sigma).
DEFAULT_F_SCALE_SIGMAS = 2.0


def check_loss(loss: str, f_scale: float | None) -> None:
    """Refuse an unknown loss or a scale that is not positive.

    Parameters
    ----------
    loss : str
        One of :data:`LOSSES`.
    f_scale : float or None
        The robust loss's inlier scale — in units of the weighted residual; None: the default.

    Raises
    ------
    InputError
        An unknown ``loss`` or an ``f_scale`` that is not > 0.
    """
    if loss not in LOSSES:
        raise InputError(
            f"unknown loss {loss!r}: expected one of {', '.join(LOSSES)}", source="--loss"
        )
    if f_scale is not None and not f_scale > 0:
        raise InputError(f"f_scale must be positive, got {f_scale}")


def loss_scale(residual: Array | None = None, *, floor: float = 0.0) -> float:
    """The default scale of a robust loss — in units of the weighted residual.

    Parameters
    ----------
    residual : ndarray of shape (n,), optional
        Weighted residuals of a preliminary linear-loss fit; None when sigma is given and
        trusted.

    floor : float
        The scatter assumed at least — weighted units (1: the given sigma).

    Returns
    -------
    float
        :data:`DEFAULT_F_SCALE_SIGMAS` × the residuals' robust scatter (``1.4826 · MAD``,
        unmoved by the outliers the loss is for), or × ``floor`` when that is larger;
        :data:`DEFAULT_F_SCALE_SIGMAS` without residuals.

    Examples
    --------
    >>> loss_scale()
    2.0
    >>> loss_scale(np.array([-1.0, 0.0, 1.0, 1000.0]))  # 2 × 1.4826
    2.9652
    >>> loss_scale(np.array([-0.1, 0.0, 0.1]), floor=1.0)  # never below 2 sigma
    2.0
    """
    if residual is None:
        return DEFAULT_F_SCALE_SIGMAS
    return max(DEFAULT_F_SCALE_SIGMAS * max(robust_std(residual), floor), 1e-9)


def _rho(loss: str, u: Array) -> tuple[Array, Array, Array]:
    """ρ(u), ρ'(u), ρ''(u) of ``least_squares``' ``huber`` and ``soft_l1`` at ``u = (f/c)²``."""
    if loss == "huber":
        big = u > 1.0
        root = np.sqrt(np.where(big, u, 1.0))
        return (
            np.where(big, 2.0 * root - 1.0, u),
            np.where(big, 1.0 / root, 1.0),
            np.where(big, -0.5 / root**3, 0.0),
        )
    t = 1.0 + u
    return 2.0 * (np.sqrt(t) - 1.0), t**-0.5, -0.5 * t**-1.5


def _per_equation(loss: str, scale: Array) -> Callable[[Array], Array]:
    """A ``least_squares`` loss callable (called with ``f_scale=1``, so ``z = f²``) applying
    ``loss`` at scale ``scale[i]`` to equation ``i`` and the linear loss where it is inf."""
    scale = np.asarray(scale, dtype=np.float64)
    robust = np.isfinite(scale)
    c2 = scale[robust] ** 2

    def rho(z: Array) -> Array:
        out = np.empty((3, z.size))
        out[0], out[1], out[2] = z, 1.0, 0.0
        r0, r1, r2 = _rho(loss, z[robust] / c2)
        out[0, robust], out[1, robust], out[2, robust] = c2 * r0, r1, r2 / c2
        return out

    return rho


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
    f_scale: float | Array = 1.0,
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
    f_scale : float or ndarray of shape (n_equations,)
        Scale of the robust loss — weighted units; per equation, ``inf`` where the
        equation keeps the linear loss.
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

    per_row = np.ndim(f_scale) > 0 and loss != "linear"
    res = least_squares(
        fun,
        x0,
        jac=jac,
        method=method,
        loss=_per_equation(loss, f_scale) if per_row else loss,  # type: ignore[arg-type]
        f_scale=1.0 if np.ndim(f_scale) else float(f_scale),  # type: ignore[arg-type]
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
