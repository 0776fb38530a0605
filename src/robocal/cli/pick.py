"""Command: robocal pick (browser tool)."""

from __future__ import annotations

from robocal.cli.app import app  # noqa: F401
