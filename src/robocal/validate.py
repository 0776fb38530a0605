"""Validation metrics: how well a robot model predicts measured positions or distances.

METRICS (INTERFACE.md): ``rms`` over all measured coordinates; ``mean_abs`` and ``max_abs``
per measured axis; ``mean_3d`` and ``max_3d`` over rows that measure all three coordinates;
``relative_error_percent`` — the mean over rows of ‖p_pred − p_meas‖ / ‖p_meas‖ × 100, both
norms over the row's measured coordinates (eq. (8) with the subtraction it omits as printed).

For distance observations the same keys hold the distance residuals: ``rms``,
``mean_abs``/``max_abs`` under the key ``distance``, ``relative_error_percent`` the mean of
|error| / distance × 100, ``mean_3d``/``max_3d`` null; the pivot and offset used are added.

Planar rows are compared through the plane registration of their label when one is given
(a calibration's estimated registration); otherwise the prediction is used as is.

:func:`cross_validate` splits the rows into k folds (seeded), identifies on k − 1 and
validates on the held-out fold, nominal against calibrated.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robocal.errors import InputError
from robocal.identify.registration import PlaneRegistration, apply_registration
from robocal.model.chain import SerialChain
from robocal.model.kinematics import tcp_position
from robocal.observations import AXES, DistanceObservations, Observations

__all__ = [
    "compare_distance_models",
    "compare_models",
    "cross_validate",
    "distance_metrics",
    "fit_pivot",
    "metrics",
    "prediction_errors",
]


def _check_joints(robot: SerialChain, obs: Observations | DistanceObservations) -> None:
    if obs.n_joints != robot.n_joints:
        raise InputError(
            f"the robot has {robot.n_joints} joints, the observations {obs.n_joints}",
            source=obs.source,
        )


def prediction_errors(
    robot: SerialChain,
    obs: Observations,
    registration: Mapping[str, PlaneRegistration] | None = None,
) -> NDArray[np.float64]:
    """Predicted minus measured position.

    Parameters
    ----------
    robot : SerialChain
    obs : Observations
    registration : mapping of str to PlaneRegistration, optional
        Registration per plane label, applied to that label's planar rows.

    Returns
    -------
    ndarray of shape (n_rows, 3)
        mm; NaN where the coordinate was not measured.
    """
    _check_joints(robot, obs)
    pred = tcp_position(robot, obs.q)
    for label, reg in (registration or {}).items():
        rows = obs.plane == label
        axes = obs.plane_axes(label) if rows.any() else ()
        if len(axes) == 2:
            pred[rows] = apply_registration(pred[rows], (axes[0], axes[1]), reg)
    return pred - obs.position


def metrics(
    robot: SerialChain,
    obs: Observations,
    registration: Mapping[str, PlaneRegistration] | None = None,
) -> dict[str, Any]:
    """The METRICS object of INTERFACE.md for one model on one observation set.

    Parameters
    ----------
    robot : SerialChain
        The model scored (lengths mm, angles rad).
    obs : Observations
        Measured positions (mm) at joint angles ``obs.q`` of shape (n_rows, n_joints), rad.
    registration : mapping of str to PlaneRegistration, optional
        Registration per plane label, applied to that label's planar predictions.

    Returns
    -------
    dict
        ``rms`` (mm, over all measured coordinates), ``mean_abs`` and ``max_abs`` (mm, per
        measured axis), ``mean_3d`` and ``max_3d`` (mm, rows measuring all three coordinates;
        None when there are none), ``relative_error_percent`` (%, None when no row has a
        non-zero measured norm), ``n_rows`` and ``n_equations``.
    """
    err = prediction_errors(robot, obs, registration)
    mask = obs.measured
    abs_err = np.abs(err)
    axes = [i for i in range(3) if mask[:, i].any()]
    full = mask.all(axis=1)
    norm_err = np.sqrt(np.nansum(err**2, axis=1))
    norm_meas = np.sqrt(np.nansum(obs.position**2, axis=1))
    ok = norm_meas > 0
    return {
        "rms": float(np.sqrt(np.mean(err[mask] ** 2))),
        "mean_abs": {AXES[i]: float(np.mean(abs_err[mask[:, i], i])) for i in axes},
        "max_abs": {AXES[i]: float(np.max(abs_err[mask[:, i], i])) for i in axes},
        "mean_3d": float(np.mean(norm_err[full])) if full.any() else None,
        "max_3d": float(np.max(norm_err[full])) if full.any() else None,
        "relative_error_percent": (
            float(np.mean(norm_err[ok] / norm_meas[ok]) * 100) if ok.any() else None
        ),
        "n_rows": obs.n_rows,
        "n_equations": obs.n_equations,
    }


def compare_models(
    nominal: SerialChain,
    calibrated: SerialChain | None,
    obs: Observations,
    registration: Mapping[str, PlaneRegistration] | None = None,
) -> dict[str, Any]:
    """VALIDATION.json: ``{"nominal": METRICS, "calibrated": METRICS or None}``.

    ``registration`` (the calibration's) applies to the calibrated model only.

    Parameters
    ----------
    nominal : SerialChain
        The nominal robot (lengths mm, angles rad).
    calibrated : SerialChain or None
        The calibrated robot; None scores the nominal one only.
    obs : Observations
        Validation positions (mm) at joint angles of shape (n_rows, n_joints), rad.
    registration : mapping of str to PlaneRegistration, optional
        The calibration's registration per plane label.

    Returns
    -------
    dict
        ``{"nominal": METRICS, "calibrated": METRICS or None}`` (see :func:`metrics`).
    """
    return {
        "nominal": metrics(nominal, obs),
        "calibrated": None if calibrated is None else metrics(calibrated, obs, registration),
    }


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
    from robocal.identify.nonlinear import identify

    result = identify(robot, obs, "pivot_x,pivot_y,pivot_z,distance_offset")
    if result.pivot is None or result.distance_offset is None:  # pragma: no cover - by design
        raise RuntimeError("internal: the pivot fit returned no pivot")
    return result.pivot, result.distance_offset


def distance_metrics(
    robot: SerialChain,
    obs: DistanceObservations,
    pivot: ArrayLike | None = None,
    offset: float | None = None,
) -> dict[str, Any]:
    """METRICS over distance residuals (predicted − measured).

    Parameters
    ----------
    robot : SerialChain
    obs : DistanceObservations
    pivot : array_like of shape (3,), optional
        mm; with ``offset``. When either is missing both are fitted to ``obs``.
    offset : float, optional
        mm.

    Returns
    -------
    dict
        METRICS over the distance residuals (mm; see the module docstring) plus ``pivot``
        (mm, 3 floats), ``distance_offset`` (mm) and ``pivot_from``.
    """
    _check_joints(robot, obs)
    fitted = pivot is None or offset is None
    if fitted:
        pivot, offset = fit_pivot(robot, obs)
    c = np.asarray(pivot, dtype=np.float64)
    pred = np.linalg.norm(tcp_position(robot, obs.q) - c, axis=1) + float(offset)  # type: ignore[arg-type]
    err = pred - obs.distance
    abs_err = np.abs(err)
    ok = np.abs(obs.distance) > 0
    return {
        "rms": float(np.sqrt(np.mean(err**2))),
        "mean_abs": {"distance": float(np.mean(abs_err))},
        "max_abs": {"distance": float(np.max(abs_err))},
        "mean_3d": None,
        "max_3d": None,
        "relative_error_percent": (
            float(np.mean(abs_err[ok] / np.abs(obs.distance[ok])) * 100) if ok.any() else None
        ),
        "n_rows": obs.n_rows,
        "n_equations": obs.n_equations,
        "pivot": [float(v) for v in c],
        "distance_offset": float(offset),  # type: ignore[arg-type]
        "pivot_from": "validation file" if fitted else "calibration",
    }


def compare_distance_models(
    nominal: SerialChain,
    calibrated: SerialChain | None,
    obs: DistanceObservations,
    pivot: ArrayLike | None = None,
    offset: float | None = None,
) -> dict[str, Any]:
    """VALIDATION.json for distances: nominal with pivot and offset fitted to ``obs``,
    calibrated with the calibration's ``pivot`` and ``offset`` (fitted too if not given).

    Parameters
    ----------
    nominal : SerialChain
        The nominal robot (lengths mm, angles rad).
    calibrated : SerialChain or None
        The calibrated robot; None scores the nominal one only.
    obs : DistanceObservations
        Validation distances (mm) at joint angles of shape (n_rows, n_joints), rad.
    pivot : array_like of shape (3,), optional
        The calibration's pivot — mm, robot base frame.
    offset : float, optional
        The calibration's distance offset — mm.

    Returns
    -------
    dict
        ``{"nominal": METRICS, "calibrated": METRICS or None}`` (see
        :func:`distance_metrics`).
    """
    return {
        "nominal": distance_metrics(nominal, obs),
        "calibrated": None
        if calibrated is None
        else distance_metrics(calibrated, obs, pivot, offset),
    }


def _summary(values: Sequence[float]) -> dict[str, float]:
    arr = np.asarray(values, dtype=float)
    return {"mean": float(arr.mean()), "std": float(arr.std(ddof=1)) if arr.size > 1 else 0.0,
            "max": float(arr.max())}  # fmt: skip


def cross_validate(
    chain: SerialChain,
    observations: Observations | DistanceObservations,
    params: str | Sequence[str],
    k: int = 5,
    seed: int = 0,
    **identify_options: Any,
) -> dict[str, Any]:
    """k-fold cross-validation of an identification.

    Rows are shuffled with ``numpy.random.default_rng(seed)`` and split into ``k`` folds;
    each fold is held out once, the parameters are identified on the rest
    (:func:`robocal.identify.identify`, or eq. (7) for a lengths-only request on positions)
    and both models are scored on the held-out fold.

    Parameters
    ----------
    chain : SerialChain
        Nominal robot.
    observations : Observations or DistanceObservations
    params : str or sequence of str
    k : int
        Number of folds, 2 ≤ k ≤ n_rows.
    seed : int
    **identify_options
        Passed to :func:`robocal.identify.auto.identify_auto` (``loss``, ``strict``, ...):
        the same solver rule as ``robocal identify``.

    Returns
    -------
    dict
        ``{"k", "seed", "folds": [{"fold", "n_train", "n_test", "nominal": METRICS,
        "calibrated": METRICS, "fixed": [names]}], "summary": {"nominal": {"rms": {mean,
        std, max}}, "calibrated": {...}}}``.
    """
    from robocal.identify.auto import identify_auto

    n = observations.n_rows
    if not (isinstance(k, int) and 2 <= k <= n):
        raise InputError(f"--kfold: expected 2 ≤ K ≤ {n} (the number of rows), got {k}")
    order = np.random.default_rng(seed).permutation(n)
    folds = np.array_split(order, k)
    rows = []
    for f, test in enumerate(folds):
        train_mask = np.ones(n, dtype=bool)
        train_mask[test] = False
        train, held = observations.subset(train_mask), observations.subset(test)
        result = identify_auto(chain, train, params, **identify_options)
        if isinstance(held, DistanceObservations):
            nominal = distance_metrics(chain, held)
            calibrated = distance_metrics(result.robot, held, result.pivot, result.distance_offset)
        else:
            nominal = metrics(chain, held)
            calibrated = metrics(result.robot, held, result.registration)
        rows.append({
            "fold": f, "n_train": int(train_mask.sum()), "n_test": len(test),
            "nominal": nominal, "calibrated": calibrated,
            "fixed": [x.name for x in result.fixed],
        })  # fmt: skip
    return {
        "k": k,
        "seed": seed,
        "folds": rows,
        "summary": {
            m: {"rms": _summary([r[m]["rms"] for r in rows])} for m in ("nominal", "calibrated")
        },
    }
