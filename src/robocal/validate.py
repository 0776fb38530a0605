"""Validation metrics: how well a robot model predicts measured positions.

METRICS (INTERFACE.md): ``rms`` over all measured coordinates; ``mean_abs`` and ``max_abs``
per measured axis; ``mean_3d`` and ``max_3d`` over rows that measure all three coordinates;
``relative_error_percent`` — the mean over rows of ‖p_pred − p_meas‖ / ‖p_meas‖ × 100, both
norms over the row's measured coordinates (eq. (8) with the subtraction it omits as printed).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from robocal.errors import InputError
from robocal.model.chain import SerialChain
from robocal.model.kinematics import tcp_position
from robocal.observations import AXES, Observations

__all__ = ["compare_models", "metrics", "prediction_errors"]


def prediction_errors(robot: SerialChain, obs: Observations) -> NDArray[np.float64]:
    """Predicted minus measured position.

    Returns
    -------
    ndarray of shape (n_rows, 3)
        mm; NaN where the coordinate was not measured.
    """
    if obs.n_joints != robot.n_joints:
        raise InputError(
            f"the robot has {robot.n_joints} joints, the observations {obs.n_joints}",
            source=obs.source,
        )
    return tcp_position(robot, obs.q) - obs.position


def metrics(robot: SerialChain, obs: Observations) -> dict[str, Any]:
    """The METRICS object of INTERFACE.md for one model on one observation set."""
    err = prediction_errors(robot, obs)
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
    nominal: SerialChain, calibrated: SerialChain | None, obs: Observations
) -> dict[str, Any]:
    """VALIDATION.json: ``{"nominal": METRICS, "calibrated": METRICS or None}``."""
    return {
        "nominal": metrics(nominal, obs),
        "calibrated": None if calibrated is None else metrics(calibrated, obs),
    }
