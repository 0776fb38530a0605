"""Command: robocal import-tracker (Tracker .trk/.trz)."""

from __future__ import annotations

from robocal.cli.app import app  # noqa: F401
