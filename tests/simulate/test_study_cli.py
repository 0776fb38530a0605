"""``robocal study`` option handling (the study itself is tested in test_study.py)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

import robocal.cli.simulate_run as cli_simulate
import robocal.simulate.study as study_module
from robocal.cli import app


class _Stop(Exception):
    pass


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        ([], {"processes": "cpu"}),
        (
            ["--scheduler", "tcp://10.0.0.1:8786"],
            {"processes": None, "scheduler": "tcp://10.0.0.1:8786"},
        ),
        (["--processes", "2"], {"processes": 2, "scheduler": None}),
    ],
)
def test_scheduler_does_not_get_a_process_count(
    extra: list[str], expected: dict[str, Any], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    seen: dict[str, Any] = {}

    def fake_run_study(*args: Any, **kwargs: Any) -> Any:
        seen.update(kwargs)
        raise _Stop

    monkeypatch.setattr(study_module, "run_study", fake_run_study)  # looked up when study runs
    args = [
        "study",
        "--robot",
        "irb120",
        "--trials",
        "2",
        "--out",
        str(tmp_path / "s.json"),
        *extra,
    ]
    res = CliRunner().invoke(app, args)
    assert isinstance(res.exception, _Stop), res.output
    for key, value in expected.items():
        assert seen[key] == (cli_simulate.os.cpu_count() if value == "cpu" else value), key
