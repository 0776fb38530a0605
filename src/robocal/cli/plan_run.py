"""The work of plan: the path, its excitation figures and blind spots, the files written."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
from rich.table import Table

from robocal.cli.app import number_columns, out
from robocal.cli.checks import MAX_PLAN_POINTS, check_count, check_outputs
from robocal.cli.parse import number_pair, numbers
from robocal.errors import InputError
from robocal.files import atomic_write_text
from robocal.identify.design import undetermined_parameters
from robocal.plan.defaults import default_spec, plan_from_spec
from robocal.plan.excitation import excitation
from robocal.plan.rapid import rapid_module
from robocal.robot_file import load_robot
from robocal.tables import read_table, write_csv

_PAIR = "two numbers A,B (mm)"


def run_plan(
    *,
    robot: str,
    plane: str,
    out_path: Path,
    at: float,
    shape: str | None,
    n: int,
    center: str | None,
    size: str | None,
    points: Path | None,
    speed: float,
    dwell: float,
    rapid: Path | None,
    tool_direction: str | None,
) -> None:
    """The work of ``robocal plan`` (options: :mod:`robocal.cli.plan`)."""
    check_count(n, "--n", 1, MAX_PLAN_POINTS)
    check_outputs([("--out", out_path), ("--rapid", rapid)])
    chain = load_robot(robot)
    direction = numbers(tool_direction, (3,), "--tool-direction", "DX,DY,DZ") or None
    spec = default_spec(chain, plane, at, tool_direction=direction)
    size_wh = number_pair(size, "--size", _PAIR) if size is not None else (spec.width, spec.height)
    poly = None
    if points is not None:
        table = read_table(points)
        table.require(["u", "v"])
        poly = np.column_stack([table.numbers("u", what="mm"), table.numbers("v", what="mm")])
    spec = replace(
        spec,
        center=number_pair(center, "--center", _PAIR) if center is not None else spec.center,
        width=size_wh[0],
        height=size_wh[1],
        shape=shape or ("polyline" if poly is not None else spec.shape),
    )
    if n < len(chain.length_names):
        raise InputError(
            f"expected at least {len(chain.length_names)} points (the number of length "
            f"parameters), got {n}",
            source="--n",
        )
    traj = plan_from_spec(chain, spec, n, max_speed=np.radians(speed), dwell=dwell, points=poly)
    measured = "3d" if plane == "validation" else plane
    exc = excitation(chain, traj.poses, chain.length_names, measured)
    header = ["t", *(f"q{i + 1}" for i in range(chain.n_joints))]
    program = None
    if rapid is not None:
        stop = dwell > 0
        program = rapid_module(
            traj.poses,
            t=None if stop else traj.t,
            mode="stop" if stop else "continuous",
            wait=dwell if stop else 1.0,
            robot=chain.name,
        )
    write_csv(out_path, header, [traj.t, *np.degrees(traj.q).T])
    if program is not None:
        atomic_write_text(rapid, program)
    table = Table(title=f"plan {plane} ({spec.shape}, {n} points, {traj.duration:.1f} s)")
    table.add_column("measure")
    table.add_column("value", justify="right")
    table.add_row("condition number (lengths, eq. 7)", f"{exc.condition_number:.4g}")
    for key in ("o1", "o2", "o3", "o4", "o5"):
        table.add_row(f"{key.upper()} (unit-norm columns)", f"{getattr(exc, key):.4g}")
    out.print(number_columns(table))
    blind = undetermined_parameters(chain, traj.poses, measured)
    if blind:
        out.print(
            "this plan alone cannot determine (lengths and offsets, 0.05 mm noise): "
            + "; ".join(f.reason for f in blind)
        )
    out.print(f"wrote {out_path}" + (f" and {rapid}" if rapid else ""))
