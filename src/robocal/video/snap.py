"""Snap a clicked point to the centre of a point-symmetric marker, to sub-pixel precision.

A template tracker follows whatever point was clicked: click 1.5 px beside the marker's centre
and every tracked position is 1.5 px off (≈ 1.5 mm at the paper's set-up). Discs, rings,
crosses, checkerboard corners and the stick's end markers are point-symmetric: the image around
the true centre equals itself turned by 180°. :func:`snap_to_center` finds that centre by
matching the patch against its own 180° rotation — the correlation peaks at twice the offset of
the guess from the centre — and iterates on sub-pixel resampled patches until the step is below
``tol`` px. No model of the marker is needed.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable, Sequence

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from robocal.errors import TrackingError
from robocal.video.autotrack import TrackTarget, track_video
from robocal.video.decode import iter_frames
from robocal.video.tracks import Track

__all__ = ["recentre_track", "snap_targets", "snap_to_center", "track_symmetric_marker"]


def _peak_offset(score: NDArray[np.float32]) -> tuple[float, float, float]:
    """Sub-pixel (dx, dy) of the maximum of a small score map from its centre, and the peak."""
    _, peak, _, (x, y) = cv2.minMaxLoc(score)
    h, w = score.shape
    dx = dy = 0.0
    if 0 < x < w - 1:
        lo, c, hi = score[y, x - 1], score[y, x], score[y, x + 1]
        den = lo - 2 * c + hi
        dx = 0.5 * (lo - hi) / den if den < 0 else 0.0
    if 0 < y < h - 1:
        u, c, d = score[y - 1, x], score[y, x], score[y + 1, x]
        den = u - 2 * c + d
        dy = 0.5 * (u - d) / den if den < 0 else 0.0
    return x + dx - (w - 1) / 2, y + dy - (h - 1) / 2, float(peak)


def snap_to_center(
    gray: ArrayLike,
    uv: ArrayLike,
    radius: float,
    *,
    search: float = 4.0,
    tol: float = 0.005,
    max_iter: int = 8,
    min_score: float = 0.6,
) -> tuple[NDArray[np.float64], float]:
    """The centre of the point-symmetric marker near ``uv``.

    Parameters
    ----------
    gray : array_like of shape (height, width)
        The frame (grey levels).
    uv : array_like of shape (2,)
        The clicked point — px (u right, v down, (0, 0) the centre of the top-left pixel).
    radius : float
        Half size of the patch compared with its rotation — px; about the marker's radius.
    search : float
        How far from ``uv`` the centre may be — px.
    tol : float
        Convergence threshold on the step — px.
    max_iter : int
    min_score : float
        Smallest symmetry score (NCC of the patch with its rotation) accepted.

    Returns
    -------
    center : ndarray of shape (2,)
        px.
    score : float
        Symmetry score in [-1, 1] at the centre (1: perfectly symmetric).

    Raises
    ------
    TrackingError
        The point is too near the border, nothing symmetric is found (flat or asymmetric
        surroundings), or the centre is farther than ``search`` px from ``uv``.
    """
    img = np.asarray(gray, dtype=np.float32)
    start = np.asarray(uv, dtype=float).reshape(2)
    h, w = img.shape[:2]
    r = max(2, math.ceil(radius))
    m = math.ceil(search) + 1
    half = r + 2 * m
    if not (half <= start[0] <= w - 1 - half and half <= start[1] <= h - 1 - half):
        raise TrackingError(
            f"point ({start[0]:.1f}, {start[1]:.1f}) px is within {half} px of the image border "
            f"({w}×{h}): cannot centre a {2 * r + 1} px patch on it"
        )
    center = start.copy()
    score = -1.0
    size_t = (2 * r + 1, 2 * r + 1)
    size_s = (2 * (r + 2 * m) + 1, 2 * (r + 2 * m) + 1)
    for _ in range(max_iter):
        c = (float(center[0]), float(center[1]))
        tpl = cv2.getRectSubPix(img, size_t, c)
        win = cv2.getRectSubPix(img, size_s, c)
        if float(tpl.std()) < 1e-3:
            raise TrackingError(f"no contrast around ({c[0]:.1f}, {c[1]:.1f}) px to centre on")
        res = cv2.matchTemplate(win, cv2.flip(tpl, -1), cv2.TM_CCOEFF_NORMED)
        # the rotated patch matches the window where its centre sits at the mirror point: the
        # peak offset is twice the error of the current centre
        dx, dy, score = _peak_offset(res)
        step = np.array([dx, dy]) / 2.0
        center = center + step
        if np.linalg.norm(center - start) > search:
            raise TrackingError(
                f"no symmetric marker within {search:g} px of ({start[0]:.1f}, {start[1]:.1f})"
            )
        if np.linalg.norm(step) < tol:
            break
    if score < min_score:
        raise TrackingError(
            f"the surroundings of ({start[0]:.1f}, {start[1]:.1f}) px are not point-symmetric "
            f"(score {score:.2f} < {min_score}): click on a disc, ring, cross or corner marker"
        )
    return center, score


def recentre_track(
    path: str | os.PathLike[str],
    track: Track,
    radius: float,
    *,
    every: int = 3,
    min_frames: int = 10,
) -> tuple[Track, NDArray[np.float64], int]:
    """Remove a template track's constant offset from the marker's centre of symmetry.

    A template track repeats the start point's offset from the marker's centre on every frame.
    This measures that offset on many frames (every ``every``-th ``ok`` frame: the centre of
    symmetry from the tracked position, :func:`snap_to_center`) and shifts the whole track by
    its median. Averaging over frames at many sub-pixel phases also cancels the phase-dependent
    bias of any single estimate; a motion-blurred marker stays point-symmetric about its mean
    position, so moving frames count too.

    Parameters
    ----------
    path : path-like
        The video the track came from.
    track : Track
    radius : float
        Snap patch radius — px (smaller than the marker, see :func:`snap_to_center`).
    every : int
        Use every ``every``-th ``ok`` frame.
    min_frames : int
        Fewest frames that must give an estimate.

    Returns
    -------
    track : Track
        The shifted track (statuses and scores unchanged).
    offset : ndarray of shape (2,)
        The shift applied — px.
    n_frames : int
        Frames that gave an estimate.

    Raises
    ------
    TrackingError
        Fewer than ``min_frames`` frames gave an estimate.
    """
    ok = np.flatnonzero(np.array([s == "ok" for s in track.status]))[:: max(1, every)]
    wanted = {int(track.frame[i]): i for i in ok}
    offsets = []
    if wanted:
        for frame in iter_frames(path, min(wanted), max(wanted) + 1):
            i = wanted.get(frame.index)
            if i is None:
                continue
            try:
                c, _ = snap_to_center(frame.gray, track.uv[i], radius, search=2.0)
            except TrackingError:
                continue
            offsets.append(c - track.uv[i])
    if len(offsets) < min_frames:
        raise TrackingError(
            f"only {len(offsets)} frames of {track.source} gave a centre of symmetry (need "
            f"{min_frames}): the marker is not point-symmetric or too small for radius {radius}"
        )
    shift = np.median(np.asarray(offsets), axis=0)
    moved = Track(
        frame=track.frame,
        t=track.t,
        uv=track.uv + shift,
        score=track.score,
        status=track.status,
        sigma=track.sigma,
        name=track.name,
        source=track.source,
    )
    return moved, shift, len(offsets)


def track_symmetric_marker(
    path: str | os.PathLike[str],
    click: ArrayLike,
    *,
    frame: int = 0,
    radius: float = 10.0,
    snap_radius: float | None = None,
    rest_frames: int = 1,
    mode: str = "template",
    progress: Callable[[int], None] | None = None,
) -> tuple[Track, dict[str, float]]:
    """Track a point-symmetric marker from a rough click, centred to sub-pixel precision.

    1. Snap the click to the marker's centre of symmetry on the mean of ``rest_frames`` frames
       from ``frame`` (use > 1 when the robot rests there: averaging lowers the noise);
    2. track it with the autotracker (:func:`robocal.video.autotrack.track_video`);
    3. remove the track's constant offset from the centre (:func:`recentre_track`).

    Parameters
    ----------
    path : path-like
    click : array_like of shape (2,)
        Rough marker position in frame ``frame`` — px.
    frame : int
    radius : float
        Autotracker template radius — px.
    snap_radius : float, optional
        Symmetry patch radius — px (default ``0.6 · radius``; keep it inside the marker).
    rest_frames : int
    mode : {"template", "centroid"}

    Returns
    -------
    track : Track
    info : dict
        ``snap_shift_u/v`` (click → centre, px), ``recentre_u/v`` (px), ``recentre_frames``.
    """
    sr = 0.6 * radius if snap_radius is None else snap_radius
    stop = frame + max(1, rest_frames)
    frames = [f.gray.astype(np.float32) for f in iter_frames(path, frame, stop)]
    if not frames:
        raise TrackingError(f"start frame {frame} is beyond the video {path}")
    start, _ = snap_to_center(np.mean(frames, axis=0), click, sr)
    target = TrackTarget(
        start=(float(start[0]), float(start[1])), frame=frame, radius=radius, mode=mode
    )
    track = track_video(path, [target], progress=progress)[target.name]
    c = np.asarray(click, dtype=float)
    info = {"snap_shift_u": float(start[0] - c[0]), "snap_shift_v": float(start[1] - c[1])}
    if mode == "template":
        track, shift, n = recentre_track(path, track, sr)
        info |= {
            "recentre_u": float(shift[0]),
            "recentre_v": float(shift[1]),
            "recentre_frames": float(n),
        }
    return track, info


def snap_targets(
    path: str | os.PathLike[str], targets: Sequence[TrackTarget], snap_radius: float
) -> list[TrackTarget]:
    """The targets with their start points snapped to the centre of symmetry (one decode).

    Parameters
    ----------
    path : path-like
        The video.
    targets : sequence of TrackTarget
    snap_radius : float
        Symmetry patch radius — px.

    Returns
    -------
    list of TrackTarget
        Same targets, ``start`` moved to the centre found in each one's start frame.
    """
    wanted = sorted({t.frame for t in targets})
    images: dict[int, NDArray[np.float32]] = {}
    for frame in iter_frames(path, wanted[0], wanted[-1] + 1):
        if frame.index in wanted:
            images[frame.index] = frame.gray.astype(np.float32)
    out = []
    for t in targets:
        if t.frame not in images:
            raise TrackingError(f"target '{t.name}': start frame {t.frame} is beyond the video")
        c, _ = snap_to_center(images[t.frame], t.start, snap_radius)
        out.append(dataclasses.replace(t, start=(float(c[0]), float(c[1]))))
    return out
