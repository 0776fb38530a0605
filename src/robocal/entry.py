"""The ``robocal`` console entry point: signal handlers first, then the command line.

Importing this module is cheap (the package imports its heavy parts lazily), so SIGINT and
SIGTERM are handled from the first milliseconds: an interrupt while the command line is still
importing also ends with one line ``interrupted`` and status 130 / 143, never a traceback.
"""

from __future__ import annotations

import importlib
import sys

from robocal import interrupts

__all__ = ["main"]


def main() -> None:
    """Install the signal policy (:mod:`robocal.interrupts`), then run the command line."""
    previous = interrupts.install()
    try:
        try:
            # loaded after the handlers are in place (an interrupt while importing is handled)
            importlib.import_module("robocal.cli.app").main()
        except interrupts.Interrupted as exc:
            _stop(exc.signum)
        except SystemExit:
            signum = interrupts.received()
            if signum is None:
                raise
            _stop(signum)  # typer turned the interrupt into SystemExit(130)
        signum = interrupts.received()
        if signum is not None:  # typer turned the interrupt into an exit status
            _stop(signum)
    finally:
        interrupts.restore(previous)


def _stop(signum: int) -> None:
    try:
        print("interrupted", file=sys.stderr, flush=True)
    finally:
        sys.exit(interrupts.exit_status(signum))
