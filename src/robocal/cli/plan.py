"""Command: robocal plan (a calibration path in a plane, its excitation and blind spots).

Its options and help are here; the work is in :mod:`robocal.cli.plan_run`, loaded when the
command runs, so ``--help`` loads none of the library.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from robocal.cli.app import RobotOpt, app, deferred
from robocal.cli.checks import MAX_PLAN_POINTS


@app.command()
def plan(
    robot: RobotOpt,
    plane: Annotated[str, typer.Option("--plane", help="xz, yz or validation.")],
    out_path: Annotated[Path, typer.Option("--out", help="Joint CSV: t, q1..qN (deg).")],
    at: Annotated[float, typer.Option("--at", help="Plane offset: y for xz, x for yz (mm).")] = 0.0,
    shape: Annotated[
        str | None,
        typer.Option("--shape", help="raster, rectangle, circle, lissajous or polyline."),
    ] = None,
    n: Annotated[
        int, typer.Option("--n", help=f"Number of path points (at most {MAX_PLAN_POINTS}).")
    ] = 200,
    center: Annotated[
        str | None, typer.Option("--center", help="Centre U,V in the plane (mm).")
    ] = None,
    size: Annotated[str | None, typer.Option("--size", help="Width,height (mm).")] = None,
    points: Annotated[
        Path | None, typer.Option("--points", help="CSV with u, v (mm) for --shape polyline.")
    ] = None,
    speed: Annotated[float, typer.Option("--speed", help="Largest joint speed (deg/s).")] = 20.0,
    dwell: Annotated[
        float, typer.Option("--dwell", help="Stop at each point (s); 0 = continuous.")
    ] = 0.0,
    rapid: Annotated[
        Path | None, typer.Option("--rapid", help="Also write an ABB RAPID module (.mod).")
    ] = None,
    tool_direction: Annotated[
        str | None,
        typer.Option(
            "--tool-direction",
            help="DX,DY,DZ: the tool axis to keep (base frame); default for a plane at an "
            "offset: horizontal in the plane if it fits, else tilted, else along the normal.",
        ),
    ] = None,
) -> None:
    """Plan a constant-orientation tool path in a plane, with its excitation figures and the
    parameters this plane alone cannot determine."""
    deferred("robocal.cli.plan_run", "run_plan")(
        robot=robot,
        plane=plane,
        out_path=out_path,
        at=at,
        shape=shape,
        n=n,
        center=center,
        size=size,
        points=points,
        speed=speed,
        dwell=dwell,
        rapid=rapid,
        tool_direction=tool_direction,
    )
