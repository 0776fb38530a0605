"""Synthetic phone video of a robot's tool marker, with ground truth.

A pinhole camera (:mod:`robocal.measure.camera_model`) looks at the measurement plane. The
scene, defined in plane millimetres, holds a textured background, a calibration stick (a bar
with two end markers, 152 mm apart by default), reference crosses around the work area (for a
homography) and the tool marker — a dark disc in a light ring — following the tool centre
point; optionally the robot's links as thick lines and occluder patches over the marker.

Each pixel is rendered by inverse mapping: its supersamples (``supersample²`` per pixel) are
undistorted, turned into rays and intersected with the plane (the marker's own plane through
the TCP, parallel to the measurement plane); the scene is evaluated there with edges softened
over one sample. The static layer is rendered once; each frame re-renders only the marker's
box (and the links), averaging sub-frame renders over the exposure (motion blur; the frame's
time stamp is the exposure midpoint — of the first row when a rolling-shutter row time is
set). Gaussian sensor noise is added, and the grey picture becomes the Y plane of an H.264
``yuv420p`` video (full range, so decoded ``Y`` equals the rendered grey level).

Files written beside the video: ``TRUTH.csv`` (frame, t, t_log, u, v, plane_u, plane_v, x, y,
z, occluded — the projected TCP at each frame time) and ``SCENE.yaml`` (camera, plane, stick,
reference markers, rendering settings; mm and degrees).
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import av
import av.error
import cv2
import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray

from robocal.errors import InputError
from robocal.io import atomic_write_text, read_table, write_csv
from robocal.measure.camera_model import (
    Camera,
    camera_matrix,
    look_at_plane,
    pixel_rays,
    plane_to_normalized_matrix,
    project,
    undistort_pixels,
)
from robocal.model.chain import SerialChain, check_joint_angles
from robocal.model.kinematics import joint_frames, tcp_position
from robocal.plan.paths import Plane, named_plane

__all__ = [
    "TIME_BASE",
    "Motion",
    "RenderConfig",
    "RenderResult",
    "SceneInfo",
    "SceneRenderer",
    "Truth",
    "default_layout",
    "frame_times",
    "joint_motion",
    "point_motion",
    "prepare_scene",
    "read_scene",
    "read_truth",
    "render_video",
    "texture_at",
    "texture_raster",
    "write_frames_video",
    "write_scene",
    "write_truth",
]

#: Time base of the written videos (the MPEG 90 kHz clock): frame times are multiples of it.
TIME_BASE = Fraction(1, 90000)
#: Containers that keep the 1/90000 s time base (Matroska would round times to 1 ms).
VIDEO_SUFFIXES = (".mp4", ".mov")

# grey levels of the scene
_BACKGROUND_MEAN = 150.0
_MARKER_DARK, _MARKER_LIGHT = 25.0, 235.0
_STICK_BAR, _STICK_RING, _STICK_DOT = 70.0, 20.0, 240.0
_CROSS_BACK, _CROSS_INK = 235.0, 20.0
_LINK_GREY, _OCCLUDER_GREY = 95.0, 110.0

Array = NDArray[np.float64]


# =========================================================================== motion
@dataclass(frozen=True, eq=False)
class Motion:
    """The tool centre point over time: a joint log through forward kinematics, or points.

    Attributes
    ----------
    t : ndarray of shape (n,)
        Log times, strictly increasing — s.
    q : ndarray of shape (n, n_joints) or None
        Joint angles — radians (with ``chain``).
    xyz : ndarray of shape (n, 3) or None
        TCP positions — mm, base frame (when given directly).
    chain : SerialChain or None
    """

    t: Array
    q: Array | None = None
    xyz: Array | None = None
    chain: SerialChain | None = None

    @property
    def span(self) -> tuple[float, float]:
        """First and last log time — s."""
        return float(self.t[0]), float(self.t[-1])

    def _interp(self, table: Array, times: Array) -> Array:
        flat = times.ravel()
        return np.column_stack(
            [np.interp(flat, self.t, table[:, i]) for i in range(table.shape[1])]
        )

    def joints(self, times: ArrayLike) -> Array:
        """Joint angles interpolated linearly at ``times`` (held at the ends).

        Returns
        -------
        ndarray of shape (times.size, n_joints)
            radians.
        """
        if self.q is None:
            raise InputError("this motion has TCP positions only, no joint angles")
        return self._interp(self.q, np.asarray(times, dtype=float))

    def position(self, times: ArrayLike) -> Array:
        """TCP position at ``times`` (s, log clock; any shape), held at the log's ends.

        Returns
        -------
        ndarray of shape (*times.shape, 3)
            mm, base frame.
        """
        times = np.asarray(times, dtype=float)
        if self.xyz is not None:
            p = self._interp(self.xyz, times)
        else:
            if self.chain is None:
                raise InputError("this motion has neither TCP positions nor a robot")
            p = tcp_position(self.chain, self.joints(times))
        return p.reshape(*times.shape, 3)

    def link_points(self, times: ArrayLike) -> Array | None:
        """Origins of joint frames 0 … n (base to flange) at ``times``; None without a robot.

        Returns
        -------
        ndarray of shape (n_times, n_joints + 1, 3) or None
            mm, base frame.
        """
        if self.chain is None or self.q is None:
            return None
        q = self.joints(np.atleast_1d(np.asarray(times, dtype=float)))
        frames = joint_frames(self.chain, q)
        origins = frames[:, :-1, :3, 3]
        tool = frames[:, -1, :3, 3]
        base = np.asarray(getattr(self.chain, "base", np.eye(4)))
        if not np.allclose(tool, tcp_position(self.chain, q), atol=1e-6):
            origins = origins @ base[:3, :3].T + base[:3, 3]  # joint_frames without the base
        return origins


def _check_times(t: ArrayLike, what: str) -> Array:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise InputError(f"{what}: expected at least two time stamps (s), got {t.size}")
    if not np.all(np.isfinite(t)):
        raise InputError(f"{what}: expected finite time stamps (s)")
    steps = np.diff(t)
    if np.any(steps <= 0):
        row = int(np.flatnonzero(steps <= 0)[0]) + 2
        raise InputError(
            f"{what}: expected strictly increasing times, row {row} has t = {t[row - 1]:g} s "
            f"after {t[row - 2]:g} s",
            row=row,
            column="t",
        )
    return t


def joint_motion(chain: SerialChain, t: ArrayLike, q: ArrayLike) -> Motion:
    """A joint log: times (s) and joint angles (radians) of ``chain``.

    Parameters
    ----------
    chain : SerialChain
    t : array_like of shape (n,)
        s, strictly increasing.
    q : array_like of shape (n, n_joints)
        radians.
    """
    t = _check_times(t, "joint log")
    q = check_joint_angles(q, chain.n_joints)
    if len(q) != len(t):
        raise InputError(f"joint log: {len(t)} time stamps but {len(q)} rows of joint angles")
    return Motion(t=t, q=q, chain=chain)


def point_motion(t: ArrayLike, xyz: ArrayLike) -> Motion:
    """TCP positions given directly: times (s) and points (mm, base frame)."""
    t = _check_times(t, "TCP track")
    xyz = np.asarray(xyz, dtype=float)
    if xyz.shape != (len(t), 3) or not np.all(np.isfinite(xyz)):
        raise InputError(
            f"TCP track: expected ({len(t)}, 3) finite positions (mm), got {xyz.shape}"
        )
    return Motion(t=t, xyz=xyz)


# =========================================================================== settings
@dataclass(frozen=True)
class RenderConfig:
    """Every setting of the synthetic video (Python API: mm, radians, s).

    Attributes
    ----------
    width, height : int
        Image size — px (even, for ``yuv420p``).
    focal : float or None
        Focal length — px (default 1450 × width / 1920).
    distortion : sequence of 5 float
        OpenCV ``(k1, k2, p1, p2, k3)``.
    distance : float
        Camera centre to the plane centre point along the optical axis — mm.
    center : (float, float) or None
        The plane point the camera looks at, plane coordinates — mm (default: the centre of
        the trajectory's bounding box).
    tilt : (float, float)
        Camera rotations about its x and y axes — radians.
    roll : float
        Rotation about the optical axis — radians.
    side : {1, -1}
        Camera on the side the plane normal points to (``-y`` for ``xz``) or the other.
    marker_radius : float
        Radius of the marker's dark disc — mm; ``ring_ratio`` × that is the light ring's.
    ring_ratio : float
    stick_length : float
        Distance between the stick's end markers — mm.
    stick : ((float, float), (float, float)) or None
        End-marker centres, plane coordinates — mm (default: horizontal, below the work area).
    references : sequence of (float, float) or None
        Reference-cross centres, plane coordinates — mm (default: the corners of the work
        area's bounding box widened by ``reference_margin``).
    reference_margin : float
        mm.
    reference_size : float
        Half size of a reference cross's light backing square — mm (arms 0.75 × that long,
        0.094 × that half wide).
    texture_contrast : float
        Standard deviation of the background texture — grey levels.
    links : bool
        Draw the robot's links (joint-frame origins joined by thick lines).
    link_width : float
        mm.
    occlusions : sequence of (float, float)
        Video-time intervals ``[t0, t1]`` (s) during which an occluder hides the marker.
    fps : float
        Nominal frame rate — frames/s.
    pts_jitter : float
        Standard deviation of the frame-time jitter, as a fraction of the period (variable
        frame rate; clipped to ± 0.45 periods).
    exposure : float
        Exposure time — s (0: no motion blur).
    row_time : float
        Rolling-shutter delay between consecutive rows — s (0: global shutter).
    noise : float
        Sensor noise standard deviation — grey levels.
    supersample : int
        Samples per pixel along each axis.
    blur_step : float
        Largest marker displacement between sub-frame renders — px.
    lead_in, lead_out : float
        Video before / after the joint log, the robot resting at its first / last pose — s.
    crf : int
        libx264 constant rate factor (0: lossless).
    preset : str
        libx264 preset.
    threads : int
        Encoder threads (0: automatic).
    seed : int
        Seed of the texture, the frame-time jitter and the noise.
    """

    width: int = 1920
    height: int = 1080
    focal: float | None = None
    distortion: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    distance: float = 1450.0
    center: tuple[float, float] | None = None
    tilt: tuple[float, float] = (0.0, 0.0)
    roll: float = 0.0
    side: int = 1
    marker_radius: float = 6.0
    ring_ratio: float = 1.7
    stick_length: float = 152.0
    stick: tuple[tuple[float, float], tuple[float, float]] | None = None
    references: tuple[tuple[float, float], ...] | None = None
    reference_margin: float = 40.0
    reference_size: float = 8.0
    texture_contrast: float = 25.0
    links: bool = False
    link_width: float = 40.0
    occlusions: tuple[tuple[float, float], ...] = ()
    fps: float = 30.0
    pts_jitter: float = 0.0
    exposure: float = 1 / 120
    row_time: float = 0.0
    noise: float = 2.0
    supersample: int = 4
    blur_step: float = 0.25
    lead_in: float = 0.0
    lead_out: float = 0.0
    crf: int = 16
    preset: str = "fast"
    threads: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        def positive(name: str, value: float, unit: str) -> None:
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"{name}: expected a positive number ({unit}), got {value}")

        def non_negative(name: str, value: float, unit: str) -> None:
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"{name}: expected a number >= 0 ({unit}), got {value}")

        for name in ("width", "height"):
            v = getattr(self, name)
            if not isinstance(v, int | np.integer) or v < 16 or v % 2:
                raise InputError(f"{name}: expected an even number of pixels >= 16, got {v}")
        if len(self.distortion) != 5 or not all(math.isfinite(d) for d in self.distortion):
            raise InputError(f"distortion: expected 5 finite numbers, got {self.distortion}")
        positive("distance", self.distance, "mm")
        positive("marker_radius", self.marker_radius, "mm")
        positive("stick_length", self.stick_length, "mm")
        positive("link_width", self.link_width, "mm")
        positive("reference_size", self.reference_size, "mm")
        positive("fps", self.fps, "frames/s")
        positive("blur_step", self.blur_step, "px")
        if not (math.isfinite(self.ring_ratio) and self.ring_ratio > 1):
            raise InputError(f"ring_ratio: expected a number > 1, got {self.ring_ratio}")
        for name, unit in (
            ("exposure", "s"), ("row_time", "s"), ("noise", "grey levels"),
            ("texture_contrast", "grey levels"), ("lead_in", "s"), ("lead_out", "s"),
            ("reference_margin", "mm"), ("pts_jitter", "periods"),
        ):  # fmt: skip
            non_negative(name, getattr(self, name), unit)
        if self.exposure > 1 / self.fps:
            raise InputError(
                f"exposure: expected at most one frame period ({1 / self.fps:.4g} s at "
                f"{self.fps:g} frames/s), got {self.exposure:g} s"
            )
        if not 1 <= int(self.supersample) <= 8:
            raise InputError(f"supersample: expected 1 … 8, got {self.supersample}")
        if not 0 <= int(self.crf) <= 51:
            raise InputError(f"crf: expected 0 … 51 (libx264), got {self.crf}")
        for t0, t1 in self.occlusions:
            if not (math.isfinite(t0) and math.isfinite(t1) and t0 <= t1):
                raise InputError(f"occlusions: expected intervals t0 <= t1 (s), got ({t0}, {t1})")

    @property
    def camera_focal(self) -> float:
        """The focal length used — px."""
        return float(camera_matrix(self.width, self.height, self.focal)[0, 0])


# =========================================================================== layout
@dataclass(frozen=True)
class Layout:
    """The static scene in plane coordinates (mm).

    Attributes
    ----------
    center : ndarray of shape (2,)
        The plane point the camera looks at.
    stick : ndarray of shape (2, 2)
        End-marker centres.
    references : ndarray of shape (k, 2)
        Reference-cross centres.
    """

    center: Array
    stick: Array
    references: Array


def default_layout(track_uv: ArrayLike, config: RenderConfig) -> Layout:
    """Plane centre, stick and reference crosses placed around a trajectory.

    Parameters
    ----------
    track_uv : array_like of shape (n, 2)
        The TCP's plane coordinates — mm.
    config : RenderConfig

    Returns
    -------
    Layout
    """
    uv = np.asarray(track_uv, dtype=float).reshape(-1, 2)
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    mid = (lo + hi) / 2
    center = np.asarray(config.center, dtype=float) if config.center is not None else mid
    ring = config.marker_radius * config.ring_ratio
    if config.stick is not None:
        stick = np.asarray(config.stick, dtype=float)
        if stick.shape != (2, 2) or not np.all(np.isfinite(stick)):
            raise InputError(f"stick: expected two plane points ((a, b), (a, b)) mm, got {stick}")
    else:
        b = lo[1] - max(25.0, 2.5 * ring)
        half = config.stick_length / 2
        stick = np.array([[mid[0] - half, b], [mid[0] + half, b]])
    if config.references is not None:
        refs = np.asarray(config.references, dtype=float)
        if refs.ndim != 2 or refs.shape[1] != 2 or len(refs) < 4 or not np.all(np.isfinite(refs)):
            raise InputError(
                f"references: expected at least 4 plane points (mm), got {refs.tolist()}"
            )
    else:
        m = config.reference_margin + ring
        half = np.maximum((hi - lo) / 2 + m, [config.stick_length / 2 + 20.0, 40.0])
        refs = mid + half * np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    return Layout(center=center, stick=stick, references=refs)


# =========================================================================== soft shapes
def _coverage(signed_distance: Array, width: float) -> Array:
    """Fraction inside a shape, from the signed distance (mm, < 0 inside), edge ``width``."""
    return np.clip(0.5 - signed_distance / width, 0.0, 1.0)


def _box_sdf(a: Array, b: Array, ca: float, cb: float, ha: float, hb: float) -> Array:
    da, db = np.abs(a - ca) - ha, np.abs(b - cb) - hb
    outside = np.hypot(np.maximum(da, 0), np.maximum(db, 0))
    return outside + np.minimum(np.maximum(da, db), 0)


def _segment_distance(a: Array, b: Array, p0: Array, p1: Array) -> Array:
    d = p1 - p0
    length2 = float(d @ d)
    if length2 < 1e-18:
        return np.hypot(a - p0[0], b - p0[1])
    s = np.clip(((a - p0[0]) * d[0] + (b - p0[1]) * d[1]) / length2, 0.0, 1.0)
    return np.hypot(a - p0[0] - s * d[0], b - p0[1] - s * d[1])


def _over(image: Array, alpha: Array, value: float | Array) -> None:
    """Composite a layer over ``image`` in place."""
    image *= 1.0 - alpha
    image += alpha * value


# =========================================================================== texture
#: Value-noise octaves of the background: (cell size mm, amplitude).
TEXTURE_OCTAVES: tuple[tuple[float, float], ...] = ((40.0, 1.0), (12.0, 0.6), (4.0, 0.35))


def _hash_unit(seed: int, octave: int, i: NDArray[np.int64], j: NDArray[np.int64]) -> Array:
    """A uniform value in [-1, 1) for every lattice node (i, j): splitmix64 of the indices."""
    with np.errstate(over="ignore"):
        z = np.asarray(i, dtype=np.int64).astype(np.uint64) * np.uint64(0x9E3779B97F4A7C15)
        z = z + np.asarray(j, dtype=np.int64).astype(np.uint64) * np.uint64(0xC2B2AE3D27D4EB4F)
        z = z + np.uint64((int(seed) * 0x165667B19E3779F9 + octave * 0x27D4EB2F165667C5) % 2**64)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)).astype(float) * 2.0**-52 - 1.0


def _cubic_weights(frac: Array) -> Array:
    """Catmull-Rom weights of the nodes at offsets -1, 0, 1, 2, shape (..., 4)."""
    f = frac[..., None]
    x = np.abs(f - np.array([-1.0, 0.0, 1.0, 2.0]))
    near = 1.5 * x**3 - 2.5 * x**2 + 1
    far = -0.5 * x**3 + 2.5 * x**2 - 4 * x + 2
    return np.where(x <= 1, near, np.where(x < 2, far, 0.0))


def _texture_scale(contrast: float) -> float:
    """Grey levels per unit of summed noise, so that the texture's std is ``contrast``."""
    f = (np.arange(256) + 0.5) / 256
    per_axis = float(np.mean(np.sum(_cubic_weights(f) ** 2, axis=-1)))
    var = sum(a * a for _, a in TEXTURE_OCTAVES) * (1 / 3) * per_axis**2
    return contrast / math.sqrt(var)


def texture_at(ab: ArrayLike, seed: int, contrast: float) -> Array:
    """The background texture at plane points, evaluated directly (reference implementation).

    A sum of value-noise octaves (:data:`TEXTURE_OCTAVES`): node values hashed from the seed
    and the node's absolute lattice indices, interpolated bicubically (Catmull-Rom) — a fixed
    function of plane coordinates, whatever the camera.

    Parameters
    ----------
    ab : array_like of shape (n, 2)
        Plane coordinates — mm.
    seed : int
    contrast : float
        Standard deviation — grey levels.

    Returns
    -------
    ndarray of shape (n,)
        Grey levels (mean 150).
    """
    ab = np.asarray(ab, dtype=float).reshape(-1, 2)
    total = np.zeros(len(ab))
    for octave, (cell, amplitude) in enumerate(TEXTURE_OCTAVES):
        g = ab / cell
        base = np.floor(g).astype(np.int64)
        wa, wb = _cubic_weights(g[:, 0] - base[:, 0]), _cubic_weights(g[:, 1] - base[:, 1])
        for di in range(4):
            for dj in range(4):
                node = _hash_unit(seed, octave, base[:, 0] + di - 1, base[:, 1] + dj - 1)
                total += amplitude * wa[:, di] * wb[:, dj] * node
    return _BACKGROUND_MEAN + _texture_scale(contrast) * total


def _cubic_matrix(coords: Array, first: int, n_nodes: int) -> Any:
    """Sparse (len(coords), n_nodes) matrix interpolating nodes ``first …`` at ``coords``."""
    from scipy.sparse import csr_matrix

    base = np.floor(coords).astype(np.int64)
    w = _cubic_weights(coords - base)
    cols = base[:, None] + np.arange(-1, 3) - first
    rows = np.repeat(np.arange(len(coords)), 4)
    return csr_matrix((w.ravel(), (rows, cols.ravel())), shape=(len(coords), n_nodes))


def texture_raster(
    lo: ArrayLike, hi: ArrayLike, res: float, seed: int, contrast: float
) -> NDArray[np.float32]:
    """:func:`texture_at` sampled on a grid: pixel (r, c) is plane point ``lo + (c, r) res``.

    Parameters
    ----------
    lo, hi : array_like of shape (2,)
        Plane coordinates of the covered box — mm.
    res : float
        Grid step — mm.
    seed : int
    contrast : float
        grey levels.

    Returns
    -------
    ndarray of shape (n_rows, n_cols), float32
    """
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    n = np.ceil((hi - lo) / res).astype(int) + 1
    xa = lo[0] + np.arange(n[0]) * res
    xb = lo[1] + np.arange(n[1]) * res
    scale = _texture_scale(contrast)
    total_t = np.full((n[0], n[1]), _BACKGROUND_MEAN, np.float32)  # transposed: (a, b)
    for octave, (cell, amplitude) in enumerate(TEXTURE_OCTAVES):
        ia = np.arange(math.floor(xa[0] / cell) - 1, math.floor(xa[-1] / cell) + 3)
        ib = np.arange(math.floor(xb[0] / cell) - 1, math.floor(xb[-1] / cell) + 3)
        nodes = _hash_unit(seed, octave, ia[:, None], ib[None, :])  # (len(ia), len(ib))
        ma = _cubic_matrix(xa / cell, int(ia[0]), len(ia)).astype(np.float32)
        mb = _cubic_matrix(xb / cell, int(ib[0]), len(ib)).astype(np.float32)
        along_b = (mb @ (nodes.T * (scale * amplitude)).astype(np.float32)).T  # (len(ia), n_b)
        total_t += ma @ np.ascontiguousarray(along_b)
    return np.ascontiguousarray(total_t.T)


# =========================================================================== renderer
def _corner_grid(camera: Camera) -> Array:
    """Normalised undistorted coordinates of every pixel corner, shape (H+1, W+1, 2)."""
    w, h = camera.width, camera.height
    u = np.arange(w + 1) - 0.5
    v = np.arange(h + 1) - 0.5
    uu, vv = np.meshgrid(u, v)
    xy = undistort_pixels(camera, np.column_stack([uu.ravel(), vv.ravel()]))
    return xy.reshape(h + 1, w + 1, 2)


def _subsample(grid: Array, r0: int, r1: int, c0: int, c1: int, ss: int) -> Array:
    """Bilinear samples of a corner grid inside pixels ``[r0, r1) × [c0, c1)``.

    Returns
    -------
    ndarray of shape (r1 - r0, ss, c1 - c0, ss, C)
        Sample (i, j) of a pixel is at its corner + ((i + 0.5) / ss, (j + 0.5) / ss).
    """
    f = (np.arange(ss) + 0.5) / ss
    top, bottom = grid[r0:r1, c0 : c1 + 1], grid[r0 + 1 : r1 + 1, c0 : c1 + 1]
    rows = top[:, None] * (1 - f)[None, :, None, None] + bottom[:, None] * f[None, :, None, None]
    left, right = rows[:, :, :-1], rows[:, :, 1:]
    return (
        left[:, :, :, None] * (1 - f)[None, None, None, :, None]
        + right[:, :, :, None] * f[None, None, None, :, None]
    )


class SceneRenderer:
    """Renders the scene seen by a camera (noise-free grey images, float32, 0 … 255).

    Parameters
    ----------
    camera : Camera
    plane : Plane
        The measurement plane (static scene and marker orientation).
    motion : Motion
    config : RenderConfig
    layout : Layout
    """

    def __init__(
        self, camera: Camera, plane: Plane, motion: Motion, config: RenderConfig, layout: Layout
    ) -> None:
        self.camera, self.plane, self.motion, self.config, self.layout = (
            camera, plane, motion, config, layout,
        )  # fmt: skip
        self.ss = int(config.supersample)
        self.normal = plane.normal
        depth = float((camera.R @ (plane.to_base(layout.center[None])[0]) + camera.t)[2])
        self.mm_per_px = depth / camera.focal
        self.edge = self.mm_per_px / self.ss  # soft-edge width of one sample — mm
        self.ring = config.marker_radius * config.ring_ratio
        self._xy = _corner_grid(camera)
        g = plane_to_normalized_matrix(camera, plane)
        h1, w1 = self._xy.shape[:2]
        rhs = np.vstack([self._xy.reshape(-1, 2).T, np.ones(h1 * w1)])
        abw = np.linalg.solve(g, rhs)
        if np.any(abw[2] <= 0):
            raise InputError(
                "part of the image looks away from the plane (the horizon is in view): "
                "reduce the tilt or the field of view"
            )
        self._ab = (abw[:2] / abw[2]).T.reshape(h1, w1, 2)
        self._texture = self._make_texture()
        self.static = self._render_static()
        self.static.setflags(write=False)

    # ------------------------------------------------------------------ static layer
    def _make_texture(self) -> tuple[NDArray[np.float32], float, Array]:
        ab = self._ab.reshape(-1, 2)
        lo = ab.min(axis=0) - 20.0
        hi = ab.max(axis=0) + 20.0
        res = float(np.clip(self.mm_per_px / 2, 0.05, 0.5))  # 0.5 mm: 1/8 of the finest cell
        while np.prod(np.ceil((hi - lo) / res) + 1) > 16_000_000:
            res *= 1.25
        raster = texture_raster(lo, hi, res, self.config.seed, self.config.texture_contrast)
        return raster, res, lo

    def _texture_at(self, ab: Array) -> Array:
        raster, res, lo = self._texture
        shape = ab.shape[:-1]
        flat = ab.reshape(-1, 2)
        rows = max(1, int(np.prod(shape[:2])))
        mx = ((flat[:, 0] - lo[0]) / res).astype(np.float32).reshape(rows, -1)
        my = ((flat[:, 1] - lo[1]) / res).astype(np.float32).reshape(rows, -1)
        out = cv2.remap(raster, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        return out.reshape(shape).astype(float)

    def _static_features(self) -> list[tuple[Array, Callable[[Array, Array, Array], None]]]:
        """(plane-coordinate box corners (4, 2), painter(image, a, b)) for each feature."""
        e = self.edge
        feats: list[tuple[Array, Callable[[Array, Array, Array], None]]] = []
        p0, p1 = self.layout.stick
        ring_r, dot_r, bar_hw = 4.5, 2.5, 1.5

        def bar(img: Array, a: Array, b: Array) -> None:
            _over(img, _coverage(_segment_distance(a, b, p0, p1) - bar_hw, e), _STICK_BAR)

        lo = np.minimum(p0, p1) - ring_r - 3 * self.mm_per_px
        hi = np.maximum(p0, p1) + ring_r + 3 * self.mm_per_px
        feats.append((np.array([lo, [hi[0], lo[1]], hi, [lo[0], hi[1]]]), bar))
        for end in (p0, p1):

            def end_marker(img: Array, a: Array, b: Array, c: Array = end) -> None:
                rho = np.hypot(a - c[0], b - c[1])
                _over(img, _coverage(rho - ring_r, e), _STICK_RING)
                _over(img, _coverage(rho - dot_r, e), _STICK_DOT)

            feats.append((self._square(end, ring_r), end_marker))
        back = float(self.config.reference_size)
        arm, arm_hw = 0.75 * back, 0.09375 * back
        for c in self.layout.references:

            def cross(img: Array, a: Array, b: Array, c: Array = c) -> None:
                _over(img, _coverage(_box_sdf(a, b, c[0], c[1], back, back), e), _CROSS_BACK)
                sdf = np.minimum(
                    _box_sdf(a, b, c[0], c[1], arm, arm_hw), _box_sdf(a, b, c[0], c[1], arm_hw, arm)
                )
                _over(img, _coverage(sdf, e), _CROSS_INK)

            feats.append((self._square(c, back), cross))
        return feats

    def _square(self, c: Array, half: float) -> Array:
        h = half + 3 * self.mm_per_px
        return c + h * np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])

    def _pixel_box(self, plane_corners: Array) -> tuple[int, int, int, int] | None:
        """Pixel rows/columns [r0, r1) × [c0, c1) covering a plane box (None: off-image)."""
        pts = np.vstack([plane_corners, (plane_corners + np.roll(plane_corners, 1, axis=0)) / 2])
        uv = project(self.camera, self.plane.to_base(pts))
        return self._clip_box(uv.min(axis=0) - 2, uv.max(axis=0) + 2)

    def _clip_box(self, lo: Array, hi: Array) -> tuple[int, int, int, int] | None:
        c0, r0 = max(math.floor(lo[0]), 0), max(math.floor(lo[1]), 0)
        c1 = min(math.ceil(hi[0]) + 1, self.camera.width)
        r1 = min(math.ceil(hi[1]) + 1, self.camera.height)
        if r1 <= r0 or c1 <= c0:
            return None
        return r0, r1, c0, c1

    def _render_static(self) -> NDArray[np.float32]:
        w, h, ss = self.camera.width, self.camera.height, self.ss
        feats = [(self._pixel_box(corners), paint) for corners, paint in self._static_features()]
        out = np.empty((h, w), np.float32)
        chunk = max(1, 2**20 // (w * ss * ss))
        for r0 in range(0, h, chunk):
            r1 = min(r0 + chunk, h)
            ab = _subsample(self._ab, r0, r1, 0, w, ss)  # (rows, ss, w, ss, 2)
            img = self._texture_at(ab)
            for box, paint in feats:
                if box is None or box[1] <= r0 or box[0] >= r1:
                    continue
                br0, br1 = max(box[0], r0) - r0, min(box[1], r1) - r0
                sub = img[br0:br1, :, box[2] : box[3]]
                sab = ab[br0:br1, :, box[2] : box[3]]
                paint(sub, sab[..., 0], sab[..., 1])
            out[r0:r1] = img.mean(axis=(1, 3))
        return out

    # ------------------------------------------------------------------ moving layer
    def blur_offsets(self, t_log: float) -> Array:
        """Sub-frame time offsets (s) averaged for motion blur at frame time ``t_log``."""
        e = self.config.exposure
        if e <= 0:
            return np.zeros(1)
        ends = self.motion.position(np.array([t_log - e / 2, t_log + e / 2]))
        uv = project(self.camera, ends)
        n = int(np.clip(math.ceil(np.hypot(*(uv[1] - uv[0])) / self.config.blur_step) + 1, 2, 64))
        return ((np.arange(n) + 0.5) / n - 0.5) * e

    def marker_patch(
        self, background: NDArray[np.float32], t_log: float, *, occluded: bool = False
    ) -> tuple[tuple[int, int, int, int], NDArray[np.float32]] | None:
        """Render the marker's box over ``background`` (the image under it).

        Parameters
        ----------
        background : ndarray of shape (H, W), float32
        t_log : float
            Frame time on the log clock (the exposure midpoint of row 0) — s.
        occluded : bool
            Draw the occluder over the marker.

        Returns
        -------
        ((r0, r1, c0, c1), patch) or None
            The pixel box and its new values (None when the marker is off the image).
        """
        cam, ss = self.camera, self.ss
        offsets = self.blur_offsets(t_log)
        rt = self.config.row_time
        p_mid = self.motion.position(np.array([t_log]))[0]
        depth = float((cam.R @ p_mid + cam.t)[2])
        grow = 1.9 if occluded else 1.05  # the occluder square's corners reach 1.84 rings
        r_px = grow * self.ring * cam.focal / depth + 2
        v0 = float(project(cam, p_mid[None])[0, 1])

        def bounds(times: Array) -> tuple[int, int, int, int] | None:
            uv = project(cam, self.motion.position(times).reshape(-1, 3))
            return self._clip_box(uv.min(axis=0) - r_px, uv.max(axis=0) + r_px)

        box = bounds(t_log + offsets + v0 * rt)
        if box is None:
            return None
        for _ in range(3 if rt > 0 else 0):  # rolling shutter: the box's rows set the times
            rows = box[0] - 0.5 + (np.arange((box[1] - box[0]) * ss) + 0.5) / ss
            new = bounds(t_log + offsets[:, None] + rows[None, :] * rt)
            if new is None:
                return None
            union = (
                min(box[0], new[0]), max(box[1], new[1]), min(box[2], new[2]), max(box[3], new[3])
            )  # fmt: skip
            if union == box:
                break
            box = union
        r0, r1, c0, c1 = box
        xy = _subsample(self._xy, r0, r1, c0, c1, ss)  # (h, ss, w, ss, 2)
        d = pixel_rays(cam, xy)
        u_ax, v_ax, n_ax = self.plane.u, self.plane.v, self.normal
        du, dv, dn = d @ u_ax, d @ v_ax, d @ n_ax
        c = cam.center
        if rt > 0:
            rows = r0 - 0.5 + (np.arange((r1 - r0) * ss) + 0.5) / ss
            times = t_log + offsets[:, None] + rows[None, :] * rt
            p = self.motion.position(times).reshape(len(offsets), r1 - r0, ss, 1, 1, 3)
        else:
            p = self.motion.position(t_log + offsets).reshape(-1, 1, 1, 1, 1, 3)
        rel = c - p
        s = -(rel @ n_ax) / dn  # ray parameter where it meets the marker's plane
        a = rel @ u_ax + s * du
        b = rel @ v_ax + s * dv
        rho = np.hypot(a, b)
        e = self.edge
        alpha = _coverage(rho - self.ring, e)
        dark = _coverage(rho - self.config.marker_radius, e)
        emit = (alpha * (_MARKER_LIGHT + (_MARKER_DARK - _MARKER_LIGHT) * dark)).mean(axis=0)
        transmit = 1.0 - alpha.mean(axis=0)
        if occluded:
            rel0 = c - p_mid
            s0 = -(rel0 @ n_ax) / dn
            a0, b0 = rel0 @ u_ax + s0 * du, rel0 @ v_ax + s0 * dv
            half = 1.3 * self.ring
            occ = _coverage(_box_sdf(a0, b0, 0.0, 0.0, half, half), e)
            emit = emit * (1 - occ) + occ * _OCCLUDER_GREY
            transmit = transmit * (1 - occ)
        bg = background[r0:r1, c0:c1].astype(float)
        patch = bg * transmit.mean(axis=(1, 3)) + emit.mean(axis=(1, 3))
        return box, patch.astype(np.float32)

    def draw_links(
        self, canvas: NDArray[np.float32], t_log: float
    ) -> list[tuple[int, int, int, int]]:
        """Draw the robot's links (at the frame time, no blur) onto ``canvas`` in place.

        Returns
        -------
        list of (r0, r1, c0, c1)
            The pixel boxes changed.
        """
        pts = self.motion.link_points(np.array([t_log]))
        if pts is None:
            return []
        pts = pts[0]
        cam = self.camera
        depth = pts @ cam.R[2] + cam.t[2]
        if np.any(depth <= 0):
            return []
        uv = project(cam, pts)
        half = 0.5 * self.config.link_width * cam.focal / float(np.mean(depth))
        boxes = []
        for k in range(len(uv) - 1):
            p0, p1 = uv[k], uv[k + 1]
            box = self._clip_box(np.minimum(p0, p1) - half - 1, np.maximum(p0, p1) + half + 1)
            if box is None:
                continue
            r0, r1, c0, c1 = box
            vv, uu = np.mgrid[r0:r1, c0:c1].astype(float)
            cov = _coverage(_segment_distance(uu, vv, p0, p1) - half, 1.0).astype(np.float32)
            region = canvas[r0:r1, c0:c1]
            region *= 1 - cov
            region += cov * np.float32(_LINK_GREY)
            boxes.append(box)
        return boxes

    def render(self, t_log: float, *, occluded: bool = False) -> NDArray[np.float32]:
        """A noise-free frame at log time ``t_log`` (s).

        Returns
        -------
        ndarray of shape (H, W), float32
            Grey levels 0 … 255 (not rounded).
        """
        canvas = self.static.copy()
        if self.config.links:
            self.draw_links(canvas, t_log)
        res = self.marker_patch(canvas, t_log, occluded=occluded)
        if res is not None:
            (r0, r1, c0, c1), patch = res
            canvas[r0:r1, c0:c1] = patch
        return canvas


# =========================================================================== truth & scene
@dataclass(frozen=True, eq=False)
class Truth:
    """Ground truth of each frame.

    Attributes
    ----------
    frame : ndarray of shape (n,), int
    t : ndarray of shape (n,)
        Frame time relative to the first frame (video clock) — s.
    t_log : ndarray of shape (n,)
        The same instant on the joint log's clock — s.
    uv : ndarray of shape (n, 2)
        Projected TCP (with distortion) at the frame time — px. With a rolling shutter, image
        row ``v`` shows the scene at ``t + v · row_time``, so the marker appears elsewhere.
    plane_uv : ndarray of shape (n, 2)
        TCP plane coordinates (``x, z`` for ``xz``; ``y, z`` for ``yz``) — mm.
    xyz : ndarray of shape (n, 3)
        TCP — mm, base frame.
    occluded : ndarray of shape (n,), bool
    """

    frame: NDArray[np.int64]
    t: Array
    t_log: Array
    uv: Array
    plane_uv: Array
    xyz: Array
    occluded: NDArray[np.bool_]

    def __len__(self) -> int:
        return len(self.frame)


TRUTH_COLUMNS = ("frame", "t", "t_log", "u", "v", "plane_u", "plane_v", "x", "y", "z", "occluded")


def write_truth(path: str | os.PathLike[str], truth: Truth) -> Path:
    """Write TRUTH.csv (atomically)."""
    cols = [
        truth.frame, truth.t, truth.t_log, truth.uv[:, 0], truth.uv[:, 1],
        truth.plane_uv[:, 0], truth.plane_uv[:, 1], *truth.xyz.T, truth.occluded.astype(int),
    ]  # fmt: skip
    return write_csv(path, TRUTH_COLUMNS, cols, comments=["robocal render ground truth: px, mm, s"])


def read_truth(path: str | os.PathLike[str]) -> Truth:
    """Read a TRUTH.csv written by :func:`write_truth`."""
    table = read_table(path)
    table.require(TRUTH_COLUMNS)
    num = {c: table.numbers(c) for c in TRUTH_COLUMNS}
    return Truth(
        frame=num["frame"].astype(np.int64),
        t=num["t"],
        t_log=num["t_log"],
        uv=np.column_stack([num["u"], num["v"]]),
        plane_uv=np.column_stack([num["plane_u"], num["plane_v"]]),
        xyz=np.column_stack([num["x"], num["y"], num["z"]]),
        occluded=num["occluded"] != 0,
    )


@dataclass(frozen=True, eq=False)
class SceneInfo:
    """What a synthetic video shows, for tests and for checking measurements.

    Attributes
    ----------
    camera : Camera
    plane_name : str
        ``xz`` or ``yz``.
    at : float
        Plane offset (y for ``xz``, x for ``yz``) — mm.
    plane : Plane
    center : ndarray of shape (2,)
        Plane point on the optical axis (before tilts) — mm.
    distance : float
        mm.
    tilt : ndarray of shape (2,)
        radians.
    roll : float
        radians.
    marker_radius, ring_radius : float
        mm.
    stick_plane, stick_pixel : ndarray of shape (2, 2)
        Stick end-marker centres — mm (plane) and px.
    reference_plane, reference_pixel : ndarray of shape (k, 2)
        Reference-cross centres — mm and px.
    settings : dict
        fps, exposure, row_time, noise, crf, preset, supersample, seed, pts_jitter,
        time_offset (log time of video t = 0, s), n_frames, occlusions, links.
    """

    camera: Camera
    plane_name: str
    at: float
    plane: Plane
    center: Array
    distance: float
    tilt: Array
    roll: float
    marker_radius: float
    ring_radius: float
    stick_plane: Array
    stick_pixel: Array
    reference_plane: Array
    reference_pixel: Array
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def stick_length(self) -> float:
        """Distance between the stick's end markers — mm."""
        return float(np.hypot(*(self.stick_plane[1] - self.stick_plane[0])))

    def to_dict(self) -> dict[str, Any]:
        """The scene file's content (mm, degrees, s)."""

        def lst(a: Array) -> list:
            return np.round(np.asarray(a, dtype=float), 9).tolist()

        return {
            "format": "robocal-scene 1",
            "camera": {
                **{
                    k: (lst(v) if isinstance(v, list) else v)
                    for k, v in self.camera.to_dict().items()
                },
                "distance": float(self.distance),
                "tilt_deg": lst(np.degrees(self.tilt)),
                "roll_deg": float(np.degrees(self.roll)),
            },
            "plane": {
                "name": self.plane_name,
                "at": float(self.at),
                "origin": lst(self.plane.origin),
                "u": lst(self.plane.u),
                "v": lst(self.plane.v),
                "center": lst(self.center),
            },
            "marker": {"radius": float(self.marker_radius), "ring_radius": float(self.ring_radius)},
            "stick": {
                "length": round(self.stick_length, 9),
                "plane": lst(self.stick_plane),
                "xyz": lst(self.plane.to_base(self.stick_plane)),
                "pixel": lst(self.stick_pixel),
            },
            "references": {
                "plane": lst(self.reference_plane),
                "xyz": lst(self.plane.to_base(self.reference_plane)),
                "pixel": lst(self.reference_pixel),
            },
            "render": dict(self.settings),
        }


def write_scene(path: str | os.PathLike[str], scene: SceneInfo) -> Path:
    """Write SCENE.yaml (or .json by suffix), atomically."""
    data = scene.to_dict()
    if str(path).lower().endswith(".json"):
        import json

        return atomic_write_text(path, json.dumps(data, indent=2) + "\n")
    return atomic_write_text(
        path, yaml.safe_dump(data, sort_keys=False, width=100, default_flow_style=None)
    )


def _get(data: Any, keys: str, source: str) -> Any:
    node = data
    for key in keys.split("."):
        if not isinstance(node, dict) or key not in node:
            raise InputError(
                f"missing field '{keys}' (expected a robocal scene file)", source=source
            )
        node = node[key]
    return node


def _array(data: Any, keys: str, shape: tuple[int, ...], source: str) -> Array:
    value = _get(data, keys, source)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = np.empty(0)
    ok_shape = arr.shape == shape if -1 not in shape else (
        arr.ndim == len(shape) and all(s in (-1, a) for s, a in zip(shape, arr.shape, strict=True))
    )  # fmt: skip
    if not ok_shape or not np.all(np.isfinite(arr)):
        raise InputError(
            f"field '{keys}': expected finite numbers of shape {shape}, got {value!r}"[:300],
            source=source,
        )
    return arr


def read_scene(path: str | os.PathLike[str]) -> SceneInfo:
    """Read a scene file written by :func:`write_scene` (YAML or JSON).

    Raises
    ------
    InputError
        Missing file, malformed YAML, or a missing / malformed field (named).
    """
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("file not found (expected a robocal scene file)", source=source) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read the scene file: {exc}", source=source) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError:
        raise InputError(
            "not valid YAML/JSON (expected a robocal scene file)", source=source
        ) from None
    if not isinstance(data, dict) or data.get("format") != "robocal-scene 1":
        raise InputError("expected a robocal scene file ('format: robocal-scene 1')", source=source)
    cam = Camera(
        width=int(_get(data, "camera.width", source)),
        height=int(_get(data, "camera.height", source)),
        K=_array(data, "camera.K", (3, 3), source),
        dist=_array(data, "camera.distortion", (5,), source),
        R=_array(data, "camera.R", (3, 3), source),
        t=_array(data, "camera.t", (3,), source),
    )
    plane = Plane(
        _array(data, "plane.origin", (3,), source),
        _array(data, "plane.u", (3,), source),
        _array(data, "plane.v", (3,), source),
        str(_get(data, "plane.name", source)),
    )
    return SceneInfo(
        camera=cam,
        plane_name=plane.name,
        at=float(_get(data, "plane.at", source)),
        plane=plane,
        center=_array(data, "plane.center", (2,), source),
        distance=float(_get(data, "camera.distance", source)),
        tilt=np.radians(_array(data, "camera.tilt_deg", (2,), source)),
        roll=math.radians(float(_get(data, "camera.roll_deg", source))),
        marker_radius=float(_get(data, "marker.radius", source)),
        ring_radius=float(_get(data, "marker.ring_radius", source)),
        stick_plane=_array(data, "stick.plane", (2, 2), source),
        stick_pixel=_array(data, "stick.pixel", (2, 2), source),
        reference_plane=_array(data, "references.plane", (-1, 2), source),
        reference_pixel=_array(data, "references.pixel", (-1, 2), source),
        settings=dict(_get(data, "render", source)),
    )


# =========================================================================== video writing
def _temp_video(path: Path) -> Path:
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"output folder does not exist: {folder}", source=str(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=folder)
    os.close(fd)
    return Path(tmp)


def _check_video_path(path: Path) -> None:
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise InputError(
            f"expected a video file name ending in {', '.join(VIDEO_SUFFIXES)}, got '{path.name}'",
            source=str(path),
        )


def write_frames_video(
    path: str | os.PathLike[str],
    frames: Iterable[NDArray[np.uint8]],
    times: ArrayLike,
    *,
    crf: int = 16,
    preset: str = "fast",
    threads: int = 0,
    rotation: int = 0,
) -> Path:
    """Encode grey frames as an H.264 video with the given presentation times, atomically.

    Parameters
    ----------
    path : path-like
        ``.mp4`` or ``.mov``.
    frames : iterable of ndarray of shape (H, W), uint8
        Grey pictures (H, W even); they become the Y plane (full range) of ``yuv420p``.
    times : array_like of shape (n_frames,)
        Presentation times — s, strictly increasing (rounded to 1/90000 s).
    crf : int
        libx264 constant rate factor (0: lossless).
    preset : str
    threads : int
        Encoder threads (0: automatic).
    rotation : int
        Display rotation written to the container (counter-clockwise, degrees).

    Returns
    -------
    Path

    Raises
    ------
    InputError
        Bad name, sizes, times, or a frame count different from ``len(times)``; nothing is
        left on disk.
    """
    path = Path(path)
    _check_video_path(path)
    times = np.asarray(times, dtype=float)
    if times.ndim != 1 or times.size == 0 or not np.all(np.isfinite(times)):
        raise InputError("expected one or more finite frame times (s)", source=str(path))
    pts = np.round(times / float(TIME_BASE)).astype(np.int64)
    if np.any(np.diff(pts) <= 0):
        raise InputError(
            "expected strictly increasing frame times (at least 1/90000 s apart)", source=str(path)
        )
    tmp = _temp_video(path)
    try:
        _encode(tmp, frames, pts, crf=crf, preset=preset, threads=threads, rotation=rotation)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)  # mkstemp made it private; give it the usual mode
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _encode(
    path: Path,
    frames: Iterable[NDArray[np.uint8]],
    pts: NDArray[np.int64],
    *,
    crf: int,
    preset: str,
    threads: int,
    rotation: int,
) -> None:
    yuv: NDArray[np.uint8] | None = None
    size: tuple[int, ...] = ()
    stream: Any = None
    n = 0
    with av.open(str(path), "w") as container:
        for n, image in enumerate(frames):
            if n >= len(pts):
                raise InputError(f"more frames than the {len(pts)} frame times", source=str(path))
            if yuv is None:
                if image.ndim != 2 or image.dtype != np.uint8:
                    raise InputError(
                        f"expected grey uint8 frames (H, W), got {image.dtype} {image.shape}",
                        source=str(path),
                    )
                size = image.shape
                h, w = size
                if h % 2 or w % 2:
                    raise InputError(
                        f"expected an even frame size, got {w} × {h}", source=str(path)
                    )
                options = {"crf": str(int(crf)), "preset": preset}
                if threads:
                    options["threads"] = str(int(threads))
                try:
                    stream = container.add_stream("libx264", options=options)
                except (av.error.FFmpegError, ValueError) as exc:
                    raise InputError(f"cannot set up libx264: {exc}", source=str(path)) from None
                stream.width, stream.height, stream.pix_fmt = w, h, "yuv420p"
                stream.time_base = TIME_BASE
                stream.codec_context.time_base = TIME_BASE
                stream.codec_context.color_range = 2  # full range: Y = the grey level
                if threads:
                    stream.codec_context.thread_count = int(threads)
                if rotation:
                    stream.set_display_rotation(int(rotation))
                yuv = np.full((h * 3 // 2, w), 128, np.uint8)
            if image.shape != size:
                raise InputError(
                    f"frame {n} has size {image.shape}, expected the first frame's {size}",
                    source=str(path),
                )
            yuv[: size[0]] = image
            frame = av.VideoFrame.from_ndarray(yuv, format="yuv420p")
            frame.color_range = 2
            frame.pts = int(pts[n])
            frame.time_base = TIME_BASE
            container.mux(stream.encode(frame))
        if stream is None:
            raise InputError("no frames to write", source=str(path))
        if n + 1 != len(pts):
            raise InputError(f"{n + 1} frames but {len(pts)} frame times", source=str(path))
        container.mux(stream.encode())


# =========================================================================== the whole video
def frame_times(
    span: tuple[float, float], config: RenderConfig, rng: np.random.Generator | None = None
) -> tuple[Array, float]:
    """Video frame times for a log span.

    Frames are rendered only where the whole exposure (and the rolling-shutter readout) lies
    inside ``[t0 - lead_in, t1 + lead_out]``.

    Parameters
    ----------
    span : (float, float)
        Log start and end — s.
    config : RenderConfig
    rng : numpy.random.Generator, optional
        For the frame-time jitter (``config.pts_jitter``).

    Returns
    -------
    t : ndarray of shape (n_frames,)
        Video times from 0, multiples of 1/90000 s.
    offset : float
        Log time of video time 0 — s.
    """
    period = 1.0 / config.fps
    readout = (config.height - 1) * config.row_time
    start = span[0] - config.lead_in + config.exposure / 2
    end = span[1] + config.lead_out - config.exposure / 2 - readout
    if end < start:
        raise InputError(
            f"the joint log spans {span[1] - span[0]:.4g} s, less than one exposure "
            f"({config.exposure:.4g} s) and readout ({readout:.4g} s)"
        )
    n = math.floor((end - start) / period + 1e-9) + 1
    t = np.arange(n) * period
    if config.pts_jitter > 0 and n > 1:
        rng = rng if rng is not None else np.random.default_rng(config.seed)
        jitter = np.clip(rng.standard_normal(n - 1) * config.pts_jitter, -0.45, 0.45) * period
        t[1:] += jitter
        t = np.minimum(t, end - start)
    tb = float(TIME_BASE)
    t = np.round(t / tb) * tb
    if n > 1 and np.any(np.diff(t) <= 0):
        raise InputError("frame times collide: lower the frame rate jitter")
    return t, start


@dataclass(frozen=True, eq=False)
class RenderResult:
    """What :func:`render_video` wrote.

    Attributes
    ----------
    video : Path
    truth_path, scene_path : Path or None
    truth : Truth
    scene : SceneInfo
    seconds : float
        Wall time of rendering + encoding — s.
    """

    video: Path
    truth_path: Path | None
    scene_path: Path | None
    truth: Truth
    scene: SceneInfo
    seconds: float

    @property
    def frames_per_second(self) -> float:
        """Rendering + encoding speed — frames/s."""
        return len(self.truth) / self.seconds if self.seconds > 0 else math.inf


def _plane(plane: str | Plane, at: float) -> Plane:
    return plane if isinstance(plane, Plane) else named_plane(plane, at)


def prepare_scene(
    motion: Motion, plane: str | Plane = "xz", at: float = 0.0, config: RenderConfig | None = None
) -> tuple[SceneRenderer, Truth, SceneInfo]:
    """Camera, renderer, per-frame ground truth and scene description — without encoding.

    Raises
    ------
    InputError
        When the marker, the stick or a reference marker falls outside the image.
    """
    config = config or RenderConfig()
    pl = _plane(plane, at)
    t_video, offset = frame_times(
        motion.span, config, np.random.default_rng(np.random.SeedSequence([config.seed, 2]))
    )
    t_log = t_video + offset
    xyz = motion.position(t_log)
    rel = xyz - pl.origin
    plane_uv = np.column_stack([rel @ pl.u, rel @ pl.v])
    sample_t = np.linspace(*motion.span, 512)
    rel_all = motion.position(np.concatenate([motion.t, sample_t])) - pl.origin
    layout = default_layout(np.column_stack([rel_all @ pl.u, rel_all @ pl.v]), config)
    r, t = look_at_plane(
        pl, pl.to_base(layout.center[None])[0], config.distance,
        tilt=config.tilt, roll=config.roll, side=config.side,
    )  # fmt: skip
    camera = Camera(
        config.width, config.height, camera_matrix(config.width, config.height, config.focal),
        np.asarray(config.distortion, dtype=float), r, t,
    )  # fmt: skip
    uv = project(camera, xyz)
    ring = config.marker_radius * config.ring_ratio
    margin = ring * camera.focal / config.distance
    _inside(uv, camera, margin, "the marker", frames=t_video)
    stick_px = project(camera, pl.to_base(layout.stick))
    ref_px = project(camera, pl.to_base(layout.references))
    _inside(stick_px, camera, 5 * camera.focal / config.distance, "a stick end marker")
    _inside(ref_px, camera, 8 * camera.focal / config.distance, "a reference cross")
    occluded = np.zeros(len(t_video), bool)
    for t0, t1 in config.occlusions:
        occluded |= (t_video >= t0) & (t_video <= t1)
    truth = Truth(
        frame=np.arange(len(t_video), dtype=np.int64), t=t_video, t_log=t_log, uv=uv,
        plane_uv=plane_uv, xyz=xyz, occluded=occluded,
    )  # fmt: skip
    settings = {
        "fps": config.fps, "pts_jitter": config.pts_jitter, "exposure": config.exposure,
        "row_time": config.row_time, "noise": config.noise, "crf": int(config.crf),
        "preset": config.preset, "supersample": int(config.supersample), "seed": int(config.seed),
        "time_offset": float(offset), "n_frames": len(t_video), "links": bool(config.links),
        "occlusions": [[float(a), float(b)] for a, b in config.occlusions],
        "texture_contrast": config.texture_contrast,
    }  # fmt: skip
    scene = SceneInfo(
        camera=camera, plane_name=pl.name, at=float(at), plane=pl, center=layout.center,
        distance=float(config.distance), tilt=np.asarray(config.tilt, dtype=float),
        roll=float(config.roll), marker_radius=config.marker_radius, ring_radius=ring,
        stick_plane=layout.stick, stick_pixel=stick_px, reference_plane=layout.references,
        reference_pixel=ref_px, settings=settings,
    )  # fmt: skip
    renderer = SceneRenderer(camera, pl, motion, config, layout)
    return renderer, truth, scene


def _inside(
    uv: Array, camera: Camera, margin: float, what: str, frames: Array | None = None
) -> None:
    bad = (
        (uv[:, 0] < margin) | (uv[:, 0] > camera.width - 1 - margin)
        | (uv[:, 1] < margin) | (uv[:, 1] > camera.height - 1 - margin)
    )  # fmt: skip
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        when = f" at frame {k} (t = {frames[k]:.3f} s)" if frames is not None else ""
        raise InputError(
            f"{what} falls outside the {camera.width} × {camera.height} image{when}, at "
            f"({uv[k, 0]:.1f}, {uv[k, 1]:.1f}) px: move the camera back (distance) or use a "
            "larger image"
        )


def _quantize_frames(
    renderer: SceneRenderer, truth: Truth, config: RenderConfig,
    progress: Callable[[int, int], None] | None,
) -> Iterator[NDArray[np.uint8]]:  # fmt: skip
    """The frames as uint8: static layer, links, marker, noise (cv2's seeded generator)."""
    h, w = config.height, config.width
    static = renderer.static
    canvas = static.copy()
    out = np.empty((h, w), np.float32)
    image = np.empty((h, w), np.uint8)
    dirty: list[tuple[int, int, int, int]] = []
    n = len(truth)
    for k in range(n):
        for r0, r1, c0, c1 in dirty:
            canvas[r0:r1, c0:c1] = static[r0:r1, c0:c1]
        dirty = renderer.draw_links(canvas, float(truth.t_log[k])) if config.links else []
        res = renderer.marker_patch(canvas, float(truth.t_log[k]), occluded=bool(truth.occluded[k]))
        if res is not None:
            box, patch = res
            canvas[box[0] : box[1], box[2] : box[3]] = patch
            dirty.append(box)
        if config.noise > 0:
            # a hashed seed per frame (consecutive seeds of cv2's generator are related)
            seed = np.random.SeedSequence([int(config.seed), 3, k]).generate_state(1)[0]
            cv2.setRNGSeed(int(seed % 2**31))
            cv2.randn(out, 0.0, float(config.noise))
            out += canvas
        else:
            np.copyto(out, canvas)
        np.clip(out, 0.0, 255.0, out=out)
        out += 0.5
        np.copyto(image, out, casting="unsafe")  # truncation of x + 0.5: rounding
        yield image
        if progress is not None:
            progress(k + 1, n)


def render_video(
    path: str | os.PathLike[str],
    motion: Motion,
    *,
    plane: str | Plane = "xz",
    at: float = 0.0,
    config: RenderConfig | None = None,
    truth_path: str | os.PathLike[str] | None = None,
    scene_path: str | os.PathLike[str] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> RenderResult:
    """Render and encode the synthetic phone video of a motion, with its ground truth.

    Parameters
    ----------
    path : path-like
        Output video (``.mp4`` or ``.mov``).
    motion : Motion
        :func:`joint_motion` (a joint log) or :func:`point_motion`.
    plane : {"xz", "yz"} or Plane
        The measurement plane.
    at : float
        Plane offset: y for ``xz``, x for ``yz`` — mm.
    config : RenderConfig, optional
    truth_path, scene_path : path-like, optional
        Where to write TRUTH.csv and SCENE.yaml (nothing when None).
    progress : callable(done, total), optional
        Called after each frame.

    Returns
    -------
    RenderResult

    Raises
    ------
    InputError
        Bad settings or names, an output folder that does not exist, or a scene that does not
        fit in the image. No file is left behind on failure.
    """
    start = time.perf_counter()
    config = config or RenderConfig()
    path = Path(path)
    _check_video_path(path)
    for p in (path, truth_path, scene_path):
        if p is not None and not (Path(p).parent if str(Path(p).parent) else Path(".")).is_dir():
            raise InputError(f"output folder does not exist: {Path(p).parent}", source=str(p))
    renderer, truth, scene = prepare_scene(motion, plane, at, config)
    frames = _quantize_frames(renderer, truth, config, progress)
    write_frames_video(
        path, frames, truth.t, crf=config.crf, preset=config.preset, threads=config.threads
    )
    try:
        if truth_path is not None:
            write_truth(truth_path, truth)
        if scene_path is not None:
            write_scene(scene_path, scene)
    except BaseException:
        path.unlink(missing_ok=True)
        raise
    return RenderResult(
        video=path,
        truth_path=None if truth_path is None else Path(truth_path),
        scene_path=None if scene_path is None else Path(scene_path),
        truth=truth,
        scene=scene,
        seconds=time.perf_counter() - start,
    )
