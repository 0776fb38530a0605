"""Command: robocal render (synthetic phone video with ground truth)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from robocal.cli.app import RobotOpt, app, deferred, out
from robocal.cli.checks import check_outputs, check_seed
from robocal.cli.parse import grid_size, intervals, numbers
from robocal.errors import InputError
from robocal.io import read_joints_csv
from robocal.robot_file import load_robot


@app.command("render")
def render(
    joints: Annotated[Path, typer.Argument(help="Joint log CSV: t (s), q1..qN (deg).")],
    robot: RobotOpt,
    plane: Annotated[str, typer.Option("--plane", help="Measurement plane: xz or yz.")],
    out_path: Annotated[Path, typer.Option("--out", help="Output video (.mp4 or .mov).")],
    at: Annotated[float, typer.Option("--at", help="Plane offset: y for xz, x for yz (mm).")] = 0.0,
    truth: Annotated[
        Path | None, typer.Option("--truth", help="Ground truth CSV (default: VIDEO.truth.csv).")
    ] = None,
    scene: Annotated[
        Path | None, typer.Option("--scene", help="Scene file (default: VIDEO.scene.yaml).")
    ] = None,
    calib: Annotated[
        Path | None,
        typer.Option(
            "--calib",
            help="Plane calibration a perfect click gives (default: VIDEO.calib.yaml).",
        ),
    ] = None,
    size: Annotated[
        str, typer.Option("--size", help="Image size WIDTHxHEIGHT (px).")
    ] = "1920x1080",
    fps: Annotated[float, typer.Option("--fps", help="Frame rate (frames/s).")] = 30.0,
    vfr: Annotated[
        float, typer.Option("--vfr", help="Frame-time jitter, std in frame periods (0: constant).")
    ] = 0.0,
    focal: Annotated[
        float | None, typer.Option("--focal", help="Focal length, px (default: 1450 × W/1920).")
    ] = None,
    distance: Annotated[
        float, typer.Option("--distance", help="Camera to plane centre (mm).")
    ] = 1450.0,
    tilt: Annotated[
        str | None, typer.Option("--tilt", help="Camera tilts about its x and y axes: DEG,DEG.")
    ] = None,
    roll: Annotated[float, typer.Option("--roll", help="Camera roll (deg).")] = 0.0,
    distortion: Annotated[
        str | None, typer.Option("--distortion", help="Lens distortion k1,k2[,p1,p2,k3].")
    ] = None,
    exposure: Annotated[
        float, typer.Option("--exposure", help="Exposure time (s); 0: no motion blur.")
    ] = 1 / 120,
    row_time: Annotated[
        float, typer.Option("--row-time", help="Rolling-shutter delay per row (s).")
    ] = 0.0,
    noise: Annotated[float, typer.Option("--noise", help="Sensor noise std (grey levels).")] = 2.0,
    marker: Annotated[float, typer.Option("--marker", help="Marker disc radius (mm).")] = 6.0,
    links: Annotated[bool, typer.Option("--links", help="Draw the robot's links.")] = False,
    occlude: Annotated[
        str | None, typer.Option("--occlude", help="Hide the marker during T0:T1,... (video s).")
    ] = None,
    lead_in: Annotated[float, typer.Option("--lead-in", help="Rest before the log (s).")] = 0.0,
    lead_out: Annotated[float, typer.Option("--lead-out", help="Rest after the log (s).")] = 0.0,
    crf: Annotated[int, typer.Option("--crf", help="H.264 quality (0 lossless … 51).")] = 16,
    preset: Annotated[str, typer.Option("--preset", help="libx264 preset.")] = "fast",
    seed: Annotated[int, typer.Option("--seed", help="Random seed.")] = 0,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
) -> None:
    """Render a synthetic phone video of the tool marker following a joint log.

    Writes the H.264 video, its ground truth (per frame: t, u, v, plane and base coordinates),
    a scene file (camera, stick, reference markers; mm and degrees) and the CALIB.yaml of the
    stick and reference crosses at their exact pixels (what robocal pick writes for a real
    video). Prints the marker's pixel in frame 0, for robocal track --start.
    """
    check_seed(seed)
    stem = out_path.with_suffix("")
    truth_path = truth if truth is not None else Path(f"{stem}.truth.csv")
    scene_path = scene if scene is not None else Path(f"{stem}.scene.yaml")
    calib_path = calib if calib is not None else Path(f"{stem}.calib.yaml")
    check_outputs(
        [
            ("--out", out_path),
            ("--truth", truth_path),
            ("--scene", scene_path),
            ("--calib", calib_path),
        ]
    )
    render = "robocal.simulate.render"  # loaded here: OpenCV, PyAV and scipy.sparse
    RenderConfig, joint_motion = deferred(render, "RenderConfig"), deferred(render, "joint_motion")
    render_video = deferred(render, "render_video")
    scene_calibration = deferred(render, "scene_calibration")
    chain = load_robot(robot)
    table = read_joints_csv(joints, chain.n_joints)
    if table.t is None:
        raise InputError("expected a column t (s): rendering needs time stamps", source=str(joints))
    width, height = grid_size(size, "--size", "WIDTHxHEIGHT in pixels")
    tilts = numbers(tilt, (2,), "--tilt", "degrees") or [0.0, 0.0]
    dist = numbers(distortion, (2, 5), "--distortion", "dimensionless")
    dist = [*dist, 0.0, 0.0, 0.0][:5] if dist else [0.0] * 5
    if plane not in ("xz", "yz"):
        raise InputError(f"expected xz or yz, got {plane!r}", source="--plane")
    config = RenderConfig(
        width=width,
        height=height,
        focal=focal,
        distortion=tuple(dist),  # type: ignore[arg-type]
        distance=distance,
        tilt=(math.radians(tilts[0]), math.radians(tilts[1])),
        roll=math.radians(roll),
        marker_radius=marker,
        links=links,
        occlusions=intervals(occlude, "--occlude"),
        fps=fps,
        pts_jitter=vfr,
        exposure=exposure,
        row_time=row_time,
        noise=noise,
        lead_in=lead_in,
        lead_out=lead_out,
        crf=crf,
        preset=preset,
        seed=seed,
    )
    motion = joint_motion(chain, table.t, table.q)
    if quiet:
        result = render_video(
            out_path,
            motion,
            plane=plane,
            at=at,
            config=config,
            truth_path=truth_path,
            scene_path=scene_path,
        )
    else:
        with Progress(console=Console(stderr=True), transient=True) as bar:
            task = bar.add_task("rendering", total=None)
            result = render_video(
                out_path,
                motion,
                plane=plane,
                at=at,
                config=config,
                truth_path=truth_path,
                scene_path=scene_path,
                progress=lambda done, total: bar.update(task, completed=done, total=total),
            )
    scene_calibration(result.scene).to_yaml(calib_path)
    cam = result.scene.camera
    t = result.truth.t
    u0, v0 = result.truth.uv[0]
    summary = Table(
        title=f"synthetic video of {chain.name} in the {plane} plane", show_header=False
    )
    summary.add_column("what")
    summary.add_column("value", justify="right")
    rows = [
        ("frames", f"{len(t)} over {t[-1]:.3f} s"),
        ("image", f"{cam.width} × {cam.height} px, f = {cam.focal:.1f} px"),
        ("scale at the plane", f"{distance / cam.focal:.4f} mm/px"),
        ("marker radius", f"{marker * cam.focal / distance:.2f} px"),
        ("log time of the first frame", f"{result.scene.settings['time_offset']:.6f} s"),
        ("speed", f"{result.frames_per_second:.1f} frames/s"),
    ]
    for what, value in rows:
        summary.add_row(what, value)
    if not quiet:
        out.print(summary)
    out.print(f"wrote {out_path}, {truth_path}, {scene_path} and {calib_path}")
    out.print(f"marker in frame 0 at {u0:.1f},{v0:.1f} px (robocal track --start)")
