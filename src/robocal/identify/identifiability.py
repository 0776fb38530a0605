"""Rank and conditioning checks: which parameter combinations the measurements cannot see.

Two uses: :func:`scaled_svd` refuses an unidentifiable linear (eq. (7)) problem and names
the inseparable combinations; :func:`select_identifiable` picks the identifiable (base)
parameter subset of a nonlinear problem's Jacobian, so that the others can be fixed at
nominal with a reason ("d1 and plane_xz_v act identically: d1 fixed at nominal").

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

__all__ = [
    "DEFAULT_MAX_CONDITION",
    "DEFAULT_RANK_TOLERANCE",
    "FixedParameter",
    "ParameterSelection",
    "ScaledSVD",
    "format_combination",
    "scaled_svd",
    "select_identifiable",
]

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


# --------------------------------------------------------------------------- base parameter set
#: A column whose part orthogonal to the columns already kept is below this fraction of its
#: norm (the sine of its angle to their span) adds no independent information.
DEFAULT_RANK_TOLERANCE = 1e-6


@dataclass(frozen=True)
class FixedParameter:
    """A requested parameter that the measurements cannot determine, left at nominal.

    Attributes
    ----------
    name : str
    reason : str
        One sentence naming what it is confounded with.
    confounded_with : dict of str to float
        ``{other: c}``: changing ``name`` by ``t`` changes the measurements (to first order)
        as changing each ``other`` by ``c · t`` does — parameter units (mm, rad).
    """

    name: str
    reason: str
    confounded_with: dict[str, float]

    def to_dict(self) -> dict[str, object]:
        """JSON-ready form."""
        return {"name": self.name, "reason": self.reason, "confounded_with": self.confounded_with}


@dataclass(frozen=True)
class ParameterSelection:
    """The identifiable (base) parameter set of a Jacobian.

    Attributes
    ----------
    keep : tuple of int
        Column indices (into the names given) that are identifiable, ascending.
    fixed : tuple of FixedParameter
        The others, with their reasons.
    rank : int
        Numerical rank of the column-scaled matrix (pivoted QR, same tolerance); equals
        ``len(keep)``.
    """

    keep: tuple[int, ...]
    fixed: tuple[FixedParameter, ...]
    rank: int


def _reason(name: str, partners: dict[str, float], identical: bool) -> str:
    if not partners:
        return f"{name} has no effect on the measured quantities: {name} fixed at nominal"
    if identical:
        (other,) = partners
        return f"{name} and {other} act identically on the measurements: {name} fixed at nominal"
    return (
        f"{name} cannot be separated from {', '.join(partners)} (its effect equals "
        f"{format_combination(partners)}): {name} fixed at nominal"
    )


def select_identifiable(
    a: NDArray[np.float64],
    names: Sequence[str],
    tiers: Sequence[int] | None = None,
    *,
    tolerance: float = DEFAULT_RANK_TOLERANCE,
) -> ParameterSelection:
    """Choose an identifiable subset of columns, preferring low tiers, and explain the rest.

    Columns are scaled to unit norm. Tier by tier (lowest first), the columns of a tier are
    projected off the span of those already kept and a QR factorisation with column
    pivoting (``scipy.linalg.qr(pivoting=True)``) picks, greedily, the most independent
    ones; a column whose remaining norm is below ``tolerance`` is fixed. So a nuisance
    parameter in a low tier (a plane registration, the base frame) is kept and a robot
    parameter that acts like it is fixed — not the other way round.

    Parameters
    ----------
    a : ndarray of shape (n_equations, n_params)
        Weighted Jacobian (any column units).
    names : sequence of str
        Name of each column.
    tiers : sequence of int, optional
        Priority of each column (lower = kept first); default all equal.
    tolerance : float
        Smallest accepted sine of the angle between a column and the span of those kept.

    Returns
    -------
    ParameterSelection
    """
    from scipy.linalg import qr

    m, n = a.shape
    tiers = [0] * n if tiers is None else list(tiers)
    norms = np.linalg.norm(a, axis=0)
    alive = norms > 1e-10 * max(float(norms.max(initial=0.0)), 1.0)
    unit = np.where(alive, a / np.where(alive, norms, 1.0), 0.0)
    basis = np.zeros((m, 0))
    keep: list[int] = []
    for tier in sorted(set(tiers)):
        idx = np.array([j for j in range(n) if tiers[j] == tier and alive[j]], dtype=int)
        if idx.size == 0:
            continue
        block = unit[:, idx]
        for _ in range(2):  # re-orthogonalise once (classical Gram–Schmidt twice is stable)
            block = block - basis @ (basis.T @ block)
        q, r, piv = qr(block, mode="economic", pivoting=True)
        diag = np.abs(np.diag(r))
        rank = int(np.count_nonzero(diag > tolerance))
        keep += [int(j) for j in idx[piv[:rank]]]
        basis = np.hstack([basis, q[:, :rank]])
    keep_sorted = tuple(sorted(keep))
    kept_unit = unit[:, list(keep_sorted)]
    lost = [j for j in range(n) if j not in keep_sorted]
    coefs = np.zeros((len(keep_sorted), len(lost)))
    if lost and keep_sorted:  # one least-squares solve for every fixed column at once
        coefs = np.linalg.lstsq(kept_unit, unit[:, lost], rcond=None)[0]
    fixed = []
    for col, j in enumerate(lost):
        partners: dict[str, float] = {}
        identical = False
        if alive[j]:
            coef = coefs[:, col]
            big = np.flatnonzero(np.abs(coef) > 1e-3)
            for k in big:
                other = keep_sorted[k]
                partners[names[other]] = float(f"{coef[k] * norms[j] / norms[other]:.4g}")
            identical = big.size == 1 and abs(abs(coef[big[0]]) - 1.0) < 1e-6
        fixed.append(FixedParameter(names[j], _reason(names[j], partners, identical), partners))
    return ParameterSelection(keep_sorted, tuple(fixed), len(keep_sorted))
