"""Command: robocal measure and camera-calibrate (pixels to plane mm, lens calibration)."""

from __future__ import annotations

from robocal.cli.app import app  # noqa: F401
