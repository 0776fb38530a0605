"""Batched forward kinematics, the length regressor of eq. (6) and analytic parameter Jacobians.

Everything here is vectorised over poses: the only Python loop runs over the joints of the
chain. Internally the rotation of the current frame is kept as three column vectors of shape
``(3, n_poses)`` so that composing one joint is a handful of element-wise array operations
(no per-pose work and no generic 4 × 4 products).

Two facts make the identification linear (eq. (6)): for fixed joint angles, the position of
the tool point is ``p = Σ_k L_k u_k(q)`` — a sum over every length parameter (each ``d_i``,
``a_i`` and tool component) of the length times a unit direction that depends only on the
angles. :func:`length_regressor` returns those directions for any robot.

The base frame of the chain (``chain.base``) is applied from the start of the walk, so every
returned quantity is in the world (measurement) frame: ``p_world = R_b · p + t_b``. The
position stays linear in the lengths, ``p = Σ_k L_k u_k(q) + t_b``, where the base
translation components ``base_x|y|z`` are length columns too (unit directions ``e_x, e_y,
e_z``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robocal.errors import InputError
from robocal.model.chain import (
    LENGTH_KINDS,
    TOOL_NAMES,
    SerialChain,
    check_joint_angles,
    parse_parameter_name,
)
from robocal.model.rotations import rpy_matrix

__all__ = [
    "ChainWalk",
    "all_length_names",
    "base_rotation_axes",
    "forward_kinematics",
    "joint_frames",
    "length_regressor",
    "position_jacobian",
    "rpy_rotation_axes",
    "tcp_position",
    "walk_chain",
    "walk_jacobian",
]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ChainWalk:
    """Everything the kinematic quantities need, from one pass over the chain.

    Arrays use the *component-first* layout: a vector field over poses has shape
    ``(n_joints, 3, n_poses)`` (per joint) or ``(3, n_poses)``.

    Attributes
    ----------
    d_dir, a_dir : ndarray of shape (n_joints, 3, n_poses)
        Unit directions along which ``d_i`` and ``a_i`` translate, in the base frame.
    theta_axis, theta_point : ndarray of shape (n_joints, 3, n_poses)
        Axis (unit) and a point on it (mm) of the rotation by ``theta_i + q_i``.
    alpha_axis, alpha_point : ndarray of shape (n_joints, 3, n_poses)
        Axis (unit) and a point on it (mm) of the rotation by ``alpha_i``.
    beta_axis, beta_point : ndarray of shape (n_joints, 3, n_poses)
        Axis (unit) and a point on it (mm) of the Hayati rotation by ``beta_i``.
    rotation : ndarray of shape (3, 3, n_poses)
        Orientation of the last joint frame; ``rotation[:, j]`` is its j-th column.
    flange : ndarray of shape (3, n_poses)
        Origin of the last joint frame — mm.
    tcp : ndarray of shape (3, n_poses)
        Tool point — mm.
    """

    d_dir: Array
    a_dir: Array
    theta_axis: Array
    theta_point: Array
    alpha_axis: Array
    alpha_point: Array
    rotation: Array
    flange: Array
    tcp: Array
    beta_axis: Array
    beta_point: Array


def _rotate_about_z(x: Array, y: Array, c: Array, s: Array) -> tuple[Array, Array]:
    """Columns x, y of R · Rz(angle) given the columns of R (z is unchanged)."""
    return c * x + s * y, c * y - s * x


def walk_chain(chain: SerialChain, q: ArrayLike, *, record: bool = True) -> ChainWalk:
    """Compose the chain for many poses at once.

    Parameters
    ----------
    chain : SerialChain
    q : array_like of shape (n_poses, n_joints)
        Joint angles — radians.
    record : bool
        Keep the per-joint axes needed by the regressor and the Jacobian. ``False`` is
        faster when only the final frame is wanted.

    Returns
    -------
    ChainWalk
    """
    q = check_joint_angles(q, chain.n_joints)
    n_poses, n_joints = q.shape
    angles = (q + chain.theta).T  # (n_joints, n_poses)
    cos_t, sin_t = np.cos(angles), np.sin(angles)
    cos_a, sin_a = np.cos(chain.alpha), np.sin(chain.alpha)
    cos_b, sin_b = np.cos(chain.beta), np.sin(chain.beta)

    r_b, t_b = chain.base[:3, :3], chain.base[:3, 3]
    x = np.repeat(r_b[:, 0:1], n_poses, axis=1)
    y = np.repeat(r_b[:, 1:2], n_poses, axis=1)
    z = np.repeat(r_b[:, 2:3], n_poses, axis=1)
    p = np.repeat(t_b[:, np.newaxis], n_poses, axis=1)

    shape = (n_joints, 3, n_poses) if record else (0,)
    d_dir, a_dir = np.empty(shape), np.empty(shape)
    t_axis, t_point = np.empty(shape), np.empty(shape)
    al_axis, al_point = np.empty(shape), np.empty(shape)
    be_axis, be_point = np.empty(shape), np.empty(shape)

    dh = chain.convention == "dh"
    for i in range(n_joints):
        c, s, ca, sa = cos_t[i], sin_t[i], cos_a[i], sin_a[i]
        tilt = chain.beta[i] != 0.0
        if dh:  # Rz(theta) Tz(d) Tx(a) Rx(alpha) Ry(beta)
            if record:
                t_axis[i], t_point[i], d_dir[i] = z, p, z
            x, y = _rotate_about_z(x, y, c, s)
            p = p + chain.d[i] * z + chain.a[i] * x
            if record:
                a_dir[i], al_axis[i], al_point[i] = x, x, p
            y, z = ca * y + sa * z, ca * z - sa * y
            if record:
                be_axis[i], be_point[i] = y, p
            if tilt:
                x, z = cos_b[i] * x - sin_b[i] * z, sin_b[i] * x + cos_b[i] * z
        else:  # Rx(alpha) Tx(a) Ry(beta) Rz(theta) Tz(d)
            if record:
                al_axis[i], al_point[i], a_dir[i] = x, p, x
            y, z = ca * y + sa * z, ca * z - sa * y
            p = p + chain.a[i] * x
            if record:
                be_axis[i], be_point[i] = y, p
            if tilt:
                x, z = cos_b[i] * x - sin_b[i] * z, sin_b[i] * x + cos_b[i] * z
            if record:
                t_axis[i], t_point[i], d_dir[i] = z, p, z
            x, y = _rotate_about_z(x, y, c, s)
            p = p + chain.d[i] * z
    rotation = np.stack([x, y, z], axis=1)  # (3, 3, n_poses)
    tool = chain.tool
    tcp = p + tool[0] * x + tool[1] * y + tool[2] * z
    return ChainWalk(
        d_dir, a_dir, t_axis, t_point, al_axis, al_point, rotation, p, tcp, be_axis, be_point
    )


def forward_kinematics(chain: SerialChain, q: ArrayLike) -> Array:
    """Homogeneous transform of the tool frame for every pose.

    The tool frame has the orientation of the last joint frame and its origin at the tool
    point.

    Parameters
    ----------
    chain : SerialChain
    q : array_like of shape (n_poses, n_joints)
        Joint angles — radians.

    Returns
    -------
    ndarray of shape (n_poses, 4, 4)
        Translation in mm.
    """
    walk = walk_chain(chain, q, record=False)
    n_poses = walk.tcp.shape[1]
    out = np.zeros((n_poses, 4, 4))
    out[:, :3, :3] = np.moveaxis(walk.rotation, 2, 0)
    out[:, :3, 3] = walk.tcp.T
    out[:, 3, 3] = 1.0
    return out


def tcp_position(chain: SerialChain, q: ArrayLike) -> Array:
    """Tool point position for every pose.

    Parameters
    ----------
    chain : SerialChain
    q : array_like of shape (n_poses, n_joints)
        Joint angles — radians.

    Returns
    -------
    ndarray of shape (n_poses, 3)
        mm, base frame.
    """
    return walk_chain(chain, q, record=False).tcp.T.copy()


def joint_frames(chain: SerialChain, q: ArrayLike) -> Array:
    """Every joint frame by chained 4 × 4 matrix products (eq. (2)).

    A deliberately plain, independent implementation: each link transform is built as a
    full homogeneous matrix and multiplied in order. Used as a reference in tests.

    Parameters
    ----------
    chain : SerialChain
    q : array_like of shape (n_poses, n_joints)
        Joint angles — radians.

    Returns
    -------
    ndarray of shape (n_poses, n_joints + 2, 4, 4)
        Frame 0 (``chain.base``), frames 1 … n, and the tool frame last (world frame).
    """
    q = check_joint_angles(q, chain.n_joints)
    n_poses = q.shape[0]

    def rot(axis: str, angle: Array) -> Array:
        c, s = np.cos(angle), np.sin(angle)
        m = np.zeros((*np.shape(angle), 4, 4))
        m[..., 3, 3] = 1.0
        if axis == "z":
            m[..., 0, 0], m[..., 0, 1], m[..., 1, 0], m[..., 1, 1], m[..., 2, 2] = c, -s, s, c, 1
        elif axis == "y":
            m[..., 0, 0], m[..., 0, 2], m[..., 2, 0], m[..., 2, 2], m[..., 1, 1] = c, s, -s, c, 1
        else:
            m[..., 1, 1], m[..., 1, 2], m[..., 2, 1], m[..., 2, 2], m[..., 0, 0] = c, -s, s, c, 1
        return m

    def trans(axis: int, length: float) -> Array:
        m = np.eye(4)
        m[axis, 3] = length
        return m

    frames = np.empty((n_poses, chain.n_joints + 2, 4, 4))
    current = np.broadcast_to(chain.base, (n_poses, 4, 4)).copy()
    frames[:, 0] = current
    for i in range(chain.n_joints):
        rz = rot("z", q[:, i] + chain.theta[i])
        rx = rot("x", np.asarray(chain.alpha[i]))
        ry = rot("y", np.asarray(chain.beta[i]))
        if chain.convention == "dh":
            link = rz @ trans(2, chain.d[i]) @ trans(0, chain.a[i]) @ rx @ ry
        else:
            link = rx @ trans(0, chain.a[i]) @ ry @ rz @ trans(2, chain.d[i])
        current = current @ link
        frames[:, i + 1] = current
    tool = np.eye(4)
    tool[:3, 3] = chain.tool
    frames[:, -1] = current @ tool
    return frames


def _check_names(chain: SerialChain, names: Sequence[str] | None) -> list[tuple[str, str, int]]:
    names = list(chain.parameter_names if names is None else names)
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise InputError(f"parameter names must be unique, got {', '.join(dup)} twice")
    return [(n, *parse_parameter_name(n, chain.n_joints)) for n in names]


def length_regressor(chain: SerialChain, q: ArrayLike, names: Sequence[str] | None = None) -> Array:
    """The observation matrix of eq. (6): TCP position as a linear function of lengths.

    For fixed joint angles, ``tcp_position(chain, q) == length_regressor(chain, q) @ L + t_b``
    where ``L`` holds every length parameter of the chain (:func:`all_length_names`) and
    ``t_b`` is the base translation (zero for the default base). With a subset of names the
    columns of the others are left out (their contribution is then a known constant). The
    base translation ``base_x|y|z`` may be asked for as columns too (constant unit vectors).

    Parameters
    ----------
    chain : SerialChain
    q : array_like of shape (n_poses, n_joints)
        Joint angles — radians.
    names : sequence of str, optional
        Length parameters (``d{i}``, ``a{i}``, ``tool_x|y|z``, ``base_x|y|z``); default
        :func:`all_length_names` (without the base translation).

    Returns
    -------
    ndarray of shape (n_poses, 3, n_names)
        Dimensionless (mm of position per mm of length).

    Raises
    ------
    InputError
        If a name is not a length parameter.
    """
    if names is None:
        names = all_length_names(chain)
    parsed = _check_names(chain, names)
    for name, kind, _ in parsed:
        if kind not in LENGTH_KINDS:
            raise InputError(
                f"'{name}' is an angle: the position is linear only in lengths "
                f"(d{{i}}, a{{i}}, tool_x|y|z)"
            )
    walk = walk_chain(chain, q)
    return _columns(chain, walk, parsed)


def position_jacobian(
    chain: SerialChain, q: ArrayLike, names: Sequence[str] | None = None
) -> Array:
    """Analytic Jacobian of the TCP position with respect to geometric parameters.

    Parameters
    ----------
    chain : SerialChain
    q : array_like of shape (n_poses, n_joints)
        Joint angles — radians.
    names : sequence of str, optional
        Parameters to differentiate by; default :attr:`SerialChain.parameter_names`. Any
        name of :func:`robocal.model.chain.parse_parameter_name` is accepted: ``beta{i}``
        (Hayati angle), ``base_x|y|z`` and ``base_rx|ry|rz`` (the base's fixed-axis roll,
        pitch, yaw as :meth:`SerialChain.get` returns them) too.

    Returns
    -------
    ndarray of shape (n_poses, 3, n_names)
        mm per mm for lengths, mm per radian for angles.
    """
    parsed = _check_names(chain, names)
    walk = walk_chain(chain, q)
    return _columns(chain, walk, parsed)


def rpy_rotation_axes(pitch: float, yaw: float) -> Array:
    """Axes of the roll, pitch and yaw rotations of ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    ``∂(R v)/∂roll = (Rz Ry e_x) × (R v)``, ``∂(R v)/∂pitch = (Rz e_y) × (R v)``,
    ``∂(R v)/∂yaw = e_z × (R v)`` (for any fixed ``v``; independent of roll).

    Returns
    -------
    ndarray of shape (3, 3)
        Column k is the axis of the k-th angle (roll, pitch, yaw).
    """
    rz, rzy = rpy_matrix(0.0, 0.0, yaw), rpy_matrix(0.0, pitch, yaw)
    return np.column_stack([rzy[:, 0], rz[:, 1], [0.0, 0.0, 1.0]])


def base_rotation_axes(chain: SerialChain) -> Array:
    """:func:`rpy_rotation_axes` of the chain's base roll, pitch, yaw, shape (3, 3)."""
    _, pitch, yaw = chain.base_rpy
    return rpy_rotation_axes(pitch, yaw)


def walk_jacobian(
    chain: SerialChain,
    walk: ChainWalk,
    names: Sequence[str],
    rotation_axes: Array | None = None,
) -> Array:
    """:func:`position_jacobian` from a recorded :func:`walk_chain` (no second walk).

    Parameters
    ----------
    chain : SerialChain
        The chain ``walk`` was computed for.
    walk : ChainWalk
        From ``walk_chain(chain, q, record=True)``.
    names : sequence of str
        Parameters (columns).
    rotation_axes : ndarray of shape (3, 3), optional
        Axes for the ``base_rx|ry|rz`` columns; default :func:`base_rotation_axes` (the
        derivative by the chain's own base roll, pitch, yaw). :mod:`robocal.identify`
        passes the axes of its base *correction* angles.

    Returns
    -------
    ndarray of shape (n_poses, 3, n_names)
    """
    return _columns(chain, walk, _check_names(chain, names), rotation_axes)


def _columns(
    chain: SerialChain,
    walk: ChainWalk,
    parsed: list[tuple[str, str, int]],
    rotation_axes: Array | None = None,
) -> Array:
    n_poses = walk.tcp.shape[1]
    out = np.empty((n_poses, 3, len(parsed)))
    rot_axes = base_rotation_axes(chain) if rotation_axes is None else rotation_axes
    for col, (_, kind, idx) in enumerate(parsed):
        if kind == "d":
            vec = walk.d_dir[idx]
        elif kind == "a":
            vec = walk.a_dir[idx]
        elif kind == "tool":
            vec = walk.rotation[:, idx]
        elif kind == "base":
            out[:, :, col] = 0.0
            out[:, idx, col] = 1.0
            continue
        elif kind == "base_rot":
            arm = walk.tcp - chain.base[:3, 3:4]
            vec = np.cross(rot_axes[:, idx : idx + 1], arm, axis=0)
        else:
            axis, point = {
                "theta": (walk.theta_axis, walk.theta_point),
                "alpha": (walk.alpha_axis, walk.alpha_point),
                "beta": (walk.beta_axis, walk.beta_point),
            }[kind]
            vec = np.cross(axis[idx], walk.tcp - point[idx], axis=0)
        out[:, :, col] = vec.T
    return out


def all_length_names(chain: SerialChain) -> tuple[str, ...]:
    """Every length parameter of the chain (zero or not): ``d1, a1, ..., dN, aN, tool_x|y|z``."""
    names = [f"{k}{i + 1}" for i in range(chain.n_joints) for k in ("d", "a")]
    return (*names, *TOOL_NAMES)
