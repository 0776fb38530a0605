"""Serial chains of revolute joints in standard or modified Denavit–Hartenberg form.

A :class:`SerialChain` is immutable. Lengths are in millimetres, angles in radians (the file
formats use degrees; conversion happens in :mod:`robocal.io` only).

Conventions (per joint *i*, joint variable ``q_i``):

* ``dh`` (standard, eq. (1) of the paper):
  ``T_i = Rz(theta_i + q_i) · Tz(d_i) · Tx(a_i) · Rx(alpha_i)``
* ``mdh`` (modified, Craig): the row holds the *preceding* link's twist and length,
  ``T_i = Rx(alpha_i) · Tx(a_i) · Rz(theta_i + q_i) · Tz(d_i)``

The tool point ``tool`` (mm) is expressed in the last joint frame.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robocal.errors import InputError, RobotModelError

__all__ = [
    "ANGLE_KINDS",
    "JOINT_KINDS",
    "LENGTH_KINDS",
    "TOOL_NAMES",
    "Convention",
    "SerialChain",
    "check_joint_angles",
    "parse_parameter_name",
]

Convention = Literal["dh", "mdh"]
JOINT_KINDS: tuple[str, ...] = ("theta", "d", "a", "alpha")
LENGTH_KINDS: frozenset[str] = frozenset({"d", "a", "tool"})
ANGLE_KINDS: frozenset[str] = frozenset({"theta", "alpha"})
TOOL_NAMES: tuple[str, ...] = ("tool_x", "tool_y", "tool_z")
_NAME_RE = re.compile(r"^(theta|alpha|d|a)([1-9][0-9]*)$")


def parse_parameter_name(name: str, n_joints: int) -> tuple[str, int]:
    """Split a parameter name into its kind and index.

    Parameters
    ----------
    name : str
        ``theta{i}``, ``d{i}``, ``a{i}``, ``alpha{i}`` (1-based joint index) or
        ``tool_x``, ``tool_y``, ``tool_z``.
    n_joints : int
        Number of joints of the chain the name refers to.

    Returns
    -------
    kind : str
        One of ``theta``, ``d``, ``a``, ``alpha``, ``tool``.
    index : int
        0-based joint index, or the tool component (0, 1, 2).

    Raises
    ------
    InputError
        If the name is not a parameter of a chain with ``n_joints`` joints.
    """
    if name in TOOL_NAMES:
        return "tool", TOOL_NAMES.index(name)
    match = _NAME_RE.match(name)
    if match is None or not 1 <= int(match.group(2)) <= n_joints:
        raise InputError(
            f"unknown parameter '{name}': expected theta1..theta{n_joints}, d1..d{n_joints}, "
            f"a1..a{n_joints}, alpha1..alpha{n_joints} or tool_x, tool_y, tool_z",
            column=None,
        )
    return match.group(1), int(match.group(2)) - 1


def _frozen(values: ArrayLike, shape: tuple[int, ...], what: str) -> NDArray[np.float64]:
    arr = np.array(values, dtype=np.float64)
    if arr.shape != shape:
        raise RobotModelError(f"expected {what} of shape {shape}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise RobotModelError(f"{what} must be finite numbers, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class SerialChain:
    """An immutable serial chain of revolute joints.

    Parameters
    ----------
    theta : array_like of shape (n_joints,)
        Constant joint offsets added to the joint variables — radians.
    d : array_like of shape (n_joints,)
        Offsets along the joint axis — mm.
    a : array_like of shape (n_joints,)
        Link lengths (common normal) — mm.
    alpha : array_like of shape (n_joints,)
        Link twists — radians.
    qmin, qmax : array_like of shape (n_joints,), optional
        Joint limits — radians; default ±π.
    tool : array_like of shape (3,), optional
        Tool centre point in the last joint frame — mm.
    convention : {"dh", "mdh"}
        Standard (eq. (1)) or modified (Craig) Denavit–Hartenberg.
    name : str
        Robot name.
    source : str
        Where the nominal values come from (citation).
    """

    theta: NDArray[np.float64]
    d: NDArray[np.float64]
    a: NDArray[np.float64]
    alpha: NDArray[np.float64]
    qmin: NDArray[np.float64] | None = None
    qmax: NDArray[np.float64] | None = None
    tool: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    convention: Convention = "dh"
    name: str = "robot"
    source: str = ""

    def __post_init__(self) -> None:
        theta = np.asarray(self.theta)
        if theta.ndim != 1 or theta.size == 0:
            raise RobotModelError(
                f"expected at least one joint (theta of shape (n_joints,)), got shape {theta.shape}"
            )
        n = theta.size
        if self.convention not in ("dh", "mdh"):
            raise RobotModelError(f"convention must be 'dh' or 'mdh', got {self.convention!r}")
        for attr in ("theta", "d", "a", "alpha"):
            object.__setattr__(self, attr, _frozen(getattr(self, attr), (n,), attr))
        qmin = np.full(n, -np.pi) if self.qmin is None else self.qmin
        qmax = np.full(n, np.pi) if self.qmax is None else self.qmax
        object.__setattr__(self, "qmin", _frozen(qmin, (n,), "qmin"))
        object.__setattr__(self, "qmax", _frozen(qmax, (n,), "qmax"))
        bad = np.flatnonzero(self.qmin > self.qmax)
        if bad.size:
            i = int(bad[0])
            raise RobotModelError(
                f"joint {i + 1}: min ({np.degrees(self.qmin[i]):g} deg) is above "
                f"max ({np.degrees(self.qmax[i]):g} deg)"
            )
        object.__setattr__(self, "tool", _frozen(self.tool, (3,), "tool"))

    # ------------------------------------------------------------------ sizes and names
    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return int(self.theta.size)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Names of every geometric parameter, joint by joint, then the tool.

        Order: ``theta1, d1, a1, alpha1, theta2, ..., alphaN, tool_x, tool_y, tool_z``.
        """
        names = [f"{kind}{i + 1}" for i in range(self.n_joints) for kind in JOINT_KINDS]
        return (*names, *TOOL_NAMES)

    def parameter_vector(self) -> NDArray[np.float64]:
        """All parameters in :attr:`parameter_names` order.

        Returns
        -------
        ndarray of shape (4 * n_joints + 3,)
            Angles in radians, lengths in mm.
        """
        joints = np.stack([self.theta, self.d, self.a, self.alpha], axis=1).ravel()
        return np.concatenate([joints, self.tool])

    def get(self, name: str) -> float:
        """The value of one parameter (radians or mm)."""
        kind, idx = parse_parameter_name(name, self.n_joints)
        return float(getattr(self, kind)[idx])

    @property
    def length_names(self) -> tuple[str, ...]:
        """The ``lengths`` group: every ``d``, ``a`` and tool component that is non-zero.

        For the IRB 120 this is ``d1, a2, a3, d4, d6`` — the paper's l1 … l5 + lh.
        """
        names = [
            f"{kind}{i + 1}"
            for i in range(self.n_joints)
            for kind in ("d", "a")
            if getattr(self, kind)[i] != 0.0
        ]
        names += [n for n, v in zip(TOOL_NAMES, self.tool, strict=True) if v != 0.0]
        return tuple(names)

    # ------------------------------------------------------------------ derived chains
    def with_parameters(self, values: Mapping[str, float]) -> SerialChain:
        """A copy with some parameters replaced.

        Parameters
        ----------
        values : mapping of str to float
            New values by parameter name — radians for angles, mm for lengths.

        Returns
        -------
        SerialChain
        """
        arrays = {k: np.array(getattr(self, k)) for k in (*JOINT_KINDS, "tool")}
        for name, value in values.items():
            kind, idx = parse_parameter_name(name, self.n_joints)
            if not np.isfinite(value):
                raise RobotModelError(f"parameter '{name}' must be finite, got {value}")
            arrays[kind][idx] = float(value)
        return SerialChain(
            **arrays,
            qmin=self.qmin,
            qmax=self.qmax,
            convention=self.convention,
            name=self.name,
            source=self.source,
        )

    def shifted(self, deltas: Mapping[str, float]) -> SerialChain:
        """A copy with ``deltas`` (radians / mm) added to the named parameters."""
        return self.with_parameters({k: self.get(k) + float(v) for k, v in deltas.items()})

    def renamed(self, name: str, source: str | None = None) -> SerialChain:
        """A copy with another name (and optionally source)."""
        return SerialChain(
            self.theta,
            self.d,
            self.a,
            self.alpha,
            self.qmin,
            self.qmax,
            self.tool,
            self.convention,
            name,
            self.source if source is None else source,
        )

    def within_limits(self, q: ArrayLike) -> NDArray[np.bool_]:
        """Whether each pose respects every joint limit.

        Parameters
        ----------
        q : array_like of shape (n_poses, n_joints)
            Joint angles — radians.

        Returns
        -------
        ndarray of shape (n_poses,) of bool
        """
        q = check_joint_angles(q, self.n_joints)
        return np.all((q >= self.qmin) & (q <= self.qmax), axis=1)

    def random_joints(self, n: int, rng: np.random.Generator) -> NDArray[np.float64]:
        """``n`` poses drawn uniformly within the joint limits.

        Returns
        -------
        ndarray of shape (n, n_joints)
            Radians.
        """
        return rng.uniform(self.qmin, self.qmax, size=(n, self.n_joints))


def check_joint_angles(q: ArrayLike, n_joints: int) -> NDArray[np.float64]:
    """Validate joint angles at the API boundary.

    Parameters
    ----------
    q : array_like of shape (n_poses, n_joints) or (n_joints,)
        Joint angles — radians. A single pose is promoted to shape (1, n_joints).
    n_joints : int
        Number of joints expected.

    Returns
    -------
    ndarray of shape (n_poses, n_joints)

    Raises
    ------
    InputError
        Wrong shape or non-finite values.
    """
    arr = np.asarray(q, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[np.newaxis, :]
    if arr.ndim != 2 or arr.shape[1] != n_joints:
        raise InputError(
            f"expected joint angles of shape (n_poses, {n_joints}), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise InputError("joint angles must be finite numbers (found NaN or inf)")
    return arr


def names_by_kind(names: Iterable[str], n_joints: int) -> dict[str, list[int]]:
    """Group parameter names by kind: ``{"d": [0, 3], "a": [1], ...}`` (0-based indices)."""
    out: dict[str, list[int]] = {}
    for name in names:
        kind, idx = parse_parameter_name(name, n_joints)
        out.setdefault(kind, []).append(idx)
    return out
