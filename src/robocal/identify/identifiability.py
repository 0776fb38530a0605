"""Rank and conditioning checks: which parameter combinations the measurements cannot see.

The check works on the weighted observation matrix with unit-norm columns (equilibrated), so
that its singular values compare parameters of different sizes fairly. A singular value
below ``1 / max_condition`` of the largest marks a direction of parameter space that leaves
every measured coordinate (almost) unchanged; that direction is reported by name.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robocal.errors import IdentifiabilityError

__all__ = ["DEFAULT_MAX_CONDITION", "ScaledSVD", "format_combination", "scaled_svd"]

#: Largest accepted condition number of the column-equilibrated matrix. Beyond it the
#: estimate's standard deviation is amplified over a million-fold along some direction.
DEFAULT_MAX_CONDITION = 1e6


@dataclass(frozen=True)
class ScaledSVD:
    """SVD of a column-equilibrated matrix ``A / scale = U · diag(s) · Vt``.

    Attributes
    ----------
    u : ndarray of shape (n_equations, n_params)
    s : ndarray of shape (n_params,)
        Singular values, descending.
    vt : ndarray of shape (n_params, n_params)
    scale : ndarray of shape (n_params,)
        Column norms of ``A``.
    """

    u: NDArray[np.float64]
    s: NDArray[np.float64]
    vt: NDArray[np.float64]
    scale: NDArray[np.float64]

    @property
    def condition_number(self) -> float:
        """Condition number of the equilibrated matrix."""
        return float(self.s[0] / self.s[-1]) if self.s[-1] > 0 else float("inf")

    def solve(self, b: NDArray[np.float64]) -> NDArray[np.float64]:
        """Least-squares solution ``x`` of ``A x ≈ b`` (full rank assumed)."""
        return (self.vt.T @ ((self.u.T @ b) / self.s)) / self.scale

    def covariance(self) -> NDArray[np.float64]:
        """``(Aᵀ A)⁻¹`` from the SVD (no explicit inversion of ``Aᵀ A``)."""
        v_over_s = self.vt.T / self.s
        return (v_over_s @ v_over_s.T) / np.outer(self.scale, self.scale)


def format_combination(coefficients: dict[str, float]) -> str:
    """``{'d1': 1.0, 'd6': -1.0}`` → ``'+1·d1 −1·d6'`` (3 significant digits)."""
    parts = []
    for name, c in coefficients.items():
        sign = "+" if c >= 0 else "−"
        parts.append(f"{sign}{abs(c):.3g}·{name}")
    return " ".join(parts)


def scaled_svd(
    a: NDArray[np.float64],
    names: Sequence[str],
    *,
    max_condition: float = DEFAULT_MAX_CONDITION,
) -> ScaledSVD:
    """Equilibrate, decompose and refuse unidentifiable parameter sets.

    Parameters
    ----------
    a : ndarray of shape (n_equations, n_params)
        Weighted observation matrix (rows already divided by their sigma).
    names : sequence of str
        Parameter name of each column.
    max_condition : float
        Largest accepted condition number of the equilibrated matrix.

    Returns
    -------
    ScaledSVD

    Raises
    ------
    IdentifiabilityError
        Fewer equations than parameters, a parameter without effect, or a (near) null
        space; the message names each inseparable combination.
    """
    n_eq, n_par = a.shape
    if n_eq < n_par:
        raise IdentifiabilityError(
            f"{n_eq} measured coordinates cannot determine {n_par} parameters "
            f"({', '.join(names)}): expected at least {n_par}"
        )
    scale = np.linalg.norm(a, axis=0)
    dead = [n for n, sc in zip(names, scale, strict=True) if not sc > 1e-12 * max(scale.max(), 1)]
    if dead:
        raise IdentifiabilityError(
            f"{', '.join(dead)} {'has' if len(dead) == 1 else 'have'} no effect on the measured "
            "coordinates: remove from --params or measure other coordinates",
            [{n: 1.0} for n in dead],
        )
    u, s, vt = np.linalg.svd(a / scale, full_matrices=False)
    small = np.flatnonzero(s < s[0] / max_condition)
    if small.size:
        combos = []
        for k in small:
            direction = vt[k] / scale  # back to parameter units
            direction = direction / np.abs(direction).max()
            keep = np.abs(direction) >= 1e-3
            if direction[np.argmax(np.abs(direction))] < 0:
                direction = -direction
            combos.append(
                {n: float(round(c, 3)) for n, c, m in zip(names, direction, keep, strict=True) if m}
            )
        text = "; ".join(
            f"{', '.join(c)} cannot be separated: changing them by "
            f"t·({format_combination(c)}) leaves every measured coordinate unchanged"
            for c in combos
        )
        cond = s[0] / s[-1] if s[-1] > 0 else float("inf")
        raise IdentifiabilityError(
            f"parameters not identifiable from these measurements (scaled condition number "
            f"{cond:.3g} > {max_condition:.3g}): {text}. Fix some of them at nominal "
            "(--params) or add measurements that move them differently (another plane).",
            combos,
        )
    return ScaledSVD(u, s, vt, scale)
