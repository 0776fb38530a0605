"""The plane track a video gives (PLANE.csv) as a typed value, and its reader.

PLANE.csv (written by ``robocal measure``): ``frame, t`` and the two robot coordinates the
video measures — ``x, z`` for an XZ video, ``y, z`` for a YZ video (mm, robot base frame) —
with optional ``sigma`` (mm) and ``status`` (``ok``, ``uncertain``, ``manual``; ``lost`` rows,
if present, carry no coordinates and are never used). ``t`` is the frame's presentation time.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robocal.errors import InputError
from robocal.io import read_table
from robocal.observations import AXES

__all__ = ["PLANE_STATUSES", "PlaneSamples", "read_plane_track"]

PLANE_STATUSES: tuple[str, ...] = ("ok", "uncertain", "manual", "lost")


def _readonly(arr: NDArray) -> NDArray:
    arr = np.array(arr, copy=True)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class PlaneSamples:
    """Robot coordinates measured in the video frames, on the video's clock.

    Parameters
    ----------
    t : array_like of shape (n_frames,)
        Frame presentation time — s, strictly increasing.
    coords : array_like of shape (n_frames, n_axes)
        Measured coordinates — mm, robot base frame; NaN only on ``lost`` frames.
    axes : tuple of str
        The measured axes, two or three of ``x, y, z`` in that order (``("x", "z")``).
    frame : array_like of shape (n_frames,) of int, optional
        Frame index.
    sigma : array_like of shape (n_frames,), optional
        Standard deviation of each coordinate — mm, positive.
    status : sequence of str, optional
        One of :data:`PLANE_STATUSES` per frame (default: all ``ok``).
    source : str
        File name, for messages.
    """

    t: NDArray[np.float64]
    coords: NDArray[np.float64]
    axes: tuple[str, ...]
    frame: NDArray[np.int64] | None = None
    sigma: NDArray[np.float64] | None = None
    status: tuple[str, ...] | None = None
    source: str = "<plane track>"

    def __post_init__(self) -> None:
        src = self.source
        t = np.asarray(self.t, dtype=float)
        coords = np.asarray(self.coords, dtype=float)
        axes = tuple(self.axes)
        if t.ndim != 1 or t.size == 0:
            raise InputError(f"expected frame times of shape (n_frames,), got {t.shape}",
                             source=src)  # fmt: skip
        n = t.size
        if not (2 <= len(axes) <= 3 and len(set(axes)) == len(axes) and set(axes) <= set(AXES)):
            raise InputError(f"expected two or three of the axes x, y, z, got {axes}", source=src)
        axes = tuple(a for a in AXES if a in axes)
        if coords.shape != (n, len(axes)):
            raise InputError(f"expected coordinates of shape ({n}, {len(axes)}), got "
                             f"{coords.shape}", source=src)  # fmt: skip
        if not np.all(np.isfinite(t)):
            raise InputError("frame times must be finite numbers (s)", source=src, column="t")
        back = np.flatnonzero(np.diff(t) <= 0)
        if back.size:
            i = int(back[0])
            raise InputError(
                f"expected strictly increasing frame times, got {t[i]:.6g} s then "
                f"{t[i + 1]:.6g} s", source=src, row=i + 2, column="t",
            )  # fmt: skip
        status = ("ok",) * n if self.status is None else tuple(self.status)
        if len(status) != n:
            raise InputError(f"expected {n} statuses, got {len(status)}", source=src)
        unknown = sorted(set(status) - set(PLANE_STATUSES))
        if unknown:
            raise InputError(f"expected status one of {', '.join(PLANE_STATUSES)}, got "
                             f"{unknown[0]!r}", source=src, column="status")  # fmt: skip
        lost = np.array([s == "lost" for s in status], dtype=bool)
        finite = np.all(np.isfinite(coords), axis=1)
        bad = np.flatnonzero(~lost & ~finite)
        if bad.size:
            raise InputError(
                f"expected finite coordinates {', '.join(axes)} (mm) on every frame that is "
                "not lost", source=src, row=int(bad[0]) + 1,
            )  # fmt: skip
        object.__setattr__(self, "t", _readonly(t))
        object.__setattr__(self, "coords", _readonly(np.where(lost[:, None], np.nan, coords)))
        object.__setattr__(self, "axes", axes)
        object.__setattr__(self, "status", status)
        if self.frame is not None:
            frame = np.asarray(self.frame, dtype=np.int64)
            if frame.shape != (n,):
                raise InputError(f"expected {n} frame indices, got {frame.shape}", source=src)
            object.__setattr__(self, "frame", _readonly(frame))
        if self.sigma is not None:
            sigma = np.asarray(self.sigma, dtype=float)
            if sigma.shape != (n,):
                raise InputError(f"expected {n} sigma values, got {sigma.shape}", source=src)
            bad = np.flatnonzero(~lost & ~(np.isfinite(sigma) & (sigma > 0)))
            if bad.size:
                raise InputError(
                    "expected a positive sigma (mm) on every frame that is not lost",
                    source=src, row=int(bad[0]) + 1, column="sigma",
                )  # fmt: skip
            object.__setattr__(self, "sigma", _readonly(sigma))

    @classmethod
    def from_plane_track(cls, track: Any) -> PlaneSamples:
        """From a :class:`robocal.measure.plane.PlaneTrack` (what ``measure`` computes).

        A zero sigma (an exact measurement) is not a usable weight: such a track gives no
        sigma here, and the fit weighs its frames equally.

        Raises
        ------
        InputError
            Frames without a time, or times that do not increase.
        """
        sigma = np.asarray(track.sigma, dtype=float)
        return cls(t=track.t, coords=track.coords, axes=tuple(track.axis_names),
                   frame=track.frame, sigma=sigma if np.all(sigma > 0) else None,
                   status=track.status, source=track.source)  # fmt: skip

    @property
    def n_frames(self) -> int:
        """Number of rows."""
        return int(self.t.size)

    @property
    def axis_index(self) -> tuple[int, ...]:
        """Index of each measured axis in (x, y, z)."""
        return tuple(AXES.index(a) for a in self.axes)

    def usable(self, include_uncertain: bool = False) -> NDArray[np.bool_]:
        """Frames to use, shape (n_frames,): ``ok`` and ``manual`` (and ``uncertain``)."""
        keep = {"ok", "manual", "uncertain"} if include_uncertain else {"ok", "manual"}
        return np.array([s in keep for s in self.status or ()], dtype=bool)


def read_plane_track(path: str | os.PathLike[str]) -> PlaneSamples:
    """Read PLANE.csv: ``frame, t`` and two of ``x, y, z`` (mm), optional ``sigma``, ``status``.

    Returns
    -------
    PlaneSamples

    Raises
    ------
    InputError
        A missing ``t`` column, not exactly two or three coordinate columns, bad cells
        (naming row, line and column), times that do not increase, or unknown statuses.
    """
    table = read_table(path)
    source = str(path)
    table.require(["t"])
    axes = tuple(a for a in AXES if a in table.header)
    if len(axes) < 2:
        raise InputError(
            "expected two robot coordinate columns (x, z for an XZ video or y, z for a YZ "
            f"video), got {', '.join(axes) or 'none'} (header has: {', '.join(table.header)})",
            source=source,
        )
    status = (tuple(table.strings("status")) if "status" in table.header
              else ("ok",) * len(table.rows))  # fmt: skip
    unknown = [i for i, s in enumerate(status) if s not in PLANE_STATUSES]
    if unknown:
        i = unknown[0]
        raise InputError(
            f"expected status one of {', '.join(PLANE_STATUSES)}, got {status[i]!r}",
            source=source, row=i + 1, line=table.lines[i], column="status",
        )  # fmt: skip
    lost = np.array([s == "lost" for s in status], dtype=bool)
    coords = np.column_stack([table.numbers(a, what="mm", allow_empty=True) for a in axes])
    missing = np.flatnonzero(~lost & np.any(np.isnan(coords), axis=1))
    if missing.size:
        i = int(missing[0])
        col = axes[int(np.flatnonzero(np.isnan(coords[i]))[0])]
        raise InputError("expected a number (mm), got an empty cell", source=source,
                         row=i + 1, line=table.lines[i], column=col)  # fmt: skip
    t = table.numbers("t", what="s")
    frame = None
    if "frame" in table.header:
        f = table.numbers("frame", what="frame index")
        if np.any(f != np.round(f)):
            raise InputError("expected integer frame indices", source=source, column="frame")
        frame = f.astype(np.int64)
    sigma = (table.numbers("sigma", what="mm", allow_empty=True)
             if "sigma" in table.header else None)  # fmt: skip
    return PlaneSamples(t=t, coords=coords, axes=axes, frame=frame, sigma=sigma, status=status,
                        source=source)  # fmt: skip
