"""URDF import and export.

Import: :func:`read_urdf` reads a ``.urdf`` or ``.xacro`` file (safe XML, the small xacro
expander of :mod:`robocal.model.xacro`) and extracts the serial chain of revolute (and
continuous) joints from a base link to a tip link as a :class:`UrdfChain`. Fixed joints are
folded into the neighbouring transforms. :func:`urdf_forward` is an independent, vectorised
forward kinematics straight from the URDF data (Rodrigues' formula per joint axis).
:func:`urdf_to_dh` / :func:`urdf_to_serial_chain` derive standard Denavit–Hartenberg
parameters from the joint-axis lines.

Export: :func:`serial_chain_to_urdf` writes a (calibrated) chain as URDF.

Units: URDF files hold metres and radians; everything here is mm and radians.

Frame choices of the DH derivation (standard DH, ``z_{i-1}`` along joint *i*'s axis, with the
URDF axis direction so that the joint variables are the same):

* frame 0: the URDF base link when joint 1's axis is the base z axis through the origin;
  otherwise frame 0 sits at joint 1's URDF frame origin with z0 along axis 1 and x0 that
  frame's x projected normal to z0 — this transform goes into ``SerialChain.base``.
* frame i (1 ≤ i < N): origin and x axis on the common normal of axes i and i+1 (``a_i ≥ 0``);
  for parallel axes the normal through the origin of frame i-1 (``d_i = 0``); for
  intersecting axes the origin at the intersection, x along ±(z_{i-1} × z_i). Axes closer to
  parallel than ``PARALLEL_TOLERANCE`` (1°) but not parallel take the Hayati form instead
  (``Rz Tx Rx(alpha) Ry(beta)``, ``d_i = 0``, origin where axis i+1 meets the plane through
  the previous origin normal to z_{i-1}), not a common normal metres away.
* frame N: the tip link's orientation when a DH frame can take it (the tip x axis normal
  to the last joint axis, as for ROS-I ``tool0`` or an exported chain); otherwise z_N along the
  last joint axis (``alpha_N = 0``) turned about it as close as possible to the tip link frame.
  ``a_N = 0`` and ``d_N`` is the tip origin's projection on the last axis; the rest of the tip
  offset is the tool point. The remaining orientation difference between frame N and the tip
  link (a rotation that :class:`SerialChain` cannot hold) is reported as
  :attr:`DhConversion.tool_rotation`.
* x signs: where the x axis of the URDF's own joint-(i+1) frame is not normal to the
  candidate, the sign follows it (so a URDF written by :func:`serial_chain_to_urdf` re-imports
  to the same table); otherwise ``a_i ≥ 0``, and for intersecting axes the sign is chosen from
  the tip backwards so that consecutive x axes agree (theta offsets near 0 toward the tip),
  remaining ties from the base forwards.

For the ROS-Industrial IRB 120 this reproduces the paper's table (Table 1 of
``robocal.model.robots.irb120`` with ``d6 = 72``, tool 0) exactly, and the last DH frame is
ROS-I's ``tool0``.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robocal.errors import RobotModelError
from robocal.files import atomic_write_text
from robocal.model.chain import PARALLEL_TOLERANCE, SerialChain, check_joint_angles
from robocal.model.kinematics import forward_kinematics, joint_frames
from robocal.model.rotations import matrix_rpy, rpy_matrix
from robocal.model.xacro import expand_xacro, read_xml_file

__all__ = [
    "DhConversion",
    "UrdfChain",
    "UrdfJoint",
    "parse_urdf",
    "read_urdf",
    "serial_chain_to_urdf",
    "urdf_forward",
    "urdf_to_dh",
    "urdf_to_serial_chain",
    "write_urdf",
]

Array = NDArray[np.float64]
MOVABLE_KINDS: frozenset[str] = frozenset({"revolute", "continuous"})
_ALL_KINDS: frozenset[str] = frozenset(
    {"revolute", "continuous", "prismatic", "fixed", "floating", "planar"}
)
_PARALLEL_SIN = 1e-9  # |z_a × z_b| below this: parallel axes
_ZERO_LENGTH = 1e-7  # mm: a common normal shorter than this leaves the x sign free
_CHECK_POSITION_MM = 1e-6
_CHECK_ROTATION = 1e-9
_HINT_DOT = 1e-6  # |x_urdf · x_candidate| above this decides the sign of a DH x axis
_HAS_BETA = any(f.name == "beta" for f in fields(SerialChain))


def _transform(xyz: ArrayLike, rpy: ArrayLike) -> Array:
    out = np.eye(4)
    out[:3, :3] = rpy_matrix(*np.asarray(rpy, dtype=float))
    out[:3, 3] = np.asarray(xyz, dtype=float)
    return out


def _rigid_inverse(t: Array) -> Array:
    out = np.eye(4)
    out[:3, :3] = t[:3, :3].T
    out[:3, 3] = -t[:3, :3].T @ t[:3, 3]
    return out


def _rodrigues(axis: Array, angle: Array) -> Array:
    """Rotations about one unit axis by many angles: shape (n, 3, 3)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    s = np.sin(angle)[:, None, None]
    c = np.cos(angle)[:, None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


# --------------------------------------------------------------------------- data
@dataclass(frozen=True, eq=False)
class UrdfJoint:
    """One movable joint of a URDF chain, fixed joints before it folded in.

    Attributes
    ----------
    name : str
        URDF joint name.
    kind : {"revolute", "continuous"}
    parent, child : str
        URDF parent and child link names.
    origin : ndarray of shape (4, 4)
        The joint frame in the frame of the previous movable joint's child link (or the base
        link for the first joint), fixed joints in between included — translation in mm.
    axis : ndarray of shape (3,)
        Unit rotation axis in the joint frame.
    lower, upper : float
        Joint limits — radians (±π for a continuous joint).
    """

    name: str
    kind: str
    parent: str
    child: str
    origin: Array
    axis: Array
    lower: float
    upper: float

    @property
    def xyz(self) -> Array:
        """Origin translation, shape (3,) — mm."""
        return self.origin[:3, 3].copy()

    @property
    def rpy(self) -> Array:
        """Origin rotation as URDF roll-pitch-yaw, shape (3,) — radians."""
        return np.array(matrix_rpy(self.origin[:3, :3]))


@dataclass(frozen=True, eq=False)
class UrdfChain:
    """The serial chain of movable joints of a URDF from a base link to a tip link.

    Attributes
    ----------
    name : str
        The URDF robot name.
    base_link, tip_link : str
    joints : tuple of UrdfJoint
        From the base to the tip.
    tip : ndarray of shape (4, 4)
        The tip link frame in the last joint's child link frame (fixed joints folded) — mm.
    source : str
        File the chain was read from.
    notes : tuple of str
        What the reader skipped or assumed (unresolved includes, continuous-joint limits).
    """

    name: str
    base_link: str
    tip_link: str
    joints: tuple[UrdfJoint, ...]
    tip: Array
    source: str = ""
    notes: tuple[str, ...] = ()

    @property
    def n_joints(self) -> int:
        """Number of movable joints."""
        return len(self.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """URDF names of the movable joints, base to tip."""
        return tuple(j.name for j in self.joints)

    @property
    def qmin(self) -> Array:
        """Lower joint limits, shape (n_joints,) — radians."""
        return np.array([j.lower for j in self.joints])

    @property
    def qmax(self) -> Array:
        """Upper joint limits, shape (n_joints,) — radians."""
        return np.array([j.upper for j in self.joints])


# --------------------------------------------------------------------------- reading
@dataclass(frozen=True)
class _RawJoint:
    name: str
    kind: str
    parent: str
    child: str
    origin: Array
    axis: Array
    lower: float
    upper: float
    mimic: bool


def _floats(elem: ET.Element | None, key: str, default: str, what: str, source: str) -> Array:
    text = default if elem is None else elem.get(key, default)
    try:
        values = np.array([float(v) for v in text.split()])
    except ValueError:
        values = np.array([])
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise RobotModelError(
            f"{what}: expected three finite numbers in {key}=, got {text!r}", source=source
        )
    return values


def _number(elem: ET.Element, key: str, what: str, source: str) -> float:
    text = elem.get(key, "0")
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise RobotModelError(
            f"{what}: expected a finite number in {key}=, got {text!r}", source=source
        )
    return value


def _link_ref(elem: ET.Element, tag: str, what: str, source: str) -> str:
    ref = elem.find(tag)
    if ref is None or not ref.get("link"):
        raise RobotModelError(f"{what}: missing <{tag} link=...>", source=source)
    return str(ref.get("link"))


def _raw_joint(elem: ET.Element, source: str) -> _RawJoint:
    name = elem.get("name")
    if not name:
        raise RobotModelError("a <joint> has no name", source=source)
    what = f"joint '{name}'"
    kind = elem.get("type", "")
    if kind not in _ALL_KINDS:
        raise RobotModelError(
            f"{what}: unknown type {kind!r} (expected one of {', '.join(sorted(_ALL_KINDS))})",
            source=source,
        )
    parent = _link_ref(elem, "parent", what, source)
    child = _link_ref(elem, "child", what, source)
    origin_elem = elem.find("origin")
    xyz = _floats(origin_elem, "xyz", "0 0 0", f"{what} <origin>", source)
    rpy = _floats(origin_elem, "rpy", "0 0 0", f"{what} <origin>", source)
    axis = _floats(elem.find("axis"), "xyz", "1 0 0", f"{what} <axis>", source)
    norm = float(np.linalg.norm(axis))
    if kind in MOVABLE_KINDS and norm < 1e-12:
        raise RobotModelError(f"{what}: the axis is the zero vector", source=source)
    lower, upper = -math.pi, math.pi
    if kind == "revolute":
        limit = elem.find("limit")
        if limit is None:
            raise RobotModelError(
                f"{what}: a revolute joint needs <limit lower=... upper=...> (radians)",
                source=source,
            )
        lower = _number(limit, "lower", f"{what} <limit>", source)
        upper = _number(limit, "upper", f"{what} <limit>", source)
        if lower > upper:
            raise RobotModelError(
                f"{what}: lower limit {lower:g} rad is above upper limit {upper:g} rad",
                source=source,
            )
    return _RawJoint(
        name=name,
        kind=kind,
        parent=parent,
        child=child,
        origin=_transform(1000.0 * xyz, rpy),
        axis=axis / norm if norm > 0 else axis,
        lower=lower,
        upper=upper,
        mimic=elem.find("mimic") is not None,
    )


def parse_urdf(
    root: ET.Element,
    *,
    base_link: str | None = None,
    tip_link: str | None = None,
    source: str = "<urdf>",
    notes: tuple[str, ...] = (),
) -> UrdfChain:
    """Extract the serial chain from an expanded URDF ``robot`` element.

    Parameters
    ----------
    root : xml.etree.ElementTree.Element
        The ``<robot>`` element, xacro already expanded.
    base_link : str, optional
        Default: the unique root link.
    tip_link : str, optional
        Default: the unique leaf link reached through at least one movable joint.
    source : str
        File name for messages.
    notes : tuple of str
        Notes carried over (from the xacro expansion).

    Returns
    -------
    UrdfChain

    Raises
    ------
    RobotModelError
        Not a robot, a broken tree, an unknown base or tip, a branch without ``tip_link``, no
        movable joint, or an unsupported joint (prismatic, planar, floating, mimic) on the path.
    """
    if root.tag != "robot":
        raise RobotModelError(f"expected a <robot> root element, got <{root.tag}>", source=source)
    links = [e.get("name") for e in root.findall("link")]
    if any(not n for n in links):
        raise RobotModelError("a <link> has no name", source=source)
    link_set = set(links)
    if len(link_set) != len(links):
        dup = sorted({n for n in links if links.count(n) > 1})
        raise RobotModelError(f"link '{dup[0]}' is defined twice", source=source)
    raw = [_raw_joint(e, source) for e in root.findall("joint")]
    names = [j.name for j in raw]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise RobotModelError(f"joint '{dup[0]}' is defined twice", source=source)
    parent_joint: dict[str, _RawJoint] = {}
    children: dict[str, list[_RawJoint]] = {}
    for j in raw:
        for end in (j.parent, j.child):
            if end not in link_set:
                raise RobotModelError(
                    f"joint '{j.name}' refers to link '{end}', which is not defined", source=source
                )
        if j.child in parent_joint:
            raise RobotModelError(
                f"link '{j.child}' has two parent joints ('{parent_joint[j.child].name}' and "
                f"'{j.name}'): a URDF must be a tree",
                source=source,
            )
        parent_joint[j.child] = j
        children.setdefault(j.parent, []).append(j)
    if not links:
        raise RobotModelError("the robot has no links", source=source)

    if base_link is None:
        roots = [n for n in links if n not in parent_joint]
        if len(roots) != 1:
            raise RobotModelError(
                f"expected one root link, found {len(roots)} "
                f"({', '.join(roots) or 'none: the joints form a loop'}); give the base link",
                source=source,
            )
        base = str(roots[0])
    else:
        if base_link not in link_set:
            raise RobotModelError(
                f"unknown base link '{base_link}' (links: {', '.join(map(str, links))})",
                source=source,
            )
        base = base_link

    if tip_link is None:
        tip = _default_tip(base, children, source)
    else:
        if tip_link not in link_set:
            raise RobotModelError(
                f"unknown tip link '{tip_link}' (links: {', '.join(map(str, links))})",
                source=source,
            )
        tip = tip_link

    path: list[_RawJoint] = []
    link = tip
    while link != base:
        j = parent_joint.get(link)
        if j is None or len(path) > len(raw):
            raise RobotModelError(
                f"tip link '{tip}' is not below base link '{base}' in the tree", source=source
            )
        path.append(j)
        link = j.parent
    path.reverse()

    all_notes = list(notes)
    joints: list[UrdfJoint] = []
    acc = np.eye(4)
    for j in path:
        if j.kind == "fixed":
            acc = acc @ j.origin
            continue
        if j.kind not in MOVABLE_KINDS:
            raise RobotModelError(
                f"joint '{j.name}' between '{base}' and '{tip}' is {j.kind}: only revolute and "
                "continuous joints are supported (a SerialChain has revolute joints only)",
                source=source,
            )
        if j.mimic:
            raise RobotModelError(
                f"joint '{j.name}' mimics another joint: mimic joints are not supported",
                source=source,
            )
        if j.kind == "continuous":
            all_notes.append(f"continuous joint '{j.name}': limits set to ±180°")
        joints.append(
            UrdfJoint(j.name, j.kind, j.parent, j.child, acc @ j.origin, j.axis, j.lower, j.upper)
        )
        acc = np.eye(4)
    if not joints:
        raise RobotModelError(
            f"no revolute or continuous joint between base link '{base}' and tip link '{tip}'",
            source=source,
        )
    for j in joints:
        j.origin.setflags(write=False)
        j.axis.setflags(write=False)
    acc.setflags(write=False)
    return UrdfChain(
        name=root.get("name") or "robot",
        base_link=base,
        tip_link=tip,
        joints=tuple(joints),
        tip=acc,
        source=source,
        notes=tuple(all_notes),
    )


def _default_tip(base: str, children: dict[str, list[_RawJoint]], source: str) -> str:
    """The unique leaf below ``base`` reached through at least one movable joint."""
    leaves: list[str] = []
    stack: list[tuple[str, bool]] = [(base, False)]
    seen: set[str] = set()
    while stack:
        link, moved = stack.pop()
        if link in seen:
            continue
        seen.add(link)
        below = children.get(link, [])
        if not below and moved:
            leaves.append(link)
        stack.extend((j.child, moved or j.kind != "fixed") for j in below)
    if not leaves:
        raise RobotModelError(
            f"no revolute or continuous joint below base link '{base}'", source=source
        )
    if len(leaves) > 1:
        raise RobotModelError(
            f"the tree branches below '{base}': leaf links {', '.join(sorted(leaves))}; "
            "give the tip link",
            source=source,
        )
    return leaves[0]


def read_urdf(
    path: str | os.PathLike[str],
    *,
    base_link: str | None = None,
    tip_link: str | None = None,
) -> UrdfChain:
    """Read the serial chain of a ``.urdf`` or ``.xacro`` file.

    Parameters
    ----------
    path : path-like
        URDF or xacro file; xacro includes resolve only inside its folder (nothing is
        downloaded).
    base_link : str, optional
        Default: the unique root link.
    tip_link : str, optional
        Default: the unique leaf reached through a movable joint.

    Returns
    -------
    UrdfChain
        Lengths in mm, angles in radians.

    Raises
    ------
    InputError
        Unreadable or unsafe XML (DTD, entities), bad xacro.
    RobotModelError
        See :func:`parse_urdf`.
    """
    p = Path(path)
    root = read_xml_file(p)
    expanded = expand_xacro(root, folder=p.parent, source=str(path))
    return parse_urdf(
        expanded.root,
        base_link=base_link,
        tip_link=tip_link,
        source=str(path),
        notes=expanded.notes,
    )


# --------------------------------------------------------------------------- FK
def urdf_forward(chain: UrdfChain, q: ArrayLike) -> Array:
    """Forward kinematics straight from the URDF data: the tip link frame for every pose.

    Each joint contributes ``origin · Rot(axis, q_i)`` (Rodrigues' formula); the product is
    vectorised over poses.

    Parameters
    ----------
    chain : UrdfChain
    q : array_like of shape (n_poses, n_joints)
        Joint angles — radians.

    Returns
    -------
    ndarray of shape (n_poses, 4, 4)
        Tip link frames in the base link frame — translation in mm.
    """
    q = check_joint_angles(q, chain.n_joints)
    n_poses = q.shape[0]
    rotation = np.broadcast_to(np.eye(3), (n_poses, 3, 3))
    position = np.zeros((n_poses, 3))
    for i, joint in enumerate(chain.joints):
        position = position + rotation @ joint.origin[:3, 3]
        rotation = rotation @ joint.origin[:3, :3] @ _rodrigues(joint.axis, q[:, i])
    out = np.zeros((n_poses, 4, 4))
    out[:, :3, :3] = rotation @ chain.tip[:3, :3]
    out[:, :3, 3] = position + rotation @ chain.tip[:3, 3]
    out[:, 3, 3] = 1.0
    return out


# --------------------------------------------------------------------------- URDF → DH
@dataclass(frozen=True, eq=False)
class DhConversion:
    """A URDF chain in standard DH form, with what the DH form cannot hold.

    Attributes
    ----------
    chain : SerialChain
        Standard DH; the tip link origin is the tool point; the base transform is in
        ``chain.base`` when the chain model has one.
    base : ndarray of shape (4, 4)
        DH frame 0 in the URDF base link frame — mm (identity for most robots).
    tool_rotation : ndarray of shape (3, 3)
        Orientation of the URDF tip link in the last DH frame (identity when they agree).
    max_position_error : float
        Largest tool-point difference between the DH chain and :func:`urdf_forward` over the
        check poses — mm.
    max_rotation_error : float
        Largest orientation difference (Frobenius norm) after ``tool_rotation`` — rad.
    """

    chain: SerialChain
    base: Array
    tool_rotation: Array
    max_position_error: float
    max_rotation_error: float

    @property
    def tool_rotation_angle(self) -> float:
        """Angle of :attr:`tool_rotation` — radians."""
        c = (np.trace(self.tool_rotation) - 1.0) / 2.0
        return float(math.acos(min(1.0, max(-1.0, c))))

    @property
    def tool_rotation_rpy(self) -> Array:
        """:attr:`tool_rotation` as roll-pitch-yaw, shape (3,) — radians."""
        return np.array(matrix_rpy(self.tool_rotation))


def _unit(v: Array) -> Array:
    return v / np.linalg.norm(v)


def _axis_lines(chain: UrdfChain) -> tuple[list[Array], list[Array], list[Array], Array]:
    """At q = 0, in the base frame: a point on and the direction of every joint axis, the x
    axis of every URDF joint frame, and the tip link frame."""
    current = np.eye(4)
    points, dirs, x_axes = [], [], []
    for joint in chain.joints:
        current = current @ joint.origin
        points.append(current[:3, 3].copy())
        dirs.append(_unit(current[:3, :3] @ joint.axis))
        x_axes.append(current[:3, 0].copy())
    return points, dirs, x_axes, current @ chain.tip


def _angle(a: Array, b: Array, about: Array) -> float:
    """Signed angle from unit vector a to unit vector b about the unit axis ``about``."""
    value = math.atan2(float(np.cross(a, b) @ about), float(a @ b))
    return math.pi if value <= -math.pi + 1e-12 else value


@dataclass
class _Frame:
    """One DH frame under construction: origin, z, x (None while its sign/direction is free)."""

    origin: Array
    z: Array
    x: Array | None
    free: str = ""  # "", "sign" (x = ±candidate) or "dir" (any x normal to z)
    candidate: Array | None = None
    slide: Array | None = None  # Hayati frames: the direction of Tx(a) (x before Rx·Ry)


def _signed(candidate: Array, hint: Array, default: bool = True) -> Array | None:
    """``±candidate`` agreeing with ``hint``; when the hint is undecided, ``+`` or None."""
    dot = float(candidate @ hint)
    if abs(dot) > _HINT_DOT:
        return candidate if dot > 0 else -candidate
    return candidate if default else None


def _next_frame(prev: _Frame, point: Array, zi: Array, hint: Array, hayati_sin: float) -> _Frame:
    """DH frame i from frame i-1 and the line of joint i+1's axis (``point``, ``zi``).

    ``hint`` is the x axis of the URDF's own joint-(i+1) frame: where it decides, the x sign
    follows it (so a URDF exported from a DH chain re-imports to the same table).
    """
    zp, op = prev.z, prev.origin
    w = point - op
    c = np.cross(zp, zi)
    sin_angle = float(np.linalg.norm(c))
    if sin_angle < _PARALLEL_SIN:  # parallel: the common normal through the previous origin
        perp = w - (w @ zp) * zp
        if np.linalg.norm(perp) < _ZERO_LENGTH:  # the same line: any x normal to it
            h = hint - (hint @ zi) * zi
            if np.linalg.norm(h) > _HINT_DOT:
                return _Frame(op.copy(), zi, _unit(h))
            return _Frame(op.copy(), zi, None, "dir")
        x = _unit(perp - (perp @ zi) * zi)
        return _Frame(op + perp, zi, _signed(x, hint))
    if sin_angle < hayati_sin:  # nearly parallel: Hayati, the origin in the plane of o_{i-1}
        origin = point - float(w @ zp) / float(zi @ zp) * zi
        slide = origin - op
        if np.linalg.norm(slide) >= _ZERO_LENGTH:
            u = _signed(_unit(slide - (slide @ zp) * zp), hint)
            alpha, beta = _hayati_angles(zp, u, zi)
            # x of Rz(theta) Tx(a) Rx(alpha) Ry(beta), in the basis (u, zp × u, zp)
            v = np.cross(zp, u)
            x = math.cos(beta) * u + math.sin(beta) * (math.sin(alpha) * v - math.cos(alpha) * zp)
            return _Frame(origin, zi, x, slide=u)
    s2 = sin_angle * sin_angle
    b = float(zp @ zi)
    da, db = float(w @ zp), float(w @ zi)
    ca = op + (da - b * db) / s2 * zp
    cb = point + (b * da - db) / s2 * zi
    normal = cb - ca
    cross_unit = c / sin_angle
    if np.linalg.norm(normal) < _ZERO_LENGTH:  # intersecting axes: x = ±(zp × zi)
        x = _signed(cross_unit, hint, default=False)
        return _Frame(cb, zi, x, "" if x is not None else "sign", cross_unit)
    away = cross_unit if normal @ cross_unit >= 0 else -cross_unit  # a >= 0 unless hinted
    return _Frame(cb, zi, _signed(away, hint))


def _hayati_angles(zp: Array, u: Array, zi: Array) -> tuple[float, float]:
    """alpha, beta with ``zi = Rx(alpha) Ry(beta) e_z`` in the basis (u, zp × u, zp)."""
    v = np.cross(zp, u)
    alpha = math.atan2(-float(zi @ v), float(zi @ zp))
    beta = math.atan2(float(zi @ u), math.hypot(float(zi @ v), float(zi @ zp)))
    return alpha, beta


def _last_frame(prev: _Frame, tip: Array) -> _Frame:
    """DH frame N from the last joint axis and the tip link frame (see module notes)."""
    zl, ol = prev.z, prev.origin
    rt, pt = tip[:3, :3], tip[:3, 3]
    xt, yt, zt = rt[:, 0], rt[:, 1], rt[:, 2]
    if abs(float(xt @ zl)) < _PARALLEL_SIN:  # a DH frame can take the tip orientation
        xn = _unit(xt - (xt @ zl) * zl)
        alpha_n = _angle(zl, zt, xn)
        zn = math.cos(alpha_n) * zl + math.sin(alpha_n) * np.cross(xn, zl)
    else:  # z along the last axis, turned about it as close as possible to the tip frame
        e1 = xt - (xt @ zl) * zl
        e1 = _unit(e1 if np.linalg.norm(e1) > 1e-6 else yt - (yt @ zl) * zl)
        e2 = np.cross(zl, e1)
        cos_w, sin_w = float(e1 @ xt + e2 @ yt), float(e2 @ xt - e1 @ yt)
        phi = math.atan2(sin_w, cos_w) if math.hypot(cos_w, sin_w) > 1e-12 else 0.0
        xn = math.cos(phi) * e1 + math.sin(phi) * e2
        zn = zl
    return _Frame(ol + float((pt - ol) @ zl) * zl, zn, xn)


def _settle_free_axes(frames: list[_Frame]) -> None:
    """Choose the free x axes: from the tip backwards, ties from the base forwards."""
    n = len(frames) - 1
    for i in range(n - 1, 0, -1):
        f, ref = frames[i], frames[i + 1].x
        if f.x is not None or ref is None:
            continue
        if f.free == "dir":
            f.x = _unit(ref - (ref @ frames[i - 1].z) * frames[i - 1].z)
        elif f.candidate is not None and abs(float(f.candidate @ ref)) > 1e-9:
            f.x = f.candidate if f.candidate @ ref > 0 else -f.candidate
    for i in range(1, n):
        f, prev = frames[i], frames[i - 1]
        if f.x is not None:
            continue
        ref = prev.x if prev.x is not None else np.zeros(3)
        if f.free == "dir" or f.candidate is None:
            f.x = _unit(ref - (ref @ prev.z) * prev.z)
        else:
            f.x = -f.candidate if f.candidate @ ref < 0 else f.candidate


def urdf_to_dh(chain: UrdfChain) -> DhConversion:
    """Standard DH parameters of a URDF chain from its joint-axis lines (see module notes).

    Consecutive axes closer to parallel than :data:`robocal.model.chain.PARALLEL_TOLERANCE`
    (but not exactly parallel) get the Hayati form (``beta``, ``d = 0``) where the chain model
    has it, instead of a common normal far away.

    Parameters
    ----------
    chain : UrdfChain

    Returns
    -------
    DhConversion
        Checked: the DH chain reproduces :func:`urdf_forward` (tool point to 1e-6 mm,
        orientation after ``tool_rotation`` to 1e-9) on seeded random in-limit poses.

    Raises
    ------
    RobotModelError
        If the URDF needs a base transform and :class:`SerialChain` has no base frame, or if
        the conversion does not reproduce the URDF.
    """
    n = chain.n_joints
    points, z_axis, hints, tip = _axis_lines(chain)
    ez, ex, ey = np.eye(3)[2], np.eye(3)[0], np.eye(3)[1]
    z0 = z_axis[0]
    foot = points[0] - (points[0] @ z0) * z0
    trivial_base = bool(np.linalg.norm(z0 - ez) < 1e-12 and np.linalg.norm(foot) < 1e-9)
    if trivial_base:
        frame0 = _Frame(np.zeros(3), ez, ex.copy())
    else:
        # at joint 1's URDF frame, x from it (else from the base link's x or y)
        for ref in (hints[0], ex, ey):
            x0 = ref - (ref @ z0) * z0
            if np.linalg.norm(x0) > 1e-6:
                break
        frame0 = _Frame(points[0].copy(), z0, _unit(x0))
    hayati_sin = math.sin(PARALLEL_TOLERANCE) if _HAS_BETA else 0.0
    frames = [frame0]
    for i in range(1, n):
        frames.append(_next_frame(frames[-1], points[i], z_axis[i], hints[i], hayati_sin))
    frames.append(_last_frame(frames[-1], tip))
    _settle_free_axes(frames)
    xs = [f.x for f in frames]
    if any(x is None for x in xs):
        raise RobotModelError("internal: a DH frame has no x axis", source=chain.source or None)

    theta, d, a, alpha, beta = (np.zeros(n) for _ in range(5))
    for i in range(1, n + 1):
        prev, f = frames[i - 1], frames[i]
        u = f.slide if f.slide is not None else f.x
        step = f.origin - prev.origin
        theta[i - 1] = _angle(prev.x, u, prev.z)  # type: ignore[arg-type]
        d[i - 1] = step @ prev.z
        a[i - 1] = step @ u
        if f.slide is not None:
            alpha[i - 1], beta[i - 1] = _hayati_angles(prev.z, f.slide, f.z)
        else:
            alpha[i - 1] = _angle(prev.z, f.z, f.x)  # type: ignore[arg-type]
    last = frames[n]
    rn = np.column_stack([last.x, np.cross(last.z, last.x), last.z])  # type: ignore[list-item]
    tool = rn.T @ (tip[:3, 3] - last.origin)
    tool_rotation = rn.T @ tip[:3, :3]
    base = np.eye(4)
    base[:3, :3] = np.column_stack([frames[0].x, np.cross(z0, frames[0].x), frames[0].z])  # type: ignore[list-item]
    base[:3, 3] = frames[0].origin
    if trivial_base:
        base = np.eye(4)
    extra = {"beta": _clean(beta, 1e-15)} if _HAS_BETA else {}
    dh = SerialChain(
        theta=_clean(theta, 1e-12),
        d=_clean(d, 1e-9),
        a=_clean(a, 1e-9),
        alpha=_clean(alpha, 1e-12),
        qmin=chain.qmin,
        qmax=chain.qmax,
        tool=_clean(tool, 1e-9),
        convention="dh",
        name=chain.name,
        source=(f"URDF {chain.source}: " if chain.source else "URDF: ")
        + f"{chain.base_link} → {chain.tip_link}",
        **extra,
    )
    if not trivial_base:
        if not hasattr(SerialChain, "with_base"):
            raise RobotModelError(
                "the first joint axis of this URDF is not the base z axis through the origin: "
                "it needs a base transform, which this version's SerialChain cannot hold",
                source=chain.source or None,
            )
        dh = dh.with_base(base)
    pos_err, rot_err = _check(chain, dh, tool_rotation)
    return DhConversion(dh, base, tool_rotation, pos_err, rot_err)


def _clean(values: Array, tol: float) -> Array:
    out = np.array(values, dtype=float)
    out[np.abs(out) < tol] = 0.0
    return out


def _check(chain: UrdfChain, dh: SerialChain, tool_rotation: Array) -> tuple[float, float]:
    rng = np.random.default_rng(20250101)
    q = np.vstack(
        [np.zeros(chain.n_joints), rng.uniform(chain.qmin, chain.qmax, (48, chain.n_joints))]
    )
    ref = urdf_forward(chain, q)
    got = forward_kinematics(dh, q)
    pos_err = float(np.max(np.linalg.norm(got[:, :3, 3] - ref[:, :3, 3], axis=1)))
    rot_err = float(
        np.max(np.linalg.norm(got[:, :3, :3] @ tool_rotation - ref[:, :3, :3], axis=(1, 2)))
    )
    if not (pos_err <= _CHECK_POSITION_MM and rot_err <= _CHECK_ROTATION):
        raise RobotModelError(
            f"the DH chain derived from the URDF does not reproduce it: tool point off by up to "
            f"{pos_err:.3g} mm, orientation by {rot_err:.3g} (expected < {_CHECK_POSITION_MM} mm "
            f"and {_CHECK_ROTATION})",
            source=chain.source or None,
        )
    return pos_err, rot_err


def urdf_to_serial_chain(chain: UrdfChain) -> SerialChain:
    """The standard-DH :class:`SerialChain` of a URDF chain (see :func:`urdf_to_dh`).

    The tip link origin becomes the tool point; its orientation difference to the last DH frame
    is lost (use :func:`urdf_to_dh` to get it). Joint limits are carried over (radians).
    """
    return urdf_to_dh(chain).chain


# --------------------------------------------------------------------------- DH → URDF
def _num(value: float) -> str:
    v = float(value) + 0.0
    return "0" if v == 0 else repr(v)


def _triple(values: Array) -> str:
    """Three numbers; values below 1e-15 (m or rad) are rounding noise of the frame products."""
    return " ".join(_num(0.0 if abs(v) < 1e-15 else v) for v in values)


def _check_name(text: str, what: str) -> None:
    if any(ord(ch) < 32 or ch.isspace() for ch in text):
        raise RobotModelError(f"{what} may not hold whitespace or control characters: {text!r}")


def serial_chain_to_urdf(
    chain: SerialChain, *, name: str | None = None, link_prefix: str = ""
) -> str:
    """A URDF document of a (calibrated) chain.

    Links ``base_link, link_1 … link_N, tool0`` (with ``link_prefix``), revolute joints
    ``joint_1 … joint_N`` about their z axes (``axis 0 0 1``), limits from the chain. Each
    link transform is split into a fixed origin and a rotation about z; link_i's frame is the
    joint-i frame (DH frame i-1 turned by q_i for standard DH, DH frame i for modified DH).
    ``tool0`` sits at the tool point with the orientation of the last DH frame. The base
    transform, when the chain has one, is joint 1's origin.

    Parameters
    ----------
    chain : SerialChain
    name : str, optional
        Robot name (default ``chain.name``).
    link_prefix : str
        Prefix of every link and joint name.

    Returns
    -------
    str
        The URDF text (metres, radians).
    """
    robot_name = chain.name if name is None else name
    if not robot_name:
        raise RobotModelError("the robot name may not be empty")
    _check_name(link_prefix, "the link prefix")
    n = chain.n_joints
    frames = joint_frames(chain, np.zeros((1, n)))[0]  # (n + 2, 4, 4): base, 1..n, tool
    joint_frame = [
        frames[i] if chain.convention == "mdh" else frames[i - 1] for i in range(1, n + 1)
    ]
    origins = [joint_frame[0]]
    origins += [_rigid_inverse(joint_frame[i - 1]) @ joint_frame[i] for i in range(1, n)]
    tool_origin = _rigid_inverse(joint_frame[-1]) @ frames[n + 1]

    p = link_prefix
    link_names = [f"{p}base_link", *(f"{p}link_{i}" for i in range(1, n + 1)), f"{p}tool0"]
    robot = ET.Element("robot", {"name": robot_name})
    comment = (
        f"generated by robocal from a {chain.convention.upper()} chain"
        + (f" ({chain.source})" if chain.source else "")
        + "; tool0 is the tool point with the orientation of the last DH frame"
    )
    robot.append(ET.Comment(" " + comment.replace("--", "- -").rstrip("-") + " "))
    for link in link_names:
        ET.SubElement(robot, "link", {"name": link})

    def joint(name: str, kind: str, parent: str, child: str, origin: Array) -> ET.Element:
        elem = ET.SubElement(robot, "joint", {"name": name, "type": kind})
        ET.SubElement(elem, "parent", {"link": parent})
        ET.SubElement(elem, "child", {"link": child})
        ET.SubElement(
            elem,
            "origin",
            {"xyz": _triple(origin[:3, 3] / 1000.0), "rpy": _triple(matrix_rpy(origin[:3, :3]))},
        )
        return elem

    for i in range(n):
        elem = joint(f"{p}joint_{i + 1}", "revolute", link_names[i], link_names[i + 1], origins[i])
        ET.SubElement(elem, "axis", {"xyz": "0 0 1"})
        ET.SubElement(
            elem,
            "limit",
            {
                "lower": _num(chain.qmin[i]),
                "upper": _num(chain.qmax[i]),
                "effort": "0",
                "velocity": "0",
            },
        )
    joint(f"{p}link_{n}-tool0", "fixed", link_names[n], link_names[n + 1], tool_origin)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def write_urdf(
    chain: SerialChain,
    path: str | os.PathLike[str],
    *,
    name: str | None = None,
    link_prefix: str = "",
) -> Path:
    """Write :func:`serial_chain_to_urdf` atomically (no partial file on failure).

    Parameters
    ----------
    chain : SerialChain
        The (calibrated) robot; written in metres and radians.
    path : path-like
        The URDF file to write.
    name : str, optional
        Robot name (default ``chain.name``).
    link_prefix : str
        Prefix of every link and joint name.

    Returns
    -------
    Path
        The written file.
    """
    text = serial_chain_to_urdf(chain, name=name, link_prefix=link_prefix)
    return atomic_write_text(path, text)
