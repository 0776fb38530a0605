"""Command: robocal track (autotracker)."""

from __future__ import annotations

from robocal.cli.app import app  # noqa: F401
