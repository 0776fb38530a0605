"""The ``robocal`` command line: parse arguments, call the library, print. No logic here.

Each module of this package registers its commands on :data:`robocal.cli.app.app`; the app
imports a command's module only when that command runs (:data:`robocal.cli.app.COMMANDS`).
"""

from robocal.cli.app import app
from robocal.entry import main

__all__ = ["app", "main"]
