"""Validation metrics (INTERFACE.md METRICS) against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from robocal.errors import InputError
from robocal.model import builtin_robot
from robocal.observations import Observations
from robocal.validate import compare_models, metrics


def test_metrics_by_hand():
    robot = builtin_robot("irb120")  # q = 0 → (526, 0, 630)
    obs = Observations(
        q=np.zeros((2, 6)),
        position=[[527.0, np.nan, 628.0], [526.0, 3.0, 634.0]],
    )
    m = metrics(robot, obs)
    # errors (pred − meas): row 1 (−1, ·, 2), row 2 (0, −3, −4)
    assert m["rms"] == pytest.approx(np.sqrt((1 + 4 + 0 + 9 + 16) / 5))
    assert m["mean_abs"] == pytest.approx({"x": 0.5, "y": 3.0, "z": 3.0})
    assert m["max_abs"] == pytest.approx({"x": 1.0, "y": 3.0, "z": 4.0})
    assert m["mean_3d"] == pytest.approx(5.0)
    assert m["max_3d"] == pytest.approx(5.0)
    rel1 = np.sqrt(5) / np.hypot(527, 628)
    rel2 = 5 / np.linalg.norm([526, 3, 634])
    assert m["relative_error_percent"] == pytest.approx(100 * (rel1 + rel2) / 2)
    assert m["n_equations"] == 5


def test_planar_only_has_no_3d_figures():
    obs = Observations(q=np.zeros((1, 6)), position=[[520.0, np.nan, 630.0]])
    m = metrics(builtin_robot("irb120"), obs)
    assert m["mean_3d"] is None
    assert m["max_3d"] is None
    assert set(m["mean_abs"]) == {"x", "z"}


def test_compare_models_side_by_side():
    nominal = builtin_robot("irb120")
    true = nominal.shifted({"d1": 1.0})
    obs = Observations(q=np.zeros((1, 6)), position=[[526.0, 0.0, 631.0]])
    report = compare_models(nominal, true, obs)
    assert report["nominal"]["rms"] == pytest.approx(np.sqrt(1 / 3))
    assert report["calibrated"]["rms"] == pytest.approx(0.0, abs=1e-12)
    assert compare_models(nominal, None, obs)["calibrated"] is None


def test_joint_count_mismatch():
    with pytest.raises(InputError, match="6 joints, the observations 5"):
        metrics(builtin_robot("irb120"), Observations(np.zeros((1, 5)), [[1.0, 2.0, 3.0]]))
