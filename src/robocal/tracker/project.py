"""The typed Tracker project: coordinate system, tracks, video and clip, and their builders.

:func:`read_tracker_project` reads a ``.trk`` / ``.trz`` file (through
:mod:`~robocal.tracker.osp_xml`) and builds a :class:`TrackerProject`: the coordinate system
(:class:`TrackerCoords`), the point-mass tracks (:class:`PointMassTrack`), the calibration
tools (:class:`TapeMeasure`, :class:`CalibrationPoints`, :class:`OffsetOrigin`), the video
(:class:`TrackerVideo`) and its clip (:class:`ClipInfo`).

Tracker's coordinate system (``ImageCoordSystem``) maps image position (u, v) of frame n to
world position (x, y) with the last coordinate key frame ≤ n (a step function), θ its angle,
``xscale``, ``yscale`` its scales (px per world unit), ``du = u − xorigin``, ``dv = v − yorigin``::

    x =  cos θ · du / xscale − sin θ · dv / yscale
    y = −sin θ · du / xscale − cos θ · dv / yscale

(the inverse of Tracker's world → image affine map ``u = xscale (cos θ x − sin θ y) + xorigin``,
``v = −yscale (sin θ x + cos θ y) + yorigin``). When ``referenceframe`` names a point-mass track,
the origin of frame n is that track's image position instead (held from its last marked frame
≤ n, or its first one before it), angle and scale still from ``coords``.

Positions are in Tracker's pixels as stored in the file (see
:mod:`~robocal.tracker.export` for robocal's pixel convention).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robocal.arrays import readonly
from robocal.errors import InputError
from robocal.tracker.osp_xml import (
    OspObject,
    _finite,
    _get,
    _number_row,
    _short,
    parse_osp_xml,
    read_tracker_xml,
)

__all__ = [
    "GEOMETRIC_FILTERS",
    "CalibrationPoints",
    "ClipInfo",
    "OffsetOrigin",
    "PointMassTrack",
    "TapeMeasure",
    "TrackerCoords",
    "TrackerProject",
    "TrackerVideo",
    "read_tracker_project",
]

#: Video filters that change the pixel geometry (positions are in the filtered image).
GEOMETRIC_FILTERS = ("PerspectiveFilter", "RadialDistortionFilter", "RotateFilter", "ResizeFilter")

_TRACKER = "org.opensourcephysics.cabrillo.tracker."


# =========================================================================== typed project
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


@dataclass(frozen=True, eq=False)
class PointMassTrack:
    """A point-mass track: the positions marked in the video.

    Attributes
    ----------
    name : str
    mass : float
        As stored (Tracker's mass unit).
    frame : ndarray of shape (n,), int
        Video frame numbers holding a position, ascending.
    uv : ndarray of shape (n, 2)
        Image positions — Tracker px.
    """

    name: str
    mass: float
    frame: NDArray[np.int64]
    uv: NDArray[np.float64]

    def __post_init__(self) -> None:
        object.__setattr__(self, "frame", readonly(self.frame, np.int64).reshape(-1))
        object.__setattr__(self, "uv", readonly(self.uv, float).reshape(-1, 2))

    @property
    def n_positions(self) -> int:
        """Number of marked frames."""
        return len(self.frame)


@dataclass(frozen=True, eq=False)
class TapeMeasure:
    """A tape measure, or a calibration stick when ``stick`` is true.

    Attributes
    ----------
    name : str
    stick : bool
        Tracker's ``stickmode``: the world length is fixed and sets the scale.
    fixed_position, fixed_length, readonly : bool
        Tracker's ``fixedtape``, ``fixedlength``, ``readonly``.
    frame : ndarray of shape (k,), int
        Frames of the stored end positions (key frames).
    ends : ndarray of shape (k, 2, 2)
        End 1 and end 2 (u, v) per key frame — Tracker px.
    length_frame : ndarray of shape (m,), int
        Frames of the stored world lengths.
    world_length : ndarray of shape (m,)
        Stored world lengths — length unit. Read the scale from ``coords``, not from this:
        they can disagree in real files.
    """

    name: str
    stick: bool
    fixed_position: bool
    fixed_length: bool
    readonly: bool
    frame: NDArray[np.int64]
    ends: NDArray[np.float64]
    length_frame: NDArray[np.int64]
    world_length: NDArray[np.float64]

    def __post_init__(self) -> None:
        object.__setattr__(self, "frame", readonly(self.frame, np.int64).reshape(-1))
        object.__setattr__(self, "ends", readonly(self.ends, float).reshape(-1, 2, 2))
        object.__setattr__(self, "length_frame", readonly(self.length_frame, np.int64).reshape(-1))
        object.__setattr__(self, "world_length", readonly(self.world_length, float).reshape(-1))

    def pixel_length(self) -> NDArray[np.float64]:
        """Image length of the tape at each key frame — px, shape (k,)."""
        return np.linalg.norm(self.ends[:, 1] - self.ends[:, 0], axis=1)

    def length_from_coords(self, coords: TrackerCoords) -> NDArray[np.float64]:
        """World length of the tape per key frame, through ``coords`` — length unit, (k,)."""
        w1 = coords.image_to_world(self.frame, self.ends[:, 0])
        w2 = coords.image_to_world(self.frame, self.ends[:, 1])
        return np.linalg.norm(w2 - w1, axis=1)


@dataclass(frozen=True, eq=False)
class CalibrationPoints:
    """A calibration-points track: two points with given world coordinates.

    Tracker stores no image positions for them; those follow from ``coords``.

    Attributes
    ----------
    name : str
    axes : str
        ``XY``, ``X`` or ``Y``: which coordinates the points set.
    frame : ndarray of shape (k,), int
        Key frames.
    world : ndarray of shape (k, 2, 2)
        Point 1 (x0, y0) and point 2 (x1, y1) per key frame — length unit.
    legacy : bool
        True when read from the older ``worldX0 … worldY1`` properties.
    """

    name: str
    axes: str
    frame: NDArray[np.int64]
    world: NDArray[np.float64]
    legacy: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "frame", readonly(self.frame, np.int64).reshape(-1))
        object.__setattr__(self, "world", readonly(self.world, float).reshape(-1, 2, 2))


@dataclass(frozen=True, eq=False)
class OffsetOrigin:
    """An offset-origin track: a point with given world coordinates.

    Attributes
    ----------
    name : str
    frame : ndarray of shape (k,), int
        Key frames.
    world : ndarray of shape (k, 2)
        x, y per key frame — length unit.
    legacy : bool
        True when read from the older ``worldX``, ``worldY`` properties.
    """

    name: str
    frame: NDArray[np.int64]
    world: NDArray[np.float64]
    legacy: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "frame", readonly(self.frame, np.int64).reshape(-1))
        object.__setattr__(self, "world", readonly(self.world, float).reshape(-1, 2))

    def image_position(self, coords: TrackerCoords) -> NDArray[np.float64]:
        """Image position of the point at each key frame — Tracker px, shape (k, 2)."""
        return coords.world_to_image(self.frame, self.world)


@dataclass(frozen=True)
class TrackerVideo:
    """The project's video.

    Attributes
    ----------
    kind : str
        Video class without package (``XuggleVideo``, ``MovieVideo``, ``ImageVideo``...).
    path : str or None
        The path as stored in the file.
    resolved : str or None
        Where it was found: a file path, or ``ARCHIVE!MEMBER`` inside a .trz; None if not found.
    frame_count : int or None
    frame_rate : float or None
        As stored (Tracker rounds it to an integer) — frames per second.
    filters : tuple of str
        Video filter classes without package, in order.
    frame_times : tuple of float
        The video's frame start times when stored (``start_times``) — ms.
    """

    kind: str
    path: str | None
    resolved: str | None
    frame_count: int | None
    frame_rate: float | None
    filters: tuple[str, ...] = ()
    frame_times: tuple[float, ...] = ()

    @property
    def geometric_filters(self) -> tuple[str, ...]:
        """The filters that change pixel geometry (see :data:`GEOMETRIC_FILTERS`)."""
        return tuple(f for f in self.filters if f in GEOMETRIC_FILTERS)


@dataclass(frozen=True)
class ClipInfo:
    """The video clip: which frames are steps.

    Attributes
    ----------
    start_frame : int
    step_size : int
    step_count : int or None
        None when the file does not say (then every grid frame ≥ start_frame counts).
    start_time : float
        Time of the start frame — ms.
    """

    start_frame: int = 0
    step_size: int = 1
    step_count: int | None = None
    start_time: float = 0.0

    @property
    def end_frame(self) -> int | None:
        """Last frame of the clip, or None when unbounded."""
        if self.step_count is None:
            return None
        return self.start_frame + max(self.step_count - 1, 0) * self.step_size

    def includes(self, frame: ArrayLike) -> NDArray[np.bool_]:
        """Whether each frame is a step of the clip (Tracker's ``includesFrame``), shape (n,)."""
        f = np.asarray(frame, dtype=np.int64)
        k = f - self.start_frame
        ok = (k >= 0) & (k % self.step_size == 0)
        if self.step_count is not None:
            ok &= k // self.step_size < self.step_count
        return ok


@dataclass(frozen=True, eq=False)
class TrackerProject:
    """A Tracker project read from a .trk or .trz file.

    Attributes
    ----------
    source : str
        The file (``ARCHIVE!MEMBER`` for a .trz).
    version : str or None
        Tracker's ``semantic_version`` (or ``version``).
    image_size : tuple of float or None
        ``width``, ``height`` — px.
    length_unit : str
        World length unit of x, y (Tracker's default ``m`` when the file has none).
    video : TrackerVideo or None
    clip : ClipInfo
    delta_t : float
        Frame duration — ms.
    coords : TrackerCoords
    reference_frame : str or None
        Name of the point-mass track whose position is the origin of exported x, y.
    point_masses, tapes, calibrations, offset_origins : tuple
        The tracks by kind, in file order.
    other_tracks : tuple of (str, str)
        ``(class, name)`` of tracks of other kinds (axes, protractors, models...).
    notes : tuple of str
        What the reader chose or noticed (several .trk in the archive, a broken video path...).
    """

    source: str
    version: str | None
    image_size: tuple[float, float] | None
    length_unit: str
    video: TrackerVideo | None
    clip: ClipInfo
    delta_t: float
    coords: TrackerCoords
    reference_frame: str | None
    point_masses: tuple[PointMassTrack, ...]
    tapes: tuple[TapeMeasure, ...] = ()
    calibrations: tuple[CalibrationPoints, ...] = ()
    offset_origins: tuple[OffsetOrigin, ...] = ()
    other_tracks: tuple[tuple[str, str], ...] = ()
    notes: tuple[str, ...] = field(default=())

    @property
    def track_names(self) -> list[str]:
        """Names of the point-mass tracks."""
        return [t.name for t in self.point_masses]

    def track(self, name: str | None = None) -> PointMassTrack:
        """The point-mass track named ``name``; without a name, the only one.

        Raises
        ------
        InputError
            No point-mass track, an unknown or ambiguous name, or several tracks and no name.
        """
        names = self.track_names
        listing = ", ".join(repr(n) for n in names)
        if not names:
            others = ", ".join(f"{n!r} ({c})" for c, n in self.other_tracks + self._tool_names())
            raise InputError(
                "expected a point-mass track, the file has none"
                + (f" (its tracks: {others})" if others else ""),
                source=self.source,
            )
        if name is None:
            if len(names) > 1:
                raise InputError(
                    f"the file has {len(names)} point-mass tracks ({listing}): choose one with "
                    "--track NAME",
                    source=self.source,
                )
            return self.point_masses[0]
        hits = [t for t in self.point_masses if t.name == name]
        if not hits:
            raise InputError(
                f"no point-mass track named {name!r}; the file has: {listing}", source="--track"
            )
        if len(hits) > 1:
            raise InputError(
                f"{len(hits)} point-mass tracks are named {name!r}; rename one in Tracker",
                source=self.source,
            )
        return hits[0]

    def _tool_names(self) -> tuple[tuple[str, str], ...]:
        tools = [("CalibrationStick" if t.stick else "TapeMeasure", t.name) for t in self.tapes]
        tools += [("Calibration", c.name) for c in self.calibrations]
        tools += [("OffsetOrigin", o.name) for o in self.offset_origins]
        return tuple(tools)

    def times(self, frame: ArrayLike) -> NDArray[np.float64]:
        """Exported time of each frame: (starttime + (frame − startframe)·delta_t) / 1000 — s."""
        f = np.asarray(frame, dtype=float)
        return (self.clip.start_time + (f - self.clip.start_frame) * self.delta_t) / 1000.0

    def reference_origin(self, frame: ArrayLike) -> NDArray[np.float64] | None:
        """Image origin of the reference frame at each frame, or None without one.

        The origin is the reference track's position at its last marked frame ≤ frame (its
        first marked frame before that; the coordinate origin of frame 0 if it is empty).

        Returns
        -------
        ndarray of shape (n, 2) or None
            Tracker px.
        """
        if self.reference_frame is None:
            return None
        ref = self.track(self.reference_frame)
        f = np.asarray(frame, dtype=np.int64).reshape(-1)
        if ref.n_positions == 0:
            return np.broadcast_to(self.coords.origin[0], (len(f), 2)).copy()
        idx = np.clip(np.searchsorted(ref.frame, f, side="right") - 1, 0, None)
        return ref.uv[idx]

    def world_positions(self, track: PointMassTrack) -> NDArray[np.float64]:
        """x, y of every position of ``track`` as Tracker exports them, shape (n, 2) — unit."""
        return self.coords.image_to_world(
            track.frame, track.uv, origin=self.reference_origin(track.frame)
        )


# --------------------------------------------------------------------------- builders
def _coords(obj: OspObject | None, src: str) -> TrackerCoords:
    if obj is None:
        raise InputError("expected a 'coords' object (the coordinate system)", source=src)
    data = _get(obj, "framedata", "array", src, required=True)
    frames, origin, angle, scale = [], [], [], []
    for n in sorted(data.items):
        fd = data.items[n]
        if not isinstance(fd, OspObject):
            raise InputError(f"{obj.path}/framedata[{n}]: expected a FrameData object", source=src)
        vals = [
            _get(fd, k, "number", src, required=True)
            for k in ("xorigin", "yorigin", "angle", "xscale", "yscale")
        ]
        for k, v in zip(("xorigin", "yorigin", "angle", "xscale", "yscale"), vals, strict=True):
            _finite(v, f"{obj.path}/framedata[{n}]/{k}", src)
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
        k: bool(_get(obj, k, "boolean", src)) for k in ("fixedorigin", "fixedangle", "fixedscale")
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


def _point_mass(obj: OspObject, name: str, src: str) -> PointMassTrack:
    data = _get(obj, "framedata", "array", src)
    frames, uv = [], []
    for n in sorted(data.items) if data is not None else []:
        fd = data.items[n]
        if not isinstance(fd, OspObject):
            raise InputError(f"{obj.path}/framedata[{n}]: expected a FrameData object", source=src)
        x = _get(fd, "x", "number", src, required=True)
        y = _get(fd, "y", "number", src, required=True)
        _finite(x, f"{fd.path}/x", src)
        _finite(y, f"{fd.path}/y", src)
        frames.append(n)
        uv.append((x, y))
    mass = _get(obj, "mass", "number", src)
    return PointMassTrack(
        name,
        1.0 if mass is None else mass,
        np.array(frames, dtype=np.int64),
        np.array(uv, dtype=float).reshape(-1, 2),
    )


def _tape(obj: OspObject, name: str, src: str) -> TapeMeasure:
    data = _get(obj, "framedata", "array", src)
    frames, ends = [], []
    for n in sorted(data.items) if data is not None else []:
        fd = data.items[n]
        if not isinstance(fd, OspObject):
            raise InputError(f"{obj.path}/framedata[{n}]: expected a FrameData object", source=src)
        vals = [
            _finite(_get(fd, k, "number", src, required=True), f"{fd.path}/{k}", src)
            for k in ("x1", "y1", "x2", "y2")
        ]
        frames.append(n)
        ends.append([vals[0:2], vals[2:4]])
    lengths = _get(obj, "worldlengths", "array", src)
    lf, wl = [], []
    for n in sorted(lengths.items) if lengths is not None else []:
        v = lengths.items[n]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(f"{obj.path}/worldlengths[{n}]: expected a number", source=src)
        lf.append(n)
        wl.append(_finite(float(v), f"{obj.path}/worldlengths[{n}]", src))
    flag = {
        k: bool(_get(obj, k, "boolean", src))
        for k in ("stickmode", "fixedtape", "fixedlength", "readonly")
    }
    return TapeMeasure(
        name,
        flag["stickmode"],
        flag["fixedtape"],
        flag["fixedlength"],
        flag["readonly"],
        np.array(frames, dtype=np.int64),
        np.array(ends, dtype=float).reshape(-1, 2, 2),
        np.array(lf, dtype=np.int64),
        np.array(wl, dtype=float),
    )


def _world_rows(obj: OspObject, n_values: int, legacy_keys: Sequence[str], src: str):
    """Key frames and world coordinates of a Calibration or OffsetOrigin track."""
    arr = _get(obj, "world_coordinates", "array", src)
    if arr is not None:
        frames = sorted(arr.items)
        rows = [
            _number_row(arr.items[n], n_values, f"{obj.path}/world_coordinates[{n}]", src)
            for n in frames
        ]
        return frames, rows, False
    if all(k in obj.props for k in legacy_keys):
        row = [
            _finite(_get(obj, k, "number", src, required=True), f"{obj.path}/{k}", src)
            for k in legacy_keys
        ]
        return [0], [row], True
    return [], [], False


def _calibration(obj: OspObject, name: str, src: str) -> CalibrationPoints:
    frames, rows, legacy = _world_rows(obj, 4, ("worldX0", "worldY0", "worldX1", "worldY1"), src)
    axes = _get(obj, "axes", "text", src) or "XY"
    if axes not in ("XY", "X", "Y"):
        raise InputError(f"{obj.path}/axes: expected XY, X or Y, got {axes!r}", source=src)
    return CalibrationPoints(
        name,
        axes,
        np.array(frames, dtype=np.int64),
        np.array(rows, dtype=float).reshape(-1, 2, 2),
        legacy,
    )


def _offset_origin(obj: OspObject, name: str, src: str) -> OffsetOrigin:
    frames, rows, legacy = _world_rows(obj, 2, ("worldX", "worldY"), src)
    return OffsetOrigin(
        name, np.array(frames, dtype=np.int64), np.array(rows, dtype=float).reshape(-1, 2), legacy
    )


def _video(
    clip: OspObject | None, path: Path, members: Sequence[str], src: str, notes: list[str]
) -> TrackerVideo | None:
    video = _get(clip, "video", "object", src) if clip is not None else None
    if video is None:
        return None
    stored = _get(video, "path", "text", src)
    stored = stored.strip() if stored else None
    count = _get(video, "frame_count", "integer", src)
    if count is None and clip is not None:
        count = _get(clip, "video_framecount", "integer", src)
    rate = _get(video, "frame_rate", "number", src)
    filters = tuple(
        _short(f.cls)
        for f in (_get(video, "filters", "collection", src) or [])
        if isinstance(f, OspObject)
    )
    resolved = None
    if stored:
        posix = stored.replace("\\", "/")
        base = PurePosixPath(posix).name
        if members:
            norm = str(PurePosixPath(posix))
            exact = [m for m in members if m == norm]
            by_name = [m for m in members if PurePosixPath(m).name == base]
            hit = (exact or by_name or [None])[0]
            if hit is not None:
                resolved = f"{path}!{hit}"
                if not exact:
                    notes.append(f"video path {stored!r} is not in the archive; using {hit!r}")
        else:
            direct = Path(posix) if Path(posix).is_absolute() else path.parent / posix
            if direct.is_file():
                resolved = str(direct)
            elif (path.parent / base).is_file():
                resolved = str(path.parent / base)
                notes.append(f"video path {stored!r} is broken; using {base!r} next to the file")
        if resolved is None and members and (path.parent / base).is_file():
            resolved = str(path.parent / base)
            notes.append(f"video {base!r} is not in the archive; using the file next to it")
        if resolved is None:
            notes.append(
                f"video {stored!r} not found (neither as stored nor as {base!r} next to the file)"
            )
    starts = _get(video, "start_times", "array", src)
    times: tuple[float, ...] = ()
    if starts is not None and starts.length == len(starts.items):
        times = tuple(
            float(starts.items[i])
            for i in range(starts.length)
            if isinstance(starts.items[i], (int, float))
        )
    if len(times) >= 3 and len(times) == starts.length:
        gaps = np.diff(times)
        if np.ptp(gaps) > 0.5:
            notes.append(
                f"the video's frame spacing varies ({gaps.min():.2f}–{gaps.max():.2f} ms): "
                "Tracker's own export takes t from the video's frame times, this import from "
                "delta_t (INTERFACE.md)"
            )
    geo = [f for f in filters if f in GEOMETRIC_FILTERS]
    if geo:
        notes.append(
            f"video filters {', '.join(geo)} change the image geometry: positions are in the "
            "filtered image's pixels, not the raw video's"
        )
    return TrackerVideo(_short(video.cls), stored, resolved, count, rate, filters, times)


def _clip(obj: OspObject | None, src: str) -> ClipInfo:
    if obj is None:
        return ClipInfo()
    start = _get(obj, "startframe", "integer", src)
    size = _get(obj, "stepsize", "integer", src)
    count = _get(obj, "stepcount", "integer", src)
    t0 = _get(obj, "starttime", "number", src)
    start = 0 if start is None else start
    size = 1 if size is None else size
    if start < 0 or size < 1 or (count is not None and count < 0):
        raise InputError(
            f"expected startframe ≥ 0, stepsize ≥ 1 and stepcount ≥ 0 in the video clip, got "
            f"{start}, {size}, {count}",
            source=src,
        )
    t0 = 0.0 if t0 is None or math.isnan(t0) else _finite(t0, "videoclip/starttime", src)
    return ClipInfo(start, size, count, t0)


_TRACK_KINDS = {
    _TRACKER + "PointMass": "pointmass",
    _TRACKER + "TapeMeasure": "tape",
    _TRACKER + "Calibration": "calibration",
    _TRACKER + "OffsetOrigin": "offset",
}


def _project(
    root: OspObject, path: Path, src: str, members: Sequence[str], notes: list[str]
) -> TrackerProject:
    if root.short_class != "TrackerPanel":
        raise InputError(
            "expected a Tracker project (root object TrackerPanel), got "
            f"{root.cls or 'no class'!r}",
            source=src,
        )
    version = _get(root, "semantic_version", "text", src) or _get(root, "version", "text", src)
    w, h = _get(root, "width", "number", src), _get(root, "height", "number", src)
    unit = _get(root, "length_unit", "text", src)
    if unit is None or not unit.strip():
        unit = "m"
        notes.append("the file stores no length_unit; Tracker's default is m")
    clip_obj = _get(root, "videoclip", "object", src)
    control = _get(root, "clipcontrol", "object", src)
    delta_t = _get(control, "delta_t", "number", src) if control is not None else None
    if delta_t is None:
        raise InputError("expected clipcontrol/delta_t (the frame duration, ms)", source=src)
    if not (math.isfinite(delta_t) and delta_t > 0):
        raise InputError(f"expected clipcontrol/delta_t > 0 ms, got {delta_t}", source=src)
    coords = _coords(_get(root, "coords", "object", src), src)
    pms, tapes, cals, offsets, others = [], [], [], [], []
    for i, trk in enumerate(_get(root, "tracks", "collection", src) or []):
        if not isinstance(trk, OspObject):
            continue
        name = _get(trk, "name", "text", src)
        if name is None:
            name = f"(unnamed {trk.short_class} {i + 1})"
            notes.append(f"track {i + 1} ({trk.short_class}) has no name; calling it {name!r}")
        kind = _TRACK_KINDS.get(trk.cls)
        if kind == "pointmass":
            pms.append(_point_mass(trk, name, src))
        elif kind == "tape":
            tapes.append(_tape(trk, name, src))
        elif kind == "calibration":
            cals.append(_calibration(trk, name, src))
        elif kind == "offset":
            offsets.append(_offset_origin(trk, name, src))
        else:
            others.append((trk.short_class, name))
    ref = _get(root, "referenceframe", "text", src)
    if ref is not None and ref not in [p.name for p in pms]:
        raise InputError(
            f"referenceframe names {ref!r}, which is not a point-mass track of the file "
            f"(point-mass tracks: {', '.join(p.name for p in pms) or 'none'})",
            source=src,
        )
    video = _video(clip_obj, path, members, src, notes)
    return TrackerProject(
        source=src,
        version=version,
        image_size=None if w is None or h is None else (w, h),
        length_unit=unit.strip(),
        video=video,
        clip=_clip(clip_obj, src),
        delta_t=delta_t,
        coords=coords,
        reference_frame=ref,
        point_masses=tuple(pms),
        tapes=tuple(tapes),
        calibrations=tuple(cals),
        offset_origins=tuple(offsets),
        other_tracks=tuple(others),
        notes=tuple(notes),
    )


def read_tracker_project(path: str | os.PathLike[str]) -> TrackerProject:
    """Read a Tracker ``.trk`` or ``.trz`` project.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    TrackerProject

    Raises
    ------
    InputError
        Hostile XML (``refusing XML with entity declarations ...``), a hostile or empty
        archive, malformed XML, or a document that is not a Tracker project.
    """
    data, src, members, notes = read_tracker_xml(path)
    root = parse_osp_xml(data, src)
    return _project(root, Path(path), src, members, notes)
