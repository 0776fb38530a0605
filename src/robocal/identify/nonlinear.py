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

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import qr
from scipy.optimize import least_squares

from robocal.errors import ConvergenceError, IdentifiabilityError, InputError
from robocal.identify.identifiability import (
    DEFAULT_RANK_TOLERANCE,
    FixedParameter,
    ParameterSelection,
    select_identifiable,
)
from robocal.identify.parameters import (
    DISTANCE_NAMES,
    SURFACE_FIELDS,
    is_measurement_name,
    parameter_unit,
    parse_registration_name,
    parse_surface_name,
    resolve_parameters,
)
from robocal.identify.registration import PlaneRegistration, fit_similarity
from robocal.identify.result import ContactSurface, IdentificationResult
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
_MAD_TO_SIGMA = 1.4826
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


def _tier(name: str) -> int:
    """Which of two parameters that act alike is kept: the lower tier.

    Measurement nuisances (registration, pivot) first, then the base, then link lengths, then
    joint angles (offsets, twists, β), then the tool: with constant-orientation planar data
    ``d1`` and ``theta5`` both shift the tool vertically, and the length is the one kept.
    """
    if is_measurement_name(name):
        return 0
    if name.startswith("base_"):
        return 1
    if name.startswith("tool_"):
        return 4
    if name.startswith(("theta", "alpha", "beta")):
        return 3
    return 2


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
            n for n in names if _tier(n) in (1, 2, 3, 4) and n not in BASE_ROTATION_NAMES
        ]
        self.all_robot = [n for n in names if _tier(n) in (1, 2, 3, 4)]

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
) -> tuple[Array, int]:
    cache: dict[str, Array] = {}

    def full(x: Array) -> Array:
        v = values.copy()
        v[free] = x
        return v

    def fun(x: Array) -> Array:
        return model.evaluate(full(x), jac=False)[0]

    def jac(x: Array) -> Array:
        _, j = model.evaluate(full(x), jac=True)
        cache["j"] = j  # type: ignore[assignment]
        return j[:, free]  # type: ignore[index]

    res = least_squares(
        fun,
        values[free],
        jac=jac,
        method=method,
        loss=loss,
        f_scale=f_scale,
        x_scale=x_scale,
        max_nfev=max_nfev,
        ftol=1e-12,
        xtol=1e-12,
        gtol=1e-12,
    )
    if res.status <= 0 or not res.success or not np.all(np.isfinite(res.x)):
        raise ConvergenceError(
            f"the fit did not converge after {res.nfev} residual evaluations"
            + (f" (max_nfev={max_nfev})" if max_nfev is not None else "")
            + f": {res.message}. Check the observations for outliers (try --loss huber), "
            "fix ill-determined parameters, or allow more evaluations"
        )
    return full(res.x), int(res.nfev)


def _robust_sigma(residual: Array) -> float:
    """Standard deviation from the median absolute deviation (Gaussian-consistent)."""
    return _MAD_TO_SIGMA * float(np.median(np.abs(residual - np.median(residual))))


def _column_norms(j: Array) -> Array:
    norms = np.linalg.norm(j, axis=0)
    return np.where(norms > 0, norms, 1.0)


def _covariance(jw: Array) -> Array:
    """``(Jᵀ J)⁻¹`` from the SVD of the column-equilibrated matrix (no normal equations).

    The tall matrix is first reduced to its triangular QR factor (same singular values
    and right singular vectors), which keeps the SVD small.
    """
    scale = _column_norms(jw)
    r = qr(jw / scale, mode="r")[0]
    _, s, vt = np.linalg.svd(r, full_matrices=False)
    v_over_s = vt.T / s
    return (v_over_s @ v_over_s.T) / np.outer(scale, scale)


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
        The solver stopped without meeting its tolerances.
    """
    pos, dist, surf = split_measurements(observations)
    _check_inputs(chain, (pos, dist, surf), loss, method, f_scale)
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
    nuisance = (*(DISTANCE_NAMES if dist is not None else ()),
                *(f"surface_{s}_{f}" for s in surfaces for f in SURFACE_FIELDS))  # fmt: skip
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
    tiers = [_tier(n) for n in names]
    r0, j0 = model.evaluate(start, jac=True)
    selection = _select(j0, r0, start, names, tiers, chain.n_joints, rank_tolerance)  # type: ignore[arg-type]
    fixed = list(selection.fixed)
    free = np.array(selection.keep, dtype=np.intp)
    _refuse(fixed, requested, strict, "at the nominal")
    values = start.copy()
    for f in fixed:
        values[names.index(f.name)] = nominal[names.index(f.name)]
    if n_eq < free.size or (not has_sigma and n_eq == free.size):
        raise IdentifiabilityError(
            f"{n_eq} measured quantities for {free.size} parameters: expected more "
            "equations than parameters (or give sigma)"
        )

    x_scale = 1.0 / _column_norms(j0[:, free])  # type: ignore[index]
    kwargs = {"method": method, "max_nfev": max_nfev, "x_scale": x_scale}
    nfev_total = 0
    scale = f_scale
    if loss != "linear" and scale is None:
        if has_sigma:
            scale = DEFAULT_F_SCALE_SIGMAS
        else:
            values, nfev = _solve(model, values, free, loss="linear", f_scale=1.0, **kwargs)  # type: ignore[arg-type]
            nfev_total += nfev
            r = model.evaluate(values, jac=False)[0]
            scale = (
                DEFAULT_F_SCALE_SIGMAS * _MAD_TO_SIGMA * float(np.median(np.abs(r - np.median(r))))
            )
            scale = max(scale, 1e-9)
    values, nfev = _solve(model, values, free, loss=loss, f_scale=scale or 1.0, **kwargs)  # type: ignore[arg-type]
    nfev_total += nfev

    # identifiability again at the solution: fix what became inseparable and refit
    rs, js = model.evaluate(values, jac=True)
    again = _select(js, rs, values, names, tiers, chain.n_joints, rank_tolerance, free)  # type: ignore[arg-type]
    if again.fixed:
        extra = [
            FixedParameter(f.name, f.reason.replace("fixed at nominal", "fixed at nominal "
                           "(at the solution)"), f.confounded_with)
            for f in again.fixed
        ]  # fmt: skip
        fixed += extra
        _refuse(fixed, requested, strict, "at the solution")
        for f in extra:
            values[names.index(f.name)] = nominal[names.index(f.name)]
        free = free[list(again.keep)]
        kwargs["x_scale"] = 1.0 / _column_norms(js[:, free])  # type: ignore[index]
        values, nfev = _solve(model, values, free, loss=loss, f_scale=scale or 1.0, **kwargs)  # type: ignore[arg-type]
        nfev_total += nfev
        _, js = model.evaluate(values, jac=True)

    residual, jw = model.evaluate(values, jac=True)
    jw = jw[:, free]  # type: ignore[index]
    weights = data.row_weights
    covariance = _covariance(jw)
    dof = n_eq - free.size
    reduced_chi2 = float(np.sum(residual**2) / dof) if has_sigma and dof > 0 else None
    if not has_sigma:
        if loss == "linear":
            s2 = float(np.sum(residual**2) / dof)
        else:
            s2 = _robust_sigma(residual) ** 2
        covariance = covariance * s2
    exc_w = excitation_measures(jw)
    raw_cond = exc_w.condition_number  # unweighted = weighted when every sigma is equal
    if np.ptp(weights) > 0:
        raw_cond = float(np.linalg.cond(qr(jw / weights[:, None], mode="r")[0]))
    free_names = tuple(names[k] for k in free)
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
        std=np.sqrt(np.diag(covariance)),
        covariance=covariance,
        robot=robot,
        condition_number=raw_cond,
        scaled_condition_number=exc_w.scaled_condition_number,
        residuals=-residual / weights,
        n_equations=n_eq,
        std_from="sigma" if has_sigma else "residuals",
        reduced_chi2=reduced_chi2,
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
    )


def _select(
    jac: Array,
    residual: Array,
    values: Array,
    names: tuple[str, ...],
    tiers: list[int],
    n_joints: int,
    tolerance: float,
    free: NDArray[np.intp] | None = None,
) -> ParameterSelection:
    """:func:`select_identifiable` on the columns ``free`` (default all), with the global
    scale direction removed when the residual is scale-invariant.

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
    v = np.array([values[k] if parameter_unit(n, n_joints) == "mm" else 0.0
                  for k, n in enumerate(names)])  # fmt: skip
    jv = jac @ v
    scale_free = bool(np.any(jv)) and float(np.linalg.norm(jv - residual)) <= 1e-9 * (
        float(np.linalg.norm(jv) + np.linalg.norm(residual)) + 1e-300
    )
    sub_names, sub_tiers = [names[k] for k in cols], [tiers[k] for k in cols]
    plain = select_identifiable(jac[:, cols], sub_names, sub_tiers, tolerance=tolerance)
    if not scale_free:
        return plain
    u = jv / np.linalg.norm(jv)
    projected = jac - np.outer(u, u @ jac)
    sel = select_identifiable(projected[:, cols], sub_names, sub_tiers, tolerance=tolerance)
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


def _refuse(
    fixed: list[FixedParameter], requested: tuple[str, ...], strict: bool, where: str
) -> None:
    fixed_names = {f.name for f in fixed}
    if all(n in fixed_names for n in requested):
        reasons = "; ".join(f.reason for f in fixed if f.name in requested)
        raise IdentifiabilityError(
            f"none of the requested parameters is identifiable from these measurements "
            f"({where}): {reasons}",
            [dict(f.confounded_with) for f in fixed],
        )
    if strict and fixed:
        reasons = "; ".join(f.reason for f in fixed)
        raise IdentifiabilityError(
            f"{len(fixed)} requested parameter{'s are' if len(fixed) > 1 else ' is'} not "
            f"identifiable ({where}; strict mode): {reasons}. Remove "
            f"{'them' if len(fixed) > 1 else 'it'} from --params or add measurements",
            [dict(f.confounded_with) for f in fixed],
        )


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
    idx = [k for k, n in enumerate(result.names) if _tier(n) in (1, 2, 3, 4)]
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
