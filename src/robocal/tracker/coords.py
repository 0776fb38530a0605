"""Tracker's image coordinate system (``ImageCoordSystem``): key frames, image ↔ world.

Tracker's coordinate system maps image position (u, v) of frame n to world position (x, y)
with the last coordinate key frame ≤ n (a step function), θ its angle, ``xscale``, ``yscale``
its scales (px per world unit), ``du = u − xorigin``, ``dv = v − yorigin``::

    x =  cos θ · du / xscale − sin θ · dv / yscale
    y = −sin θ · du / xscale − cos θ · dv / yscale

(the inverse of Tracker's world → image affine map ``u = xscale (cos θ x − sin θ y) + xorigin``,
``v = −yscale (sin θ x + cos θ y) + yorigin``). When ``referenceframe`` names a point-mass track,
the origin of frame n is that track's image position instead
(:meth:`~robocal.tracker.project.TrackerProject.reference_origin`), angle and scale still from
``coords``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robocal.arrays import readonly
from robocal.errors import InputError
from robocal.tracker.osp_xml import (
    OspObject,
    finite_number,
    get_property,
)

__all__ = ["TrackerCoords", "coords_from_osp"]


@dataclass(frozen=True, eq=False)
class TrackerCoords:
    """Tracker's image coordinate system: key frames and their step-function lookup.

    Attributes
    ----------
    frames : ndarray of shape (n_keys,), int
        Key frame numbers, ascending, the first 0. Values hold until the next key frame.
    origin : ndarray of shape (n_keys, 2)
        Image position of the world origin (``xorigin``, ``yorigin``) — Tracker px.
    angle : ndarray of shape (n_keys,)
        Angle of the world x axis measured counter-clockwise from the image u axis — rad
        (the file stores degrees).
    scale : ndarray of shape (n_keys, 2)
        ``xscale``, ``yscale`` — px per world unit.
    fixed_origin, fixed_angle, fixed_scale : bool
        Tracker's flags; a fixed quantity takes the value of the last stored key frame for all
        frames (what Tracker's loader does).
    """

    frames: NDArray[np.int64]
    origin: NDArray[np.float64]
    angle: NDArray[np.float64]
    scale: NDArray[np.float64]
    fixed_origin: bool = True
    fixed_angle: bool = True
    fixed_scale: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "frames", readonly(self.frames, np.int64))
        object.__setattr__(self, "origin", readonly(self.origin, float).reshape(-1, 2))
        object.__setattr__(self, "angle", readonly(self.angle, float).reshape(-1))
        object.__setattr__(self, "scale", readonly(self.scale, float).reshape(-1, 2))
        k = len(self.frames)
        if k == 0 or {len(self.origin), len(self.angle), len(self.scale)} != {k}:
            raise InputError(f"expected one origin, angle and scale per key frame ({k})")
        if self.frames[0] != 0 or np.any(np.diff(self.frames) <= 0):
            raise InputError("expected ascending key frames starting at frame 0")
        if not (np.all(np.isfinite(self.origin)) and np.all(np.isfinite(self.angle))):
            raise InputError("expected finite coordinate-system origins and angles")
        if not np.all(np.isfinite(self.scale) & (self.scale > 0)):
            raise InputError("expected finite, positive coordinate-system scales (px per unit)")

    @classmethod
    def from_key_values(
        cls,
        frames: ArrayLike,
        origin: ArrayLike,
        angle_deg: ArrayLike,
        scale: ArrayLike,
        *,
        fixed_origin: bool = False,
        fixed_angle: bool = False,
        fixed_scale: bool = False,
    ) -> TrackerCoords:
        """Build the coordinate system as Tracker's loader does from stored key frames.

        Parameters
        ----------
        frames : array_like of shape (n,), int
            Frame numbers of the stored entries (frame 0 among them).
        origin : array_like of shape (n, 2)
            ``xorigin``, ``yorigin`` — px.
        angle_deg : array_like of shape (n,)
            ``angle`` — degrees, as in the file.
        scale : array_like of shape (n, 2)
            ``xscale``, ``yscale`` — px per unit.
        fixed_origin, fixed_angle, fixed_scale : bool
            A fixed quantity takes its last entry's value at every frame.
        """
        f = np.asarray(frames, dtype=np.int64).reshape(-1)
        order = np.argsort(f, kind="stable")
        f = f[order]
        o = np.asarray(origin, dtype=float).reshape(-1, 2)[order]
        a = np.radians(np.asarray(angle_deg, dtype=float).reshape(-1))[order]
        s = np.asarray(scale, dtype=float).reshape(-1, 2)[order]
        if len(f) == 0 or f[0] != 0:
            raise InputError("expected a coordinate-system entry for frame 0 (Tracker writes it)")
        if np.any(np.diff(f) == 0):
            raise InputError("expected one coordinate-system entry per frame")
        if fixed_origin:
            o = np.broadcast_to(o[-1], o.shape)
        if fixed_angle:
            a = np.broadcast_to(a[-1], a.shape)
        if fixed_scale:
            s = np.broadcast_to(s[-1], s.shape)
        if fixed_origin and fixed_angle and fixed_scale:
            f, o, a, s = f[:1], o[:1], a[:1], s[:1]
        return cls(f, o, a, s, fixed_origin, fixed_angle, fixed_scale)

    @property
    def n_keys(self) -> int:
        """Number of key frames."""
        return len(self.frames)

    def key_index(self, frame: ArrayLike) -> NDArray[np.intp]:
        """Index of the key frame in force at each frame (the last key frame ≤ frame).

        Parameters
        ----------
        frame : int or array_like of shape (n,)
            Video frame numbers (≥ 0).

        Returns
        -------
        ndarray of shape (n,) (or scalar shape for a scalar frame), int
        """
        f = np.asarray(frame)
        if f.size and (not np.issubdtype(f.dtype, np.integer) or np.any(f < 0)):
            raise InputError(f"expected frame numbers ≥ 0 (integers), got {frame!r}"[:200])
        return np.searchsorted(self.frames, f, side="right") - 1

    def values_at(self, frame: int) -> tuple[NDArray[np.float64], float, NDArray[np.float64]]:
        """``(origin (2,) px, angle rad, scale (2,) px/unit)`` in force at one frame."""
        i = int(self.key_index(np.int64(frame)))
        return self.origin[i].copy(), float(self.angle[i]), self.scale[i].copy()

    def _parts(self, frame: ArrayLike, n: int) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        idx = self.key_index(frame)
        if idx.shape not in ((), (n,)):
            raise InputError(f"expected one frame number or {n}, got shape {idx.shape}")
        idx = np.broadcast_to(idx, (n,))
        return self.origin[idx], np.cos(self.angle[idx]), np.sin(self.angle[idx]), self.scale[idx]

    def image_to_world(
        self, frame: ArrayLike, uv: ArrayLike, *, origin: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """World coordinates of image points, as Tracker computes them.

        Parameters
        ----------
        frame : int or array_like of shape (n,)
            Video frame number of each point (one number applies to all).
        uv : array_like of shape (n, 2)
            Image positions — Tracker px.
        origin : array_like of shape (n, 2) or (2,), optional
            Per-point image origin replacing the key frames' (a reference frame) — px.

        Returns
        -------
        ndarray of shape (n, 2)
            x, y in the project's length unit.
        """
        uv = np.asarray(uv, dtype=float).reshape(-1, 2)
        o, c, s, sc = self._parts(frame, len(uv))
        if origin is not None:
            o = np.broadcast_to(np.asarray(origin, dtype=float).reshape(-1, 2), uv.shape)
        du = (uv[:, 0] - o[:, 0]) / sc[:, 0]
        dv = (uv[:, 1] - o[:, 1]) / sc[:, 1]
        return np.column_stack([c * du - s * dv, -s * du - c * dv])

    def world_to_image(
        self, frame: ArrayLike, xy: ArrayLike, *, origin: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Image positions of world points (the inverse of :meth:`image_to_world`).

        Parameters
        ----------
        frame : int or array_like of shape (n,)
            Video frame numbers.
        xy : array_like of shape (n, 2)
            World coordinates — length unit.
        origin : array_like of shape (n, 2) or (2,), optional
            Per-point image origin replacing the key frames' — px.

        Returns
        -------
        ndarray of shape (n, 2)
            u, v — Tracker px.
        """
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        o, c, s, sc = self._parts(frame, len(xy))
        if origin is not None:
            o = np.broadcast_to(np.asarray(origin, dtype=float).reshape(-1, 2), xy.shape)
        x, y = xy[:, 0], xy[:, 1]
        return np.column_stack(
            [sc[:, 0] * (c * x - s * y) + o[:, 0], -sc[:, 1] * (s * x + c * y) + o[:, 1]]
        )


def coords_from_osp(obj: OspObject | None, src: str) -> TrackerCoords:
    """The coordinate system from a project's ``coords`` object (``ImageCoordSystem``).

    Raises
    ------
    InputError
        No ``coords``, a key frame without finite values or with a scale ≤ 0, or no key
        frame 0 — naming the object's path in ``src``.
    """
    if obj is None:
        raise InputError("expected a 'coords' object (the coordinate system)", source=src)
    data = get_property(obj, "framedata", "array", src, required=True)
    frames, origin, angle, scale = [], [], [], []
    for n in sorted(data.items):
        fd = data.items[n]
        if not isinstance(fd, OspObject):
            raise InputError(f"{obj.path}/framedata[{n}]: expected a FrameData object", source=src)
        vals = [
            get_property(fd, k, "number", src, required=True)
            for k in ("xorigin", "yorigin", "angle", "xscale", "yscale")
        ]
        for k, v in zip(("xorigin", "yorigin", "angle", "xscale", "yscale"), vals, strict=True):
            finite_number(v, f"{obj.path}/framedata[{n}]/{k}", src)
        if vals[3] <= 0 or vals[4] <= 0:
            raise InputError(
                f"{obj.path}/framedata[{n}]: expected positive xscale, yscale (px per unit), "
                f"got {vals[3]}, {vals[4]}",
                source=src,
            )
        frames.append(n)
        origin.append(vals[0:2])
        angle.append(vals[2])
        scale.append(vals[3:5])
    if not frames or frames[0] != 0:
        raise InputError(
            "expected a coordinate-system entry for frame 0 in coords/framedata "
            f"(found frames {frames[:5]})",
            source=src,
        )
    flags = {
        k: bool(get_property(obj, k, "boolean", src))
        for k in ("fixedorigin", "fixedangle", "fixedscale")
    }
    return TrackerCoords.from_key_values(
        frames,
        origin,
        angle,
        scale,
        fixed_origin=flags["fixedorigin"],
        fixed_angle=flags["fixedangle"],
        fixed_scale=flags["fixedscale"],
    )
