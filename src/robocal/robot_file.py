"""The robot file (INTERFACE.md's robot YAML): reading, writing, and the built-in robots.

Lengths in mm, angles in degrees in the file; radians in :class:`~robocal.model.chain.SerialChain`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from robocal.errors import RobotModelError
from robocal.files import Number, atomic_write_text, load_yaml, read_text
from robocal.model.chain import SerialChain
from robocal.model.robots import BUILTIN_ROBOTS, builtin_robot
from robocal.model.rotations import rpy_matrix

__all__ = [
    "load_robot",
    "read_robot_yaml",
    "robot_from_dict",
    "robot_to_dict",
    "robot_to_yaml",
    "write_robot_yaml",
]


class _JointRow(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=False, defer_build=True)
    theta: Number
    d: Number
    a: Number
    alpha: Number
    beta: Number = 0.0
    min: Number = -180.0
    max: Number = 180.0


class _BaseSpec(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, defer_build=True)
    xyz: list[Number] = Field(default_factory=lambda: [0.0, 0.0, 0.0], min_length=3, max_length=3)
    rpy: list[Number] = Field(default_factory=lambda: [0.0, 0.0, 0.0], min_length=3, max_length=3)


class _RobotFile(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, defer_build=True)
    name: str = "robot"
    convention: Literal["dh", "mdh"] = "dh"
    base: _BaseSpec | None = None
    joints: list[_JointRow] = Field(min_length=1)
    tool: list[Number] = Field(default_factory=lambda: [0.0, 0.0, 0.0], min_length=3, max_length=3)
    source: str = ""


def _field_path(loc: tuple[Any, ...]) -> str:
    parts: list[str] = []
    for i, item in enumerate(loc):
        if isinstance(item, int):
            if loc[i - 1 : i] == ("joints",):
                parts[-1] = f"joints[{item + 1}]"
            else:
                parts[-1] = f"{parts[-1]}[{item}]"
        else:
            parts.append(str(item))
    return ".".join(parts)


def robot_from_dict(data: Any, source: str = "<robot>") -> SerialChain:
    """Build a robot from the robot-file schema (mm, degrees).

    Optional fields beyond INTERFACE.md: ``beta`` per joint (Hayati angle, degrees, default
    0; see :mod:`robocal.model.chain`) and ``base: {xyz: [mm], rpy: [deg]}`` — the base frame
    in the world frame, fixed-axis roll–pitch–yaw ``R = Rz(yaw) · Ry(pitch) · Rx(roll)``
    (default identity).

    Raises
    ------
    RobotModelError
        Naming the first invalid field, e.g. ``joints[3].alpha`` (joints counted from 1).
    """
    if not isinstance(data, dict):
        raise RobotModelError(
            f"expected a mapping with 'joints' (robot file schema), got {type(data).__name__}",
            source=source,
        )
    try:
        spec = _RobotFile.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = _field_path(tuple(err["loc"]))
        got = err.get("input")
        got_txt = "" if isinstance(got, dict) else f" (got {got!r})"
        raise RobotModelError(
            f"field '{field}': {err['msg']}{got_txt}", source=source, column=None
        ) from None
    rows = np.array([[j.theta, j.d, j.a, j.alpha, j.min, j.max, j.beta] for j in spec.joints])
    base = np.eye(4)
    if spec.base is not None:
        base[:3, :3] = rpy_matrix(*np.radians(spec.base.rpy))
        base[:3, 3] = spec.base.xyz
    try:
        return SerialChain(
            theta=np.radians(rows[:, 0]),
            d=rows[:, 1],
            a=rows[:, 2],
            alpha=np.radians(rows[:, 3]),
            qmin=np.radians(rows[:, 4]),
            qmax=np.radians(rows[:, 5]),
            tool=np.asarray(spec.tool),
            convention=spec.convention,
            name=spec.name,
            source=spec.source,
            beta=np.radians(rows[:, 6]),
            base=base,
        )
    except RobotModelError as exc:
        raise RobotModelError(exc.message, source=source) from None


def robot_to_dict(chain: SerialChain) -> dict[str, Any]:
    """The robot-file schema (mm, degrees) of a chain.

    ``beta`` appears only in rows where it is non-zero, ``base`` only when it is not the
    identity, so plain DH robots keep exactly the INTERFACE.md layout.
    """
    joints = []
    for i in range(chain.n_joints):
        row = {
            "theta": _clean(np.degrees(chain.theta[i])),
            "d": _clean(chain.d[i]),
            "a": _clean(chain.a[i]),
            "alpha": _clean(np.degrees(chain.alpha[i])),
        }
        if chain.beta[i] != 0.0:
            row["beta"] = _clean(np.degrees(chain.beta[i]))
        row["min"] = _clean(np.degrees(chain.qmin[i]))
        row["max"] = _clean(np.degrees(chain.qmax[i]))
        joints.append(row)
    out: dict[str, Any] = {"name": chain.name, "convention": chain.convention}
    if not np.array_equal(chain.base, np.eye(4)):
        out["base"] = {
            "xyz": [_clean(v) for v in chain.base[:3, 3]],
            "rpy": [_clean(np.degrees(v)) for v in chain.base_rpy],
        }
    out["joints"] = joints
    out["tool"] = [_clean(v) for v in chain.tool]
    if chain.source:
        out["source"] = chain.source
    return out


def _clean(value: float) -> float:
    """Round-trip-safe float: 12 significant digits removes degree-conversion noise."""
    v = float(f"{float(value):.12g}")
    return 0.0 if v == 0 else v


def robot_to_yaml(chain: SerialChain) -> str:
    """The robot file text (flow-style joint rows, as in INTERFACE.md)."""
    data = robot_to_dict(chain)
    head = {k: v for k, v in data.items() if k not in ("joints", "tool", "base")}
    text = yaml.safe_dump(head, sort_keys=False, allow_unicode=True, width=1000)
    if "base" in data:
        flow = yaml.safe_dump(data["base"], default_flow_style=True, sort_keys=False, width=1000)
        text += "base: " + flow.strip() + "  # xyz mm; rpy deg, R = Rz(yaw) Ry(pitch) Rx(roll)\n"
    text += "joints:\n"
    for j in data["joints"]:
        row = yaml.safe_dump(j, default_flow_style=True, sort_keys=False, width=1000)
        text += "  - " + row.strip() + "\n"
    text += "tool: " + yaml.safe_dump(data["tool"], default_flow_style=True).strip() + "\n"
    return text


def write_robot_yaml(chain: SerialChain, path: str | os.PathLike[str]) -> Path:
    """Write a robot file atomically."""
    return atomic_write_text(path, robot_to_yaml(chain))


def read_robot_yaml(path: str | os.PathLike[str]) -> SerialChain:
    """Read a robot file (INTERFACE.md schema)."""
    data = load_yaml(read_text(path), str(path), error=RobotModelError)
    return robot_from_dict(data, source=str(path))


def load_robot(spec: str | os.PathLike[str]) -> SerialChain:
    """A built-in robot by name, or a robot file by path."""
    if isinstance(spec, str) and spec in BUILTIN_ROBOTS:
        return builtin_robot(spec)
    path = Path(spec)
    if not path.exists():
        raise RobotModelError(
            f"not a built-in robot ({', '.join(BUILTIN_ROBOTS)}) nor an existing file",
            source=str(spec),
        )
    return read_robot_yaml(path)
