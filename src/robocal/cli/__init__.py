"""The ``robocal`` command line: parse arguments, call the library, print. No logic here.

Each module of this package registers its commands on :data:`robocal.cli.app.app`.
"""

from robocal.cli import (  # noqa: F401  (importing a module registers its commands)
    calibration,
    core,
    measure,
    pick,
    project,
    render,
    sync,
    track,
    tracker_import,
    urdf,
)
from robocal.cli.app import app
from robocal.entry import main

__all__ = ["app", "main"]
