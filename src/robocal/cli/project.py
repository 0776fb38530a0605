"""Command: robocal calibrate / init (calibration projects)."""

from __future__ import annotations

from robocal.cli.app import app  # noqa: F401
