"""Tracker's track objects: point-mass tracks and the calibration tools (tape measure or
stick, calibration points, offset origin), and their builders from OSP objects.

Positions are in Tracker's pixels as stored in the file (see :mod:`~robocal.tracker.export`
for robocal's pixel convention).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robocal.arrays import readonly
from robocal.errors import InputError
from robocal.tracker.coords import TrackerCoords
from robocal.tracker.osp_xml import (
    OspObject,
    finite_number,
    get_property,
    number_row,
)

__all__ = [
    "CalibrationPoints",
    "OffsetOrigin",
    "PointMassTrack",
    "TapeMeasure",
    "calibration_from_osp",
    "offset_origin_from_osp",
    "point_mass_from_osp",
    "tape_from_osp",
]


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


def point_mass_from_osp(obj: OspObject, name: str, src: str) -> PointMassTrack:
    """A ``PointMass`` track object as the typed track
    (``src`` names the file in errors)."""
    data = get_property(obj, "framedata", "array", src)
    frames, uv = [], []
    for n in sorted(data.items) if data is not None else []:
        fd = data.items[n]
        if not isinstance(fd, OspObject):
            raise InputError(f"{obj.path}/framedata[{n}]: expected a FrameData object", source=src)
        x = get_property(fd, "x", "number", src, required=True)
        y = get_property(fd, "y", "number", src, required=True)
        finite_number(x, f"{fd.path}/x", src)
        finite_number(y, f"{fd.path}/y", src)
        frames.append(n)
        uv.append((x, y))
    mass = get_property(obj, "mass", "number", src)
    return PointMassTrack(
        name,
        1.0 if mass is None else mass,
        np.array(frames, dtype=np.int64),
        np.array(uv, dtype=float).reshape(-1, 2),
    )


def tape_from_osp(obj: OspObject, name: str, src: str) -> TapeMeasure:
    """A ``TapeMeasure`` track object (tape or calibration stick) as the typed track
    (``src`` names the file in errors)."""
    data = get_property(obj, "framedata", "array", src)
    frames, ends = [], []
    for n in sorted(data.items) if data is not None else []:
        fd = data.items[n]
        if not isinstance(fd, OspObject):
            raise InputError(f"{obj.path}/framedata[{n}]: expected a FrameData object", source=src)
        vals = [
            finite_number(get_property(fd, k, "number", src, required=True), f"{fd.path}/{k}", src)
            for k in ("x1", "y1", "x2", "y2")
        ]
        frames.append(n)
        ends.append([vals[0:2], vals[2:4]])
    lengths = get_property(obj, "worldlengths", "array", src)
    lf, wl = [], []
    for n in sorted(lengths.items) if lengths is not None else []:
        v = lengths.items[n]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(f"{obj.path}/worldlengths[{n}]: expected a number", source=src)
        lf.append(n)
        wl.append(finite_number(float(v), f"{obj.path}/worldlengths[{n}]", src))
    flag = {
        k: bool(get_property(obj, k, "boolean", src))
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
    arr = get_property(obj, "world_coordinates", "array", src)
    if arr is not None:
        frames = sorted(arr.items)
        rows = [
            number_row(arr.items[n], n_values, f"{obj.path}/world_coordinates[{n}]", src)
            for n in frames
        ]
        return frames, rows, False
    if all(k in obj.props for k in legacy_keys):
        row = [
            finite_number(
                get_property(obj, k, "number", src, required=True), f"{obj.path}/{k}", src
            )
            for k in legacy_keys
        ]
        return [0], [row], True
    return [], [], False


def calibration_from_osp(obj: OspObject, name: str, src: str) -> CalibrationPoints:
    """A ``Calibration`` (calibration points) track object as the typed track
    (``src`` names the file in errors)."""
    frames, rows, legacy = _world_rows(obj, 4, ("worldX0", "worldY0", "worldX1", "worldY1"), src)
    axes = get_property(obj, "axes", "text", src) or "XY"
    if axes not in ("XY", "X", "Y"):
        raise InputError(f"{obj.path}/axes: expected XY, X or Y, got {axes!r}", source=src)
    return CalibrationPoints(
        name,
        axes,
        np.array(frames, dtype=np.int64),
        np.array(rows, dtype=float).reshape(-1, 2, 2),
        legacy,
    )


def offset_origin_from_osp(obj: OspObject, name: str, src: str) -> OffsetOrigin:
    """An ``OffsetOrigin`` track object as the typed track
    (``src`` names the file in errors)."""
    frames, rows, legacy = _world_rows(obj, 2, ("worldX", "worldY"), src)
    return OffsetOrigin(
        name, np.array(frames, dtype=np.int64), np.array(rows, dtype=float).reshape(-1, 2), legacy
    )
