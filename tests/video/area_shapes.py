"""An independent generator of calibration features: exact pixel-area coverage, per sub-row.

Not robocal's renderer: each image row is cut into ``sub`` horizontal lines; on each line the
convex shapes (rectangles seen through a homography, discs) are exact intervals, whose overlap
with every pixel is exact. Only the row direction is sampled (midpoint rule): an edge's
position is off by at most ``0.5 / sub`` px (1e-3 px at the default 512), less when tilted.
Pixels: ``u`` right, ``v`` down, (0, 0) the centre of the top-left pixel.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

CROSS_OUT, CROSS_BACK, CROSS_INK = 120.0, 235.0, 20.0
RING_OUT, RING_BAR, RING_DARK, RING_DOT = 120.0, 70.0, 20.0, 240.0


def _rows(shape: tuple[int, int], sub: int) -> Array:
    f = (np.arange(sub) + 0.5) / sub - 0.5
    return (np.arange(shape[0])[:, None] + f[None, :]).reshape(-1)  # (h * sub,)


def _polygon_spans(vertices: Array, y: Array) -> tuple[Array, Array]:
    """[left, right] of a convex polygon (k, 2) on each line ``y`` (empty: left > right)."""
    p0, p1 = vertices, np.roll(vertices, -1, axis=0)
    dy = p1[:, 1] - p0[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (y[:, None] - p0[None, :, 1]) / dy[None, :]
    x = p0[None, :, 0] + t * (p1[None, :, 0] - p0[None, :, 0])
    ok = (t >= 0) & (t <= 1) & (dy[None, :] != 0)
    left = np.where(ok, x, np.inf).min(axis=1)
    right = np.where(ok, x, -np.inf).max(axis=1)
    return left, right


def _disc_spans(center: Array, radius: float, y: Array) -> tuple[Array, Array]:
    h = np.sqrt(np.clip(radius**2 - (y - center[1]) ** 2, 0.0, None))
    inside = np.abs(y - center[1]) < radius
    return np.where(inside, center[0] - h, np.inf), np.where(inside, center[0] + h, -np.inf)


def _overlap(span: tuple[Array, Array], width: int) -> Array:
    """Length of each line's span inside each pixel column, shape (lines, width)."""
    lo = np.arange(width) - 0.5
    left = np.maximum(span[0][:, None], lo[None, :])
    right = np.minimum(span[1][:, None], lo[None, :] + 1.0)
    return np.clip(right - left, 0.0, None)


def _meet(a: tuple[Array, Array], b: tuple[Array, Array]) -> tuple[Array, Array]:
    return np.maximum(a[0], b[0]), np.minimum(a[1], b[1])


def _to_image(homography: Array, pts: Array) -> Array:
    q = np.column_stack([pts, np.ones(len(pts))]) @ homography.T
    return q[:, :2] / q[:, 2:]


def _rect(c0: float, c1: float, h0: float, h1: float) -> Array:
    return np.array(
        [[c0 - h0, c1 - h1], [c0 + h0, c1 - h1], [c0 + h0, c1 + h1], [c0 - h0, c1 + h1]]
    )


def cross_image(
    shape: tuple[int, int],
    homography: Array,
    arm_width: float,
    *,
    sub: int = 512,
) -> NDArray[np.float32]:
    """A reference cross as the renderer draws it (``scene.py``'s proportions), area-exact.

    Parameters
    ----------
    shape : (height, width)
        px.
    homography : ndarray of shape (3, 3)
        Cross coordinates (its centre at the origin, in units of the arm width) to image px.
    arm_width : float
        Only sets the proportions: back square half size ``arm_width / 0.1875``, arms
        ``0.75 ×`` that long from the centre (the cross's own units, like the homography's).
    sub : int
        Lines per pixel row.

    Returns
    -------
    ndarray of shape (height, width), float32
        Grey levels: outside 120, back square 235, ink 20.
    """
    back = arm_width / 0.1875
    arm, hw = 0.75 * back, 0.5 * arm_width
    y = _rows(shape, sub)
    spans = [
        _polygon_spans(_to_image(homography, _rect(0.0, 0.0, *half)), y)
        for half in ((back, back), (arm, hw), (hw, arm))
    ]
    w = shape[1]
    ink = _overlap(spans[1], w) + _overlap(spans[2], w) - _overlap(_meet(spans[1], spans[2]), w)
    img = (
        CROSS_OUT
        + (CROSS_BACK - CROSS_OUT) * _overlap(spans[0], w)
        + (CROSS_INK - CROSS_BACK) * ink
    )
    return img.reshape(shape[0], sub, w).mean(axis=1).astype(np.float32)


def ring_end_image(
    shape: tuple[int, int],
    center: tuple[float, float],
    px_per_mm: float,
    *,
    bar_angle: float = 0.0,
    sub: int = 512,
) -> NDArray[np.float32]:
    """A stick end as the renderer draws it: bar (1.5 mm half width), ring 4.5 mm, dot 2.5 mm.

    Parameters
    ----------
    shape : (height, width)
        px.
    center : (u, v)
        px.
    px_per_mm : float
    bar_angle : float
        Direction of the stick from this end — radians from ``u`` toward ``v``.
    sub : int
        Lines per pixel row.
    """
    c = np.asarray(center, float)
    d = np.array([np.cos(bar_angle), np.sin(bar_angle)])
    n = np.array([-d[1], d[0]])
    length, hw = 1000.0, 1.5 * px_per_mm
    bar = np.array([c - hw * n, c + length * d - hw * n, c + length * d + hw * n, c + hw * n])
    y = _rows(shape, sub)
    w = shape[1]
    s_bar = _polygon_spans(bar, y)
    s_ring = _disc_spans(c, 4.5 * px_per_mm, y)
    s_dot = _disc_spans(c, 2.5 * px_per_mm, y)
    bar_only = _overlap(s_bar, w) - _overlap(_meet(s_bar, s_ring), w)
    img = (
        RING_OUT
        + (RING_BAR - RING_OUT) * bar_only
        + (RING_DARK - RING_OUT) * _overlap(s_ring, w)
        + (RING_DOT - RING_DARK) * _overlap(s_dot, w)
    )
    return img.reshape(shape[0], sub, w).mean(axis=1).astype(np.float32)


def similarity(center: tuple[float, float], scale: float, angle: float) -> Array:
    """Homography of a rotation by ``angle`` (radians), a scale, then a shift to ``center``."""
    c, s = scale * np.cos(angle), scale * np.sin(angle)
    return np.array([[c, -s, center[0]], [s, c, center[1]], [0.0, 0.0, 1.0]])


def tilted(center: tuple[float, float], angle: float, keystone: tuple[float, float]) -> Array:
    """Similarity (scale 1) times a perspective row ``(kx, ky, 1)`` — mild keystone (1/px)."""
    h = similarity((0.0, 0.0), 1.0, angle)
    h[2, :2] = keystone
    shift = np.array([[1.0, 0.0, center[0]], [0.0, 1.0, center[1]], [0.0, 0.0, 1.0]])
    return shift @ h
