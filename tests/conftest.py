"""Shared fixtures. Random generators are seeded here, in the code."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

settings.register_profile("robocal", max_examples=60, deadline=None)
settings.load_profile("robocal")

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240607)


@pytest.fixture
def shared() -> Path:
    if not SHARED.is_dir():
        pytest.skip(f"../shared not present at {SHARED}")
    return SHARED


def run_cli(
    *args: str, cwd: Path | None = None, timeout: float = 120
) -> subprocess.CompletedProcess[str]:
    """Run ``python -m robocal ARGS`` and capture its output (``timeout`` in s)."""
    return subprocess.run(
        [sys.executable, "-m", "robocal", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
        check=False,
    )


@pytest.fixture(scope="session")
def quick_demo(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """One ``robocal demo --quick`` run (four small rendered videos), shared by the tests."""
    import json

    out = tmp_path_factory.mktemp("demo") / "run"
    # ~30 s on two idle cores; a loaded machine may take several times that
    res = run_cli("demo", "--quick", "--quiet", "--out", str(out), timeout=600)
    assert res.returncode == 0, res.stderr
    return out, json.loads((out / "results.json").read_text())
