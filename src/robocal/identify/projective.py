"""Identification through the camera: residuals in pixels, no plane assumed.

The plane method maps pixels to millimetres in an assumed plane, so a tilted camera or a
marker that leaves the plane becomes length errors. Here every tracked sample is compared
where it was measured, in the image::

    r = (project(camera, FK(q; robot)) − uv) / σ_px

with each camera's pose (rotation vector and translation of ``X_c = R X + t``, base frame
→ camera) and optionally its focal length (one per view, or one shared by the views of one
phone: ``camera_{phone}_f``) estimated together with the robot's parameters —
a bundle adjustment whose 3-D points come from the kinematics. The projection and its
derivatives by pose and focal length are OpenCV's (:func:`cv2.projectPoints`, with the
lens distortion of CAMERA.yaml); by the robot parameters they are chained through the
analytic kinematic Jacobian, ``∂uv/∂θ = ∂uv/∂t · R · ∂X/∂θ``.

Timing: a view given with its joint log (:meth:`PixelView.from_log`) predicts each
sample at its own time on the log clock, ``τ = t_frame + dt + row_time · v`` (``t_frame`` the
exposure midpoint of image row 0 as synchronised, ``v`` the sample's image row): the joints
are interpolated there at every evaluation, and ``dt`` (what the synchronisation left) and
the rolling shutter's ``row_time`` can be estimated with the rest; their derivatives are
``∂uv/∂X · J_q(q) · q̇`` (times ``v`` for the row time).

The gauge: calibration points with known base-frame coordinates (reference marks, stick
ends: plane coordinates plus the plane's offset, or x, y, z anywhere in the robot's frame —
points not all in one plane fix a pose far better) enter as residuals too; they fix each
camera's pose — and so the scale — in the robot's frame. Without them the pose and the
robot's base are confounded and the determinability rule holds what the data cannot
separate at nominal, as everywhere else: the same rule, the same stopping criteria
(:mod:`robocal.identify.solver`) and the same honest covariance
(:mod:`robocal.identify.uncertainty`, samples of a view being one sequence).

The calibration points' pixel sigma is a guess (the calibration's ``pixel_sigma``, 0.05 px
by default), and clicks snapped on crosses over resting frames often do better. After the
first fit, when the points' residuals (all views pooled, each equation's degrees of freedom
``1 − leverage``) are clearly smaller than their sigma (χ² below 1 − 3√(2/dof)), they get the
sigma they show — a variance component — and parameters held before the fit that this
noise determines are then estimated too. The tracked samples keep theirs: a tracker's errors
are correlated along the path (pixel locking, blur), which their scatter does not show. A
sigma is never raised this way: residuals larger than the sigma are misfit, and scale the
covariance up.

Outliers: real tracks have glitches (a hand in front of the marker, a reflection). With
``loss="huber"`` or ``"soft_l1"`` the tracked samples' residuals are downweighted beyond a
scale in pixels — by default, per view, :data:`~robocal.identify.solver.
DEFAULT_F_SCALE_SIGMAS` (2) times the larger of the samples' sigma and the robust scatter
(``1.4826 · MAD``) of their pixel residuals (:func:`~robocal.identify.solver.loss_scale`,
the rule of the plane method without sigma, here never below 2 sigma: a tracker's sigma is a
guess, and a scale below the real scatter would treat every sample as an outlier). The
scatter is taken at a linear-loss fit first, then at the robust fit that scale allows, until
the scale changes by less than 10 % (the outliers pull a linear fit off and inflate the
scatter its residuals show: 3 % of samples 20–60 px off made it 15–25 sigma, and Huber at
that scale left the lengths 6 std off). The calibration points keep the linear loss: they are few,
clicked or snapped with care, and they fix the gauge. The covariance is then that of
:mod:`robocal.identify.uncertainty` with the scatter taken robustly (the MAD, not the RMS,
decides the misfit factor), as for the plane method.

Plane videos measured the plane way (millimetres in the filmed plane) join the same problem
as a second residual block (``positions``): the plane method's
:class:`~robocal.identify.residual_model.ResidualModel` on the same value vector, its
residuals divided by their mm sigma below the pixels' divided by theirs, the robot's
parameters shared — so the determinability rule, the covariance (with the plane
calibrations' uncertainty, :func:`~robocal.identify.uncertainty.mapping_sensitivity`) and the
stopping criteria cover both. The residuals of such a fit are reported in units of sigma.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal, get_args

import cv2
import numpy as np
from numpy.typing import NDArray

from robocal.errors import IdentifiabilityError, InputError
from robocal.identify.camera_estimate import CameraEstimate
from robocal.identify.identifiability import (
    DeterminabilityRule,
    normal_covariance,
    refuse_fixed,
    select_determined,
)
from robocal.identify.parameters import (
    CAMERA_FIELDS,
    is_measurement_name,
    parameter_tier,
    resolve_parameters,
)
from robocal.identify.plausibility import check_changes, check_units
from robocal.identify.registration import MappingUncertainty
from robocal.identify.residual_model import (
    MeasurementData,
    ResidualModel,
    measurement_data,
    planar_groups,
)
from robocal.identify.result import IdentificationResult
from robocal.identify.solver import Loss, check_loss, loss_scale, solve
from robocal.identify.start_values import nominal_values
from robocal.identify.uncertainty import (
    MAPPING_SOURCE,
    Uncertainty,
    estimate_uncertainty,
    mapping_systematic,
)
from robocal.model.chain import BASE_ROTATION_NAMES, SerialChain
from robocal.model.ik import joint_jacobian
from robocal.model.kinematics import walk_chain, walk_jacobian
from robocal.observations import Observations
from robocal.sync.joints import JointLog, interpolate_joints

__all__ = [
    "CameraEstimate",
    "PixelModel",
    "PixelView",
    "identify_from_pixels",
    "pixel_jacobian",
]

Array = NDArray[np.float64]
Focal = Literal["known", "each"]
Timing = Literal["fixed", "offset", "rolling"]

#: samples this close to the joint log's ends (s) are left out of a timed view, so that the
#: estimated clock offset and row time never move a sample outside the log
LOG_MARGIN = 0.1
_POSE = CAMERA_FIELDS[:6]
#: fits (a linear-loss one, then robust ones) that settle the default robust-loss scale
_SCALE_FITS = 6
_LABEL = re.compile(r"^[a-z0-9]+$")


@dataclass(frozen=True, eq=False)
class PixelView:
    """One camera's measurements: the tracked tool and the calibration points.

    Attributes
    ----------
    name : str
        Label (lower-case letters and digits), used in the parameter names
        ``camera_{name}_*``.
    q : ndarray of shape (n, n_joints)
        Joint angles at each tracked sample — radians (the joint log at the frame times).
    uv : ndarray of shape (n, 2)
        Tracked tool pixels — px (rows with NaN are skipped).
    camera_matrix : ndarray of shape (3, 3)
        Intrinsics — px; the start value when the focal length is estimated.
    distortion : ndarray of shape (5,)
        OpenCV ``(k1, k2, p1, p2, k3)``.
    points_xyz : ndarray of shape (m, 3)
        Calibration points — mm, base frame.
    points_uv : ndarray of shape (m, 2)
        Their pixels — px.
    sigma, points_sigma : float
        Std of a tracked and of a calibration-point pixel coordinate — px.
    log : JointLog or None
        The joint log the samples were taken from (:meth:`from_log`); ``q`` is then
        re-interpolated at each sample's time as the clock offset and row time change.
    times : ndarray of shape (n,) or None
        Each sample's frame time on the log clock (the exposure midpoint of row 0) — s.
    row_time : float
        Rolling shutter: time between the exposures of two image rows — s (0: global
        shutter); known, or the start value when it is estimated.
    """

    name: str
    q: Array
    uv: Array
    camera_matrix: Array
    distortion: Array = field(default_factory=lambda: np.zeros(5))
    points_xyz: Array = field(default_factory=lambda: np.zeros((0, 3)))
    points_uv: Array = field(default_factory=lambda: np.zeros((0, 2)))
    sigma: float = 0.05
    points_sigma: float = 0.05
    log: JointLog | None = None
    times: Array | None = None
    row_time: float = 0.0

    def __post_init__(self) -> None:
        q = np.asarray(self.q, dtype=np.float64)
        uv = np.asarray(self.uv, dtype=np.float64)
        pts, ppx = (
            np.asarray(self.points_xyz, float).reshape(-1, 3),
            np.asarray(self.points_uv, float).reshape(-1, 2),
        )
        k = np.asarray(self.camera_matrix, dtype=np.float64)
        if q.ndim != 2 or uv.shape != (len(q), 2):
            raise InputError(
                f"view {self.name}: expected q (n, n_joints) and uv (n, 2), got "
                f"{q.shape} and {uv.shape}"
            )
        if len(pts) != len(ppx) or k.shape != (3, 3) or not (self.sigma > 0 < self.points_sigma):
            raise InputError(
                f"view {self.name}: expected matching calibration points, a 3×3 "
                "camera matrix and positive sigmas"
            )
        if (self.log is None) != (self.times is None):
            raise InputError(f"view {self.name}: expected the joint log and the times together")
        if self.times is not None:
            times = np.asarray(self.times, dtype=np.float64)
            if times.shape != (len(q),) or not np.all(np.isfinite(times)):
                raise InputError(
                    f"view {self.name}: expected {len(q)} finite sample times, got shape "
                    f"{times.shape}"
                )
            object.__setattr__(self, "times", times)
        if not (np.isfinite(self.row_time) and abs(self.row_time) < 1e-3):
            raise InputError(
                f"view {self.name}: expected a row time below 1 ms per row, got {self.row_time} s"
            )
        for attr, value in (
            ("q", q),
            ("uv", uv),
            ("points_xyz", pts),
            ("points_uv", ppx),
            ("camera_matrix", k),
            ("distortion", np.asarray(self.distortion, float).reshape(5)),
        ):
            object.__setattr__(self, attr, value)

    @classmethod
    def from_log(
        cls,
        name: str,
        log: JointLog,
        times: Array,
        uv: Array,
        camera_matrix: Array,
        *,
        row_time: float = 0.0,
        **kwargs: Any,
    ) -> PixelView:
        """A view whose joint angles come from a joint log at the samples' times.

        Parameters
        ----------
        name : str
        log : JointLog
            Joint log (s, radians).
        times : ndarray of shape (n,)
            Frame time of each sample on the log clock (after synchronisation) — s.
        uv : ndarray of shape (n, 2)
            Tracked pixels — px; rows with NaN, and samples within :data:`LOG_MARGIN` of the
            log's ends, are left out.
        camera_matrix : ndarray of shape (3, 3)
        row_time : float
            s per image row (rolling shutter); 0 for a global shutter.
        **kwargs
            The other :class:`PixelView` fields (distortion, calibration points, sigmas).

        Returns
        -------
        PixelView

        Raises
        ------
        InputError
            When no sample lies inside the log.
        """
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        px = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        if len(t) != len(px):
            raise InputError(
                f"view {name}: expected one time per sample, got {len(t)} and {len(px)}"
            )
        lo, hi = log.span
        keep = np.all(np.isfinite(px), axis=1) & (t >= lo + LOG_MARGIN) & (t <= hi - LOG_MARGIN)
        if not keep.any():
            raise InputError(
                f"view {name}: no sample lies inside the joint log ({lo:.6g} … {hi:.6g} s)"
            )
        t, px = t[keep], px[keep]
        q = interpolate_joints(log, t + row_time * px[:, 1])[0]
        return cls(name, q, px, camera_matrix, log=log, times=t, row_time=row_time, **kwargs)


class PixelModel:
    """Weighted pixel residuals and their Jacobian for a full value vector, followed by the
    plane positions' (mm / sigma) when a joint fit has them.

    Parameters
    ----------
    chain : SerialChain
        Nominal robot; the robot parameters among ``names`` replace its values.
    views : sequence of PixelView
    names : sequence of str
        The value vector's names: robot parameters and ``camera_{view}_*`` (every view's
        pose; its ``f``, ``dt`` and ``rowtime`` when estimated), and ``plane_*`` registrations
        of a joint fit.
    focal_names : sequence of str or None
        Each view's focal-length parameter (None: its camera matrix's).
    plane : ResidualModel, optional
        The plane method's :class:`~robocal.identify.residual_model.ResidualModel` on the same
        value vector (its columns of camera parameters are zero, as the pixel rows' of
        registrations are).

    :meth:`evaluate` gives ``(projected − tracked) / sigma`` for each view's samples, then
    its calibration points, u and v alternating (px / px), then the plane rows, and their
    Jacobian by ``names``.
    """

    def __init__(
        self,
        chain: SerialChain,
        views: Sequence[PixelView],
        names: Sequence[str],
        focal_names: Sequence[str | None],
        plane: ResidualModel | None = None,
    ) -> None:
        self.chain, self.views, self.names = chain, list(views), tuple(names)
        self.focal_names = tuple(focal_names)  # each view's focal parameter (None: known)
        self.plane = plane
        self.col = {n: k for k, n in enumerate(names)}
        self.robot_names = [n for n in names if not is_measurement_name(n)]
        self.keep = [np.all(np.isfinite(v.uv), axis=1) for v in self.views]

    def robot(self, values: Array) -> SerialChain:
        plain = {n: float(values[self.col[n]]) for n in self.robot_names}
        return self.chain.with_parameters(plain) if plain else self.chain

    def _get(self, values: Array, k: int, field_name: str, default: float) -> float:
        c = self.col.get(f"camera_{self.views[k].name}_{field_name}")
        return default if c is None else float(values[c])

    def camera(self, values: Array, k: int) -> tuple[Array, Array, Array]:
        """Rotation vector, translation (mm) and camera matrix (px) of view ``k``."""
        v = self.views[k]
        get = [values[self.col[f"camera_{v.name}_{f}"]] for f in _POSE]
        km = v.camera_matrix.copy()
        c = self.col.get(self.focal_names[k] or "")
        if c is not None:
            km[0, 0] = km[1, 1] = float(values[c])
        return np.array(get[:3]), np.array(get[3:]), km

    def timing(self, values: Array, k: int) -> tuple[float, float]:
        """Clock offset (s) and row time (s per row) of view ``k``."""
        return self._get(values, k, "dt", 0.0), self._get(
            values, k, "rowtime", self.views[k].row_time
        )

    def joints(self, values: Array, k: int) -> tuple[Array, Array | None]:
        """Joint angles (rad) of view ``k``'s samples and, for a timed view, their rates
        (rad/s)."""
        v, keep = self.views[k], self.keep[k]
        if v.log is None or v.times is None:
            return v.q[keep], None
        dt, rt = self.timing(values, k)
        lo, hi = v.log.span
        tau = np.clip(v.times[keep] + dt + rt * v.uv[keep, 1], lo, hi)
        return interpolate_joints(v.log, tau)

    def evaluate(self, values: Array) -> tuple[Array, Array]:
        """Residuals (n_equations,) and Jacobian (n_equations, n_names), both weighted."""
        robot = self.robot(values)
        res_parts, jac_parts = [], []
        n_names = len(self.names)
        for k, v in enumerate(self.views):
            rvec, tvec, km = self.camera(values, k)
            rot = cv2.Rodrigues(rvec)[0]
            q, qdot = self.joints(values, k)
            walk = walk_chain(robot, q, record=True)
            tcp = walk.tcp.T
            time_cols = {
                f: self.col[f"camera_{v.name}_{f}"]
                for f in ("dt", "rowtime")
                if f"camera_{v.name}_{f}" in self.col
            }
            jx = walk_jacobian(robot, walk, self.robot_names) if self.robot_names else None
            xdot = None
            if time_cols and qdot is not None:  # tool velocity, mm/s
                xdot = np.einsum("nij,nj->ni", joint_jacobian(robot, q)[:, :3, :], qdot)
            parts = (
                (tcp, v.uv[self.keep[k]], v.sigma, True),
                (v.points_xyz, v.points_uv, v.points_sigma, False),
            )
            for pts, obs, sigma, robotic in parts:
                if not len(pts):
                    continue
                uv, jcv = cv2.projectPoints(pts.reshape(-1, 1, 3), rvec, tvec, km, v.distortion)
                uv = uv.reshape(-1, 2)
                jac = np.zeros((2 * len(pts), n_names))
                jac[:, [self.col[f"camera_{v.name}_{f}"] for f in _POSE]] = jcv[:, :6]
                if (self.focal_names[k] or "") in self.col:
                    jac[:, self.col[self.focal_names[k]]] = jcv[:, 6] + jcv[:, 7]
                if robotic and (jx is not None or xdot is not None):
                    duv_dx = (jcv[:, 3:6] @ rot).reshape(-1, 2, 3)
                    if jx is not None:
                        jr = np.einsum("nij,njk->nik", duv_dx, jx).reshape(
                            -1, len(self.robot_names)
                        )
                        jac[:, [self.col[n] for n in self.robot_names]] = jr
                    if xdot is not None:
                        duv_dt = np.einsum("nij,nj->ni", duv_dx, xdot).reshape(-1)
                        rows = np.repeat(obs[:, 1], 2)
                        if "dt" in time_cols:
                            jac[:, time_cols["dt"]] = duv_dt
                        if "rowtime" in time_cols:
                            jac[:, time_cols["rowtime"]] = duv_dt * rows
                res_parts.append((uv - obs).reshape(-1) / sigma)
                jac_parts.append(jac / sigma)
        if self.plane is not None:
            r_mm, j_mm = self.plane.evaluate(values, jac=True)
            res_parts.append(r_mm)
            jac_parts.append(j_mm)
        return np.concatenate(res_parts), np.vstack(jac_parts)

    def rows(self) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Data row of every equation and the sequence of every row: view ``k``'s samples
        ``2k``, its calibration points ``2k + 1``; then the plane positions, a sequence per
        plane label from ``2 n_views`` on (3-D rows the last)."""
        row, seq, at = [], [], 0
        for k, v in enumerate(self.views):
            for n, s in ((int(self.keep[k].sum()), 2 * k), (len(v.points_xyz), 2 * k + 1)):
                row.append(np.repeat(np.arange(at, at + n), 2))
                seq.append(np.full(n, s))
                at += n
        if self.plane is not None:
            d, first = self.plane.data, 2 * len(self.views)
            labels = np.full(d.n_pos, first + len(d.planes))
            for i, (rows, _) in enumerate(d.planes.values()):
                labels[rows] = first + i
            row.append(at + np.nonzero(d.mask)[0])
            seq.append(labels)
        return np.concatenate(row).astype(np.intp), np.concatenate(seq).astype(np.intp)


def _start_pose(chain: SerialChain, v: PixelView) -> tuple[Array, Array]:
    """The camera pose from the calibration points and the nominal tool points (PnP)."""
    keep = np.all(np.isfinite(v.uv), axis=1)
    tcp = walk_chain(chain, v.q[keep], record=False).tcp.T
    xyz = np.vstack([v.points_xyz, tcp])
    uv = np.vstack([v.points_uv, v.uv[keep]])
    if len(xyz) < 6:
        raise InputError(
            f"view {v.name}: expected at least 6 points to place the camera, got {len(xyz)}"
        )
    ok, rvec, tvec = cv2.solvePnP(
        xyz, uv, v.camera_matrix, v.distortion, flags=cv2.SOLVEPNP_ITERATIVE
    )
    if not ok:
        raise InputError(f"view {v.name}: the camera could not be placed from its points")
    return rvec.reshape(3), tvec.reshape(3)


def _fit(
    model: PixelModel,
    values: Array,
    free: NDArray[np.intp],
    jac: Array,
    max_nfev: int | None,
    loss: str = "linear",
    scale: Array | None = None,
):
    """One data-tied solve of the free parameters from ``values``, with ``loss`` at the
    per-equation ``scale`` (weighted units, inf: linear)."""
    norms = np.linalg.norm(jac[:, free], axis=0)
    std0 = np.sqrt(np.clip(np.diag(normal_covariance(jac[:, free])), 0, None))

    def full(x: Array) -> Array:
        out = values.copy()
        out[free] = x
        return out

    return solve(
        lambda x: model.evaluate(full(x))[0],
        lambda x: model.evaluate(full(x))[1][:, free],
        values[free],
        step_tol=0.01 * std0,
        x_scale=1.0 / np.where(norms > 0, norms, 1.0),
        loss=loss if scale is not None else "linear",
        f_scale=scale if scale is not None else 1.0,
        max_nfev=max_nfev,
    )


def _loss_scales(
    views: Sequence[PixelView],
    residual: Array,
    row: NDArray[np.intp],
    sequence: NDArray[np.intp],
    f_scale: float | None,
) -> Array:
    """The robust loss's scale of every equation — weighted units (px or mm / sigma), inf
    for the calibration points, which keep the linear loss: for the samples ``f_scale`` px,
    or per view :func:`~robocal.identify.solver.loss_scale` of its weighted sample residuals
    ``residual`` (a linear-loss fit's) with the floor 1 (its sigma); for plane positions the
    plane method's (2 sigma)."""
    seq = sequence[row]
    out = np.where(seq >= 2 * len(views), loss_scale(), np.inf)
    for k, v in enumerate(views):
        pick = seq == 2 * k
        out[pick] = (
            f_scale / v.sigma if f_scale is not None else loss_scale(residual[pick], floor=1.0)
        )
    return out


def _plane_data(chain: SerialChain, positions: Observations) -> MeasurementData:
    """The plane positions of a joint fit, as the plane method's residual model reads them."""
    if positions.n_joints != chain.n_joints:
        raise InputError(
            f"the robot has {chain.n_joints} joints, the plane positions {positions.n_joints}",
            source=positions.source,
        )
    if positions.sigma is None:
        raise InputError(
            "a joint fit with pixels expected the plane positions' sigma (mm), got none: "
            "without it mm and px cannot be weighed",
            source=positions.source,
        )
    check_units(chain, positions)
    return measurement_data(positions, None, chain.n_joints)


def _mapped(
    data: MeasurementData | None, mapping: Mapping[str, MappingUncertainty] | None, n_eq: int
) -> tuple[Array, Array] | None:
    """The plane calibrations' error as a systematic source over all ``n_eq`` equations (the
    positions are the last), or None."""
    if data is None:
        return None
    return mapping_systematic(data, mapping, n_eq, n_eq - int(np.count_nonzero(data.mask)))


def _below(r: Array, dof: Array) -> float | None:
    """χ² per degree of freedom of weighted residuals ``r`` whose equations keep ``dof``
    (1 − leverage each) when clearly below 1 (by 3√(2/Σdof)), else None."""
    n = float(np.sum(dof))
    if r.size == 0 or n < 2.0:
        return None
    chi2 = float(np.sum(r**2) / n)
    return chi2 if 0.0 < chi2 < 1.0 - 3.0 * np.sqrt(2.0 / n) else None


def _points_sigma(
    views: Sequence[PixelView],
    residual: Array,
    jacobian: Array,
    row: NDArray[np.intp],
    sequence: NDArray[np.intp],
) -> list[PixelView] | None:
    """Views whose calibration points have the sigma their residuals show (all views pooled),
    when clearly below the given one; None otherwise.

    Each equation keeps ``1 − h`` degrees of freedom, ``h`` its leverage (the diagonal of the
    hat matrix of ``jacobian``, the weighted Jacobian of the free parameters): the points lose
    most of theirs to the camera poses they fix, so their raw scatter would understate their
    noise.
    """
    q = np.linalg.qr(jacobian, mode="reduced")[0]
    dof = 1.0 - np.sum(q**2, axis=1)
    seq = sequence[row]
    pts = (seq % 2 == 1) & (seq < 2 * len(views))
    chi2 = _below(residual[pts], dof[pts])
    if chi2 is None:
        return None
    return [replace(v, points_sigma=v.points_sigma * np.sqrt(chi2)) for v in views]


def _readmitted(
    jac: Array,
    names: Sequence[str],
    tiers: Sequence[int],
    bounds: Array,
    free: NDArray[np.intp],
    fixed: Sequence[Any],
    noise: float,
    n_joints: int,
) -> list[str]:
    """Held parameters that the data determine at the noise ``noise`` (a factor on sigma)."""
    if not fixed:
        return []
    held = [names.index(f.name) for f in fixed]
    trial_idx = np.array(sorted({*free.tolist(), *held}))
    trial = select_determined(
        jac[:, trial_idx],
        [names[k] for k in trial_idx],
        [tiers[k] for k in trial_idx],
        bounds[trial_idx],
        n_joints,
        noise=noise,
        what="at the solution, at the tracker's noise",
    )
    kept = {names[trial_idx[k]] for k in trial.keep}
    return [f.name for f in fixed if f.name in kept]


def _per_view(
    value: Any, views: Sequence[PixelView], what: str, allowed: tuple[str, ...]
) -> dict[str, str]:
    """A setting for every view: one value for all, or a mapping by view name."""
    out = {v.name: value for v in views} if isinstance(value, str) else dict(value)
    missing = [v.name for v in views if v.name not in out]
    if missing:
        raise InputError(f"{what}: expected a value for every view, none for {', '.join(missing)}")
    bad = sorted({str(out[v.name]) for v in views} - set(allowed))
    if bad:
        raise InputError(f"{what}: expected one of {', '.join(allowed)}, got {', '.join(bad)}")
    return {v.name: out[v.name] for v in views}


def _focal_names(
    views: Sequence[PixelView], focal_of: Mapping[str, str], phone: Mapping[str, str] | None
) -> list[str | None]:
    """Each view's focal-length parameter: ``camera_{phone}_f`` shared by the views of one
    phone, ``camera_{view}_f`` of its own, or None (known)."""
    phone = dict(phone or {})
    labels = {v.name for v in views}
    unknown = sorted(set(phone) - labels)
    if unknown:
        raise InputError(f"phone: expected view names, got {', '.join(unknown)} (no such view)")
    for view, label in phone.items():
        if not isinstance(label, str) or not _LABEL.match(label):
            raise InputError(
                f"phone of view {view}: expected lower-case letters and digits (it names the "
                f"parameter camera_{{phone}}_f), got {label!r}"
            )
        if focal_of[view] != "each":
            raise InputError(
                f"phone of view {view}: a shared focal length is estimated, so expected "
                f"focal each for view {view}, got {focal_of[view]}"
            )
        if label in labels:
            raise InputError(
                f"phone {label}: expected a name no view has (camera_{label}_f would be both "
                f"the phone's and view {label}'s focal length)"
            )
    _one_lens_per_phone(views, phone)
    return [
        f"camera_{phone[v.name]}_f"
        if v.name in phone
        else (f"camera_{v.name}_f" if focal_of[v.name] == "each" else None)
        for v in views
    ]


def _one_lens_per_phone(views: Sequence[PixelView], phone: Mapping[str, str]) -> None:
    """Refuse views of one phone whose lens models differ (principal point, aspect, lens
    distortion): one focal length is shared only by one lens."""
    of_phone: dict[str, list[PixelView]] = {}
    for v in views:
        if v.name in phone:
            of_phone.setdefault(phone[v.name], []).append(v)
    for label, group in of_phone.items():
        lens = [
            np.r_[v.camera_matrix[:2, 2], v.camera_matrix[1, 1] / v.camera_matrix[0, 0],
                  np.asarray(v.distortion, float).ravel()]
            for v in group
        ]  # fmt: skip
        if any(not np.allclose(x, lens[0], rtol=1e-9, atol=1e-12) for x in lens[1:]):
            which = "; ".join(
                f"{v.name}: centre ({x[0]:.6g}, {x[1]:.6g}) px, fy/fx {x[2]:.6g}, distortion "
                f"[{', '.join(f'{d:.4g}' for d in x[3:])}]"
                for v, x in zip(group, lens, strict=True)
            )
            raise InputError(
                f"phone {label}: expected its videos with one lens model (they share a focal "
                f"length), got {which}"
            )


def identify_from_pixels(
    chain: SerialChain,
    views: Sequence[PixelView],
    params: str | Sequence[str] = "lengths",
    *,
    focal: Focal | Mapping[str, Focal] = "known",
    timing: Timing | Mapping[str, Timing] = "fixed",
    phone: Mapping[str, str] | None = None,
    positions: Observations | None = None,
    mapping: Mapping[str, MappingUncertainty] | None = None,
    loss: Loss = "linear",
    f_scale: float | None = None,
    strict: bool = False,
    rule: DeterminabilityRule | None = None,
    max_nfev: int | None = None,
) -> IdentificationResult:
    """Identify robot parameters and camera poses from tracked pixels (see the module
    docstring).

    Parameters
    ----------
    chain : SerialChain
        Nominal robot (lengths mm, angles rad).
    views : sequence of PixelView
        One per camera (or per video of one camera).
    params : str or sequence of str
        Robot parameters and groups (:mod:`robocal.identify.parameters`); the base
        rotation is left out (the camera pose holds it). ``camera_{view}_*`` are added.
    focal : {"known", "each"} or mapping of view name to it
        Keep each view's focal length, or estimate it (``fx = fy``): per view, or per phone.
    timing : {"fixed", "offset", "rolling"} or mapping of view name to it
        For views with a joint log (:meth:`PixelView.from_log`): keep the synchronised
        times, also estimate each view's clock offset ``dt``, or the offset and the
        rolling-shutter row time.
    phone : mapping of view name to phone name, optional
        Views filmed by one phone (at one resolution and zoom) share one estimated focal
        length, ``camera_{phone}_f`` (start value: the geometric mean of theirs); their focal
        setting must be ``each``. A phone name is lower-case letters and digits, not the name
        of a view. Views not named here have their own.
    positions : Observations, optional
        Plane videos measured the plane way (``measurement: plane``; mm, with ``sigma``)
        to fit jointly: their residuals, the plane method's
        (:class:`~robocal.identify.residual_model.ResidualModel`, registrations
        ``plane_{label}_*`` where ``params`` asks for them), divided by their sigma, are
        stacked below the pixels' divided by theirs — one problem, the robot's parameters
        shared, one determinability rule and one covariance over both.
    mapping : mapping of str to MappingUncertainty, optional
        Per plane label of ``positions``, its plane calibration's uncertainty
        (propagated into ``std``, as by :func:`robocal.identify.nonlinear.identify`).
    loss : {"linear", "huber", "soft_l1"}
        Loss of the tracked samples' residuals: robust losses downweight glitches. The
        calibration points' residuals always keep the linear loss (they are few and fix
        the gauge); positions get the plane method's scale, 2 sigma.
    f_scale : float, optional
        Scale of the robust loss — px (the same for every view). Default, per view: 2 × the
        larger of its samples' sigma and the robust scatter (1.4826 · MAD) of their
        residuals, settled over a linear-loss fit and robust ones (the module docstring).
    strict : bool
        Refuse parameters the data do not determine instead of holding them at nominal.
    rule : DeterminabilityRule, optional
    max_nfev : int, optional

    Returns
    -------
    IdentificationResult
        ``names`` include the camera parameters (nuisances); ``cameras`` the estimated
        cameras; residuals in px (``residual_unit``), or, with ``positions``, in units of
        each equation's sigma (``"sigma"``: px and mm do not add up); ``loss`` as given.

    Raises
    ------
    InputError
        Bad views, a view whose camera cannot be placed, duplicate view names, a timing
        to estimate for a view without a joint log, a bad ``phone`` mapping, an unknown
        loss or a scale that is not positive, ``positions`` without sigma or for another
        joint count.
    IdentifiabilityError
        Nothing requested determined, or (``strict``) anything not determined.
    """
    rule = rule or DeterminabilityRule()
    check_loss(loss, f_scale)
    robust = loss != "linear"
    if not views:
        raise InputError("expected at least one view, got none")
    labels = [v.name for v in views]
    if len(set(labels)) != len(labels):
        raise InputError(f"expected distinct view names, got {labels}")
    plane_data = None if positions is None else _plane_data(chain, positions)
    planes = tuple(planar_groups(positions))
    requested = tuple(
        n for n in resolve_parameters(chain, params, planes=planes) if n not in BASE_ROTATION_NAMES
    )
    focal_of, timing_of = (
        _per_view(focal, views, "focal", get_args(Focal)),
        _per_view(timing, views, "timing", get_args(Timing)),
    )
    untimed = [v.name for v in views if v.log is None and timing_of[v.name] != "fixed"]
    if untimed:
        raise InputError(
            f"a timing to estimate needs the view's joint log (PixelView.from_log), none for "
            f"{', '.join(untimed)}"
        )
    focal_names = _focal_names(views, focal_of, phone)
    fields_of = {
        v.name: [
            *_POSE,
            *(("f",) if focal_names[k] == f"camera_{v.name}_f" else ()),
            *{"fixed": (), "offset": ("dt",), "rolling": ("dt", "rowtime")}[timing_of[v.name]],
        ]
        for k, v in enumerate(views)
    }
    cam_names = tuple(f"camera_{v.name}_{f}" for v in views for f in fields_of[v.name])
    shared = tuple(dict.fromkeys(n for n in focal_names if n is not None and n not in cam_names))
    names = (*requested, *cam_names, *shared)
    block = None if plane_data is None else ResidualModel(chain, plane_data, names, {})
    model = PixelModel(chain, views, names, focal_names, block)
    start = np.array(
        [chain.get(n) if n in requested and not is_measurement_name(n) else 0.0 for n in names]
    )
    regs = [k for k, n in enumerate(names) if n.startswith("plane_")]
    start[regs] = nominal_values(chain, tuple(names[k] for k in regs), {})
    for n in shared:  # a phone's focal length starts at the geometric mean of its views'
        guesses = [v.camera_matrix[0, 0] for v, f in zip(views, focal_names, strict=True) if f == n]
        start[model.col[n]] = float(np.exp(np.mean(np.log(guesses))))
    for v in views:
        rvec, tvec = _start_pose(chain, v)
        initial = {
            **dict(zip(_POSE, (*rvec, *tvec), strict=True)),
            "f": v.camera_matrix[0, 0],
            "dt": 0.0,
            "rowtime": v.row_time,
        }
        for f in fields_of[v.name]:
            start[model.col[f"camera_{v.name}_{f}"]] = initial[f]
    nominal = start.copy()
    row, sequence = model.rows()
    tiers = [parameter_tier(n) for n in names]
    bounds = rule.std_bounds(names, chain.n_joints)
    r0, j0 = model.evaluate(start)
    if r0.size <= len(names):
        raise IdentifiabilityError(
            f"{r0.size} pixel coordinates for {len(names)} parameters: expected more samples"
        )
    mapped = _mapped(plane_data, mapping, r0.size)
    selection = select_determined(j0, names, tiers, bounds, chain.n_joints)
    fixed = list(selection.fixed)
    refuse_fixed(fixed, requested, strict, "from pixels")
    free = np.array(selection.keep, dtype=np.intp)
    values = start.copy()

    jac_now, nfev, njev = j0, 0, 0
    scale = None
    if robust:
        scale = _loss_scales(views, r0, row, sequence, f_scale)
        for k in range(_SCALE_FITS if f_scale is None else 0):
            # the samples' scatter sets the scale: at a linear-loss fit first, then at the
            # robust fit it allows, until it settles (outliers pull a linear fit off and
            # inflate the scatter the first scale comes from)
            fit = _fit(model, values, free, jac_now, max_nfev, loss if k else "linear", scale)
            values[free] = fit.x
            nfev, njev = nfev + fit.nfev, njev + fit.njev
            r0, jac_now = model.evaluate(values)
            new = _loss_scales(views, r0, row, sequence, None)
            fin = np.isfinite(new)
            settled = k > 0 and bool(np.all(np.abs(new[fin] - scale[fin]) <= 0.1 * scale[fin]))
            scale = new
            if settled:
                break

    def uncertainty(
        jac: Array, residual: Array, free: NDArray[np.intp], held: tuple[Array, Array] | None = None
    ) -> Uncertainty:
        # of the free columns, a view's samples one sequence, with the plane calibrations'
        # systematic rows (a joint fit) and what held parameters add (std_held)
        return estimate_uncertainty(
            jac[:, free],
            residual,
            row,
            sequence,
            has_sigma=True,
            robust=robust,
            systematic=mapped,
            sources=(MAPPING_SOURCE,),
            held=held,
        )

    views, rescaled = list(views), False
    for _ in range(5):
        fit = _fit(model, values, free, jac_now, max_nfev, loss, scale)
        values = values.copy()
        values[free] = fit.x
        nfev, njev = nfev + fit.nfev, njev + fit.njev
        residual, jac_now = model.evaluate(values)
        if not rescaled:
            rescaled = True
            tuned = _points_sigma(views, residual, jac_now[:, free], row, sequence)
            if tuned is not None:
                # the calibration points are better than their sigma said: they get the noise
                # their residuals show, and parameters held before the fit that this noise
                # determines are estimated after all
                views, model = tuned, PixelModel(chain, tuned, names, focal_names, block)
                residual, jac_now = model.evaluate(values)
                unc = uncertainty(jac_now, residual, free)
                back = _readmitted(
                    jac_now, names, tiers, bounds, free, fixed, unc.noise_scale, chain.n_joints
                )
                fixed = [f for f in fixed if f.name not in back]
                free = np.array(sorted({*free.tolist(), *(names.index(n) for n in back)}))
                continue
        # a robot parameter held at nominal leaves its error in the others: at its std bound,
        # reported as std_held (not in the covariance)
        held = [i for i in (names.index(f.name) for f in fixed) if np.isfinite(bounds[i])]
        prior = (jac_now[:, held], np.diag(bounds[held] ** 2)) if held else None
        unc = uncertainty(jac_now, residual, free, prior)
        again = select_determined(
            jac_now[:, free],
            [names[k] for k in free],
            [tiers[k] for k in free],
            bounds[free],
            chain.n_joints,
            noise=unc.noise_scale,
            what="at the solution, with the misfit",
        )
        if not again.fixed:
            break
        fixed += list(again.fixed)
        refuse_fixed(fixed, requested, strict, "from pixels, at the solution")
        for f in again.fixed:
            values[names.index(f.name)] = nominal[names.index(f.name)]
        free = free[list(again.keep)]
    free_names = tuple(names[k] for k in free)
    check_changes(free_names, values[free], nominal[free], chain.n_joints, rule)
    cameras = {}
    std_of = dict(zip(free_names, unc.std, strict=True))
    for k, v in enumerate(views):
        rvec, tvec, km = model.camera(values, k)
        pick = sequence[row] == 2 * k
        px = (residual[pick] * v.sigma).reshape(-1, 2)
        rms = float(np.sqrt(np.mean(px**2)))
        scale_px = None if scale is None else float(scale[pick][0] * v.sigma)
        dt, rt = model.timing(values, k)
        std = {
            f: float(std_of[f"camera_{v.name}_{f}"])
            for f in CAMERA_FIELDS
            if f"camera_{v.name}_{f}" in std_of
        }
        cameras[v.name] = CameraEstimate(
            cv2.Rodrigues(rvec)[0],
            tvec,
            km,
            rms,
            std,
            dt,
            rt,
            v.uv[model.keep[k]],
            -px,
            v.sigma,
            v.points_sigma,
            phone=(phone or {}).get(v.name),
            loss_scale_px=scale_px,
            n_downweighted=0
            if scale_px is None
            else int(np.sum(np.any(np.abs(px) > scale_px, axis=1))),
        )
    sig = np.concatenate(
        [
            np.r_[
                np.full(2 * int(model.keep[k].sum()), v.sigma),
                np.full(2 * len(v.points_xyz), v.points_sigma),
            ]
            for k, v in enumerate(views)
        ]
        + ([] if plane_data is None else [1.0 / plane_data.row_weights])
    )
    return IdentificationResult(
        names=free_names,
        nominal=nominal[free],
        value=values[free],
        std=unc.std,
        covariance=unc.covariance,
        robot=model.robot(values),
        condition_number=float(np.linalg.cond(jac_now[:, free] * sig[:, None])),
        scaled_condition_number=float(
            np.linalg.cond(jac_now[:, free] / np.linalg.norm(jac_now[:, free], axis=0))
        ),
        residuals=-residual * sig if block is None else -residual,
        n_equations=int(residual.size),
        std_from=unc.std_from,
        reduced_chi2=unc.reduced_chi2,
        fixed=tuple(fixed),
        fixed_nominal={f.name: float(nominal[names.index(f.name)]) for f in fixed},
        loss=loss,
        method="trf",
        nfev=nfev,
        njev=njev,
        std_sigma=unc.std_sigma,
        std_held=unc.std_held,
        uncertainty=unc.to_dict(),
        termination=fit.termination,
        cameras=cameras,
        registration={} if block is None else block.registrations(values),
        residual_unit="px" if block is None else "sigma",
    )


def pixel_jacobian(
    chain: SerialChain,
    view: PixelView,
    params: Sequence[str],
    rotation: Array,
    translation: Array,
    *,
    focal: Focal = "known",
) -> tuple[Array, tuple[str, ...]]:
    """The weighted Jacobian :func:`identify_from_pixels` fits, at a given camera pose.

    For planning (which poses excite the parameters through this camera), at the robot
    ``chain`` and the camera ``X_c = rotation · X + translation``.

    Parameters
    ----------
    chain : SerialChain
        Robot at the linearisation point (lengths mm, angles rad).
    view : PixelView
        Samples (``q``; ``uv`` only selects the finite rows) and calibration points.
    params : sequence of str
        Robot parameter names (columns first, in this order).
    rotation : ndarray of shape (3, 3)
        Base → camera rotation.
    translation : ndarray of shape (3,)
        mm.
    focal : {"known", "each"}
        Whether the focal length is a column (``camera_{view}_f``, px).

    Returns
    -------
    jacobian : ndarray of shape (2 n_samples + 2 n_points, n_names)
        Rows of the samples (u, v per sample, in order), then of the calibration points;
        divided by their sigmas (per mm, rad or px of each parameter).
    names : tuple of str
        ``params`` then ``camera_{view}_rx … _tz`` (and ``_f``).
    """
    fields = [*_POSE, *(("f",) if focal == "each" else ())]
    names = (*params, *(f"camera_{view.name}_{f}" for f in fields))
    focal_names = [f"camera_{view.name}_f" if focal == "each" else None]
    model = PixelModel(chain, [view], names, focal_names)
    rvec = cv2.Rodrigues(np.asarray(rotation, dtype=np.float64))[0].reshape(3)
    camera = dict(zip(_POSE, (*rvec, *np.asarray(translation, float)), strict=True))
    camera["f"] = float(view.camera_matrix[0, 0])
    values = np.array(
        [chain.get(n) for n in params] + [camera[f] for f in fields], dtype=np.float64
    )
    return model.evaluate(values)[1], names
