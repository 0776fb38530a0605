"""The typer application object, shared options, and the entry point with error mapping."""

from __future__ import annotations

import re
import sys
import traceback
import warnings
from typing import Annotated, Any

import typer
from rich.console import Console
from typer.exceptions import TyperException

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


def _one_line(text: object) -> str:
    """A message as one line (line breaks become spaces; other spacing is kept)."""
    return re.sub(r"\s*[\r\n]+\s*", " ", str(text)).strip()


def main() -> None:
    """Run the command line: user errors → one ``error:`` line and exit 2; bugs → exit 1.

    Usage errors of the parser (a missing option, a bad number, an unknown command or choice)
    are user errors too; warnings print as one ``warning:`` line each. The console entry point
    (:func:`robocal.entry.main`) installs the signal policy and calls this.
    """
    shown = warnings.showwarning
    warnings.showwarning = _show_warning
    try:
        status = app(standalone_mode=False)
    except TyperException as exc:  # the parser's usage errors (typer's vendored click)
        ctx = getattr(exc, "ctx", None)
        if type(exc).__name__ == "NoArgsIsHelpError" and ctx is not None:
            typer.echo(ctx.get_help())  # bare ``robocal`` or a group without a command
            sys.exit(2)
        sub = ctx is not None and ctx.parent is not None
        where = f"{ctx.info_name}: " if sub else ""  # the command, not the program
        print(f"error: {where}{_one_line(exc.format_message())}", file=sys.stderr)
        sys.exit(2)
    except typer.Abort:
        print("error: aborted (end of input)", file=sys.stderr)
        sys.exit(2)
    except RobocalError as exc:
        if _state["debug"]:
            traceback.print_exc()
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        sys.exit(2)
    except Exception as exc:
        if _state["debug"]:
            traceback.print_exc()
        print(f"internal error (a bug, please report it): {_one_line(repr(exc))}", file=sys.stderr)
        sys.exit(1)
    finally:
        warnings.showwarning = shown
    if isinstance(status, int) and status:
        sys.exit(status)
