"""Command: robocal sync (joint log and video track in time)."""

from __future__ import annotations

from robocal.cli.app import app  # noqa: F401
