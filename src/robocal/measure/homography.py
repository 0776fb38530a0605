"""Homographies of the plane calibration: the stick's similarity and the fit through points.

A homography ``H`` (3 × 3) maps undistorted image pixels to plane millimetres,
``plane_mm ~ H · (u, v, 1)``. :func:`stick_homography` builds the stick method's similarity
(one scale, a rotation, possibly a reflection); :func:`fit_homography` fits ≥ 4 reference
points (normalised DLT by ``cv2.findHomography`` without RANSAC, refined by Gauss–Newton).
Points given in 3-D that are not all in the filmed plane fix a projective camera instead
(:func:`fit_projection`, ≥ 6 points not all in one plane), which gives the homography of any
plane of the filmed orientation (:func:`projection_homography`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from robocal.camera.lens import LensModel
from robocal.errors import InputError
from robocal.measure.calib_file import AxesSpec, StickSpec

__all__ = [
    "apply_homography",
    "dlt_rank_ok",
    "fit_homography",
    "fit_projection",
    "projection_homography",
    "stick_homography",
]

_DEGENERATE = 1e-6  # relative singular value below which a point set is degenerate


def apply_homography(H: NDArray, xy: NDArray) -> tuple[NDArray, NDArray]:
    """Points mapped by a homography, shape (n, 2), and the homogeneous weights, shape (n,)."""
    num = xy @ H[:2, :2].T + H[:2, 2]
    w = xy @ H[2, :2] + H[2, 2]
    return num / w[:, None], w


def _normalizer(p: NDArray) -> NDArray:
    """Hartley's similarity: centroid to 0, mean distance √2."""
    c = p.mean(axis=0)
    spread = float(np.sqrt(np.mean(np.sum((p - c) ** 2, axis=1))))
    s = math.sqrt(2) / spread if spread > 0 else 1.0
    return np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1.0]])


def dlt_rank_ok(src: NDArray, dst: NDArray) -> bool:
    """Whether ≥ 4 correspondences fix a unique homography (normalised DLT matrix of rank 8)."""
    a = src @ _normalizer(src)[:2, :2].T + _normalizer(src)[:2, 2]
    b = dst @ _normalizer(dst)[:2, :2].T + _normalizer(dst)[:2, 2]
    n = len(a)
    x, y = a.T
    u, v = b.T
    one, zero = np.ones(n), np.zeros(n)
    A = np.empty((2 * n, 9))
    A[0::2] = np.column_stack([x, y, one, zero, zero, zero, -u * x, -u * y, -u])
    A[1::2] = np.column_stack([zero, zero, zero, x, y, one, -v * x, -v * y, -v])
    s = np.linalg.svd(A, compute_uv=False)
    return bool(s[7] > _DEGENERATE * s[0])


def _second_axis(e1: NDArray, which: str, source: str) -> NDArray:
    """The image direction of the second axis: the perpendicular of e1 pointing ``which``."""
    perp = np.array([e1[1], -e1[0]])  # e1 turned counterclockwise on screen (v down)
    comp = {"up": -perp[1], "down": perp[1], "left": -perp[0], "right": perp[0]}[which]
    if abs(comp) < 0.5:
        alt = "left or right" if which in ("up", "down") else "up or down"
        raise InputError(
            f"field 'axes.second_axis': '{which}' is ambiguous when the first axis points "
            f"{'up or down' if which in ('up', 'down') else 'left or right'} in the image; "
            f"say {alt}",
            source=source,
        )
    return perp if comp > 0 else -perp


def stick_homography(
    stick: StickSpec, axes: AxesSpec, camera: LensModel | None, source: str
) -> NDArray:
    raw = np.array([stick.a, stick.b, axes.origin, axes.axis_point], dtype=float)
    a, b, o, q = camera.undistort_points(raw) if camera is not None else raw
    px_len = float(np.hypot(*(b - a)))
    if px_len < 1e-6:
        raise InputError(
            f"field 'stick.b': the stick's ends a and b are the same pixel "
            f"({stick.a[0]:g}, {stick.a[1]:g}); expected a stick of non-zero "
            "length in the image",
            source=source,
        )
    axis_len = float(np.hypot(*(q - o)))
    if axis_len < 1e-6:
        raise InputError(
            "field 'axes.axis_point': expected a point away from the origin on "
            f"the first axis, got the origin itself ({axes.origin[0]:g}, "
            f"{axes.origin[1]:g})",
            source=source,
        )
    scale = stick.length / px_len
    e1 = (q - o) / axis_len
    e2 = _second_axis(e1, axes.second_axis, source)
    R = scale * np.vstack([e1, e2])
    H = np.eye(3)
    H[:2, :2] = R
    H[:2, 2] = np.asarray(axes.origin_mm) - R @ o
    return H


def _refine(H: NDArray, px: NDArray, mm: NDArray, steps: int = 20) -> NDArray:
    """Gauss–Newton polish of ``H`` on the plane residuals (mm), in normalised coordinates.

    ``cv2.findHomography`` already minimises the same cost; this brings the solution from its
    ~1e-5 relative precision to that of float64 (exact reference points map exactly).
    """
    Tp, Tm = _normalizer(px), _normalizer(mm)
    xn = px @ Tp[:2, :2].T + Tp[:2, 2]
    mn = mm @ Tm[:2, :2].T + Tm[:2, 2]
    hn = Tm @ H @ np.linalg.solve(Tp, np.eye(3))
    hn = hn / np.linalg.norm(hn)
    xh = np.column_stack([xn, np.ones(len(xn))])

    def resid(h: NDArray) -> NDArray:
        p, _ = apply_homography(h, xn)
        return (p - mn).ravel()

    r = resid(hn)
    cost = float(r @ r)
    for _ in range(steps):
        p, w = apply_homography(hn, xn)
        jac = np.zeros((len(xn), 2, 9))
        jac[:, 0, 0:3] = xh / w[:, None]
        jac[:, 1, 3:6] = xh / w[:, None]
        jac[:, :, 6:9] = -p[:, :, None] * xh[:, None, :] / w[:, None, None]
        step = np.linalg.lstsq(jac.reshape(-1, 9), -r, rcond=None)[0]
        trial = hn + step.reshape(3, 3)
        trial = trial / np.linalg.norm(trial)
        r_new = resid(trial)
        new_cost = float(r_new @ r_new)
        if not new_cost < cost:
            break
        hn, r, cost = trial, r_new, new_cost
    out = np.linalg.solve(Tm, hn @ Tp)
    return out / out[2, 2]


def fit_homography(px: NDArray, mm: NDArray, source: str) -> NDArray:
    n = len(px)
    if n < 4:
        raise InputError(
            f"field 'points': method homography needs at least 4 reference points "
            f"(no three in a line), got {n}",
            source=source,
        )
    if not dlt_rank_ok(px, mm):
        raise InputError(
            "field 'points': the reference points are degenerate (coincident or "
            "collinear: expected at least 4 with no three in a line, in the image "
            "and in the plane)",
            source=source,
        )
    import cv2  # ~0.1 s to import: only when a homography is fitted

    H, _ = cv2.findHomography(px.astype(np.float64), mm.astype(np.float64), 0)
    if H is None or not np.all(np.isfinite(H)) or abs(H[2, 2]) < 1e-300:
        raise InputError("field 'points': no homography fits these reference points", source=source)
    H = _refine(H / H[2, 2], px, mm)
    # non-singular (in normalised coordinates) and every point in front of the horizon
    Hn = _normalizer(mm) @ H @ np.linalg.solve(_normalizer(px), np.eye(3))
    s = np.linalg.svd(Hn, compute_uv=False)
    _, w = apply_homography(H, px)
    if s[2] <= _DEGENERATE * s[0] or not (np.all(w > 0) or np.all(w < 0)):
        raise InputError(
            "field 'points': the reference points are degenerate or inconsistent "
            "(no three in a line; check that px and mm belong together)",
            source=source,
        )
    return H if np.all(w > 0) else -H


def fit_projection(px: NDArray, xyz: NDArray, source: str) -> NDArray:
    """The projective camera ``(u, v, 1) ~ P · (x, y, z, 1)`` through ≥ 6 points (normalised
    linear DLT), with the sign that gives the points positive depth.

    Parameters
    ----------
    px : ndarray of shape (m, 2)
        Undistorted image positions — px.
    xyz : ndarray of shape (m, 3)
        Their base-frame positions — mm, not all in one plane.
    source : str
        For messages.

    Returns
    -------
    ndarray of shape (3, 4)

    Raises
    ------
    InputError
        Fewer than 6 points, or points all in one plane (or a line).
    """
    n = len(px)
    if n < 6:
        raise InputError(
            "field 'points': xyz points not all at one offset from the filmed plane fix the "
            f"camera only as at least 6 points not all in one plane, got {n}",
            source=source,
        )
    tp = _normalizer(px)
    c = xyz.mean(axis=0)
    spread = float(np.sqrt(np.mean(np.sum((xyz - c) ** 2, axis=1))))
    s3 = math.sqrt(3) / spread if spread > 0 else 1.0
    t3 = np.diag([s3, s3, s3, 1.0])
    t3[:3, 3] = -s3 * c
    a = px @ tp[:2, :2].T + tp[:2, 2]
    X = np.column_stack([(xyz - c) * s3, np.ones(n)])
    zero = np.zeros((n, 4))
    A = np.empty((2 * n, 12))
    A[0::2] = np.hstack([X, zero, -a[:, :1] * X])
    A[1::2] = np.hstack([zero, X, -a[:, 1:] * X])
    _, sv, vt = np.linalg.svd(A)
    centred = np.linalg.svd(xyz - c, compute_uv=False)
    if centred[2] <= _DEGENERATE * centred[0] or sv[10] <= _DEGENERATE * sv[0]:
        raise InputError(
            "field 'points': the xyz points are not at one offset from the filmed plane but "
            "all lie in one plane (or a line); expected them in the filmed plane, or at "
            "least 6 not all in one plane",
            source=source,
        )
    P = np.linalg.solve(tp, vt[-1].reshape(3, 4) @ t3)
    depth = np.column_stack([xyz, np.ones(n)]) @ P[2]
    return P if np.median(depth) > 0 else -P


def projection_homography(P: NDArray, first: int, normal: int, offset: float) -> NDArray:
    """The homography from undistorted pixels to the plane ``X[normal] = offset`` of a
    projective camera, plane coordinates ``(X[first], X[2])``.

    Parameters
    ----------
    P : ndarray of shape (3, 4)
        Camera (:func:`fit_projection`), points in front at positive depth.
    first, normal : int
        Base axes (0 x, 1 y) of the first plane coordinate and of the plane's normal.
    offset : float
        The plane's offset along its normal — mm.

    Returns
    -------
    ndarray of shape (3, 3)
        Positive homogeneous weight in front of the camera.
    """
    to_image = np.column_stack([P[:, first], P[:, 2], P[:, normal] * offset + P[:, 3]])
    return np.linalg.solve(to_image, np.eye(3))
