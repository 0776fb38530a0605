"""Readers and writers for the file formats of INTERFACE.md.

This is the only place where degrees become radians (and back). Every writer is atomic:
it writes a temporary file in the target folder and renames it, so a failure never leaves a
partial output file.
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from robocal.errors import InputError, RobotModelError
from robocal.files import Number, atomic_write_text, load_yaml, read_text
from robocal.model.chain import SerialChain
from robocal.model.robots import BUILTIN_ROBOTS, builtin_robot
from robocal.model.rotations import rpy_matrix
from robocal.observations import (
    AXES,
    DEFAULT_SURFACE_LABEL,
    PLANE_LABEL_PATTERN,
    DistanceObservations,
    Observations,
    PlaneContactObservations,
    default_plane_label,
)

__all__ = [
    "JointTable",
    "Table",
    "format_number",
    "load_robot",
    "read_distance_csv",
    "read_joints_csv",
    "read_json",
    "read_measurements_csv",
    "read_observations_csv",
    "read_robot_yaml",
    "read_surface_csv",
    "read_table",
    "robot_from_dict",
    "robot_to_dict",
    "robot_to_yaml",
    "write_csv",
    "write_distance_csv",
    "write_json",
    "write_observations_csv",
    "write_robot_yaml",
]


def format_number(value: float) -> str:
    """A CSV cell: NaN → empty; otherwise rounded to 1e-9 (mm, deg, s) and printed compactly."""
    if math.isnan(value):
        return ""
    text = f"{round(float(value), 9):.15g}"
    return "0" if text == "-0" else text


def _text_cell(value: str) -> str:
    if any(ch in value for ch in ',"\n\r'):
        raise InputError(f"a text cell may not hold a comma, quote or newline: {value!r}")
    return value


def write_csv(
    path: str | os.PathLike[str],
    header: Sequence[str],
    columns: Sequence[Iterable[Any]],
    comments: Sequence[str] = (),
) -> Path:
    """Write columns of numbers (or text) as a CSV file (NaN becomes an empty cell), atomically.

    Parameters
    ----------
    path : path-like
    header : sequence of str
        Column names.
    columns : sequence of array_like of shape (n_rows,)
        One per header entry: numbers, or text (a column of ``str`` is written as is).
    comments : sequence of str
        Lines written first, each prefixed with ``# ``.
    """
    cols: list[Any] = []
    for c in columns:
        values = list(c) if not isinstance(c, np.ndarray) else c
        if len(values) and all(isinstance(v, str) for v in values):
            cols.append([_text_cell(v) for v in values])
        else:
            cols.append([format_number(v) for v in np.asarray(values, dtype=float)])
    if len(cols) != len(header):
        raise ValueError(f"{len(header)} header names but {len(cols)} columns")
    lines = [f"# {c}" for c in comments]
    lines.append(",".join(header))
    if cols:
        lines.extend(",".join(row) for row in zip(*cols, strict=True))
    return atomic_write_text(path, "\n".join(lines) + "\n")


def write_json(path: str | os.PathLike[str], data: Any) -> Path:
    """Write ``data`` as indented JSON, atomically. NaN is refused (it is not JSON)."""
    return atomic_write_text(path, json.dumps(data, indent=2, allow_nan=False) + "\n")


def read_json(path: str | os.PathLike[str]) -> Any:
    """Read a JSON file, with a clear error when it is missing or malformed."""
    text = read_text(path)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON: {exc.msg}", source=str(path), line=exc.lineno) from None
    except RecursionError:
        raise InputError("JSON document nested too deeply", source=str(path)) from None


# --------------------------------------------------------------------------- CSV tables
@dataclass(frozen=True)
class Table:
    """A CSV file as text cells.

    Attributes
    ----------
    source : str
        File name.
    header : tuple of str
        Column names (whitespace stripped).
    rows : list of list of str
        Data cells (whitespace stripped), one list per data row.
    lines : list of int
        The 1-based file line of each data row.
    """

    source: str
    header: tuple[str, ...]
    rows: list[list[str]]
    lines: list[int]

    def require(self, names: Iterable[str]) -> None:
        """Raise if any of ``names`` is not a column."""
        missing = [n for n in names if n not in self.header]
        if missing:
            raise InputError(
                f"missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)} "
                f"(header has: {', '.join(self.header) or 'nothing'})",
                source=self.source,
                column=missing[0],
            )

    def strings(self, name: str) -> list[str]:
        """One column as text cells (missing trailing cells are empty strings)."""
        col = self.header.index(name)
        return [cells[col] if col < len(cells) else "" for cells in self.rows]

    def numbers(self, name: str, *, allow_empty: bool = False, what: str = "") -> NDArray:
        """One column as floats; empty cells are NaN when ``allow_empty``.

        Raises
        ------
        InputError
            Naming the row, line and column of the first bad cell.
        """
        col = self.header.index(name)
        out = np.empty(len(self.rows))
        unit = f" ({what})" if what else ""
        for r, (cells, line) in enumerate(zip(self.rows, self.lines, strict=True)):
            cell = cells[col] if col < len(cells) else ""
            if cell == "":
                if not allow_empty:
                    raise InputError(
                        f"expected a number{unit}, got an empty cell",
                        source=self.source,
                        row=r + 1,
                        line=line,
                        column=name,
                    )
                out[r] = np.nan
                continue
            try:
                value = float(cell)
            except ValueError:
                value = math.nan
                ok = False
            else:
                ok = math.isfinite(value)
            if not ok:
                raise InputError(
                    f"expected a finite number{unit}, got '{cell}'",
                    source=self.source,
                    row=r + 1,
                    line=line,
                    column=name,
                )
            out[r] = value
        return out


def read_table(path: str | os.PathLike[str]) -> Table:
    """Read a CSV file per INTERFACE.md: one header row, ``#`` comment lines, blank lines skipped.

    Raises
    ------
    InputError
        Missing file, no header, or no data rows.
    """
    text = read_text(path)
    source = str(path)
    header: tuple[str, ...] | None = None
    rows: list[list[str]] = []
    lines: list[int] = []
    for line_no, raw in enumerate(text.splitlines(), start=1):
        stripped = raw.strip()
        if not stripped or stripped.startswith("#"):
            continue
        cells = [c.strip() for c in next(csv.reader([raw]))]
        if header is None:
            header = tuple(cells)
            dup = sorted({c for c in header if header.count(c) > 1})
            if dup:
                raise InputError(
                    f"duplicate column name {dup[0]!r}", source=source, line=line_no, column=dup[0]
                )
            continue
        if len(cells) > len(header):
            raise InputError(
                f"expected at most {len(header)} cells (the header's count), got {len(cells)}",
                source=source,
                row=len(rows) + 1,
                line=line_no,
            )
        rows.append(cells)
        lines.append(line_no)
    if header is None:
        raise InputError("empty file: expected a header row and data rows", source=source)
    if not rows:
        raise InputError("no data rows after the header", source=source)
    return Table(source, header, rows, lines)


def _joint_columns(table: Table, n_joints: int) -> list[str]:
    names = [f"q{i + 1}" for i in range(n_joints)]
    extra = sorted(
        (c for c in table.header if c[:1] == "q" and c[1:].isdigit() and int(c[1:]) > n_joints),
        key=lambda c: int(c[1:]),
    )
    if extra:
        raise InputError(
            f"the robot has {n_joints} joints but the file has a column {extra[-1]}",
            source=table.source,
            column=extra[-1],
        )
    table.require(names)
    return names


@dataclass(frozen=True)
class JointTable:
    """Joint angles read from a CSV file.

    Attributes
    ----------
    q : ndarray of shape (n_rows, n_joints)
        Radians.
    t : ndarray of shape (n_rows,) or None
        Seconds, when the file has a ``t`` column.
    """

    q: NDArray[np.float64]
    t: NDArray[np.float64] | None


def read_joints_csv(path: str | os.PathLike[str], n_joints: int) -> JointTable:
    """Read ``q1 … qN`` (degrees) and an optional ``t`` (s).

    Returns
    -------
    JointTable
        Angles converted to radians.
    """
    table = read_table(path)
    names = _joint_columns(table, n_joints)
    q = np.column_stack([table.numbers(n, what="degrees") for n in names])
    t = table.numbers("t", what="seconds") if "t" in table.header else None
    return JointTable(np.radians(q), t)


def read_observations_csv(
    path: str | os.PathLike[str], n_joints: int, *, sigma: float | None = None
) -> Observations:
    """Read an observation file: ``q1 … qN`` (deg), any of ``x, y, z`` (mm), ``t``, ``sigma``.

    Parameters
    ----------
    path : path-like
    n_joints : int
        Joint count of the robot the file is for.
    sigma : float, optional
        Standard deviation (mm) for rows that have no ``sigma`` cell; overrides nothing that
        the file gives.

    Returns
    -------
    Observations
        Angles in radians.
    """
    table = read_table(path)
    names = _joint_columns(table, n_joints)
    axes = [a for a in AXES if a in table.header]
    if not axes:
        if "distance" in table.header:
            raise InputError(
                "this is a distance file (draw-wire / ball-bar): expected x, y, z columns "
                "here; read it with read_distance_csv or read_measurements_csv",
                source=table.source,
                column="distance",
            )
        raise InputError(
            "missing columns x, y, z: expected at least one measured coordinate column "
            f"(header has: {', '.join(table.header)})",
            source=table.source,
            column="x",
        )
    q = np.column_stack([table.numbers(n, what="degrees") for n in names])
    position = np.full((len(table.rows), 3), np.nan)
    for a in axes:
        position[:, AXES.index(a)] = table.numbers(a, allow_empty=True, what="mm")
    empty = np.flatnonzero(np.all(np.isnan(position), axis=1))
    if empty.size:
        r = int(empty[0])
        raise InputError(
            "row measures none of x, y, z (every coordinate cell is empty)",
            source=table.source,
            row=r + 1,
            line=table.lines[r],
            column=axes[0],
        )
    row_sigma = None
    if "sigma" in table.header:
        row_sigma = table.numbers("sigma", allow_empty=sigma is not None, what="mm")
        if sigma is not None:
            row_sigma = np.where(np.isnan(row_sigma), sigma, row_sigma)
        bad = np.flatnonzero(row_sigma <= 0)
        if bad.size:
            r = int(bad[0])
            raise InputError(
                f"sigma must be positive (mm), got {row_sigma[r]:g}",
                source=table.source,
                row=r + 1,
                line=table.lines[r],
                column="sigma",
            )
    elif sigma is not None:
        row_sigma = np.full(len(table.rows), float(sigma))
    t = table.numbers("t", what="seconds") if "t" in table.header else None
    plane = None
    if "plane" in table.header:
        labels = [c.lower() for c in table.strings("plane")]
        for r, label in enumerate(labels):
            if not PLANE_LABEL_PATTERN.match(label):
                raise InputError(
                    f"expected a plane label of letters and digits, got {label!r}",
                    source=table.source,
                    row=r + 1,
                    line=table.lines[r],
                    column="plane",
                )
        plane = np.array(labels)
    return Observations(
        q=np.radians(q),
        position=position,
        sigma=row_sigma,
        t=t,
        source=table.source,
        lines=np.asarray(table.lines),
        plane=plane,
    )


def _row_sigma(table: Table, sigma: float | None) -> NDArray | None:
    if "sigma" not in table.header:
        return None if sigma is None else np.full(len(table.rows), float(sigma))
    row_sigma = table.numbers("sigma", allow_empty=sigma is not None, what="mm")
    if sigma is not None:
        row_sigma = np.where(np.isnan(row_sigma), sigma, row_sigma)
    bad = np.flatnonzero(row_sigma <= 0)
    if bad.size:
        r = int(bad[0])
        raise InputError(
            f"sigma must be positive (mm), got {row_sigma[r]:g}",
            source=table.source,
            row=r + 1,
            line=table.lines[r],
            column="sigma",
        )
    return row_sigma


def read_distance_csv(
    path: str | os.PathLike[str], n_joints: int, *, sigma: float | None = None
) -> DistanceObservations:
    """Read a distance file (INTERFACE.md): ``q1 … qN`` (deg), ``distance`` (mm), ``[sigma]``.

    Parameters
    ----------
    path : path-like
    n_joints : int
        Joint count of the robot the file is for.
    sigma : float, optional
        Standard deviation (mm) for rows without a ``sigma`` cell.

    Returns
    -------
    DistanceObservations
        Angles in radians.
    """
    table = read_table(path)
    names = _joint_columns(table, n_joints)
    table.require(["distance"])
    q = np.column_stack([table.numbers(n, what="degrees") for n in names])
    distance = table.numbers("distance", what="mm")
    t = table.numbers("t", what="seconds") if "t" in table.header else None
    return DistanceObservations(
        q=np.radians(q),
        distance=distance,
        sigma=_row_sigma(table, sigma),
        t=t,
        source=table.source,
        lines=np.asarray(table.lines),
    )


def read_surface_csv(
    path: str | os.PathLike[str], n_joints: int, *, sigma: float | None = None
) -> PlaneContactObservations:
    """Read a plane-contact file: ``q1 … qN`` (deg), ``surface`` (label), ``[sigma]`` (mm).

    Every row is a pose at which the tool point touches a flat surface; rows with the same
    ``surface`` label (letters and digits, case-insensitive) lie on one plane, rows with an
    empty ``surface`` cell share the plane :data:`~robocal.observations.DEFAULT_SURFACE_LABEL`.
    An optional ``t`` column (s) is kept.

    Parameters
    ----------
    path : path-like
    n_joints : int
        Joint count of the robot the file is for.
    sigma : float, optional
        Standard deviation (mm) of the distance from the plane for rows without a ``sigma``
        cell.

    Returns
    -------
    PlaneContactObservations
        Angles in radians.

    Raises
    ------
    InputError
        A missing ``surface`` or joint column, a measured-coordinate or ``distance`` column
        (not a plane-contact file), a bad label, angle or sigma (naming row, line, column).
    """
    table = read_table(path)
    names = _joint_columns(table, n_joints)
    table.require(["surface"])
    other = [c for c in (*AXES, "distance") if c in table.header]
    if other:
        raise InputError(
            f"a plane-contact file has joint angles and a surface label only, got a column "
            f"{other[0]!r}: expected positions (x, y, z) or distances in a file of their own",
            source=table.source,
            column=other[0],
        )
    q = np.column_stack([table.numbers(n, what="degrees") for n in names])
    labels = [c.lower() or DEFAULT_SURFACE_LABEL for c in table.strings("surface")]
    for r, label in enumerate(labels):
        if not PLANE_LABEL_PATTERN.match(label):
            raise InputError(
                f"expected a surface label of letters and digits, got {label!r}",
                source=table.source,
                row=r + 1,
                line=table.lines[r],
                column="surface",
            )
    t = table.numbers("t", what="seconds") if "t" in table.header else None
    return PlaneContactObservations(
        q=np.radians(q),
        surface=np.array(labels),  # type: ignore[arg-type]
        sigma=_row_sigma(table, sigma),
        t=t,
        source=table.source,
        lines=np.asarray(table.lines),
    )


def read_measurements_csv(
    path: str | os.PathLike[str], n_joints: int, *, sigma: float | None = None
) -> Observations | DistanceObservations:
    """Read a position file or, when it has a ``distance`` column, a distance file."""
    table_header = read_table(path).header
    if "distance" in table_header and not any(a in table_header for a in AXES):
        return read_distance_csv(path, n_joints, sigma=sigma)
    return read_observations_csv(path, n_joints, sigma=sigma)


def write_distance_csv(path: str | os.PathLike[str], obs: DistanceObservations) -> Path:
    """Write a distance file: ``[t,] q1..qN`` (deg), ``distance`` (mm), ``[sigma]``."""
    header = [f"q{i + 1}" for i in range(obs.n_joints)]
    columns: list[NDArray] = [*np.degrees(obs.q).T, obs.distance]
    header.append("distance")
    if obs.t is not None:
        header, columns = ["t", *header], [obs.t, *columns]
    if obs.sigma is not None:
        header, columns = [*header, "sigma"], [*columns, obs.sigma]
    return write_csv(path, header, columns)


def write_observations_csv(path: str | os.PathLike[str], obs: Observations) -> Path:
    """Write an observation file (INTERFACE.md): ``[t,] q1..qN`` (deg), ``x, y, z`` (mm, empty
    where not measured), ``[sigma]``; only the coordinate columns some row measures. A
    ``plane`` column is added when the labels differ from the default derived on reading."""
    header = [f"q{i + 1}" for i in range(obs.n_joints)]
    columns: list[Any] = list(np.degrees(obs.q).T)
    axes = [i for i in range(3) if obs.measured[:, i].any()]
    header += [AXES[i] for i in axes]
    columns += [obs.position[:, i] for i in axes]
    if obs.t is not None:
        header, columns = ["t", *header], [obs.t, *columns]
    if obs.sigma is not None:
        header, columns = [*header, "sigma"], [*columns, obs.sigma]
    default = default_plane_label(obs.measured.any(axis=0))
    if obs.plane is not None and np.any(obs.plane != default):
        header, columns = [*header, "plane"], [*columns, [str(v) for v in obs.plane]]
    return write_csv(path, header, columns)


# --------------------------------------------------------------------------- robot files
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
