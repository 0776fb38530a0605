"""Sub-frame refinement of the time map ``t_log = rate · t_video + offset``.

Nonlinear least squares on the offset (and the rate) plus an in-plane translation nuisance —
the nominal robot differs from the true one by its calibration errors, mostly a constant
shift — minimising ``measured − FK(q(t_log)) − translation`` on the measured axes, with the
analytic Jacobian ``∂p/∂t_log = J(q) · q̇``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robocal.errors import ConvergenceError, SyncError
from robocal.model.chain import SerialChain
from robocal.model.ik import joint_jacobian
from robocal.model.kinematics import tcp_position
from robocal.sync.joints import JointLog, interpolate_joints

__all__ = ["MIN_FIT_FRAMES", "TimeFit", "fit_time_map", "refit_frames", "time_map_variance"]

MIN_FIT_FRAMES = 10
_MAX_PASSES = 6


def refit_frames(
    t: NDArray[np.float64],
    span: tuple[float, float],
    fit: Callable[[NDArray[np.int64]], tuple[float, float, NDArray[np.bool_] | None]],
    *,
    offset: float,
    rate: float = 1.0,
    where: str = "",
) -> NDArray[np.int64]:
    """Fit on the frames the time map puts inside the log until that set stops changing.

    Each fit moves the offset (and the rate), which moves frames into or out of the log's
    ``span``; the plane and the pixel alignments both refit on the new set until it is the
    one they were fitted on.

    Parameters
    ----------
    t : ndarray of shape (n_frames,)
        Video times — s.
    span : (float, float)
        Log times a frame must map into (the log's span less a margin) — s.
    fit : callable
        ``fit(frames) -> (offset, rate, left_out)``: fits on ``frames`` (indices into ``t``)
        and returns the new time map and a mask of shape (n_frames,) of frames to leave out
        of the next set (glitches), or None.
    offset, rate : float
        Start values — s, s/s.
    where : str
        Names the fit in the error messages (``" in pixels"``).

    Returns
    -------
    ndarray of int
        The frames of the last fit (stable).

    Raises
    ------
    SyncError
        Fewer than :data:`MIN_FIT_FRAMES` frames inside the log.
    ConvergenceError
        When the set still changes after ``_MAX_PASSES`` fits.
    """
    lo, hi = span
    selected: NDArray[np.int64] | None = None
    left_out = np.zeros(t.size, dtype=bool)
    for n_pass in range(_MAX_PASSES + 1):
        tau = rate * t + offset
        now = np.flatnonzero((tau >= lo) & (tau <= hi) & ~left_out)
        if selected is not None and np.array_equal(now, selected):
            return selected
        if n_pass == _MAX_PASSES:
            break
        if now.size < MIN_FIT_FRAMES:
            raise SyncError(
                f"only {now.size} video frames fall inside the joint log at offset "
                f"{offset:.3f} s (need {MIN_FIT_FRAMES}): the video and the log hardly overlap"
            )
        selected = now
        offset, rate, mask = fit(now)
        if mask is not None:
            left_out = mask
    raise ConvergenceError(
        f"the set of frames inside the joint log kept changing after {_MAX_PASSES} fits{where} "
        f"(offset now {offset:.4f} s)"
    )


@dataclass(frozen=True, eq=False)
class TimeFit:
    """A fitted time map.

    Attributes
    ----------
    offset : float
        ``t_log − rate · t_video`` — s.
    rate : float
        Log seconds per video second.
    offset_std, rate_std : float
        Standard deviations from the least-squares Jacobian, scaled by the residual
        variance (``rate_std`` is 0 when the rate was held at its start value).
    translation : ndarray of shape (n_axes,)
        Measured minus nominal position on the measured axes — mm.
    rms : float
        Root mean square of the residual coordinates — mm.
    frames : ndarray of int
        Indices (into the arrays given) of the frames used in the fit.
    n_evaluations : int
    """

    offset: float
    rate: float
    offset_std: float
    rate_std: float
    translation: NDArray[np.float64]
    rms: float
    frames: NDArray[np.int64]
    n_evaluations: int


def fit_time_map(
    chain: SerialChain,
    log: JointLog,
    t: NDArray[np.float64],
    coords: NDArray[np.float64],
    axis_index: tuple[int, ...],
    sigma: NDArray[np.float64] | None,
    *,
    offset: float,
    rate: float = 1.0,
    estimate_rate: bool = False,
    loss: str = "linear",
    f_scale: float = 1.0,
    margin: float = 0.0,
) -> TimeFit:
    """Refine the time map from a start value.

    Parameters
    ----------
    chain : SerialChain
        Nominal robot.
    log : JointLog
    t : ndarray of shape (n_frames,)
        Video times — s.
    coords : ndarray of shape (n_frames, n_axes)
        Measured coordinates — mm.
    axis_index : tuple of int
        The measured axes (0 = x, 1 = y, 2 = z), one per column of ``coords``.
    sigma : ndarray of shape (n_frames,) or None
        Per-frame standard deviation — mm (weights); None: equal weights.
    offset, rate : float
        Start values (s, s/s).
    estimate_rate : bool
        Fit the rate too (otherwise it stays at ``rate``).
    loss : str
        :func:`scipy.optimize.least_squares` loss (``linear``, ``huber``, ``soft_l1``, ...).
    f_scale : float
        Inlier scale of a robust loss — in units of ``sigma`` (mm without sigma).
    margin : float
        Frames mapped closer than this (s) to either end of the log are left out of the fit,
        so that the frame set stays inside the log while the offset moves.

    Returns
    -------
    TimeFit

    Raises
    ------
    SyncError
        Too few frames inside the log, or a track that does not constrain the offset.
    ConvergenceError
        When the least-squares solver fails.
    """
    cols = tuple(axis_index)
    w = 1.0 / (np.ones(t.size) if sigma is None else sigma)
    state: dict[str, Any] = {"rate": rate, "offset": offset}

    def fit(selected: NDArray[np.int64]) -> tuple[float, float, None]:
        tv = t[selected]
        r, off = state["rate"], state["offset"]
        prob = _Problem(
            chain,
            log,
            cols,
            tv,
            coords[selected],
            w[selected],
            float(tv.mean()),
            None if estimate_rate else r,
        )
        q0, _ = interpolate_joints(log, np.clip(r * tv + off, *log.span))
        shift0 = np.mean(prob.meas - tcp_position(chain, q0)[:, list(cols)], axis=0)
        x0 = np.concatenate([[r * prob.t_ref + off], [r] if estimate_rate else [], shift0])
        from scipy.optimize import least_squares  # ~0.4 s to import: only when a fit runs

        res = least_squares(
            _residual,
            x0,
            jac=_jacobian,
            method="trf",
            loss=loss,
            f_scale=f_scale,
            x_scale="jac",
            args=(prob,),
        )
        if res.status < 1:
            raise ConvergenceError(
                f"the time-offset fit did not converge after {res.nfev} evaluations: {res.message}"
            )
        r = float(res.x[1]) if estimate_rate else r
        state.update(prob=prob, res=res, rate=r, offset=float(res.x[0] - r * prob.t_ref))
        return state["offset"], r, None

    span = (log.span[0] + margin, log.span[1] - margin)
    selected = refit_frames(t, span, fit, offset=offset, rate=rate)
    prob, res, rate, offset = state["prob"], state["res"], state["rate"], state["offset"]
    var_off, rate_std = time_map_variance(
        res.jac, 2.0 * res.cost, prob.n_time, prob.t_ref, where="in the measured plane"
    )
    n_time = prob.n_time
    raw = _residual(res.x, prob).reshape(-1, len(cols)) / prob.w[:, None]
    return TimeFit(
        offset=offset,
        rate=float(rate),
        offset_std=float(np.sqrt(max(var_off, 0.0))),
        rate_std=rate_std,
        translation=np.array(res.x[n_time:], dtype=float),
        rms=float(np.sqrt(np.mean(raw**2))),
        frames=selected,
        n_evaluations=int(res.nfev),
    )


def time_map_variance(
    jac: NDArray[np.float64], chi2: float, n_time: int, t_ref: float, *, where: str
) -> tuple[float, float]:
    """Variance of a time map's offset and std of its rate, the nuisance columns (translation,
    camera) projected out — SVDs, no normal equations.

    Parameters
    ----------
    jac : ndarray of shape (m, p)
        Weighted Jacobian at the solution; its first ``n_time`` columns are ``b`` (and the
        rate) of ``t_log = rate · (t_video − t_ref) + b``.
    chi2 : float
        Sum of the squared weighted residuals (twice a robust loss's cost): with ``m − p``
        degrees of freedom it scales the covariance.
    n_time : {1, 2}
    t_ref : float
        s.
    where : str
        Where the robot is seen, for the message ("in the image", "in the measured plane").

    Returns
    -------
    var_offset : float
        s² (of the offset at ``t_video = 0``).
    rate_std : float
        0 when the rate is not fitted.

    Raises
    ------
    SyncError
        When the samples do not constrain the offset beyond what the nuisances explain.
    """
    jt, jn = jac[:, :n_time], jac[:, n_time:]
    if jn.shape[1]:
        norms = np.linalg.norm(jn, axis=0)
        u, s, _ = np.linalg.svd(jn / np.where(norms > 0, norms, 1.0), full_matrices=False)
        u = u[:, s > 1e-9 * s[0]]
        jt = jt - u @ (u.T @ jt)
    _, sv, vt = np.linalg.svd(jt, full_matrices=False)
    if sv[-1] <= 1e-8 * np.linalg.norm(jac[:, :n_time]):
        raise SyncError(
            f"the video track does not constrain the time offset: the robot hardly moves {where} "
            "while the video and the log overlap"
        )
    m, p = jac.shape
    cov = (vt.T / sv**2) @ vt * (chi2 / max(m - p, 1))
    if n_time == 2:
        var_off = cov[0, 0] + t_ref**2 * cov[1, 1] - 2 * t_ref * cov[0, 1]
        return float(var_off), float(np.sqrt(cov[1, 1]))
    return float(cov[0, 0]), 0.0


@dataclass(frozen=True, eq=False)
class _Problem:
    """One least-squares problem: fixed frames, parameters ``[b, (rate), shift...]``.

    ``t_log = rate · (t_video − t_ref) + b``: centring on ``t_ref`` decorrelates b and rate.
    """

    chain: SerialChain
    log: JointLog
    cols: tuple[int, ...]
    tv: NDArray[np.float64]
    meas: NDArray[np.float64]
    w: NDArray[np.float64]
    t_ref: float
    rate_fixed: float | None

    @property
    def n_time(self) -> int:
        return 1 if self.rate_fixed is not None else 2

    def joints(self, x: NDArray) -> tuple[NDArray, NDArray]:
        rate = self.rate_fixed if self.rate_fixed is not None else x[1]
        return interpolate_joints(
            self.log, np.clip(rate * (self.tv - self.t_ref) + x[0], *self.log.span)
        )


def _residual(x: NDArray, prob: _Problem) -> NDArray:
    q, _ = prob.joints(x)
    p = tcp_position(prob.chain, q)[:, list(prob.cols)]
    return ((prob.meas - p - x[prob.n_time :]) * prob.w[:, None]).ravel()


def _jacobian(x: NDArray, prob: _Problem) -> NDArray:
    q, qdot = prob.joints(x)
    cols, k, n_time = list(prob.cols), len(prob.cols), prob.n_time
    vel = np.einsum("nij,nj->ni", joint_jacobian(prob.chain, q)[:, :3, :], qdot)[:, cols]
    out = np.empty((prob.tv.size, k, n_time + k))
    out[:, :, 0] = -vel * prob.w[:, None]
    if n_time == 2:
        out[:, :, 1] = -vel * ((prob.tv - prob.t_ref) * prob.w)[:, None]
    out[:, :, n_time:] = -np.eye(k)[None] * prob.w[:, None, None]
    return out.reshape(prob.tv.size * k, n_time + k)
