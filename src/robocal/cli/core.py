"""Commands on robot models, plans and simulation: robots, fk, plan, simulate, study."""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from robocal.cli.app import RobotOpt, app, deferred, number_columns, out
from robocal.cli.checks import (
    MAX_PLAN_POINTS,
    MAX_STUDY_POSES,
    MAX_STUDY_TRIALS,
    check_count,
    check_outputs,
    check_positive,
    check_seed,
)
from robocal.cli.parse import grid_size, number_pair, numbers, parse_parameter_deltas
from robocal.errors import InputError
from robocal.files import atomic_write_text
from robocal.identify.design import undetermined_parameters
from robocal.io import read_joints_csv, write_observations_csv
from robocal.model.kinematics import tcp_position
from robocal.model.robots import BUILTIN_ROBOTS, builtin_robot
from robocal.plan.defaults import default_spec, placed_spec, plan_from_spec
from robocal.plan.excitation import excitation
from robocal.plan.paths import named_plane
from robocal.plan.rapid import rapid_module
from robocal.robot_file import load_robot, write_robot_yaml
from robocal.simulate.observe import simulate_observations
from robocal.simulate.perturb import PAPER_CLEARANCES
from robocal.simulate.study import run_study
from robocal.tables import format_number, read_table, write_csv, write_json


@app.command()
def robots() -> None:
    """List the built-in robots."""
    table = Table(title="built-in robots")
    for col in ("name", "convention", "joints", "TCP at q = 0 (mm)", "source"):
        table.add_column(col)
    for name in BUILTIN_ROBOTS:
        chain = builtin_robot(name)
        tcp = tcp_position(chain, np.zeros(chain.n_joints))[0]
        table.add_row(
            name,
            chain.convention,
            str(chain.n_joints),
            ", ".join(f"{v:.2f}" for v in tcp),
            chain.source,
        )
    out.print(number_columns(table))


@app.command()
def fk(
    joints: Annotated[Path, typer.Argument(help="CSV with q1..qN (deg), optional t (s).")],
    robot: RobotOpt,
    out_path: Annotated[
        Path | None, typer.Option("--out", help="Output CSV (default: standard output).")
    ] = None,
) -> None:
    """Tool positions x, y, z (mm) for each row of joint angles."""
    check_outputs([("--out", out_path)])
    chain = load_robot(robot)
    table = read_joints_csv(joints, chain.n_joints)
    p = tcp_position(chain, table.q)
    header = [f"q{i + 1}" for i in range(chain.n_joints)] + ["x", "y", "z"]
    columns = [*np.degrees(table.q).T, *p.T]
    if table.t is not None:
        header, columns = ["t", *header], [table.t, *columns]
    if out_path is None:
        typer.echo(",".join(header))
        for row in zip(*columns, strict=True):
            typer.echo(",".join(format_number(v) for v in row))
    else:
        write_csv(out_path, header, columns)
        out.print(f"wrote {len(p)} positions to {out_path}")


_PAIR = "two numbers A,B (mm)"


@app.command()
def plan(
    robot: RobotOpt,
    plane: Annotated[str, typer.Option("--plane", help="xz, yz or validation.")],
    out_path: Annotated[Path, typer.Option("--out", help="Joint CSV: t, q1..qN (deg).")],
    at: Annotated[float, typer.Option("--at", help="Plane offset: y for xz, x for yz (mm).")] = 0.0,
    shape: Annotated[
        str | None,
        typer.Option(
            "--shape", help="raster, rectangle, circle, lissajous, polyline or volume (3-D)."
        ),
    ] = None,
    n: Annotated[
        int | None,
        typer.Option(
            "--n",
            help=f"Number of path points (at most {MAX_PLAN_POINTS}; default 200), or of "
            "poses selected for a volume (default 24).",
        ),
    ] = None,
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
    depth: Annotated[
        float | None,
        typer.Option("--depth", help="Volume: slab thickness about the plane (mm)."),
    ] = None,
    distance: Annotated[
        float, typer.Option("--distance", help="Volume: camera to plane centre (mm), as render.")
    ] = 1450.0,
    image_size: Annotated[
        str, typer.Option("--image-size", help="Volume: image WIDTHxHEIGHT (px), as render.")
    ] = "1920x1080",
    focal: Annotated[
        float | None,
        typer.Option("--focal", help="Volume: focal length, px (default: 1450 × W/1920)."),
    ] = None,
    tilt: Annotated[
        str | None, typer.Option("--tilt", help="Volume: camera tilts DEG,DEG, as render.")
    ] = None,
    roll: Annotated[float, typer.Option("--roll", help="Volume: camera roll (deg).")] = 0.0,
) -> None:
    """Plan a constant-orientation tool path in a plane, with its excitation figures and the
    parameters this plane alone cannot determine."""
    volume = shape == "volume"
    n = n if n is not None else (24 if volume else 200)
    check_count(n, "--n", 1, MAX_PLAN_POINTS)
    check_outputs([("--out", out_path), ("--rapid", rapid)])
    chain = load_robot(robot)
    direction = numbers(tool_direction, (3,), "--tool-direction", "DX,DY,DZ") or None
    if volume:
        _plan_volume(
            chain, robot, plane, out_path, at, n, center, size, speed, dwell, rapid, direction,
            depth, distance, image_size, focal, tilt, roll,
        )  # fmt: skip
        return
    if depth is not None:
        raise InputError("--depth is for --shape volume", source="--depth")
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


def _plan_volume(
    chain, robot, plane, out_path, at, n, center, size, speed, dwell, rapid, direction,
    depth, distance, image_size, focal, tilt, roll,
) -> None:  # fmt: skip
    """``plan --shape volume``: a 3-D path in the camera's view (:mod:`robocal.view_plan`)."""
    if depth is None:
        raise InputError("--shape volume needs --depth (mm)", source="--depth")
    if plane not in ("xz", "yz"):
        raise InputError(f"expected xz or yz for a volume, got {plane!r}", source="--plane")
    if dwell > 0:
        raise InputError("a volume is filmed in continuous motion: expected --dwell 0")
    render = "robocal.simulate.render"  # loaded here: OpenCV, PyAV
    config_type = deferred(render, "RenderConfig")
    plan_view = deferred("robocal.view_plan", "plan_view")
    width, height = grid_size(image_size, "--image-size", "WIDTHxHEIGHT in pixels")
    tilts = numbers(tilt, (2,), "--tilt", "degrees") or [0.0, 0.0]
    config = config_type(
        width=width,
        height=height,
        focal=focal,
        distance=distance,
        tilt=(np.radians(tilts[0]), np.radians(tilts[1])),
        roll=np.radians(roll),
    )
    geometry = named_plane(plane, at)
    if chain.n_joints == 6 and chain.name.startswith("abb-irb120"):
        spec = placed_spec(chain, geometry, direction)
    else:
        spec = default_spec(chain, plane, at, tool_direction=direction)
    size_wh = number_pair(size, "--size", _PAIR) if size is not None else (spec.width, spec.height)
    spec = replace(
        spec,
        center=number_pair(center, "--center", _PAIR) if center is not None else spec.center,
        width=size_wh[0],
        height=size_wh[1],
        shape="volume",
    )
    result = plan_view(chain, spec, config, depth=depth, n=n, at=at, max_speed=np.radians(speed))
    traj = result.trajectory
    program = None
    if rapid is not None:
        program = rapid_module(traj.q, t=traj.t, mode="continuous", wait=1.0, robot=chain.name)
    header = ["t", *(f"q{i + 1}" for i in range(chain.n_joints))]
    write_csv(out_path, header, [traj.t, *np.degrees(traj.q).T])
    if program is not None:
        atomic_write_text(rapid, program)
    exc = result.view.excitation
    table = Table(
        title=f"plan volume about {plane} ({n} poses of {result.n_candidates} in view, "
        f"{len(traj.t)} points, {traj.duration:.1f} s)"
    )
    table.add_column("measure")
    table.add_column("value", justify="right")
    table.add_row("condition number (pixels, camera projected out)", f"{exc.condition_number:.4g}")
    for key in ("o1", "o2", "o3", "o4", "o5"):
        table.add_row(f"{key.upper()} (unit-norm columns)", f"{getattr(exc, key):.4g}")
    for name, std in zip(result.view.names, result.view.std, strict=True):
        shown = f"{np.degrees(std):.3g} deg" if name.startswith("theta") else f"{std:.3g} mm"
        table.add_row(f"predicted std {name} (0.05 px)", shown)
    out.print(number_columns(table))
    if result.view.held:
        out.print(
            "this view alone cannot determine (camera pose and focal length estimated, 0.05 px "
            "noise): " + "; ".join(f.reason for f in result.view.held)
        )
    cam = result.camera
    out.print(
        f"render with: robocal render {out_path} --robot {robot} --plane {plane} --at {at:g} "
        f"--size {cam.width}x{cam.height} --distance {distance:g}"
        + (f" --focal {focal:g}" if focal else "")
        + (f" --tilt {tilts[0]:g},{tilts[1]:g}" if tilt else "")
        + (f" --roll {roll:g}" if roll else "")
    )
    out.print(f"wrote {out_path}" + (f" and {rapid}" if rapid else ""))


@app.command()
def simulate(
    joints: Annotated[Path, typer.Argument(help="Joint CSV: q1..qN (deg), optional t.")],
    robot: RobotOpt,
    plane: Annotated[str, typer.Option("--plane", help="xz, yz or 3d.")],
    out_path: Annotated[Path, typer.Option("--out", help="Observation CSV to write.")],
    perturb: Annotated[
        str | None,
        typer.Option("--perturb", help="'paper' (d1, d4, d6 + 0.5 mm) or NAME=DELTA,..."),
    ] = None,
    noise: Annotated[float, typer.Option("--noise", help="Gaussian noise std (mm).")] = 0.0,
    seed: Annotated[int, typer.Option("--seed", help="Random seed.")] = 0,
    outliers: Annotated[
        float, typer.Option("--outliers", help="Fraction of rows with a gross error.")
    ] = 0.0,
    with_sigma: Annotated[
        bool, typer.Option("--with-sigma", help="Write the noise as a sigma column.")
    ] = False,
    true_robot: Annotated[
        Path | None, typer.Option("--true-robot", help="Write the simulated true robot YAML.")
    ] = None,
) -> None:
    """Simulate plane measurements of a robot with errors ("CAD with errors")."""
    check_seed(seed)
    check_positive(noise, "--noise", "mm", zero=True)
    if not 0.0 <= outliers <= 1.0:
        raise InputError(f"expected a fraction from 0 to 1, got {outliers}", source="--outliers")
    check_outputs([("--out", out_path), ("--true-robot", true_robot)])
    chain = load_robot(robot)
    if perturb is None:
        deltas: dict[str, float] = {}
    elif perturb == "paper":
        deltas = dict(PAPER_CLEARANCES)
    else:
        deltas = parse_parameter_deltas(perturb, chain)
    truth = chain.shifted(deltas).renamed(f"{chain.name}-true")
    table = read_joints_csv(joints, chain.n_joints)
    obs = simulate_observations(
        truth,
        table.q,
        plane,
        noise,
        np.random.default_rng(seed),
        t=table.t,
        with_sigma=with_sigma,
        outlier_fraction=outliers,
        source=str(joints),
    )
    write_observations_csv(out_path, obs)
    if true_robot is not None:
        write_robot_yaml(truth, true_robot)
    out.print(f"wrote {obs.n_rows} observations ({plane}) to {out_path}")


@app.command()
def study(
    robot: RobotOpt,
    out_path: Annotated[Path, typer.Option("--out", help="STUDY.json to write.")],
    tolerance: Annotated[
        float, typer.Option("--tolerance", help="Half-width of the uniform length error (mm).")
    ] = 0.5,
    trials: Annotated[
        int,
        typer.Option("--trials", help=f"Monte Carlo trials (at most {MAX_STUDY_TRIALS})."),
    ] = 200,
    noise: Annotated[float, typer.Option("--noise", help="Measurement noise std (mm).")] = 0.05,
    n: Annotated[
        int, typer.Option("--n", help=f"Poses per plane (at most {MAX_STUDY_POSES}).")
    ] = 100,
    seed: Annotated[int, typer.Option("--seed", help="Random seed.")] = 0,
    processes: Annotated[
        int | None, typer.Option("--processes", help="Local worker processes (default: all).")
    ] = None,
    scheduler: Annotated[
        str | None, typer.Option("--scheduler", help="Dask scheduler ADDRESS.")
    ] = None,
) -> None:
    """Monte Carlo tolerance study: simulate, identify and validate many robots with errors."""
    check_count(trials, "--trials", 1, MAX_STUDY_TRIALS)
    check_count(n, "--n", 1, MAX_STUDY_POSES)
    if processes is not None:
        check_count(processes, "--processes", 1, 256)
    check_seed(seed)
    check_positive(tolerance, "--tolerance", "mm")
    check_positive(noise, "--noise", "mm", zero=True)
    check_outputs([("--out", out_path)])
    chain = load_robot(robot)
    plans = {p: plan_from_spec(chain, default_spec(chain, p), n).poses for p in ("xz", "yz")}
    validation = plan_from_spec(chain, default_spec(chain, "validation"), n).poses
    # a scheduler runs the trials on its cluster: no local worker count then (unless given)
    workers = processes if scheduler is not None else (processes or os.cpu_count())
    with Progress(console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task("trials", total=trials)
        result = run_study(
            chain,
            plans,
            tolerance=tolerance,
            noise=noise,
            n_trials=trials,
            seed=seed,
            validation_q=validation,
            processes=workers,
            scheduler=scheduler,
            progress=lambda done, total: bar.update(task, completed=done),
        )
    write_json(out_path, result.to_dict())
    summary = result.summary()
    table = Table(title=f"tolerance study: {trials} trials, ±{tolerance} mm, noise {noise} mm")
    for col in ("parameter", "mean error", "std", "mean reported std", "p95 |error|", "max"):
        table.add_column(col, justify="right")
    for name, s in summary["parameters"].items():
        row = (
            s["mean"],
            s["std"],
            s["mean_reported_std"],
            s["abs_error"]["p95"],
            s["abs_error"]["max"],
        )
        table.add_row(name, *(f"{v:.4f}" for v in row))
    out.print(number_columns(table))
    val = summary["validation"]
    out.print(
        "validation rms (mean / p95): nominal "
        f"{val['nominal']['rms']['mean']:.4f} / {val['nominal']['rms']['p95']:.4f} mm → "
        f"calibrated {val['calibrated']['rms']['mean']:.4f} / "
        f"{val['calibrated']['rms']['p95']:.4f} mm"
    )
    out.print(f"failed trials: {summary['n_failed']} · wrote {out_path}")
