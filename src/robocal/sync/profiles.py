"""Coarse alignment: speed profiles on uniform grids and their masked cross-correlation.

The video's speed comes from smoothed finite differences of the measured coordinates, the
log's from the nominal robot's forward kinematics projected on the same axes; both are
resampled on grids of one step and smoothed with one Gaussian kernel, so their shapes agree
although the robots differ by their calibration errors. Speed (not velocity) is used: it does
not change when the measured axes are rotated or mirrored.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robocal.model.chain import SerialChain
from robocal.model.kinematics import tcp_position
from robocal.sync.joints import JointLog, interpolate_joints

__all__ = [
    "SpeedProfile",
    "log_speed_profile",
    "masked_correlation",
    "peak_candidates",
    "video_speed_profile",
]


@dataclass(frozen=True, eq=False)
class SpeedProfile:
    """A speed sampled on a uniform grid.

    Attributes
    ----------
    t0 : float
        Time of the first sample — s (on the clock of its source).
    step : float
        Grid step — s.
    speed : ndarray of shape (n,)
        Speed in the measured axes — mm/s.
    valid : ndarray of shape (n,) of bool
        Samples backed by data (not in a gap, not at a smoothed edge).
    """

    t0: float
    step: float
    speed: NDArray[np.float64]
    valid: NDArray[np.bool_]

    @property
    def times(self) -> NDArray[np.float64]:
        """Sample times, shape (n,) — s."""
        return self.t0 + self.step * np.arange(self.speed.size)

    def at(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """Speed at times ``t`` (s), shape (n,) — mm/s; ``inf`` where the profile is invalid."""
        speed = np.where(self.valid, self.speed, np.inf)
        k = np.clip(np.rint((t - self.t0) / self.step).astype(np.int64), 0, speed.size - 1)
        return speed[k]


def _grid(t_first: float, t_last: float, step: float) -> NDArray[np.float64]:
    return t_first + step * np.arange(int(np.floor((t_last - t_first) / step)) + 1)


def _gaussian_smooth(x: NDArray, sigma: float) -> NDArray:
    """Gaussian smoothing along axis 0 with zeros beyond the ends (scipy.ndimage's
    ``gaussian_filter1d(x, sigma, axis=0, mode="constant")``, kernel truncated at 4 sigma).

    Parameters
    ----------
    x : ndarray of shape (n,) or (n, k)
        Samples on a uniform grid.
    sigma : float
        Kernel std — grid samples.

    Returns
    -------
    ndarray of the shape of ``x``
    """
    radius = int(4.0 * sigma + 0.5)
    kernel = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma) ** 2)
    kernel /= kernel.sum()
    cols = x.reshape(x.shape[0], -1)
    out = np.column_stack([np.convolve(c, kernel, mode="same") for c in cols.T])
    if x.shape[0] < kernel.size:  # np.convolve's "same" follows the longer input
        full = np.column_stack([np.convolve(c, kernel) for c in cols.T])
        out = full[radius : radius + x.shape[0]]
    return out.reshape(x.shape)


def _correlate_full(y: NDArray, x: NDArray) -> NDArray:
    """``c[k] = Σ_n y[n + k − (len(x) − 1)] · x[n]`` for every overlap (scipy.signal's
    ``correlate(y, x, mode="full")``), through real FFTs.

    Parameters
    ----------
    y, x : ndarray of shape (n_y,), (n_x,)

    Returns
    -------
    ndarray of shape (n_y + n_x − 1,)
        Lags ``−(n_x − 1) … n_y − 1``.
    """
    n = y.size + x.size - 1
    nfft = 1 << max(n - 1, 1).bit_length()
    spectrum = np.fft.rfft(y, nfft) * np.fft.rfft(x[::-1], nfft)
    return np.fft.irfft(spectrum, nfft)[:n]


def _speed(values: NDArray, weight: NDArray, step: float, smooth: float) -> tuple[NDArray, NDArray]:
    """Speed of (n, k) samples on a grid by normalised Gaussian smoothing and differences."""
    s = max(smooth / step, 0.5)
    w_s = _gaussian_smooth(weight, s)
    num = _gaussian_smooth(values * weight[:, None], s)
    smoothed = num / np.maximum(w_s, 1e-12)[:, None]
    speed = np.linalg.norm(np.gradient(smoothed, step, axis=0), axis=1)
    valid = (weight > 0) & (w_s > 0.8)  # the kernel sums to 1: drop smoothed edges and gaps
    return speed, valid


def video_speed_profile(
    t: NDArray[np.float64],
    coords: NDArray[np.float64],
    step: float,
    smooth: float,
    max_gap: float,
) -> SpeedProfile:
    """Speed of the measured track on a uniform grid of the video clock.

    Parameters
    ----------
    t : ndarray of shape (n_frames,)
        Frame times — s, strictly increasing.
    coords : ndarray of shape (n_frames, n_axes)
        Measured coordinates — mm.
    step : float
        Grid step — s.
    smooth : float
        Standard deviation of the Gaussian smoothing — s.
    max_gap : float
        Longer gaps between frames (s) are not bridged: the grid there is invalid.

    Returns
    -------
    SpeedProfile
    """
    grid = _grid(float(t[0]), float(t[-1]), step)
    values = np.column_stack([np.interp(grid, t, c) for c in coords.T])
    i = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, t.size - 2)
    weight = ((t[i + 1] - t[i]) <= max_gap).astype(float)
    speed, valid = _speed(values, weight, step, smooth)
    return SpeedProfile(float(grid[0]), step, speed, valid)


def log_speed_profile(
    chain: SerialChain,
    log: JointLog,
    axis_index: tuple[int, ...],
    step: float,
    smooth: float,
    *,
    to_measured: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None = None,
) -> SpeedProfile:
    """Speed of the nominal robot's tool point, in the measured axes, on the log clock.

    Parameters
    ----------
    chain : SerialChain
        Nominal robot.
    log : JointLog
    axis_index : tuple of int
        Measured axes (0 = x, 1 = y, 2 = z).
    step, smooth : float
        Grid step and smoothing standard deviation — s.
    to_measured : callable, optional
        Maps the tool positions, shape (n, 3) — mm, base frame, to what the video measures,
        shape (n, k) (e.g. a camera's pixels, px: then the speed is px/s); default: their
        ``axis_index`` columns (mm).

    Returns
    -------
    SpeedProfile
    """
    grid = _grid(*log.span, step)
    q, _ = interpolate_joints(log, grid)
    tcp = tcp_position(chain, q)
    values = tcp[:, list(axis_index)] if to_measured is None else to_measured(tcp)
    speed, valid = _speed(values, np.ones(grid.size), step, smooth)
    return SpeedProfile(float(grid[0]), step, speed, valid)


def masked_correlation(
    video: SpeedProfile, log: SpeedProfile
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Pearson correlation of two profiles over their overlap, for every grid lag.

    At lag ``k`` video sample ``i`` pairs with log sample ``i + k``, i.e. the offset
    ``t_log − t_video = log.t0 − video.t0 + k · step``. Only samples valid in both count.

    Parameters
    ----------
    video : SpeedProfile
        Speed of the tracked target (mm/s) on the video clock; its ``step`` (s) is the lag
        step.
    log : SpeedProfile
        Speed predicted from the joint log (mm/s) on the log clock, on the same grid step.

    Returns
    -------
    offsets : ndarray of shape (n_lags,)
        Candidate offsets — s.
    r : ndarray of shape (n_lags,)
        Correlation coefficient (NaN where the overlap has no variance).
    overlap : ndarray of shape (n_lags,)
        Number of grid samples valid in both.
    """
    wa, wb = video.valid.astype(float), log.valid.astype(float)
    a = np.where(video.valid, video.speed - video.speed[video.valid].mean(), 0.0)
    b = np.where(log.valid, log.speed - log.speed[log.valid].mean(), 0.0)

    def corr(x: NDArray, y: NDArray) -> NDArray:
        return _correlate_full(y, x)

    n = np.rint(corr(wa, wb))
    sa, sb = corr(a, wb), corr(wa, b)
    saa, sbb, sab = corr(a * a, wb), corr(wa, b * b), corr(a, b)
    n2 = np.maximum(n, 1.0) ** 2
    va, vb = (n * saa - sa * sa) / n2, (n * sbb - sb * sb) / n2  # variances over the overlap
    ok = (
        (n > 2)
        & (va > 1e-10 * np.mean(a[video.valid] ** 2))
        & (vb > 1e-10 * np.mean(b[log.valid] ** 2))
    )
    r = np.full(n.size, np.nan)
    r[ok] = (n * sab - sa * sb)[ok] / n2[ok] / np.sqrt(va[ok] * vb[ok])
    lags = np.arange(-(video.speed.size - 1), log.speed.size)
    return log.t0 - video.t0 + lags * video.step, r, n


def peak_candidates(
    offsets: NDArray[np.float64],
    r: NDArray[np.float64],
    allowed: NDArray[np.bool_],
    *,
    separation: float,
    ambiguity: float,
    max_candidates: int = 8,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The best correlation peak and every separated peak within ``ambiguity`` of it.

    Parameters
    ----------
    offsets, r : ndarray of shape (n_lags,)
        From :func:`masked_correlation`.
    allowed : ndarray of shape (n_lags,) of bool
        Lags that satisfy the overlap and ``max_offset`` conditions.
    separation : float
        Peaks closer than this to a better one are the same peak — s.
    ambiguity : float
        Relative margin: peaks with ``r ≥ (1 − ambiguity) · r_best`` are candidates.
    max_candidates : int

    Returns
    -------
    offsets : ndarray of shape (n_candidates,)
        Peak offsets refined by a parabola through the three samples at the peak — s,
        best first.
    r : ndarray of shape (n_candidates,)
        Their correlation.
    """
    score = np.where(allowed & np.isfinite(r), r, -np.inf)
    left = np.concatenate([[-np.inf], score[:-1]])
    right = np.concatenate([score[1:], [-np.inf]])
    peaks = np.flatnonzero(np.isfinite(score) & (score >= left) & (score >= right))
    peaks = peaks[np.argsort(-score[peaks], kind="stable")]
    if peaks.size == 0:
        return np.empty(0), np.empty(0)
    best = score[peaks[0]]
    keep: list[int] = []
    step = float(offsets[1] - offsets[0]) if offsets.size > 1 else 1.0
    for k in peaks:
        if score[k] < best - ambiguity * abs(best) or len(keep) == max_candidates:
            break
        if all(abs(k - j) * step >= separation for j in keep):
            keep.append(int(k))
    idx = np.array(keep)
    shift = np.zeros(idx.size)
    inner = (idx > 0) & (idx < score.size - 1)
    k = idx[inner]
    lo, mid, hi = score[k - 1], score[k], score[k + 1]
    curv = lo - 2 * mid + hi
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(np.isfinite(lo + hi) & (curv < 0), 0.5 * (lo - hi) / curv, 0.0)
    shift[inner] = np.clip(frac, -0.5, 0.5)
    return offsets[idx] + shift * step, score[idx]
