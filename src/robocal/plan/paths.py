"""Planar tool paths: the shapes the tool centre point draws in a measurement plane.

A path is made in the plane's own 2-D coordinates ``(u, v)`` (mm), sampled into points equally
spaced along its length, then placed in the robot's base frame by a :class:`Plane`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robocal.errors import InputError

__all__ = [
    "PLANE_NAMES",
    "SHAPES",
    "Plane",
    "named_plane",
    "sample_polyline",
    "shape_outline",
    "vertical_plane",
]

SHAPES: tuple[str, ...] = ("raster", "rectangle", "circle", "lissajous", "polyline")
PLANE_NAMES: tuple[str, ...] = ("xz", "yz")


def _unit(v: ArrayLike, what: str) -> NDArray[np.float64]:
    arr = np.asarray(v, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{what}: expected 3 finite numbers, got {np.asarray(v).tolist()}")
    n = np.linalg.norm(arr)
    if n < 1e-12:
        raise InputError(f"{what}: expected a non-zero vector, got {arr.tolist()}")
    return arr / n


@dataclass(frozen=True, eq=False)
class Plane:
    """A measurement plane in the robot base frame.

    Attributes
    ----------
    origin : ndarray of shape (3,)
        The point with plane coordinates (0, 0) — mm.
    u, v : ndarray of shape (3,)
        Orthonormal in-plane axes (the image's horizontal and vertical directions).
    name : str
    """

    origin: NDArray[np.float64]
    u: NDArray[np.float64]
    v: NDArray[np.float64]
    name: str = "plane"

    @classmethod
    def from_normal(
        cls, origin: ArrayLike, normal: ArrayLike, up: ArrayLike = (0, 0, 1), name: str = "plane"
    ) -> Plane:
        """A plane through ``origin`` with ``normal``; ``v`` is ``up`` projected into it.

        Parameters
        ----------
        origin : array_like of shape (3,)
            The point with plane coordinates (0, 0) — mm, base frame.
        normal : array_like of shape (3,)
            Plane normal (any length, not zero); ``u × v`` equals it normalised.
        up : array_like of shape (3,)
            Direction whose projection into the plane becomes ``v`` (must not be parallel to
            ``normal``).
        name : str
            The plane's name.

        Returns
        -------
        Plane
            With unit ``u = v × n`` and ``v``.

        Raises
        ------
        InputError
            A normal that is not 3 finite numbers or is zero, or ``up`` parallel to it.
        """
        n = _unit(normal, "plane normal")
        up_in = np.asarray(up, dtype=float) - np.dot(up, n) * n
        v = _unit(up_in, "up direction projected into the plane (up ∥ normal?)")
        u = np.cross(v, n)
        return cls(np.asarray(origin, dtype=float), u, v, name)

    @property
    def normal(self) -> NDArray[np.float64]:
        """Unit normal ``u × v``."""
        return np.cross(self.u, self.v)

    def to_base(self, uv: ArrayLike) -> NDArray[np.float64]:
        """Plane coordinates (n, 2) mm → base-frame points (n, 3) mm."""
        uv = np.asarray(uv, dtype=float)
        return self.origin + uv[:, :1] * self.u + uv[:, 1:2] * self.v


def named_plane(name: str, at: float = 0.0) -> Plane:
    """The paper's planes: ``xz`` (at y = ``at``; u = x, v = z) or ``yz`` (at x = ``at``; u = y).

    Parameters
    ----------
    name : {"xz", "yz"}
        Which plane.
    at : float
        Offset along the plane's normal (y for ``xz``, x for ``yz``) — mm.

    Returns
    -------
    Plane
        Named ``name``, v = +z.

    Raises
    ------
    InputError
        On another name.
    """
    if name == "xz":
        return Plane(np.array([0.0, at, 0.0]), np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), "xz")
    if name == "yz":
        return Plane(np.array([at, 0.0, 0.0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0]), "yz")
    raise InputError(f"unknown plane {name!r}: expected one of {', '.join(PLANE_NAMES)}")


def vertical_plane(azimuth: float, name: str = "vertical") -> Plane:
    """The vertical plane through the base z axis at ``azimuth`` (radians from x toward y).

    ``u`` points outward along the azimuth, ``v`` up.

    Parameters
    ----------
    azimuth : float
        Angle of the plane from the base x axis toward y — radians.
    name : str
        The plane's name.

    Returns
    -------
    Plane
        Through the base origin, ``u = (cos azimuth, sin azimuth, 0)``, ``v = (0, 0, 1)``.
    """
    u = np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
    return Plane(np.zeros(3), u, np.array([0.0, 0.0, 1.0]), name)


def shape_outline(
    shape: str,
    center: ArrayLike,
    width: float,
    height: float,
    *,
    rows: int = 5,
    lissajous: tuple[int, int] = (3, 2),
    points: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Vertices of a shape in plane coordinates (a dense polyline for curves).

    Parameters
    ----------
    shape : {"raster", "rectangle", "circle", "lissajous", "polyline"}
    center : array_like of shape (2,)
        Centre (u, v) — mm.
    width, height : float
        Extent along u and v — mm (a circle uses ``min(width, height)`` as diameter).
    rows : int
        Number of raster lines (zig-zag, along u, stepping in v).
    lissajous : tuple of int
        Frequencies (a, b) of u = sin(a s + π/2), v = sin(b s).
    points : array_like of shape (k, 2), optional
        The user's polyline (mm, plane coordinates) for ``shape="polyline"``.

    Returns
    -------
    ndarray of shape (n_vertices, 2)
        mm.
    """
    c = np.asarray(center, dtype=float)
    if shape == "polyline":
        if points is None:
            raise InputError("shape 'polyline' needs its points (k × 2, mm)")
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2 or not np.all(np.isfinite(pts)):
            raise InputError(f"polyline: expected k ≥ 2 finite (u, v) points, got {pts.shape}")
        return pts
    if not (width > 0 and height > 0):
        raise InputError(f"shape size must be positive, got width {width}, height {height} mm")
    w, h = width / 2, height / 2
    if shape == "rectangle":
        out = np.array([[-w, -h], [w, -h], [w, h], [-w, h], [-w, -h]])
    elif shape == "raster":
        if rows < 2:
            raise InputError(f"raster: expected at least 2 rows, got {rows}")
        v = np.linspace(-h, h, rows)
        start = np.where(np.arange(rows) % 2 == 0, -w, w)  # zig-zag: alternate direction
        out = np.stack([np.stack([start, v], 1), np.stack([-start, v], 1)], 1).reshape(-1, 2)
    elif shape == "circle":
        s = np.linspace(0, 2 * np.pi, 4001)  # chord sag r·(1 − cos(π/4000)) ≈ 3e-7·r
        r = min(w, h)
        out = np.stack([r * np.cos(s), r * np.sin(s)], 1)
    elif shape == "lissajous":
        a, b = lissajous
        s = np.linspace(0, 2 * np.pi, 2001)
        out = np.stack([w * np.sin(a * s + np.pi / 2), h * np.sin(b * s)], 1)
    else:
        raise InputError(f"unknown shape {shape!r}: expected one of {', '.join(SHAPES)}")
    return out + c


def sample_polyline(vertices: ArrayLike, n: int) -> NDArray[np.float64]:
    """``n`` points equally spaced along a polyline's length (both ends included).

    Parameters
    ----------
    vertices : array_like of shape (k, d)
    n : int
        At least 2.

    Returns
    -------
    ndarray of shape (n, d)
    """
    v = np.asarray(vertices, dtype=float)
    if n < 2:
        raise InputError(f"expected at least 2 points along the path, got {n}")
    seg = np.linalg.norm(np.diff(v, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        raise InputError("the path has zero length")
    targets = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(targets, s, v[:, j]) for j in range(v.shape[1])])
