"""Identification through the camera: residuals in pixels, no plane assumed.

The plane method maps pixels to millimetres in an assumed plane, so a tilted camera or a
marker that leaves the plane becomes length errors. Here every tracked sample is compared
where it was measured, in the image::

    r = (project(camera, FK(q; robot)) − uv) / σ_px

with each camera's pose (rotation vector and translation of ``X_c = R X + t``, base frame
→ camera) and optionally its focal length estimated together with the robot's parameters —
a bundle adjustment whose 3-D points come from the kinematics. The projection and its
derivatives by pose and focal length are OpenCV's (:func:`cv2.projectPoints`, with the
lens distortion of CAMERA.yaml); by the robot parameters they are chained through the
analytic kinematic Jacobian, ``∂uv/∂θ = ∂uv/∂t · R · ∂X/∂θ``.

The gauge: calibration points with known base-frame coordinates (reference marks, stick
ends: plane coordinates plus the plane's offset) enter as residuals too; they fix each
camera's pose — and so the scale — in the robot's frame. Without them the pose and the
robot's base are confounded and the determinability rule holds what the data cannot
separate at nominal, as everywhere else: the same rule, the same stopping criteria
(:mod:`robocal.identify.solver`) and the same honest covariance
(:mod:`robocal.identify.uncertainty`, samples of a view being one sequence).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from robocal.errors import IdentifiabilityError, InputError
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
from robocal.identify.plausibility import check_changes
from robocal.identify.result import IdentificationResult
from robocal.identify.solver import solve
from robocal.identify.uncertainty import estimate_uncertainty
from robocal.model.chain import BASE_ROTATION_NAMES, SerialChain
from robocal.model.kinematics import walk_chain, walk_jacobian

__all__ = ["CameraEstimate", "PixelView", "identify_from_pixels"]

Array = NDArray[np.float64]
Focal = Literal["known", "each"]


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
        for attr, value in (
            ("q", q),
            ("uv", uv),
            ("points_xyz", pts),
            ("points_uv", ppx),
            ("camera_matrix", k),
            ("distortion", np.asarray(self.distortion, float).reshape(5)),
        ):
            object.__setattr__(self, attr, value)


@dataclass(frozen=True)
class CameraEstimate:
    """A camera as identified: pose (base → camera) and intrinsics.

    Attributes
    ----------
    rotation : ndarray of shape (3, 3)
    translation : ndarray of shape (3,)
        mm.
    camera_matrix : ndarray of shape (3, 3)
        px.
    reprojection_rms_px : float
        RMS of the tracked samples' pixel residuals.
    """

    rotation: Array
    translation: Array
    camera_matrix: Array
    reprojection_rms_px: float


class _PixelModel:
    """Weighted pixel residuals and their Jacobian for a full value vector."""

    def __init__(
        self, chain: SerialChain, views: Sequence[PixelView], names: Sequence[str], focal: Focal
    ) -> None:
        self.chain, self.views, self.names, self.focal = chain, list(views), tuple(names), focal
        self.col = {n: k for k, n in enumerate(names)}
        self.robot_names = [n for n in names if not is_measurement_name(n)]
        self.keep = [np.all(np.isfinite(v.uv), axis=1) for v in self.views]

    def robot(self, values: Array) -> SerialChain:
        plain = {n: float(values[self.col[n]]) for n in self.robot_names}
        return self.chain.with_parameters(plain) if plain else self.chain

    def camera(self, values: Array, k: int) -> tuple[Array, Array, Array]:
        v = self.views[k]
        get = [values[self.col[f"camera_{v.name}_{f}"]] for f in CAMERA_FIELDS[:6]]
        km = v.camera_matrix.copy()
        fname = f"camera_{v.name}_f"
        if fname in self.col:
            km[0, 0] = km[1, 1] = values[self.col[fname]]
        return np.array(get[:3]), np.array(get[3:]), km

    def evaluate(self, values: Array) -> tuple[Array, Array]:
        """Residuals (n_equations,) and Jacobian (n_equations, n_names), both weighted."""
        robot = self.robot(values)
        res_parts, jac_parts = [], []
        n_names = len(self.names)
        for k, v in enumerate(self.views):
            rvec, tvec, km = self.camera(values, k)
            rot = cv2.Rodrigues(rvec)[0]
            q = v.q[self.keep[k]]
            walk = walk_chain(robot, q, record=True)
            tcp = walk.tcp.T
            jx = walk_jacobian(robot, walk, self.robot_names)  # (n, 3, p)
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
                cols = [self.col[f"camera_{v.name}_{f}"] for f in CAMERA_FIELDS[:6]]
                jac[:, cols] = jcv[:, :6]
                if f"camera_{v.name}_f" in self.col:
                    jac[:, self.col[f"camera_{v.name}_f"]] = jcv[:, 6] + jcv[:, 7]
                if robotic and self.robot_names:
                    duv_dx = (jcv[:, 3:6] @ rot).reshape(-1, 2, 3)
                    jr = np.einsum("nij,njk->nik", duv_dx, jx).reshape(-1, len(self.robot_names))
                    jac[:, [self.col[n] for n in self.robot_names]] = jr
                res_parts.append((uv - obs).reshape(-1) / sigma)
                jac_parts.append(jac / sigma)
        return np.concatenate(res_parts), np.vstack(jac_parts)

    def rows(self) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Data row of every equation and the sequence of every row (a view's samples one
        sequence, its calibration points another)."""
        row, seq, at = [], [], 0
        for k, v in enumerate(self.views):
            for n, s in ((int(self.keep[k].sum()), 2 * k), (len(v.points_xyz), 2 * k + 1)):
                row.append(np.repeat(np.arange(at, at + n), 2))
                seq.append(np.full(n, s))
                at += n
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
    model: _PixelModel, values: Array, free: NDArray[np.intp], jac: Array, max_nfev: int | None
):
    """One data-tied solve of the free parameters from ``values``."""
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
        max_nfev=max_nfev,
    )


def identify_from_pixels(
    chain: SerialChain,
    views: Sequence[PixelView],
    params: str | Sequence[str] = "lengths",
    *,
    focal: Focal = "known",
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
    focal : {"known", "each"}
        Keep each view's focal length, or estimate it per view (``fx = fy``).
    strict : bool
        Refuse parameters the data do not determine instead of holding them at nominal.
    rule : DeterminabilityRule, optional
    max_nfev : int, optional

    Returns
    -------
    IdentificationResult
        ``names`` include the camera parameters (nuisances); ``cameras`` the estimated
        cameras; residuals in px.

    Raises
    ------
    InputError
        Bad views, a view whose camera cannot be placed, duplicate view names.
    IdentifiabilityError
        Nothing requested determined, or (``strict``) anything not determined.
    """
    rule = rule or DeterminabilityRule()
    if not views:
        raise InputError("expected at least one view, got none")
    labels = [v.name for v in views]
    if len(set(labels)) != len(labels):
        raise InputError(f"expected distinct view names, got {labels}")
    requested = tuple(n for n in resolve_parameters(chain, params) if n not in BASE_ROTATION_NAMES)
    cam_fields = CAMERA_FIELDS if focal == "each" else CAMERA_FIELDS[:6]
    cam_names = tuple(f"camera_{v.name}_{f}" for v in views for f in cam_fields)
    names = (*requested, *cam_names)
    model = _PixelModel(chain, views, names, focal)
    start = np.array([chain.get(n) if n in requested else 0.0 for n in names])
    for v in views:
        rvec, tvec = _start_pose(chain, v)
        for f, value in zip(CAMERA_FIELDS[:6], (*rvec, *tvec), strict=True):
            start[model.col[f"camera_{v.name}_{f}"]] = value
        if focal == "each":
            start[model.col[f"camera_{v.name}_f"]] = v.camera_matrix[0, 0]
    nominal = start.copy()
    row, sequence = model.rows()
    tiers = [parameter_tier(n) for n in names]
    bounds = rule.std_bounds(names, chain.n_joints)
    r0, j0 = model.evaluate(start)
    if r0.size <= len(names):
        raise IdentifiabilityError(
            f"{r0.size} pixel coordinates for {len(names)} parameters: expected more samples"
        )
    selection = select_determined(j0, names, tiers, bounds, chain.n_joints)
    fixed = list(selection.fixed)
    refuse_fixed(fixed, requested, strict, "from pixels")
    free = np.array(selection.keep, dtype=np.intp)
    values = start.copy()

    jac_now, nfev, njev = j0, 0, 0
    for _ in range(3):
        fit = _fit(model, values, free, jac_now, max_nfev)
        values = values.copy()
        values[free] = fit.x
        nfev, njev = nfev + fit.nfev, njev + fit.njev
        residual, jac_now = model.evaluate(values)
        unc = estimate_uncertainty(jac_now[:, free], residual, row, sequence, has_sigma=True)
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
    for k, v in enumerate(views):
        rvec, tvec, km = model.camera(values, k)
        px = residual[sequence[row] == 2 * k] * v.sigma
        rms = float(np.sqrt(np.mean(px**2)))
        cameras[v.name] = CameraEstimate(cv2.Rodrigues(rvec)[0], tvec, km, rms)
    sig = np.concatenate(
        [
            np.r_[
                np.full(2 * int(model.keep[k].sum()), v.sigma),
                np.full(2 * len(v.points_xyz), v.points_sigma),
            ]
            for k, v in enumerate(views)
        ]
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
        residuals=-residual * sig,
        n_equations=int(residual.size),
        std_from=unc.std_from,
        reduced_chi2=unc.reduced_chi2,
        fixed=tuple(fixed),
        fixed_nominal={f.name: float(nominal[names.index(f.name)]) for f in fixed},
        loss="linear",
        method="trf",
        nfev=nfev,
        njev=njev,
        std_sigma=unc.std_sigma,
        uncertainty=unc.to_dict(),
        termination=fit.termination,
        cameras=cameras,
    )
