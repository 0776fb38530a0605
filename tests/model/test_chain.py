"""SerialChain: immutability, parameter names and vectors, validation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robocal.errors import InputError, RobotModelError
from robocal.model import SerialChain, builtin_robot, parse_parameter_name
from robocal.model.robots import builtin_robot_names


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


@pytest.mark.parametrize("name", ["d0", "d7", "theta", "beta2", "tool_w", "D1", "a01"])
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
