"""Commands that identify and validate: identify, validate."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from robocal.cli.app import RobotOpt, app, out
from robocal.errors import RobocalError
from robocal.identify.linear import identify_lengths
from robocal.identify.result import IdentificationResult
from robocal.io import (
    load_robot,
    read_json,
    read_observations_csv,
    robot_from_dict,
    write_json,
    write_robot_yaml,
)
from robocal.observations import stack_observations
from robocal.validate import compare_models


def _parameter_table(result: IdentificationResult, title: str) -> Table:
    table = Table(title=title)
    for col in ("parameter", "nominal", "identified", "difference", "std"):
        table.add_column(col, justify="right")
    for row in result.file_units():
        table.add_row(
            row["name"],
            f"{row['nominal']:.4f}",
            f"{row['value']:.4f}",
            f"{row['value'] - row['nominal']:+.4f}",
            f"{row['std']:.4f}",
        )
    return table


@app.command()
def identify(
    observations: Annotated[list[Path], typer.Argument(help="Observation CSV files (stacked).")],
    robot: RobotOpt,
    out_path: Annotated[Path, typer.Option("--out", help="RESULT.json to write.")],
    params: Annotated[
        str, typer.Option("--params", help="'lengths' or a comma-separated list of names.")
    ] = "lengths",
    sigma: Annotated[
        float | None,
        typer.Option("--sigma", help="Std of each coordinate (mm) for rows without sigma."),
    ] = None,
    robot_out: Annotated[
        Path | None, typer.Option("--robot-out", help="Also write the calibrated robot YAML.")
    ] = None,
) -> None:
    """Identify link lengths by least squares (the paper's eq. 7)."""
    if sigma is not None and not sigma > 0:
        raise RobocalError(f"--sigma: expected a positive number of mm, got {sigma}")
    chain = load_robot(robot)
    obs = [read_observations_csv(p, chain.n_joints, sigma=sigma) for p in observations]
    result = identify_lengths(chain, obs, params)
    write_json(out_path, result.to_dict())
    if robot_out is not None:
        write_robot_yaml(result.robot.renamed(f"{chain.name}-calibrated"), robot_out)
    out.print(_parameter_table(result, f"identified parameters ({chain.name}; mm, deg)"))
    out.print(
        f"condition number {result.condition_number:.4g} · residual RMS "
        f"{result.rms_residual:.4f} mm · {result.n_equations} equations · std from "
        f"{result.std_from}"
        + (f" · reduced χ² {result.reduced_chi2:.3f}" if result.reduced_chi2 is not None else "")
    )
    out.print(f"wrote {out_path}")


def _metrics_table(report: dict[str, Any]) -> Table:
    table = Table(title="validation (mm)")
    table.add_column("metric")
    models = [k for k in ("nominal", "calibrated") if report.get(k) is not None]
    for m in models:
        table.add_column(m, justify="right")
    first = report["nominal"]
    rows: list[tuple[str, Any]] = [("rms", lambda m: m["rms"])]
    for axis in first["mean_abs"]:
        rows.append((f"mean |e{axis}|", lambda m, a=axis: m["mean_abs"][a]))
        rows.append((f"max |e{axis}|", lambda m, a=axis: m["max_abs"][a]))
    rows += [
        ("mean 3-D", lambda m: m["mean_3d"]),
        ("max 3-D", lambda m: m["max_3d"]),
        ("relative error %", lambda m: m["relative_error_percent"]),
    ]
    for label, get in rows:
        cells = [get(report[m]) for m in models]
        table.add_row(label, *("—" if c is None else f"{c:.4f}" for c in cells))
    return table


@app.command()
def validate(
    observations: Annotated[list[Path], typer.Argument(help="Observation CSV file(s).")],
    robot: RobotOpt,
    out_path: Annotated[Path, typer.Option("--out", help="VALIDATION.json to write.")],
    calibration: Annotated[
        Path | None, typer.Option("--calibration", help="RESULT.json from identify.")
    ] = None,
) -> None:
    """Compare nominal and calibrated predictions with measured positions."""
    chain = load_robot(robot)
    calibrated = None
    if calibration is not None:
        data = read_json(calibration)
        if not isinstance(data, dict) or "robot" not in data:
            raise RobocalError(f"{calibration}: expected a RESULT.json with a 'robot' entry")
        calibrated = robot_from_dict(data["robot"], source=f"{calibration}: robot")
        if calibrated.n_joints != chain.n_joints:
            raise RobocalError(
                f"{calibration}: the calibrated robot has {calibrated.n_joints} joints, "
                f"--robot has {chain.n_joints}"
            )
    obs = stack_observations([read_observations_csv(p, chain.n_joints) for p in observations])
    report = compare_models(chain, calibrated, obs)
    write_json(out_path, report)
    out.print(_metrics_table(report))
    out.print(f"wrote {out_path}")
