"""The command registry: every command listed once, in workflow order, with its module and
its help line; ``robocal --help`` imports none of the heavy libraries."""

from __future__ import annotations

import importlib
import inspect
import subprocess
import sys

import robocal.cli  # noqa: F401  (the package: app and entry point)

APP = sys.modules["robocal.cli.app"]


def test_the_registry_matches_the_commands_the_modules_define() -> None:
    for module in sorted({m for m, _ in APP.COMMANDS.values()}):
        importlib.import_module(f"robocal.cli.{module}")
    defined = {}
    for info in APP.app.registered_commands:
        name = info.name or info.callback.__name__.replace("_", "-")
        doc = " ".join((inspect.getdoc(info.callback) or "").split("\n\n")[0].split())
        defined[name] = (info.callback.__module__.rsplit(".", 1)[-1], doc)
    assert defined == APP.COMMANDS
    # the workflow order of the overview
    order = list(APP.COMMANDS)
    assert (
        order.index("plan")
        < order.index("track")
        < order.index("sync")
        < order.index("identify")
        < order.index("validate")
        < order.index("calibrate")
    )


def test_help_is_listed_without_importing_the_library() -> None:
    code = (
        "import sys\n"
        "from robocal.cli.app import main\n"
        "sys.argv = ['robocal', '--help']\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        "heavy = [m for m in ('scipy', 'matplotlib', 'cv2', 'av', 'robocal.identify',"
        " 'robocal.pipeline') if m in sys.modules]\n"
        "print('HEAVY', heavy)\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    assert "HEAVY []" in run.stdout, run.stdout[-300:]
    for name in APP.COMMANDS:
        assert name in run.stdout
