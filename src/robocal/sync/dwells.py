"""Stop-and-go trajectories: dwell segments in the video and the log, matched and averaged.

A dwell is where the robot stands still: in the video, the smoothed speed stays below a
threshold for at least a minimum duration; in the log, the joint speed is about zero. The
coarse time map pairs them in order; each video dwell is averaged into one observation at
the log's dwell joint angles, and the frames in transit between dwells are not used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robocal.sync.joints import JointLog

__all__ = ["DwellAverages", "average_dwells", "log_dwells", "match_dwells", "video_dwells"]


def _runs(mask: NDArray[np.bool_]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Start and stop (exclusive) indices of the runs of True in ``mask``."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)


def video_dwells(
    t: NDArray[np.float64],
    speed: NDArray[np.float64],
    threshold: float,
    min_duration: float,
    grow: float = 0.0,
) -> NDArray[np.float64]:
    """Time intervals where the video shows the robot at rest.

    Parameters
    ----------
    t : ndarray of shape (n_frames,)
        Frame times — s, increasing.
    speed : ndarray of shape (n_frames,)
        Smoothed speed at each frame — mm/s (``inf`` where unknown).
    threshold : float
        Rest means a speed below this — mm/s.
    min_duration : float
        Shortest dwell (after growing) — s.
    grow : float
        Widen each run by this at both ends — s (to undo the smoothing of ``speed``).

    Returns
    -------
    ndarray of shape (n_dwells, 2)
        Start and end of each dwell — s, video clock.
    """
    start, stop = _runs(speed < threshold)
    iv = np.column_stack([t[start] - grow, t[stop - 1] + grow]) if start.size else np.empty((0, 2))
    return iv[(iv[:, 1] - iv[:, 0]) >= min_duration]


def log_dwells(
    log: JointLog, joint_speed: float, min_duration: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Time intervals where the joint log stands still, and the joint angles there.

    Parameters
    ----------
    log : JointLog
    joint_speed : float
        A row interval whose fastest joint is slower than this (rad/s) is at rest.
    min_duration : float
        Shortest dwell — s.

    Returns
    -------
    intervals : ndarray of shape (n_dwells, 2)
        Start and end of each dwell — s, log clock.
    q : ndarray of shape (n_dwells, n_joints)
        Mean joint angles over the dwell's rows — radians.
    """
    rest = np.max(np.abs(np.diff(log.q, axis=0)), axis=1) / np.diff(log.t) < joint_speed
    start, stop = _runs(rest)  # interval k joins rows k and k + 1
    keep = (log.t[stop] - log.t[start]) >= min_duration
    start, stop = start[keep], stop[keep]
    if start.size == 0:
        return np.empty((0, 2)), np.empty((0, log.q.shape[1]))
    counts = stop - start + 1
    # mean over rows start..stop (disjoint segments): one reduceat over [start, stop + 1) pairs
    padded = np.vstack([log.q, np.zeros((1, log.q.shape[1]))])
    sums = np.add.reduceat(padded, np.column_stack([start, stop + 1]).ravel(), axis=0)[::2]
    q = sums / counts[:, None]
    return np.column_stack([log.t[start], log.t[stop]]), q


def match_dwells(
    log_iv: NDArray[np.float64], video_iv: NDArray[np.float64], offset: float, rate: float
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Pair each log dwell with the video dwell that covers it under the time map.

    A log dwell is matched when a video dwell covers at least half of it (mapped to the video
    clock). One video dwell may cover several log dwells when the transits between them are
    too short to show in the smoothed video speed; the averaging windows are then cut by the
    log dwells, which are disjoint.

    Parameters
    ----------
    log_iv : ndarray of shape (n_log, 2)
        Log dwells — s, log clock, in time order.
    video_iv : ndarray of shape (n_video, 2)
        Video dwells — s, video clock.
    offset, rate : float
        ``t_log = rate · t_video + offset``.

    Returns
    -------
    log_index, video_index : ndarray of shape (n_pairs,) of int
        In time order.
    """
    if log_iv.size == 0 or video_iv.size == 0:
        return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)
    mapped = (log_iv - offset) / rate
    lo = np.maximum(mapped[:, None, 0], video_iv[None, :, 0])
    hi = np.minimum(mapped[:, None, 1], video_iv[None, :, 1])
    overlap = np.maximum(hi - lo, 0.0)
    best = np.argmax(overlap, axis=1)
    covered = overlap[np.arange(len(mapped)), best] >= 0.5 * (mapped[:, 1] - mapped[:, 0])
    li = np.flatnonzero(covered)
    return li, best[li]


@dataclass(frozen=True, eq=False)
class DwellAverages:
    """One averaged position per dwell.

    Attributes
    ----------
    position : ndarray of shape (n, n_axes)
        Mean measured coordinates — mm.
    t : ndarray of shape (n,)
        Mean video time of the averaged frames — s.
    n_frames : ndarray of shape (n,) of int
        Frames averaged.
    sigma : ndarray of shape (n,) or None
        Standard deviation of each mean — mm (None when nothing gives a noise level).
    scatter : float
        Pooled standard deviation of the frames about their dwell means — mm.
    members : ndarray of shape (n_frames_in,) of int
        Dwell of each input frame, −1 for frames in no averaged window.
    """

    position: NDArray[np.float64]
    t: NDArray[np.float64]
    n_frames: NDArray[np.int64]
    sigma: NDArray[np.float64] | None
    scatter: float
    members: NDArray[np.int64]


def average_dwells(
    t: NDArray[np.float64],
    coords: NDArray[np.float64],
    sigma: NDArray[np.float64] | None,
    windows: NDArray[np.float64],
) -> DwellAverages:
    """Average the frames inside each window (disjoint, in time order).

    The standard deviation of a mean is ``s / √n``, with ``s`` the larger of the pooled scatter
    about the dwell means and (when given) the RMS per-frame sigma of that dwell.

    Parameters
    ----------
    t : ndarray of shape (n_frames,)
        Video times — s.
    coords : ndarray of shape (n_frames, n_axes)
        Measured coordinates — mm.
    sigma : ndarray of shape (n_frames,) or None
        Per-frame standard deviation — mm.
    windows : ndarray of shape (n, 2)
        Time windows — s, video clock, disjoint and sorted.

    Returns
    -------
    DwellAverages
    """
    n = len(windows)
    idx = np.searchsorted(windows[:, 0], t, side="right") - 1
    inside = (idx >= 0) & (t <= windows[np.clip(idx, 0, None), 1]) if n else np.zeros(t.size, bool)
    member = np.where(inside, idx, -1)
    sel = np.flatnonzero(inside)
    g = member[sel]
    count = np.bincount(g, minlength=n)
    safe = np.maximum(count, 1)
    mean = np.zeros((n, coords.shape[1]))
    for j in range(coords.shape[1]):  # two or three axes
        mean[:, j] = np.bincount(g, coords[sel, j], n)[:n] / safe
    t_mean = np.bincount(g, t[sel], n)[:n] / safe
    dev2 = np.sum((coords[sel] - mean[g]) ** 2)
    dof = (np.sum(np.maximum(count - 1, 0))) * coords.shape[1]
    scatter = float(np.sqrt(dev2 / dof)) if dof > 0 else 0.0
    if sigma is not None:
        rms_sigma = np.sqrt(np.bincount(g, sigma[sel] ** 2, n)[:n] / safe)
        s = np.maximum(rms_sigma, scatter)
    else:
        s = np.full(n, scatter)
    sig = s / np.sqrt(safe) if n and np.all(s > 0) else None
    return DwellAverages(mean, t_mean, count, sig, scatter, member)
