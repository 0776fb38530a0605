"""Measurement nuisances fitted with the robot held fixed: a distance sensor's pivot and
offset, contact planes.

Validation scores a model on data with unknowns of their own — where the draw wire is
anchored, where the touched surfaces lie — and the nominal model must get them fitted to the
validation data, as the calibrated one got them in identification.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from robocal.errors import InputError
from robocal.identify.nonlinear import identify
from robocal.identify.result import ContactSurface
from robocal.model.chain import SerialChain
from robocal.model.kinematics import tcp_position
from robocal.observations import AXES, DistanceObservations, PlaneContactObservations

__all__ = ["fit_pivot", "fit_surfaces", "surface_index"]

#: Smallest accepted ratio of the second to the first singular value of a surface's centred
#: tool points (the rule of the identification's plane fit: below it they lie on a line).
_MIN_SURFACE_SPREAD = 1e-6


def fit_pivot(robot: SerialChain, obs: DistanceObservations) -> tuple[NDArray[np.float64], float]:
    """Pivot (mm) and distance offset (mm) that best explain ``obs`` with ``robot`` fixed.

    Parameters
    ----------
    robot : SerialChain
        The robot model, held fixed (lengths mm, angles rad).
    obs : DistanceObservations
        Measured distances (mm) at joint angles of shape (n_rows, n_joints), rad.

    Returns
    -------
    pivot : ndarray of shape (3,)
        Pivot point — mm, robot base frame.
    offset : float
        Constant added to every predicted distance — mm.
    """
    result = identify(robot, obs, "pivot_x,pivot_y,pivot_z,distance_offset")
    if result.pivot is None or result.distance_offset is None:  # pragma: no cover - by design
        raise RuntimeError("internal: the pivot fit returned no pivot")
    return result.pivot, result.distance_offset


def surface_index(obs: PlaneContactObservations) -> tuple[tuple[str, ...], NDArray[np.intp]]:
    """The labels in order of first appearance and each row's index into them."""
    uniq, first, inverse = np.unique(
        np.asarray(obs.surface), return_index=True, return_inverse=True
    )
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return tuple(str(v) for v in uniq[order]), rank[inverse.ravel()]


def fit_surfaces(robot: SerialChain, obs: PlaneContactObservations) -> dict[str, ContactSurface]:
    """The plane through each surface's predicted tool points, ``robot`` fixed.

    A total-least-squares fit per label: the normal is the singular vector of the centred
    points' scatter matrix with the smallest singular value (all labels in one batched SVD),
    oriented so that its largest component is positive; ``d = normal · centroid``.

    Parameters
    ----------
    robot : SerialChain
        The robot model, held fixed (lengths mm, angles rad).
    obs : PlaneContactObservations
        Contact poses, joint angles of shape (n_rows, n_joints) — rad.

    Returns
    -------
    dict of str to ContactSurface
        By label, in order of first appearance: unit normal (base frame), ``d`` (mm), the
        reference axis (the base axis closest to the normal) and the row count.

    Raises
    ------
    InputError
        Joint-count mismatch, or a surface with fewer than three contact rows or whose
        points lie on a line.
    """
    if obs.n_joints != robot.n_joints:
        raise InputError(
            f"the robot has {robot.n_joints} joints, the observations {obs.n_joints}",
            source=obs.source,
        )
    labels, inverse = surface_index(obs)
    p = tcp_position(robot, obs.q)
    count = np.bincount(inverse, minlength=len(labels))
    centre = (
        np.stack([np.bincount(inverse, p[:, i], minlength=len(labels)) for i in range(3)], axis=1)
        / count[:, None]
    )
    c = p - centre[inverse]
    scatter = np.zeros((len(labels), 3, 3))
    np.add.at(scatter, inverse, c[:, :, None] * c[:, None, :])
    _, s2, vt = np.linalg.svd(scatter)  # s2: squared singular values of the centred points
    s = np.sqrt(np.maximum(s2, 0.0))
    bad = (count < 3) | ~(s[:, 1] > _MIN_SURFACE_SPREAD * np.maximum(s[:, 0], 1.0))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        n = int(count[k])
        raise InputError(
            f"surface '{labels[k]}': expected at least 3 contact points spanning a plane, got "
            f"{n} point{'s' if n != 1 else ''}" + (" on a line" if n >= 3 else ""),
            source=obs.source,
            column="surface",
        )
    normal = vt[:, 2, :]
    axis = np.argmax(np.abs(normal), axis=1)
    normal = normal * np.sign(normal[np.arange(len(labels)), axis])[:, None]
    d = np.einsum("li,li->l", normal, centre)
    return {
        label: ContactSurface(normal[k].copy(), float(d[k]), AXES[int(axis[k])], int(count[k]))
        for k, label in enumerate(labels)
    }
