"""Forward kinematics, the eq. (6) regressor and the parameter Jacobian."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given

from robocal.errors import InputError
from robocal.model import (
    all_length_names,
    builtin_robot,
    builtin_robot_names,
    forward_kinematics,
    joint_frames,
    length_regressor,
    position_jacobian,
    tcp_position,
)
from robocal.model.rotations import rpy_matrix
from tests.strategies import chains, seeds

L1, L2, L3, L4, L5 = 290.0, 270.0, 70.0, 302.0, 224.0  # Table 1, L5 = l5 + lh


def paper_terms(q):
    q1, q2, q3, q4, q5 = q[:, :5].T
    s1, c1, s2, c2 = np.sin(q1), np.cos(q1), np.sin(q2), np.cos(q2)
    s23, c23 = np.sin(q2 + q3), np.cos(q2 + q3)
    s4, c4, s5, c5 = np.sin(q4), np.cos(q4), np.sin(q5), np.cos(q5)
    return s1, c1, s2, c2, s23, c23, s4, c4, s5, c5


def irb120_closed_form(q):
    """Eqs. (3)–(5) with the typos corrected (derived by hand from eq. (1) and Table 1)."""
    s1, c1, s2, c2, s23, c23, s4, c4, s5, c5 = paper_terms(q)
    arm = L4 * c23 + L2 * s2 + L3 * s23
    px = c1 * arm - L5 * (s1 * s4 * s5 + c1 * (s23 * c4 * s5 - c23 * c5))
    py = s1 * arm - L5 * (s5 * (s1 * c4 * s23 - c1 * s4) - s1 * c23 * c5)
    pz = L1 + L2 * c2 + L3 * c23 - L4 * s23 - L5 * (s23 * c5 + c23 * c4 * s5)
    return np.column_stack([px, py, pz])


def irb120_paper_regressor(q):
    """The paper's listed entries p_xl1 … p_zl5 (columns l1, l2, l3, l4, l5 + lh)."""
    s1, c1, s2, c2, s23, c23, s4, c4, s5, c5 = paper_terms(q)
    zero, one = np.zeros_like(s1), np.ones_like(s1)
    x = [zero, c1 * s2, c1 * s23, c1 * c23, c1 * (c23 * c5 - c4 * s5 * s23) - s1 * s4 * s5]
    y = [zero, s1 * s2, s1 * s23, s1 * c23, s1 * c23 * c5 + s5 * (c1 * s4 - s1 * c4 * s23)]
    z = [one, c2, c23, -s23, -s23 * c5 - c23 * c4 * s5]
    return np.stack([np.column_stack(x), np.column_stack(y), np.column_stack(z)], axis=1)


@pytest.fixture
def irb120_poses(rng):
    return builtin_robot("irb120").random_joints(2000, rng)


def test_irb120_home_is_526_0_630():
    p = tcp_position(builtin_robot("irb120"), np.zeros(6))
    np.testing.assert_allclose(p, [[526.0, 0.0, 630.0]], atol=1e-12)


def test_irb120_matches_corrected_closed_form(irb120_poses):
    p = tcp_position(builtin_robot("irb120"), irb120_poses)
    np.testing.assert_allclose(p, irb120_closed_form(irb120_poses), rtol=0, atol=1e-9)


def test_irb120_regressor_matches_paper_entries(irb120_poses):
    chain = builtin_robot("irb120")
    a = length_regressor(chain, irb120_poses, chain.length_names)
    assert chain.length_names == ("d1", "a2", "a3", "d4", "d6")
    np.testing.assert_allclose(a, irb120_paper_regressor(irb120_poses), rtol=0, atol=1e-12)
    # eq. (6): p = A · [l1, l2, l3, l4, l5 + lh]
    np.testing.assert_allclose(
        a @ [L1, L2, L3, L4, L5], tcp_position(chain, irb120_poses), rtol=0, atol=1e-9
    )


def test_standard_and_modified_dh_irb120_agree(irb120_poses):
    dh = forward_kinematics(builtin_robot("irb120"), irb120_poses)
    mdh = forward_kinematics(builtin_robot("irb120-mdh"), irb120_poses)
    np.testing.assert_allclose(dh, mdh, rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", builtin_robot_names())
def test_fast_fk_matches_chained_matrices(name, rng):
    chain = builtin_robot(name).with_parameters({"tool_x": 12.0, "tool_y": -7.0, "tool_z": 40.0})
    q = chain.random_joints(500, rng)
    np.testing.assert_allclose(
        forward_kinematics(chain, q), joint_frames(chain, q)[:, -1], rtol=0, atol=1e-9
    )


@given(chain=chains(), seed=seeds)
def test_fast_fk_matches_chained_matrices_random_chains(chain, seed):
    q = chain.random_joints(20, np.random.default_rng(seed))
    np.testing.assert_allclose(
        forward_kinematics(chain, q), joint_frames(chain, q)[:, -1], rtol=0, atol=1e-8
    )


@given(chain=chains(), seed=seeds)
def test_position_is_exactly_linear_in_lengths(chain, seed):
    q = chain.random_joints(20, np.random.default_rng(seed))
    names = all_length_names(chain)
    lengths = np.array([chain.get(n) for n in names])
    np.testing.assert_allclose(
        length_regressor(chain, q) @ lengths, tcp_position(chain, q), rtol=0, atol=1e-8
    )


@given(chain=chains(max_joints=6), seed=seeds)
def test_rotation_part_is_orthonormal(chain, seed):
    t = forward_kinematics(chain, chain.random_joints(10, np.random.default_rng(seed)))
    r = t[:, :3, :3]
    np.testing.assert_allclose(
        r @ np.swapaxes(r, 1, 2), np.broadcast_to(np.eye(3), r.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)


def _central_difference(chain, q, names, h):
    cols = []
    for name in names:
        v = chain.get(name)
        plus = tcp_position(chain.with_parameters({name: v + h}), q)
        minus = tcp_position(chain.with_parameters({name: v - h}), q)
        cols.append((plus - minus) / (2 * h))
    return np.stack(cols, axis=2)


@pytest.mark.parametrize("name", builtin_robot_names())
def test_analytic_jacobian_matches_central_differences(name, rng):
    chain = builtin_robot(name).with_parameters({"tool_x": 15.0, "tool_y": 25.0, "tool_z": 35.0})
    q = chain.random_joints(100, rng)
    analytic = position_jacobian(chain, q)
    numeric = _central_difference(chain, q, chain.parameter_names, 1e-5)
    # central differences: truncation O(h²·p'''), rounding O(eps·|p|/h) ≈ 1e-8
    np.testing.assert_allclose(analytic, numeric, rtol=0, atol=1e-6)


@given(chain=chains(max_joints=5), seed=seeds)
def test_analytic_jacobian_matches_central_differences_random_chains(chain, seed):
    q = chain.random_joints(5, np.random.default_rng(seed))
    analytic = position_jacobian(chain, q)
    numeric = _central_difference(chain, q, chain.parameter_names, 1e-5)
    np.testing.assert_allclose(analytic, numeric, rtol=0, atol=1e-5)


def test_jacobian_length_columns_equal_regressor(irb120_poses):
    chain = builtin_robot("irb120")
    np.testing.assert_array_equal(
        position_jacobian(chain, irb120_poses, ["d1", "a3", "tool_z"]),
        length_regressor(chain, irb120_poses, ["d1", "a3", "tool_z"]),
    )


def test_single_pose_is_promoted():
    chain = builtin_robot("ur5")
    assert forward_kinematics(chain, np.zeros(6)).shape == (1, 4, 4)
    # UR5 at q = 0: x = a2 + a3, y = −(d4 + d6), z = d1 − d5 (published table)
    np.testing.assert_allclose(
        tcp_position(chain, np.zeros(6)), [[-817.25, -191.45, -5.491]], atol=1e-9
    )


def test_puma560_zero_pose_matches_corke():
    # Corke's toolbox: p560.fkine(qz) translation (0.4521, -0.1500, 0.4318) m
    p = tcp_position(builtin_robot("puma560"), np.zeros(6))
    np.testing.assert_allclose(p, [[452.12, -150.05, 431.8]], atol=1e-9)


@pytest.mark.parametrize(
    ("q", "message"),
    [
        (np.zeros((3, 5)), "shape (n_poses, 6)"),
        (np.array([[0, 0, np.nan, 0, 0, 0]]), "finite"),
        (np.zeros((2, 2, 6)), "shape"),
    ],
)
def test_bad_joint_arrays_are_refused(q, message):
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        tcp_position(builtin_robot("irb120"), q)


def test_regressor_refuses_angles_and_duplicates():
    chain = builtin_robot("irb120")
    with pytest.raises(InputError, match="'theta2' is an angle"):
        length_regressor(chain, np.zeros(6), ["d1", "theta2"])
    with pytest.raises(InputError, match="unique"):
        position_jacobian(chain, np.zeros(6), ["d1", "d1"])
    with pytest.raises(InputError, match="unknown parameter 'd7'"):
        position_jacobian(chain, np.zeros(6), ["d7"])


def _with_base_and_beta(chain, rng):
    base = np.eye(4)
    base[:3, :3] = rpy_matrix(*rng.uniform(-np.pi, np.pi, 3))
    base[:3, 3] = rng.uniform(-500, 500, 3)
    beta = rng.uniform(-0.2, 0.2, chain.n_joints)
    return chain.with_base(base).with_parameters({f"beta{i + 1}": b for i, b in enumerate(beta)})


@given(chain=chains(), seed=seeds)
def test_base_and_beta_fast_fk_matches_chained_matrices(chain, seed):
    rng = np.random.default_rng(seed)
    chain = _with_base_and_beta(chain, rng)
    q = chain.random_joints(10, rng)
    frames = joint_frames(chain, q)
    np.testing.assert_allclose(frames[:, 0], np.broadcast_to(chain.base, (10, 4, 4)))
    np.testing.assert_allclose(forward_kinematics(chain, q), frames[:, -1], rtol=0, atol=1e-8)


@given(chain=chains(), seed=seeds)
def test_base_applies_as_a_rigid_transform(chain, seed):
    rng = np.random.default_rng(seed)
    moved = _with_base_and_beta(chain, rng)
    plain = moved.with_base(np.eye(4))
    q = chain.random_joints(10, rng)
    r, t = moved.base[:3, :3], moved.base[:3, 3]
    np.testing.assert_allclose(
        tcp_position(moved, q), tcp_position(plain, q) @ r.T + t, rtol=0, atol=1e-8
    )
    # still linear in the lengths, plus the base translation
    lengths = np.array([moved.get(n) for n in all_length_names(moved)])
    np.testing.assert_allclose(
        length_regressor(moved, q) @ lengths + t, tcp_position(moved, q), rtol=0, atol=1e-8
    )
    with_base_cols = length_regressor(
        moved, q, [*all_length_names(moved), "base_x", "base_y", "base_z"]
    )
    np.testing.assert_allclose(
        with_base_cols @ np.concatenate([lengths, t]), tcp_position(moved, q), atol=1e-8
    )


@given(chain=chains(max_joints=5), seed=seeds)
def test_extended_jacobian_matches_central_differences(chain, seed):
    rng = np.random.default_rng(seed)
    chain = _with_base_and_beta(chain, rng)
    q = chain.random_joints(5, rng)
    names = chain.all_parameter_names
    np.testing.assert_allclose(
        position_jacobian(chain, q, names),
        _central_difference(chain, q, names, 1e-5),
        rtol=0,
        atol=2e-5,
    )


def test_beta_tilts_the_next_axis_about_y():
    """IRB 120: beta2 rotates frame 2 about its y axis — an independent check by hand."""
    chain = builtin_robot("irb120")
    beta = np.radians(0.05)
    tilted = chain.with_parameters({"beta2": beta})
    q = np.zeros((1, 6))
    f0, f1 = joint_frames(chain, q)[0], joint_frames(tilted, q)[0]
    np.testing.assert_allclose(f1[:2], f0[:2], atol=1e-12)  # frames 0, 1 unchanged
    ry = np.array([[np.cos(beta), 0, np.sin(beta)], [0, 1, 0], [-np.sin(beta), 0, np.cos(beta)]])
    np.testing.assert_allclose(f1[2, :3, :3], f0[2, :3, :3] @ ry, atol=1e-15)
    np.testing.assert_allclose(f1[2, :3, 3], f0[2, :3, 3], atol=1e-12)
