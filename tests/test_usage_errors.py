"""Usage errors of the parser and project-file syntax errors in the contract's form: one
``error:`` line, exit 2; warnings as one ``warning:`` line."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import run_cli


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["fk", "j.csv"], "error: fk: Missing option '--robot'"),
        (
            ["plan", "--robot", "irb120", "--plane", "xz", "--out", "p.csv", "--n", "abc"],
            "error: plan: Invalid value for '--n'",
        ),
        (["no-such-command"], "error: No such command 'no-such-command'"),
        (["fk", "--robot", "irb120", "j.csv", "--bogus"], "error: fk: No such option: --bogus"),
        (["fk"], "error: fk: Missing"),
    ],
)
def test_usage_error_is_one_line(args: list[str], expected: str, tmp_path: Path) -> None:
    res = run_cli(*args, cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith(expected), res.stderr
    assert list(tmp_path.iterdir()) == []


def test_project_yaml_syntax_error_is_one_line(tmp_path: Path) -> None:
    project = tmp_path / "p.yaml"
    project.write_text("robot: irb120\nplanes:\n  - name: a\n   plane: xz\n")
    res = run_cli("calibrate", str(project), "--out", str(tmp_path / "out"))
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith(f"error: {project}, line 4: not valid YAML"), res.stderr
    assert not (tmp_path / "out").exists()


def test_warning_is_one_plain_line() -> None:
    import io
    import warnings

    from robocal.cli.app import _show_warning
    from robocal.stage_cache import StageCacheWarning

    buf = io.StringIO()
    _show_warning(StageCacheWarning("a\nb"), StageCacheWarning, "<string>", 6, file=buf)
    assert buf.getvalue() == "warning: a b\n"
    assert warnings.showwarning is not _show_warning  # only the command line installs it


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (
            [
                "simulate",
                "j.csv",
                "--robot",
                "irb120",
                "--plane",
                "xz",
                "--out",
                "o.csv",
                "--seed",
                "-1",
            ],
            "--seed",
        ),
        (["demo", "--seed", "-1"], "--seed"),
        (
            ["track", "v.mp4", "--start", "1,2", "--out", "t.csv", "--snap-radius", "-1"],
            "--snap-radius",
        ),
        (["pick", "v.mp4", "--snap-radius", "-1", "--no-browser"], "--snap-radius"),
    ],
)
def test_bad_option_values_are_user_errors(args: list[str], option: str, tmp_path: Path) -> None:
    res = run_cli(*args, cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith(f"error: {option}: expected"), res.stderr
    assert list(tmp_path.iterdir()) == []
