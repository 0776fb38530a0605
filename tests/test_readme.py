"""README's Worked example, run as written: every ``bash`` block of that section, top to bottom,
in an empty folder, through the installed ``robocal`` command.

The commands are read from README.md itself, so a README edit that does not run fails here.
Each step must exit 0 and leave the files its options name (``--out``, ``--rapid``,
``--true-robot``, ``--robot-out``; ``render``'s side files); the pixel a ``--start`` gives must
be where ``render`` said the marker is; the identified lengths must find the paper's 0.5 mm
clearances, and validation must improve on the nominal robot.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
ROBOCAL = Path(sys.executable).parent / "robocal"
#: Options whose value is a file (or folder) the command writes.
OUTPUT_OPTIONS = ("--out", "--rapid", "--true-robot", "--robot-out")
#: What ``calibrate --out DIR`` must hold (README lists it).
CALIBRATE_FILES = (
    "result.json",
    "robot-calibrated.yaml",
    "validation.json",
    "report.html",
    "report.md",
    "results.json",
    ".robocal-stages.json",
    "planes/xz/track.csv",
    "planes/yz/observations.csv",
)


def worked_example() -> list[str]:
    """The command lines of the Worked example's bash blocks, in order (comments dropped)."""
    text = README.read_text(encoding="utf-8")
    match = re.search(r"^## Worked example.*?(?=^## )", text, re.S | re.M)
    assert match, "README.md has no '## Worked example' section"
    blocks = re.findall(r"^```bash\n(.*?)^```", match.group(0), re.S | re.M)
    lines = []
    for block in blocks:
        for line in block.replace("\\\n", " ").splitlines():
            if line.strip() and not line.lstrip().startswith("#"):
                lines.append(line)
    return lines


def _option_values(args: list[str], name: str) -> list[str]:
    return [args[i + 1] for i, a in enumerate(args[:-1]) if a == name]


def _outputs(args: list[str]) -> list[str]:
    """The files a command line says it writes."""
    paths = [v for name in OUTPUT_OPTIONS for v in _option_values(args, name)]
    if args[1] == "render":
        stem = Path(_option_values(args, "--out")[0]).with_suffix("")
        paths += [f"{stem}.truth.csv", f"{stem}.scene.yaml", f"{stem}.calib.yaml"]
    if args[1] == "init":
        paths.append(args[2])
    return paths


def test_worked_example_parses() -> None:
    lines = worked_example()
    assert len(lines) >= 10
    assert all(shlex.split(line, comments=True)[0] == "robocal" for line in lines), lines
    assert not any("…" in line or "..." in line for line in lines), "elided commands"


def test_worked_example_runs_as_written(tmp_path: Path) -> None:
    if not ROBOCAL.is_file():
        pytest.fail(f"the robocal command is not installed beside {sys.executable}")
    env = {**os.environ, "PATH": f"{ROBOCAL.parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    env["OPENBLAS_NUM_THREADS"] = "1"
    marker: dict[str, tuple[float, float]] = {}  # video → the pixel render printed
    for line in worked_example():
        args = shlex.split(line, comments=True)
        res = subprocess.run(
            ["bash", "-c", line],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
            check=False,
        )
        assert res.returncode == 0, f"{line}\n{res.stdout}\n{res.stderr}"
        assert "error" not in res.stderr, f"{line}\n{res.stderr}"
        for path in _outputs(args):
            out = tmp_path / path
            assert out.exists(), f"{line}: {path} missing"
            assert out.is_dir() or out.stat().st_size > 0, f"{line}: {path} empty"
        if args[1] == "render":
            found = re.search(r"marker in frame 0 at ([-\d.]+),([-\d.]+) px", res.stdout)
            assert found, res.stdout
            marker[Path(_option_values(args, "--out")[0]).stem] = (
                float(found[1]),
                float(found[2]),
            )
        starts = []
        if args[1] == "track":
            starts = [(Path(args[2]).stem, _option_values(args, "--start")[0])]
        if args[1] == "init":
            starts = [tuple(v.split("=", 1)) for v in _option_values(args, "--start")]
        for video, uv in starts:
            u, v = (float(c) for c in uv.split(","))
            assert abs(u - marker[video][0]) < 1.0, (line, marker[video])
            assert abs(v - marker[video][1]) < 1.0, (line, marker[video])
        if args[1] == "calibrate":
            folder = tmp_path / _option_values(args, "--out")[0]
            missing = [f for f in CALIBRATE_FILES if not (folder / f).is_file()]
            assert not missing, f"{line}: {missing}"
            _check_result(folder / "result.json", folder / "validation.json")
    _check_result(tmp_path / "result.json", tmp_path / "validation.json")


def _check_result(result_json: Path, validation_json: Path) -> None:
    """The paper's clearances found (d1, d4, d6 + 0.5 mm), and a better validation."""
    result = json.loads(result_json.read_text(encoding="utf-8"))
    rows = {p["name"]: p for p in result["parameters"]}
    for name in ("d1", "d4", "d6"):
        change = rows[name]["value"] - rows[name]["nominal"]
        assert abs(change - 0.5) < 0.1, (name, change)
    for name in ("a2", "a3"):
        assert abs(rows[name]["value"] - rows[name]["nominal"]) < 0.1, name
    validation = json.loads(validation_json.read_text(encoding="utf-8"))
    assert validation["calibrated"]["rms"] < 0.3 * validation["nominal"]["rms"]
