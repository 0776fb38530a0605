"""The centre of a point-symmetric marker near a point: :func:`snap_to_center`.

Discs, rings, crosses, checkerboard corners and the stick's end markers are point-symmetric:
the image around the true centre equals itself turned by 180°. :func:`snap_to_center` matches
the patch against its own 180° rotation — the correlation peaks at twice the offset of the guess
from the centre — and iterates on sub-pixel resampled patches until the step is below ``tol`` px.
No model of the marker is needed. Pixels: ``u`` right, ``v`` down, (0, 0) the centre of the
top-left pixel.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from robocal.errors import TrackingError

__all__ = ["snap_to_center"]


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
