"""Command: robocal render (synthetic phone video)."""

from __future__ import annotations

from robocal.cli.app import app  # noqa: F401
