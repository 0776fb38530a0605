"""Observations: joint angles paired with measured tool positions.

The typed value that flows from measurement (or simulation) into identification and
validation. A row may measure any of x, y, z (a video of the XZ plane gives two of three).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robocal.errors import InputError

__all__ = ["AXES", "Observations", "stack_observations"]

AXES: tuple[str, str, str] = ("x", "y", "z")


def _readonly(arr: NDArray) -> NDArray:
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Observations:
    """Measured tool positions at known joint angles.

    Parameters
    ----------
    q : array_like of shape (n_rows, n_joints)
        Joint angles — radians.
    position : array_like of shape (n_rows, 3)
        Measured tool position — mm, robot base frame; NaN where not measured.
    sigma : array_like of shape (n_rows,), optional
        Standard deviation of each row's coordinates — mm.
    t : array_like of shape (n_rows,), optional
        Time of each row — s.
    source : str
        Where the rows came from (a file name), for messages.
    lines : array_like of shape (n_rows,) of int, optional
        Line number of each row in its file, for messages.

    Attributes
    ----------
    measured : ndarray of shape (n_rows, 3) of bool
        Which coordinates each row measures.
    """

    q: NDArray[np.float64]
    position: NDArray[np.float64]
    sigma: NDArray[np.float64] | None = None
    t: NDArray[np.float64] | None = None
    source: str = "<observations>"
    lines: NDArray[np.int64] | None = None

    def __post_init__(self) -> None:
        q = np.array(self.q, dtype=np.float64)
        pos = np.array(self.position, dtype=np.float64)
        if q.ndim != 2 or q.shape[0] == 0:
            raise InputError(
                f"expected joint angles of shape (n_rows, n_joints), got {q.shape}",
                source=self.source,
            )
        n = q.shape[0]
        if pos.shape != (n, 3):
            raise InputError(
                f"expected positions of shape ({n}, 3), got {pos.shape}", source=self.source
            )
        if not np.all(np.isfinite(q)):
            raise InputError("joint angles must be finite", source=self.source)
        if np.any(np.isinf(pos)):
            raise InputError("positions must be finite or empty (NaN)", source=self.source)
        empty = np.flatnonzero(np.all(np.isnan(pos), axis=1))
        if empty.size:
            raise InputError(
                "row measures none of x, y, z", source=self.source, row=int(empty[0]) + 1
            )
        object.__setattr__(self, "q", _readonly(q))
        object.__setattr__(self, "position", _readonly(pos))
        for attr in ("sigma", "t"):
            val = getattr(self, attr)
            if val is not None:
                arr = np.array(val, dtype=np.float64)
                if arr.shape != (n,) or not np.all(np.isfinite(arr)):
                    raise InputError(
                        f"expected {attr} of shape ({n},) with finite values", source=self.source
                    )
                if attr == "sigma" and np.any(arr <= 0):
                    bad = int(np.flatnonzero(arr <= 0)[0])
                    raise InputError(
                        f"sigma must be positive (mm), got {arr[bad]:g}",
                        source=self.source,
                        row=bad + 1,
                        column="sigma",
                    )
                object.__setattr__(self, attr, _readonly(arr))
        if self.lines is not None:
            object.__setattr__(self, "lines", _readonly(np.asarray(self.lines, dtype=np.int64)))

    @property
    def measured(self) -> NDArray[np.bool_]:
        """Which coordinates each row measures, shape (n_rows, 3)."""
        return ~np.isnan(self.position)

    @property
    def n_rows(self) -> int:
        """Number of rows (poses)."""
        return int(self.q.shape[0])

    @property
    def n_joints(self) -> int:
        """Number of joints of each row."""
        return int(self.q.shape[1])

    @property
    def n_equations(self) -> int:
        """Number of measured scalar coordinates."""
        return int(self.measured.sum())

    @property
    def measured_axes(self) -> tuple[str, ...]:
        """Axes measured in at least one row."""
        any_axis = self.measured.any(axis=0)
        return tuple(a for a, m in zip(AXES, any_axis, strict=True) if m)

    def with_sigma(self, sigma: float) -> Observations:
        """A copy where every row has standard deviation ``sigma`` (mm)."""
        return Observations(
            self.q, self.position, np.full(self.n_rows, float(sigma)), self.t, self.source,
            self.lines,
        )  # fmt: skip

    def __len__(self) -> int:
        return self.n_rows


def stack_observations(parts: Sequence[Observations]) -> Observations:
    """Concatenate observation sets (e.g. an XZ and a YZ video).

    Rows without ``sigma`` get none only if no part has one; mixing is refused.

    Parameters
    ----------
    parts : sequence of Observations
        All with the same number of joints.

    Returns
    -------
    Observations
    """
    if not parts:
        raise InputError("expected at least one observation set, got none")
    n_joints = {p.n_joints for p in parts}
    if len(n_joints) != 1:
        raise InputError(f"observation sets disagree on the joint count: {sorted(n_joints)}")
    if len(parts) == 1:
        return parts[0]
    has_sigma = [p.sigma is not None for p in parts]
    if any(has_sigma) and not all(has_sigma):
        missing = [p.source for p, h in zip(parts, has_sigma, strict=True) if not h]
        raise InputError(
            "some observation files give a sigma column and others do not "
            f"(missing in {', '.join(missing)}); give --sigma or a sigma column in every file"
        )
    sigma = np.concatenate([p.sigma for p in parts]) if all(has_sigma) else None
    return Observations(
        q=np.concatenate([p.q for p in parts]),
        position=np.concatenate([p.position for p in parts]),
        sigma=sigma,
        source=" + ".join(p.source for p in parts),
    )
