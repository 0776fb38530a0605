"""Full geometric identification by nonlinear least squares with an analytic Jacobian.

Any subset of the parameters of :mod:`robocal.identify.parameters` — joint offsets, lengths,
twists, Hayati angles, base frame, tool, plane registrations, pivot and offset of distance
measurements, contact planes — is fitted with :func:`scipy.optimize.least_squares` (``trf``
or ``lm``) to four kinds of measurement, in any mix:

* 3-D positions (``Observations`` rows measuring x, y and z): residual ``p(q) − m``;
* planar positions (rows of one plane label measuring two coordinates): residual
  ``s R(rot) (p_i, p_j) + (u, v) − (m_i, m_j)`` (:mod:`robocal.identify.registration`);
* distances to a pivot (``DistanceObservations``): residual ``‖p(q) − c‖ + o − d``;
* contacts with flat surfaces (``PlaneContactObservations``): residual ``n · p(q) − d`` per
  surface label, with the plane's unit normal ``n(a, b)`` and offset ``d`` always estimated
  (their nominal and start value: the plane fitted to the nominal robot's tool points).
Every residual is divided by its row's sigma when given. The Jacobian is analytic
(:func:`robocal.model.kinematics.walk_jacobian`, chained through registration, distance and
contact plane)
and vectorised over poses. The solver works in column-scaled variables (``x_scale`` = the
inverse column norms of the weighted Jacobian at the start), so mm and radians mix.

Before the fit, and again at the solution, :func:`~robocal.identify.identifiability.
select_identifiable` finds the identifiable (base) parameter set; the rest are fixed at
nominal and reported with the reason (``strict=True`` refuses instead). Measurement
nuisance parameters (registration, pivot, offset, contact planes) are kept in preference to
the base frame,
the base frame in preference to joint parameters, joint parameters in preference to the
tool. A fit that does not converge raises :class:`~robocal.errors.ConvergenceError`.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robocal.errors import DataWarning, IdentifiabilityError, InputError
from robocal.identify.identifiability import (
    DEFAULT_RANK_TOLERANCE,
    DeterminabilityRule,
    FixedParameter,
    ParameterSelection,
    normal_covariance,
    refuse_fixed,
    select_determined,
    select_identifiable,
    weakest_parameter,
)
from robocal.identify.parameters import (
    DISTANCE_NAMES,
    SURFACE_FIELDS,
    parameter_tier,
    parameter_unit,
    parse_registration_name,
    parse_surface_name,
    resolve_parameters,
)
from robocal.identify.plausibility import (
    check_changes,
    check_units,
    describe_outliers,
    outlier_rows,
)
from robocal.identify.registration import MappingUncertainty, PlaneRegistration, fit_similarity
from robocal.identify.result import ContactSurface, IdentificationResult
from robocal.identify.solver import solve
from robocal.identify.uncertainty import (
    MAPPING_SOURCE,
    Uncertainty,
    estimate_uncertainty,
    mapping_sensitivity,
    robust_std,
)
from robocal.model.chain import BASE_ROTATION_NAMES, SerialChain
from robocal.model.kinematics import rpy_rotation_axes, walk_chain, walk_jacobian
from robocal.model.rotations import rpy_matrix
from robocal.observations import (
    AXES,
    DistanceObservations,
    Observations,
    PlaneContactObservations,
    stack_distance_observations,
    stack_observations,
    stack_surface_observations,
)
from robocal.plan.excitation import excitation_measures

__all__ = [
    "LOSSES",
    "identify",
    "planar_groups",
    "predict_uncertainty",
    "split_measurements",
    "split_observations",
]

Array = NDArray[np.float64]
Loss = Literal["linear", "huber", "soft_l1"]
LOSSES: tuple[str, ...] = ("linear", "huber", "soft_l1")
#: Default robust-loss scale in units of the weighted residual (multiples of sigma).
DEFAULT_F_SCALE_SIGMAS = 2.0
Measurements = Observations | DistanceObservations | PlaneContactObservations
#: Smallest accepted ratio of the second to the first singular value of a surface's centred
#: contact points (below it the points lie on a line and span no plane).
_MIN_SURFACE_SPREAD = 1e-6


def split_measurements(
    observations: Measurements | Sequence[Measurements],
) -> tuple[Observations | None, DistanceObservations | None, PlaneContactObservations | None]:
    """Stack position sets, distance sets and plane-contact sets separately.

    Returns
    -------
    positions : Observations or None
    distances : DistanceObservations or None
    contacts : PlaneContactObservations or None
    """
    parts = (
        [observations]
        if isinstance(observations, Measurements)  # type: ignore[misc, arg-type]
        else list(observations)  # type: ignore[arg-type]
    )
    if not parts:
        raise InputError("expected at least one observation set, got none")
    pos = [p for p in parts if isinstance(p, Observations)]
    dist = [p for p in parts if isinstance(p, DistanceObservations)]
    surf = [p for p in parts if isinstance(p, PlaneContactObservations)]
    if len(pos) + len(dist) + len(surf) != len(parts):
        bad = next(p for p in parts if not isinstance(p, Measurements))  # type: ignore[misc, arg-type]
        raise InputError(
            "expected Observations, DistanceObservations or PlaneContactObservations, got "
            f"{type(bad).__name__}"
        )
    return (
        stack_observations(pos) if pos else None,
        stack_distance_observations(dist) if dist else None,
        stack_surface_observations(surf) if surf else None,
    )


def split_observations(
    observations: Measurements | Sequence[Measurements],
) -> tuple[Observations | None, DistanceObservations | None]:
    """Stack position sets and distance sets separately.

    Plane-contact sets are refused here (callers that handle them use
    :func:`split_measurements`), so that no caller drops them silently.

    Returns
    -------
    positions : Observations or None
    distances : DistanceObservations or None

    Raises
    ------
    InputError
        If any set is a :class:`~robocal.observations.PlaneContactObservations`.
    """
    pos, dist, surf = split_measurements(observations)
    if surf is not None:
        raise InputError(
            "plane-contact observations (a 'surface' file) are fitted only by the nonlinear "
            "robocal.identify.identify: expected positions or distances here",
            source=surf.source,
        )
    return pos, dist


def planar_groups(obs: Observations | None) -> dict[str, tuple[int, int]]:
    """Plane labels whose rows measure exactly two coordinates, with those coordinates."""
    if obs is None:
        return {}
    out = {}
    for label in obs.planes:
        axes = obs.plane_axes(label)
        if len(axes) == 2:
            out[label] = (axes[0], axes[1])
    return out


@dataclass
class _Data:
    q: Array  # (n_pos + n_dist + n_surf, n_joints)
    n_pos: int
    target: Array  # (n_pos, 3), NaN unmeasured
    mask: NDArray[np.bool_]  # (n_pos, 3)
    w_pos: Array  # (n_pos,)
    planes: dict[str, tuple[NDArray[np.intp], tuple[int, int]]]
    distance: Array  # (n_dist,)
    w_dist: Array  # (n_dist,)
    surfaces: dict[str, NDArray[np.intp]] = field(default_factory=dict)  # rows in the block
    w_surf: Array = field(default_factory=lambda: np.zeros(0))  # (n_surf,)

    @property
    def n_surf(self) -> int:
        """Number of plane-contact rows."""
        return int(self.w_surf.size)

    @property
    def n_equations(self) -> int:
        """Number of measured scalars."""
        return int(self.mask.sum()) + self.distance.size + self.n_surf

    @property
    def row_weights(self) -> Array:
        """Weight of every equation, shape (n_equations,)."""
        wp = np.broadcast_to(self.w_pos[:, None], self.mask.shape)[self.mask]
        return np.concatenate([wp, self.w_dist, self.w_surf])


class _Model:
    """Residuals and Jacobian of the stacked measurements for a full value vector."""

    def __init__(
        self,
        chain: SerialChain,
        data: _Data,
        names: tuple[str, ...],
        registration: Mapping[str, PlaneRegistration],
        surface_axes: Mapping[str, int] | None = None,
    ) -> None:
        self.chain = chain
        self.data = data
        self.names = names
        self.registration = dict(registration)
        # reference axis k (0 = x … 2 = z) of each surface's tilt angles; default z
        self.surface_axes = {label: 2 for label in data.surfaces} | dict(surface_axes or {})
        self.col = {n: k for k, n in enumerate(names)}
        self.robot_names = [
            n for n in names if parameter_tier(n) in (1, 2, 3, 4) and n not in BASE_ROTATION_NAMES
        ]
        self.all_robot = [n for n in names if parameter_tier(n) in (1, 2, 3, 4)]

    # -------------------------------------------------------------- unpacking
    def base_correction(self, values: Array) -> Array:
        """The base correction angles (rx, ry, rz) — radians."""
        return np.array(
            [values[self.col[n]] if n in self.col else 0.0 for n in BASE_ROTATION_NAMES]
        )

    def robot(self, values: Array) -> SerialChain:
        """The chain at ``values`` (base rotation corrections composed on the nominal)."""
        plain = {n: float(values[self.col[n]]) for n in self.robot_names}
        chain = self.chain.with_parameters(plain) if plain else self.chain
        corr = self.base_correction(values)
        if np.any(corr):
            base = np.array(chain.base)
            base[:3, :3] = rpy_matrix(*corr) @ self.chain.base[:3, :3]
            chain = chain.with_base(base)
        return chain

    def registrations(self, values: Array) -> dict[str, PlaneRegistration]:
        """Every plane's registration at ``values`` (given or identity where not free)."""
        out = {}
        for label in self.data.planes:
            given = self.registration.get(label, PlaneRegistration())
            fields = {}
            for f in ("rot", "u", "v", "scale"):
                name = f"plane_{label}_{f}"
                fields[f] = float(values[self.col[name]]) if name in self.col else given.get(f)
            out[label] = PlaneRegistration(**fields)
        return out

    def pivot(self, values: Array) -> tuple[Array, float]:
        """Pivot (mm) and distance offset (mm) at ``values``."""
        c = np.array([values[self.col[n]] for n in DISTANCE_NAMES[:3]])
        return c, float(values[self.col["distance_offset"]])

    def surface_planes(self, values: Array) -> dict[str, tuple[Array, float, Array, Array]]:
        """Every contact surface at ``values``: unit normal, offset d (mm), ∂n/∂a, ∂n/∂b."""
        out = {}
        for label in self.data.surfaces:
            a, b, d = (float(values[self.col[f"surface_{label}_{f}"]]) for f in SURFACE_FIELDS)
            normal, dn_da, dn_db = _surface_normal(a, b, self.surface_axes[label])
            out[label] = (normal, d, dn_da, dn_db)
        return out

    # -------------------------------------------------------------- evaluation
    def evaluate(self, values: Array, *, jac: bool) -> tuple[Array, Array | None]:
        """Weighted residuals (predicted − measured) / sigma and, optionally, the Jacobian.

        Returns
        -------
        residual : ndarray of shape (n_equations,)
        jacobian : ndarray of shape (n_equations, n_names) or None
        """
        d = self.data
        chain = self.robot(values)
        walk = walk_chain(chain, d.q, record=jac)
        tcp = walk.tcp.T  # (n_rows, 3)
        n_names = len(self.names)
        jc = None
        if jac:
            corr = self.base_correction(values)
            axes = rpy_rotation_axes(corr[1], corr[2])
            jc = walk_jacobian(chain, walk, self.all_robot, rotation_axes=axes)
        robot_cols = [self.col[n] for n in self.all_robot]

        res_parts, jac_parts = [], []
        if d.n_pos:
            p = tcp[: d.n_pos]
            pred = p.copy()
            jp = np.zeros((d.n_pos, 3, n_names)) if jac else None
            if jp is not None and jc is not None:
                jp[:, :, robot_cols] = jc[: d.n_pos]
            for label, reg in self.registrations(values).items():
                rows, (i, j) = d.planes[label]
                c, s, k = np.cos(reg.rot), np.sin(reg.rot), reg.scale
                pi, pj = p[rows, i], p[rows, j]
                ri, rj = c * pi - s * pj, s * pi + c * pj
                pred[rows, i] = k * ri + reg.u
                pred[rows, j] = k * rj + reg.v
                if jp is None:
                    continue
                ji, jj = jp[rows, i, :].copy(), jp[rows, j, :].copy()
                jp[rows, i, :] = k * (c * ji - s * jj)
                jp[rows, j, :] = k * (s * ji + c * jj)
                cols = {
                    "rot": (-k * rj, k * ri),
                    "u": (1.0, 0.0),
                    "v": (0.0, 1.0),
                    "scale": (ri, rj),
                }
                for f, (di, dj) in cols.items():
                    name = f"plane_{label}_{f}"
                    if name in self.col:
                        jp[rows, i, self.col[name]] = di
                        jp[rows, j, self.col[name]] = dj
            res_parts.append(((pred - d.target) * d.w_pos[:, None])[d.mask])
            if jp is not None:
                jac_parts.append((jp * d.w_pos[:, None, None])[d.mask])
        if d.distance.size:
            centre, offset = self.pivot(values)
            diff = tcp[d.n_pos :] - centre
            r = np.linalg.norm(diff, axis=1)
            res_parts.append((r + offset - d.distance) * d.w_dist)
            if jac and jc is not None:
                unit = diff / np.where(r > 0, r, 1.0)[:, None]
                jd = np.zeros((d.distance.size, n_names))
                jd[:, robot_cols] = np.einsum("ni,nik->nk", unit, jc[d.n_pos :])
                for k, name in enumerate(DISTANCE_NAMES[:3]):
                    jd[:, self.col[name]] = -unit[:, k]
                jd[:, self.col["distance_offset"]] = 1.0
                jac_parts.append(jd * d.w_dist[:, None])
        if d.n_surf:
            p = tcp[d.n_pos + d.distance.size :]
            jcs = None if jc is None else jc[d.n_pos + d.distance.size :]
            rs = np.zeros(d.n_surf)
            js = np.zeros((d.n_surf, n_names)) if jac else None
            for label, (normal, offset, dn_da, dn_db) in self.surface_planes(values).items():
                rows = d.surfaces[label]
                rs[rows] = p[rows] @ normal - offset
                if js is None or jcs is None:
                    continue
                js[np.ix_(rows, robot_cols)] = np.einsum("i,nik->nk", normal, jcs[rows])
                js[rows, self.col[f"surface_{label}_a"]] = p[rows] @ dn_da
                js[rows, self.col[f"surface_{label}_b"]] = p[rows] @ dn_db
                js[rows, self.col[f"surface_{label}_d"]] = -1.0
            res_parts.append(rs * d.w_surf)
            if js is not None:
                jac_parts.append(js * d.w_surf[:, None])
        residual = np.concatenate(res_parts)
        return residual, (np.concatenate(jac_parts) if jac else None)


def _surface_normal(a: float, b: float, axis: int) -> tuple[Array, Array, Array]:
    """Unit normal of tilt angles ``(a, b)`` about reference axis ``axis``, and ∂n/∂a, ∂n/∂b.

    In the cyclic order ``(i, j, k)`` with ``k = axis``: ``n_i = cos a sin b``,
    ``n_j = −sin a``, ``n_k = cos a cos b``.

    Returns
    -------
    normal, dn_da, dn_db : ndarray of shape (3,)
    """
    i, j, k = (axis + 1) % 3, (axis + 2) % 3, axis
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    normal, dn_da, dn_db = np.zeros(3), np.zeros(3), np.zeros(3)
    normal[[i, j, k]] = ca * sb, -sa, ca * cb
    dn_da[[i, j, k]] = -sa * sb, -ca, -sa * cb
    dn_db[[i, j, k]] = ca * cb, 0.0, -ca * sb
    return normal, dn_da, dn_db


def _fit_surfaces(
    tcp: Array, data: _Data, contacts: PlaneContactObservations | None
) -> tuple[dict[str, int], dict[str, tuple[float, float, float]]]:
    """The plane through each surface's tool points (SVD of the centred points).

    Parameters
    ----------
    tcp : ndarray of shape (n_surf, 3)
        Tool points of the plane-contact rows at the nominal robot — mm.

    Returns
    -------
    axes : dict of str to int
        Reference axis of each surface: the base axis closest to its normal.
    angles : dict of str to (a, b, d)
        Tilt angles (rad) and offset (mm) of the fitted plane.

    Raises
    ------
    InputError
        A surface with fewer than three contact rows, or whose points lie on a line.
    """
    axes, angles = {}, {}
    source = contacts.source if contacts is not None else None
    for label, rows in data.surfaces.items():
        pts = tcp[rows]
        centre = pts.mean(axis=0)
        s, vt = (np.zeros(3), np.eye(3))
        if rows.size >= 3:
            _, s, vt = np.linalg.svd(pts - centre, full_matrices=False)
        if rows.size < 3 or not s[1] > _MIN_SURFACE_SPREAD * max(float(s[0]), 1.0):
            raise InputError(
                f"surface '{label}': expected at least 3 contact points spanning a plane, got "
                f"{rows.size} point{'s' if rows.size != 1 else ''}"
                + (" on a line" if rows.size >= 3 else ""),
                source=source,
                column="surface",
            )
        normal = vt[2]
        k = int(np.argmax(np.abs(normal)))
        normal = normal if normal[k] > 0 else -normal
        i, j = (k + 1) % 3, (k + 2) % 3
        a = float(np.arcsin(np.clip(-normal[j], -1.0, 1.0)))
        b = float(np.arctan2(normal[i], normal[k]))
        axes[label] = k
        angles[label] = (a, b, float(normal @ centre))
    return axes, angles


def _initial_pivot(p: Array, distance: Array) -> tuple[Array, float]:
    """Linear start value: ``‖p‖² − d² = 2 p·c − 2 d o + (o² − ‖c‖²)``."""
    a = np.column_stack([2 * p, -2 * distance, np.ones_like(distance)])
    b = np.sum(p**2, axis=1) - distance**2
    sol = np.linalg.lstsq(a, b, rcond=None)[0]
    return sol[:3], float(sol[3])


def _weights(obs: Measurements | None) -> Array:
    if obs is None:
        return np.zeros(0)
    return np.ones(obs.n_rows) if obs.sigma is None else 1.0 / obs.sigma


def _check_inputs(
    chain: SerialChain,
    parts: Sequence[Measurements | None],
    loss: str,
    method: str,
    f_scale: float | None,
) -> None:
    present = [obs for obs in parts if obs is not None]
    for obs in present:
        if obs.n_joints != chain.n_joints:
            raise InputError(
                f"the robot has {chain.n_joints} joints, the observations {obs.n_joints}",
                source=obs.source,
            )
    if len({obs.sigma is None for obs in present}) > 1:
        raise InputError(
            "position, distance and plane-contact files must all give sigma or all not "
            "(give --sigma to set it for all)"
        )
    if loss not in LOSSES:
        raise InputError(
            f"unknown loss {loss!r}: expected one of {', '.join(LOSSES)}", source="--loss"
        )
    if method not in ("trf", "lm"):
        raise InputError(f"unknown method {method!r}: expected 'trf' or 'lm'")
    if method == "lm" and loss != "linear":
        raise InputError(f"method 'lm' supports only the linear loss, got {loss!r}: use 'trf'")
    if f_scale is not None and not f_scale > 0:
        raise InputError(f"f_scale must be positive, got {f_scale}")


def _data(
    pos: Observations | None,
    dist: DistanceObservations | None,
    n_joints: int,
    surf: PlaneContactObservations | None = None,
) -> _Data:
    planes = planar_groups(pos)
    q = [x.q for x in (pos, dist, surf) if x is not None]
    plane_rows = {}
    if pos is not None:
        for label, axes in planes.items():
            plane_rows[label] = (np.flatnonzero(pos.plane == label), axes)
    return _Data(
        q=np.concatenate(q) if q else np.zeros((0, n_joints)),
        n_pos=0 if pos is None else pos.n_rows,
        target=np.zeros((0, 3)) if pos is None else np.asarray(pos.position),
        mask=np.zeros((0, 3), dtype=bool) if pos is None else pos.measured,
        w_pos=_weights(pos),
        planes=plane_rows,
        distance=np.zeros(0) if dist is None else np.asarray(dist.distance),
        w_dist=_weights(dist),
        surfaces={}
        if surf is None
        else {label: np.flatnonzero(surf.surface == label) for label in surf.surfaces},
        w_surf=_weights(surf),
    )


def _nominal_values(
    chain: SerialChain,
    names: tuple[str, ...],
    registration: Mapping[str, PlaneRegistration],
    surfaces: Mapping[str, tuple[float, float, float]] | None = None,
) -> Array:
    out = np.zeros(len(names))
    for k, name in enumerate(names):
        reg = parse_registration_name(name)
        surf = parse_surface_name(name)
        if surf is not None:
            out[k] = (surfaces or {})[surf[0]][SURFACE_FIELDS.index(surf[1])]
        elif reg is not None:
            out[k] = registration.get(reg[0], PlaneRegistration()).get(reg[1])
        elif name in DISTANCE_NAMES or name in BASE_ROTATION_NAMES:
            out[k] = 0.0
        else:
            out[k] = chain.get(name)
    return out


def _start_values(model: _Model, nominal: Array, pos: Observations | None) -> Array:
    """Nominal, with a linear start for free registrations and the pivot."""
    start = nominal.copy()
    tcp = None
    data = model.data
    if data.q.shape[0]:
        tcp = walk_chain(model.chain, data.q, record=False).tcp.T
    if tcp is None:
        return start
    if pos is not None:
        for label, (rows, axes) in data.planes.items():
            free = [f for f in ("rot", "u", "v", "scale") if f"plane_{label}_{f}" in model.col]
            if not free:
                continue
            given = model.registration.get(label, PlaneRegistration())
            fit = fit_similarity(tcp[rows], data.target[rows], axes, with_scale="scale" in free)
            # a rotation/scale held fixed keeps its given value; the offsets follow the fit
            for f in free:
                start[model.col[f"plane_{label}_{f}"]] = fit.get(f)
            if "rot" not in free and "scale" not in free:
                moved = tcp[rows].copy()
                i, j = axes
                c, s, k = np.cos(given.rot), np.sin(given.rot), given.scale
                moved_i = k * (c * moved[:, i] - s * moved[:, j])
                moved_j = k * (s * moved[:, i] + c * moved[:, j])
                if "u" in free:
                    start[model.col[f"plane_{label}_u"]] = np.nanmean(
                        data.target[rows, i] - moved_i
                    )
                if "v" in free:
                    start[model.col[f"plane_{label}_v"]] = np.nanmean(
                        data.target[rows, j] - moved_j
                    )
    if data.distance.size:
        centre, offset = _initial_pivot(tcp[data.n_pos :], data.distance)
        for k, name in enumerate(DISTANCE_NAMES[:3]):
            start[model.col[name]] = centre[k]
        start[model.col["distance_offset"]] = offset
    return start


@dataclass
class _Fit:
    values: Array
    nfev: int
    njev: int
    termination: str


def _solve(
    model: _Model,
    values: Array,
    free: NDArray[np.intp],
    *,
    loss: str,
    f_scale: float,
    method: str,
    max_nfev: int | None,
    x_scale: Array,
    step_tol: Array,
) -> _Fit:
    """:func:`~robocal.identify.solver.solve` on the free parameters of ``model``."""

    def full(x: Array) -> Array:
        v = values.copy()
        v[free] = x
        return v

    fit = solve(
        lambda x: model.evaluate(full(x), jac=False)[0],
        lambda x: model.evaluate(full(x), jac=True)[1][:, free],  # type: ignore[index]
        values[free],
        step_tol=step_tol,
        x_scale=x_scale,
        method=method,
        loss=loss,
        f_scale=f_scale,
        max_nfev=max_nfev,
    )
    return _Fit(full(fit.x), fit.nfev, fit.njev, fit.termination)


def _linearised_scatter(
    jac: Array, residual: Array, names: Sequence[str], tiers: Sequence[int], tolerance: float
) -> float:
    """Robust scatter of the residuals after one linearised least-squares step on a
    rank-selected set of columns: the noise level when sigma is not given."""
    keep = list(select_identifiable(jac, names, tiers, tolerance=tolerance).keep)
    left = residual
    if keep:
        sub = jac[:, keep] / _column_norms(jac[:, keep])
        left = residual - sub @ np.linalg.lstsq(sub, residual, rcond=None)[0]
    return max(robust_std(left), 1e-12)


def _column_norms(j: Array) -> Array:
    norms = np.linalg.norm(j, axis=0)
    return np.where(norms > 0, norms, 1.0)


def identify(
    chain: SerialChain,
    observations: Measurements | Sequence[Measurements],
    params: str | Sequence[str] = "all",
    *,
    loss: Loss = "linear",
    f_scale: float | None = None,
    registration: Mapping[str, PlaneRegistration] | None = None,
    strict: bool = False,
    method: Literal["trf", "lm"] = "trf",
    max_nfev: int | None = None,
    rank_tolerance: float = DEFAULT_RANK_TOLERANCE,
    rule: DeterminabilityRule | None = None,
    mapping: Mapping[str, MappingUncertainty] | None = None,
) -> IdentificationResult:
    """Identify geometric parameters by nonlinear least squares (see the module docstring).

    Parameters
    ----------
    chain : SerialChain
        Nominal robot; parameters not identified keep its values.
    observations : Observations, DistanceObservations, PlaneContactObservations or a sequence
        Position sets are stacked (each row keeps its plane label), distance sets are
        stacked and share one pivot and offset, plane-contact sets are stacked and rows
        with one surface label share one plane. When they carry ``sigma`` (mm) every
        residual is divided by it and ``std`` follows from it; otherwise ``std`` follows
        from the residual scatter.
    params : str or sequence of str
        Names and groups (:mod:`robocal.identify.parameters`), e.g. ``"all"``,
        ``"joints,base"`` or ``["d1", "beta2"]``. With distance data ``pivot_x|y|z`` and
        ``distance_offset`` are always added, with plane-contact data
        ``surface_{label}_a|b|d`` of every surface.
    loss : {"linear", "huber", "soft_l1"}
        Robust losses reduce the pull of outliers (tracking glitches).
    f_scale : float, optional
        Scale of the robust loss in units of the weighted residual (multiples of sigma
        when sigma is given, else mm). Default: 2 sigma; without sigma, 2 × the robust
        (MAD) scatter of a preliminary linear-loss fit.
    registration : mapping of str to PlaneRegistration, optional
        Known registration per plane label (used as is, or as the nominal of the free
        ``plane_*`` parameters); default identity.
    strict : bool
        Refuse (``IdentifiabilityError``) instead of fixing unidentifiable parameters.
    method : {"trf", "lm"}
        ``least_squares`` method (``lm`` only with the linear loss).
    max_nfev : int, optional
        Cap on residual evaluations; reaching it raises ``ConvergenceError``.
    rank_tolerance : float
        See :func:`~robocal.identify.identifiability.select_identifiable`.
    rule : DeterminabilityRule, optional
        Precision bounds (a robot parameter whose std, predicted before the fit and again
        with the misfit at the solution, exceeds its bound is fixed at nominal) and the
        plausible change from nominal (a larger estimate is refused).
    mapping : mapping of str to MappingUncertainty, optional
        Per plane label, the uncertainty of that video's plane mapping, common to all its
        rows; propagated into ``std`` (what a free registration absorbs goes to it).

    Returns
    -------
    IdentificationResult
        ``names`` are the identified parameters; ``fixed`` the requested ones left at
        nominal, with reasons.

    Raises
    ------
    InputError
        Unknown names, joint-count mismatch, bad options, a contact surface with fewer than
        three points or points on a line.
    IdentifiabilityError
        Every requested parameter unidentifiable; any, with ``strict``; too few equations.
    ConvergenceError
        The solver diverged, or ran out of evaluations before its cost settled.
    """
    pos, dist, surf = split_measurements(observations)
    _check_inputs(chain, (pos, dist, surf), loss, method, f_scale)
    check_units(chain, pos, dist)
    planes = planar_groups(pos)
    registration = dict(registration or {})
    unknown = sorted(set(registration) - set(planes))
    if unknown:
        raise InputError(
            f"registration given for {', '.join(unknown)}, but the planar groups present are "
            f"{', '.join(planes) or 'none'}"
        )
    surfaces = () if surf is None else surf.surfaces
    requested = resolve_parameters(
        chain, params, planes=tuple(planes), distances=dist is not None, surfaces=surfaces
    )
    nuisance = (
        *(DISTANCE_NAMES if dist is not None else ()),
        *(f"surface_{s}_{f}" for s in surfaces for f in SURFACE_FIELDS),
    )
    auto = tuple(n for n in nuisance if n not in requested)
    names = (*requested, *auto)
    data = _data(pos, dist, chain.n_joints, surf)
    if data.n_equations < len(names):
        raise IdentifiabilityError(
            f"{data.n_equations} measured quantities for {len(names)} parameters "
            f"({len(requested)} requested, {len(auto)} of the measurements): expected at least "
            "as many measured quantities as parameters; add measurements or request fewer"
        )
    surface_axes, surface_start = ({}, {})
    if surf is not None:
        tcp_nominal = walk_chain(chain, surf.q, record=False).tcp.T
        surface_axes, surface_start = _fit_surfaces(tcp_nominal, data, surf)
    model = _Model(chain, data, names, registration, surface_axes)
    nominal = _nominal_values(chain, names, registration, surface_start)
    start = _start_values(model, nominal, pos)
    has_sigma = next(x for x in (pos, dist, surf) if x is not None).sigma is not None

    n_eq = data.n_equations
    rule = rule or DeterminabilityRule()
    n_joints = chain.n_joints
    tiers = [parameter_tier(n) for n in names]
    bounds = rule.std_bounds(names, n_joints)
    robust = loss != "linear"
    row, sequence = _equation_rows(data, pos, surf)
    r0, j0 = model.evaluate(start, jac=True)
    # without sigma, the scatter left by one linearised (Gauss–Newton) step from the start
    noise = 1.0 if has_sigma else _linearised_scatter(j0, r0, names, tiers, rank_tolerance)
    what = "predicted from sigma" if has_sigma else "predicted from the residual scatter"
    selection = _select(
        j0,
        r0,
        start,
        names,
        tiers,
        n_joints,
        rank_tolerance,  # type: ignore[arg-type]
        bounds=bounds,
        noise=noise,
        what=what,
    )
    fixed = list(selection.fixed)
    free = np.array(selection.keep, dtype=np.intp)
    refuse_fixed(fixed, requested, strict, "at the nominal")
    values = start.copy()
    for f in fixed:
        values[names.index(f.name)] = nominal[names.index(f.name)]
    if n_eq < free.size or (not has_sigma and n_eq == free.size):
        raise IdentifiabilityError(
            f"{n_eq} measured quantities for {free.size} parameters: expected more "
            "equations than parameters (or give sigma)"
        )

    def predicted_std(jac: Array, cols: NDArray[np.intp], scatter: float) -> Array:
        return scatter * np.sqrt(np.clip(np.diag(normal_covariance(jac[:, cols])), 0, None))

    kwargs = {"method": method, "max_nfev": max_nfev}
    nfev_total = njev_total = 0
    scale = f_scale
    if robust and scale is None:
        if has_sigma:
            scale = DEFAULT_F_SCALE_SIGMAS
        else:
            fit = _solve(
                model,
                values,
                free,
                loss="linear",
                f_scale=1.0,  # type: ignore[arg-type]
                x_scale=1.0 / _column_norms(j0[:, free]),  # type: ignore[index]
                step_tol=0.01 * predicted_std(j0, free, noise),
                **kwargs,
            )  # type: ignore[index, arg-type]
            values, nfev_total, njev_total = fit.values, fit.nfev, fit.njev
            r = model.evaluate(values, jac=False)[0]
            scale = max(DEFAULT_F_SCALE_SIGMAS * robust_std(r), 1e-9)
    jac_now = j0
    termination = "converged"
    for attempt in range(4):
        fit = _solve(
            model,
            values,
            free,
            loss=loss,
            f_scale=scale or 1.0,  # type: ignore[arg-type]
            x_scale=1.0 / _column_norms(jac_now[:, free]),  # type: ignore[index]
            step_tol=0.01 * predicted_std(jac_now, free, noise),
            **kwargs,
        )  # type: ignore[index, arg-type]
        values, termination = fit.values, fit.termination
        nfev_total += fit.nfev
        njev_total += fit.njev
        residual, jac_now = model.evaluate(values, jac=True)
        # determinability again at the solution, now with the honest covariance
        unc = _uncertainty(
            model, values, free, jac_now, residual, row, sequence, has_sigma, robust, mapping
        )
        again = _select(
            jac_now,
            residual,
            values,
            names,
            tiers,
            n_joints,
            rank_tolerance,  # type: ignore[arg-type]
            free,
            bounds=bounds,
            noise=unc.noise_scale,
            what="at the solution, with the misfit",
        )
        new = list(again.fixed)
        sub = free[list(again.keep)]
        if not new and unc.std_systematic is not None:  # the plane calibrations' share too
            pick = [int(np.flatnonzero(free == k)[0]) for k in sub]
            weak = weakest_parameter(
                unc.covariance[np.ix_(pick, pick)],
                [names[k] for k in sub],
                [tiers[k] for k in sub],
                bounds[sub],
                n_joints,
                what="with the misfit and the plane calibrations' uncertainty",
            )
            if weak is not None:
                new = [weak]
                sub = np.array([k for k in sub if names[k] != weak.name], dtype=np.intp)
        if not new or attempt == 3:
            break
        fixed += new
        bad = outlier_rows(residual, row)
        refuse_fixed(
            fixed, requested, strict, "at the solution", describe_outliers(bad) if bad.size else ""
        )
        for f in new:
            values[names.index(f.name)] = nominal[names.index(f.name)]
        free = sub

    residual, jac_all = model.evaluate(values, jac=True)
    jw = jac_all[:, free]  # type: ignore[index]
    weights = data.row_weights
    held = [
        (k, float(bounds[k]))
        for k in (names.index(f.name) for f in fixed if f.confounded_with)
        if np.isfinite(bounds[k])
    ]
    unc = _uncertainty(
        model,
        values,
        free,
        jac_all,
        residual,
        row,
        sequence,
        has_sigma,  # type: ignore[arg-type]
        robust,
        mapping,
        held,
    )
    exc_w = excitation_measures(jw)
    raw_cond = exc_w.condition_number  # unweighted = weighted when every sigma is equal
    if np.ptp(weights) > 0:
        from scipy.linalg import qr  # ~0.2 s to import: kept off the eq. (7) path

        raw_cond = float(np.linalg.cond(qr(jw / weights[:, None], mode="r")[0]))
    free_names = tuple(names[k] for k in free)
    outliers = outlier_rows(residual, row)
    hint = describe_outliers(outliers) if outliers.size else ""
    check_changes(free_names, values[free], nominal[free], n_joints, rule, hint=hint)
    if outliers.size and not robust:  # a robust loss expects them
        warnings.warn(hint, DataWarning, stacklevel=2)
    robot = model.robot(values)
    regs = model.registrations(values)
    pivot, offset = model.pivot(values) if dist is not None else (None, None)
    contact = {
        label: ContactSurface(normal, offset_d, AXES[surface_axes[label]], int(rows.size))
        for (label, (normal, offset_d, _, _)), rows in zip(
            model.surface_planes(values).items(), data.surfaces.values(), strict=True
        )
    }
    return IdentificationResult(
        names=free_names,
        nominal=nominal[free],
        value=values[free],
        std=unc.std,
        covariance=unc.covariance,
        robot=robot,
        condition_number=raw_cond,
        scaled_condition_number=exc_w.scaled_condition_number,
        residuals=-residual / weights,
        n_equations=n_eq,
        std_from=unc.std_from,
        reduced_chi2=unc.reduced_chi2,
        fixed=tuple(fixed),
        fixed_nominal={f.name: float(nominal[names.index(f.name)]) for f in fixed},
        excitation=exc_w.to_dict(),
        registration=regs,
        pivot=pivot,
        distance_offset=offset,
        surfaces=contact,
        base_correction=model.base_correction(values),
        loss=loss,
        method=method,
        nfev=nfev_total,
        njev=njev_total,
        std_sigma=unc.std_sigma,
        std_held=unc.std_held,
        uncertainty=unc.to_dict(),
        termination=termination,
    )


def _uncertainty(
    model: _Model,
    values: Array,
    free: NDArray[np.intp],
    jac: Array,
    residual: Array,
    row: NDArray[np.intp],
    sequence: NDArray[np.intp],
    has_sigma: bool,
    robust: bool,
    mapping: Mapping[str, MappingUncertainty] | None,
    held: Sequence[tuple[int, float]] = (),
) -> Uncertainty:
    """:func:`estimate_uncertainty` at ``values``, with the plane mappings' share and that of
    the parameters ``held`` at nominal (column of ``jac``, std in API units)."""
    data = model.data
    mapped = None
    if mapping and data.n_pos:
        j_pos, cov = mapping_sensitivity(data.target, data.mask, data.w_pos, data.planes, mapping)
        j_sys = np.zeros((data.n_equations, j_pos.shape[1]))
        j_sys[: j_pos.shape[0]] = j_pos
        mapped = (j_sys, cov)
    return estimate_uncertainty(
        jac[:, free],
        residual,
        row,
        sequence,
        has_sigma=has_sigma,
        robust=robust,
        systematic=mapped,
        sources=(MAPPING_SOURCE,),
        held=(jac[:, [k for k, _ in held]], np.diag([s**2 for _, s in held])) if held else None,
    )


def _equation_rows(
    data: _Data, pos: Observations | None, surf: PlaneContactObservations | None
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Data row of every equation, and the sequence (video, file, surface) of every row."""
    n_dist = data.distance.size
    row = np.concatenate(
        [
            np.nonzero(data.mask)[0],
            data.n_pos + np.arange(n_dist),
            data.n_pos + n_dist + np.arange(data.n_surf),
        ]
    ).astype(np.intp)
    labels = [
        *([] if pos is None else [f"p:{p}" for p in pos.plane]),
        *(["distance"] * n_dist),
        *([] if surf is None else [f"s:{x}" for x in surf.surface]),
    ]
    sequence = np.unique(np.array(labels, dtype=object).astype(str), return_inverse=True)[1]
    return row, sequence.astype(np.intp)


def _select(
    jac: Array,
    residual: Array,
    values: Array,
    names: tuple[str, ...],
    tiers: list[int],
    n_joints: int,
    tolerance: float,
    free: NDArray[np.intp] | None = None,
    *,
    bounds: Array,
    noise: float,
    what: str,
) -> ParameterSelection:
    """:func:`~robocal.identify.identifiability.select_determined` on the columns ``free``
    (default all), with the global scale direction removed when the residual is
    scale-invariant.

    Plane contacts alone never fix the overall size: scaling every length (robot, base,
    tool, plane offsets) by ``λ`` scales every residual ``n · p − d`` by ``λ``, so by
    homogeneity ``J v = r`` for ``v`` = the length values (angles 0). At the start ``r`` is
    the nominal error, so that direction looks measurable, and at the solution its effect
    is noise only. When ``J v = r`` holds, every column is projected orthogonal to the
    equation-space direction ``u = J v / ‖J v‖`` before the selection (``J − u uᵀ J``:
    ``v`` becomes a null direction and every null direction of ``J`` stays one), so one
    length is fixed and reported with the reason.
    """
    cols = np.arange(len(names)) if free is None else free
    v = np.array(
        [values[k] if parameter_unit(n, n_joints) == "mm" else 0.0 for k, n in enumerate(names)]
    )
    jv = jac @ v
    scale_free = bool(np.any(jv)) and float(np.linalg.norm(jv - residual)) <= 1e-9 * (
        float(np.linalg.norm(jv) + np.linalg.norm(residual)) + 1e-300
    )
    sub_names, sub_tiers = [names[k] for k in cols], [tiers[k] for k in cols]

    def select(matrix: Array) -> ParameterSelection:
        return select_determined(
            matrix[:, cols],
            sub_names,
            sub_tiers,
            bounds[cols],
            n_joints,
            noise=noise,
            tolerance=tolerance,
            what=what,
        )

    plain = select(jac)
    if not scale_free:
        return plain
    u = jv / np.linalg.norm(jv)
    sel = select(jac - np.outer(u, u @ jac))
    plain_fixed = {f.name for f in plain.fixed}
    note = (
        " (plane contacts do not fix the overall scale: keep one length at a known value, "
        "e.g. a gauge block's, or add position or distance measurements)"
    )
    fixed = tuple(
        f if f.name in plain_fixed else FixedParameter(f.name, f.reason + note, f.confounded_with)
        for f in sel.fixed
    )
    return ParameterSelection(sel.keep, fixed, sel.rank)


def predict_uncertainty(result: IdentificationResult, q: ArrayLike) -> Array:
    """Standard deviation of the predicted tool position from the estimate's covariance.

    ``diag(J Σ Jᵀ)`` per pose over the identified robot parameters (registration, pivot,
    offset and contact planes excluded: the prediction is in the world frame), to compare
    with the error
    measured at validation poses.

    Parameters
    ----------
    result : IdentificationResult
    q : array_like of shape (n_poses, n_joints)
        Joint angles — radians.

    Returns
    -------
    ndarray of shape (n_poses, 3)
        mm, per coordinate x, y, z.
    """
    robot = result.robot
    idx = [k for k, n in enumerate(result.names) if parameter_tier(n) in (1, 2, 3, 4)]
    walk = walk_chain(robot, q, record=True)
    n_poses = walk.tcp.shape[1]
    if not idx:
        return np.zeros((n_poses, 3))
    corr = result.base_correction
    axes = rpy_rotation_axes(corr[1], corr[2])
    jac = walk_jacobian(robot, walk, [result.names[k] for k in idx], rotation_axes=axes)
    cov = result.covariance[np.ix_(idx, idx)]
    var = np.einsum("nik,kl,nil->ni", jac, cov, jac)
    return np.sqrt(np.clip(var, 0.0, None))
