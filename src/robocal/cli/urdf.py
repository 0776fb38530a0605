"""Command: robocal urdf-import / urdf-export."""

from __future__ import annotations

from robocal.cli.app import app  # noqa: F401
