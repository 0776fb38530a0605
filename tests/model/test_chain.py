"""SerialChain: immutability, parameter names and vectors, validation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robocal.errors import InputError, RobotModelError
from robocal.model import SerialChain, builtin_robot, parse_parameter_name
from robocal.model.robots import builtin_robot_names
from robocal.model.rotations import matrix_rpy, rpy_matrix


def test_irb120_is_table_1():
    c = builtin_robot("irb120")
    np.testing.assert_allclose(c.d, [290, 0, 0, 302, 0, 224])
    np.testing.assert_allclose(c.a, [0, 270, 70, 0, 0, 0])
    np.testing.assert_allclose(np.degrees(c.alpha), [-90, 0, -90, -90, 90, 0])
    np.testing.assert_allclose(np.degrees(c.theta), [0, -90, 0, 180, 0, 0])
    assert c.convention == "dh"
    assert "Table 1" in c.source


def test_chain_is_immutable():
    c = builtin_robot("irb120")
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.name = "x"  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        c.d[0] = 1.0


def test_parameter_vector_follows_names():
    c = builtin_robot("puma560").with_parameters({"tool_z": 50.0})
    vec = c.parameter_vector()
    assert len(vec) == len(c.parameter_names) == 4 * 6 + 3
    for name, value in zip(c.parameter_names, vec, strict=True):
        assert c.get(name) == value
    assert c.parameter_names[:5] == ("theta1", "d1", "a1", "alpha1", "theta2")


def test_with_parameters_returns_new_chain():
    c = builtin_robot("irb120")
    c2 = c.shifted({"d1": 0.5, "alpha2": 0.01})
    assert c.d[0] == 290.0
    assert c2.d[0] == 290.5
    assert c2.alpha[1] == pytest.approx(0.01)
    assert c2.name == c.name


@pytest.mark.parametrize("name", builtin_robot_names())
def test_builtins_have_sources_and_limits(name):
    c = builtin_robot(name)
    assert c.source
    assert np.all(c.qmin < c.qmax)


def test_length_group_excludes_zero_lengths():
    c = builtin_robot("ur5")
    assert c.length_names == ("d1", "a2", "a3", "d4", "d5", "d6")
    assert builtin_robot("irb120").with_parameters({"tool_z": 10}).length_names[-1] == "tool_z"


@pytest.mark.parametrize(
    ("name", "kind", "index"),
    [("theta1", "theta", 0), ("d6", "d", 5), ("alpha3", "alpha", 2), ("tool_y", "tool", 1)],
)
def test_parse_parameter_name(name, kind, index):
    assert parse_parameter_name(name, 6) == (kind, index)


@pytest.mark.parametrize(
    ("name", "kind", "index"),
    [("beta2", "beta", 1), ("base_z", "base", 2), ("base_rx", "base_rot", 0)],
)
def test_parse_extended_parameter_names(name, kind, index):
    assert parse_parameter_name(name, 6) == (kind, index)


@pytest.mark.parametrize("name", ["d0", "d7", "theta", "beta7", "tool_w", "D1", "a01", "base_w"])
def test_bad_parameter_names(name):
    with pytest.raises(InputError, match=f"unknown parameter '{name}'"):
        parse_parameter_name(name, 6)


def test_invalid_chains_are_refused():
    with pytest.raises(RobotModelError, match="shape"):
        SerialChain(theta=[0, 0], d=[0], a=[0, 0], alpha=[0, 0])
    with pytest.raises(RobotModelError, match="min"):
        SerialChain(theta=[0], d=[0], a=[0], alpha=[0], qmin=[1.0], qmax=[0.0])
    with pytest.raises(RobotModelError, match="finite"):
        SerialChain(theta=[0], d=[np.nan], a=[0], alpha=[0])
    with pytest.raises(RobotModelError, match="convention"):
        SerialChain(theta=[0], d=[0], a=[0], alpha=[0], convention="foo")  # type: ignore[arg-type]
    with pytest.raises(RobotModelError, match="at least one joint"):
        SerialChain(theta=[], d=[], a=[], alpha=[])


def test_within_limits(rng):
    c = builtin_robot("irb120")
    q = c.random_joints(100, rng)
    assert c.within_limits(q).all()
    q[3, 2] = np.radians(75.0)  # joint 3 max is 70°
    assert not c.within_limits(q)[3]
    assert c.within_limits(q).sum() == 99


def test_base_and_beta_default_to_plain_dh():
    c = builtin_robot("irb120")
    np.testing.assert_array_equal(c.base, np.eye(4))
    np.testing.assert_array_equal(c.beta, np.zeros(6))
    assert c.beta_joints == (1,)  # joints 2–3 of the IRB 120 are parallel
    assert builtin_robot("irb120-mdh").beta_joints == (2,)  # the same pair, Craig's rows
    assert builtin_robot("ur5").beta_joints == (1, 2)


def test_rpy_round_trip_and_convention():

    roll, pitch, yaw = 0.3, -0.2, 1.1
    r = rpy_matrix(roll, pitch, yaw)

    def axis_rot(k, t):
        c, s = np.cos(t), np.sin(t)
        m = {
            0: [[1, 0, 0], [0, c, -s], [0, s, c]],
            1: [[c, 0, s], [0, 1, 0], [-s, 0, c]],
            2: [[c, -s, 0], [s, c, 0], [0, 0, 1]],
        }[k]
        return np.array(m)

    np.testing.assert_allclose(r, axis_rot(2, yaw) @ axis_rot(1, pitch) @ axis_rot(0, roll))
    np.testing.assert_allclose(matrix_rpy(r), (roll, pitch, yaw))


def test_base_parameters_get_set_and_shift():
    c = builtin_robot("irb120").with_parameters({"base_x": 10.0, "base_rz": 0.5})
    assert c.get("base_x") == 10.0
    assert c.get("base_rz") == pytest.approx(0.5)
    np.testing.assert_allclose(c.base[:3, :3] @ [1, 0, 0], [np.cos(0.5), np.sin(0.5), 0])
    # shifting a base rotation composes it on the left (world axes, about the base origin)
    s = c.shifted({"base_rx": 0.1})
    rx = np.array([[1, 0, 0], [0, np.cos(0.1), -np.sin(0.1)], [0, np.sin(0.1), np.cos(0.1)]])
    np.testing.assert_allclose(s.base[:3, :3], rx @ c.base[:3, :3], atol=1e-15)
    np.testing.assert_array_equal(s.base[:3, 3], c.base[:3, 3])
    assert s.renamed("x").base is not None
    np.testing.assert_array_equal(s.renamed("x").base, s.base)


def test_bad_base_is_refused():
    with pytest.raises(RobotModelError, match="rigid transform"):
        builtin_robot("irb120").with_base(np.diag([2.0, 1.0, 1.0, 1.0]))
    with pytest.raises(RobotModelError, match="shape"):
        builtin_robot("irb120").with_base(np.eye(3))
