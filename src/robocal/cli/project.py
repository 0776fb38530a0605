"""Command: robocal init (write a commented calibration-project template)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from robocal.cli.app import app, out
from robocal.cli.checks import check_outputs
from robocal.cli.parse import named_pair
from robocal.errors import InputError
from robocal.files import atomic_write_text
from robocal.project_template import project_template


@app.command()
def init(
    path: Annotated[Path, typer.Argument(help="Project file to write.")] = Path("project.yaml"),
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing file.")] = False,
    start: Annotated[
        list[str] | None,
        typer.Option(
            "--start",
            help="PLANE=U,V: the marker's pixel in frame 0 of that plane's video (xz or yz; "
            "repeatable).",
        ),
    ] = None,
) -> None:
    """Write a commented calibration-project template."""
    starts = dict(named_pair(s, "--start") for s in start or [])
    text = project_template(starts)
    if path.exists() and not force:
        raise InputError("exists already (use --force to overwrite)", source=str(path))
    check_outputs([("PATH", path)])
    atomic_write_text(path, text)
    out.print(f"wrote {path}: edit it, then run  robocal calibrate {path} --out results/")
