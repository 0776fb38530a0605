"""The background texture: value-noise octaves, a fixed function of plane coordinates."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import csr_matrix

__all__ = ["TEXTURE_OCTAVES", "texture_at", "texture_raster"]

# mean grey level of the background
_BACKGROUND_MEAN = 150.0

Array = NDArray[np.float64]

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
