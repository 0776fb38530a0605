"""The typer application object, shared options, and the entry point with error mapping."""

from __future__ import annotations

import sys
import traceback
import warnings
from typing import Annotated, Any

import typer
from rich.console import Console

from robocal import __version__
from robocal.errors import RobocalError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="Kinematic calibration of serial robots from low-cost measurements. "
    "Files: mm and degrees.",
)
# piped output (files, CI logs) gets room for the wide parameter tables instead of 80 columns
out = Console(width=None if sys.stdout.isatty() else 120)
err = Console(stderr=True)
_state = {"debug": False}

RobotOpt = Annotated[str, typer.Option("--robot", "-r", help="Built-in robot name or YAML file.")]


def _version(value: bool) -> None:
    if value:
        typer.echo(f"robocal {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks on errors.")] = False,
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print version.")
    ] = False,
) -> None:
    _state["debug"] = debug


def _show_warning(
    message: Warning | str, category: type[Warning], filename: str, lineno: int,
    file: Any = None, line: str | None = None,
) -> None:  # fmt: skip
    """Warnings as one plain line each: ``warning: MESSAGE`` (no source line)."""
    text = " ".join(str(message).split())
    print(f"warning: {text}", file=sys.stderr if file is None else file)


def main() -> None:
    """Entry point: user errors → one ``error:`` line and exit 2; bugs → exit 1."""
    warnings.showwarning = _show_warning
    try:
        app()
    except RobocalError as exc:
        if _state["debug"]:
            traceback.print_exc()
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    except Exception as exc:
        if _state["debug"]:
            traceback.print_exc()
        print(f"internal error (a bug, please report it): {exc!r}", file=sys.stderr)
        sys.exit(1)
