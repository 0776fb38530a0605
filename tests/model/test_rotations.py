"""robocal.model.rotations: fixed-axis roll-pitch-yaw, seeded round trips (public API)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robocal.model.rotations import matrix_rpy, rpy_matrix


def _axis(k: int, t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array(
        {
            0: [[1, 0, 0], [0, c, -s], [0, s, c]],
            1: [[c, 0, s], [0, 1, 0], [-s, 0, c]],
            2: [[c, -s, 0], [s, c, 0], [0, 0, 1]],
        }[k]
    )


def test_convention_is_fixed_axis_xyz() -> None:
    rng = np.random.default_rng(0)
    for roll, pitch, yaw in rng.uniform(-math.pi, math.pi, (50, 3)):
        np.testing.assert_allclose(
            rpy_matrix(roll, pitch, yaw),
            _axis(2, yaw) @ _axis(1, pitch) @ _axis(0, roll),
            atol=1e-15,
        )


def test_random_angles_round_trip_to_the_same_angles() -> None:
    rng = np.random.default_rng(1)
    angles = rng.uniform(
        [-math.pi, -math.pi / 2, -math.pi], [math.pi, math.pi / 2, math.pi], (500, 3)
    )
    for rpy in angles:
        back = matrix_rpy(rpy_matrix(*rpy))
        np.testing.assert_allclose(back, rpy, atol=1e-12)
        np.testing.assert_allclose(rpy_matrix(*back), rpy_matrix(*rpy), atol=2e-15)


@pytest.mark.parametrize("pitch", [math.pi / 2, -math.pi / 2])
def test_gimbal_lock_round_trips_to_the_same_matrix(pitch: float) -> None:
    """At pitch ±90° only yaw ∓ roll is defined: the angles differ, the matrix does not."""
    rng = np.random.default_rng(2)
    near = [pitch, pitch - math.copysign(1e-8, pitch), pitch - math.copysign(1e-5, pitch)]
    for p in near:
        for roll, yaw in rng.uniform(-3.0, 3.0, (50, 2)):
            m = rpy_matrix(roll, p, yaw)
            back = matrix_rpy(m)
            assert -math.pi / 2 <= back[1] <= math.pi / 2
            np.testing.assert_allclose(rpy_matrix(*back), m, atol=2e-15)
            assert back[1] == pytest.approx(p, abs=1e-7)


@pytest.mark.parametrize("pitch", [math.pi / 2, -math.pi / 2])
def test_exact_gimbal_lock_puts_the_rotation_in_yaw(pitch: float) -> None:
    sp = round(math.sin(pitch))
    m = np.array(
        [
            [0.0, -math.sin(0.4), sp * math.cos(0.4)],
            [0.0, math.cos(0.4), sp * math.sin(0.4)],
            [-sp, 0.0, 0.0],
        ]
    )
    roll, p, yaw = matrix_rpy(m)
    assert roll == 0.0
    assert p == pytest.approx(pitch, abs=1e-15)
    assert yaw == pytest.approx(0.4, abs=1e-15)
    np.testing.assert_allclose(rpy_matrix(roll, p, yaw), m, atol=1e-15)
