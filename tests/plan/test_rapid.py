"""ABB RAPID export: structure, round trip of the targets, bad input."""

from __future__ import annotations

import re

import numpy as np
import pytest

from robocal.errors import InputError
from robocal.plan.rapid import rapid_module, write_rapid
from robocal.simulate.poses import irb120_plane_joints

NUM = r"-?\d+\.\d+"
TARGET_RE = re.compile(
    r"^\s*\[\[(" + NUM + r"(?:," + NUM + r"){5})\],\[(9E9(?:,9E9){5})\]\],?$", re.MULTILINE
)
# Lines that open or close a block, comments, blanks and array-literal continuation lines.
NOT_STATEMENT = re.compile(
    r"^\s*(MODULE \w+|ENDMODULE|PROC \w+\(\)|ENDPROC|FOR i FROM \d+ TO \d+ DO|ENDFOR|!.*|"
    r"CONST \w+ \w+\{\d+\} := \[|\[\[.*\]\],?|" + NUM + r",?|)$"
)


@pytest.fixture
def q() -> np.ndarray:
    return irb120_plane_joints("yz", 17)


def executed(text: str) -> dict[str, int]:
    """How many times each instruction of main() runs (statements in the FOR body count once
    per iteration) — the module has one flat FOR loop at most."""
    body = text.split("PROC main()")[1].split("ENDPROC")[0].splitlines()
    counts: dict[str, int] = {}
    times = 1
    for ln in body:
        word = ln.strip().split(" ")[0]
        loop = re.match(r"\s*FOR i FROM (\d+) TO (\d+) DO$", ln)
        if loop:
            times = int(loop.group(2)) - int(loop.group(1)) + 1
        elif word == "ENDFOR":
            times = 1
        elif word:
            counts[word] = counts.get(word, 0) + times
    return counts


def targets(text: str) -> np.ndarray:
    return np.array([[float(v) for v in m.group(1).split(",")] for m in TARGET_RE.finditer(text)])


@pytest.mark.parametrize("mode", ["continuous", "stop"])
def test_structure(q: np.ndarray, mode: str) -> None:
    text = rapid_module(q, mode=mode, name="calib_yz")
    lines = text.splitlines()
    assert lines[0] == "MODULE calib_yz"
    assert lines[-1] == "ENDMODULE"
    assert text.endswith("\n")
    assert sum(ln.startswith("MODULE ") for ln in lines) == 1
    assert sum(ln.strip() == "ENDMODULE" for ln in lines) == 1
    assert sum(ln.strip() == "PROC main()" for ln in lines) == 1
    assert sum(ln.strip() == "ENDPROC" for ln in lines) == 1
    assert sum(ln.strip().startswith("FOR ") for ln in lines) == 1
    assert sum(ln.strip() == "ENDFOR" for ln in lines) == 1
    # blocks nest: MODULE < PROC < FOR
    idx = {
        k: next(i for i, ln in enumerate(lines) if ln.strip().startswith(k))
        for k in ("PROC", "FOR ", "ENDFOR", "ENDPROC")
    }
    assert 0 < idx["PROC"] < idx["FOR "] < idx["ENDFOR"] < idx["ENDPROC"] < len(lines) - 1

    n = len(q)
    assert re.search(r"CONST jointtarget path\{(\d+)\} := \[", text).group(1) == str(n)
    assert f"FOR i FROM 1 TO {n} DO" in text
    assert "MoveAbsJ path{i}\\NoEOffs, v100, " in text
    got = targets(text)
    assert got.shape == (n, 6)
    np.testing.assert_allclose(got, np.degrees(q), atol=1e-4, rtol=0)
    assert text.count("[9E9,9E9,9E9,9E9,9E9,9E9]") == n

    runs = executed(text)
    assert runs["MoveAbsJ"] == n
    if mode == "stop":
        assert runs["WaitTime"] == n
        assert len(re.findall(r"^\s*WaitTime 1\.000;$", text, re.MULTILINE)) == 1
        assert "tool0;" in text
        assert ", fine, tool0;" in text
        body = lines[idx["FOR "] + 1 : idx["ENDFOR"]]
        assert [ln.strip().split()[0] for ln in body] == ["MoveAbsJ", "WaitTime"]
    else:
        assert "WaitTime" not in runs
        assert "WaitTime" not in text
        assert ", z1, tool0;" in text
        assert "fine" not in text

    for ln in lines:
        assert len(ln) <= 120, ln
        if not NOT_STATEMENT.match(ln):
            assert ln.rstrip().endswith(";"), ln
    # each jointtarget on its own line
    assert sum(ln.strip().startswith("[[") for ln in lines) == n
    # no exponent except 9E9, no timestamps
    assert re.search(r"\d[eE][+-]?\d", text.replace("9E9", "")) is None
    assert "-0.0000" not in text


def test_reproducible_and_options(q: np.ndarray) -> None:
    a = rapid_module(q, mode="stop", wait=2.5, speed="v50")
    assert a == rapid_module(q, mode="stop", wait=2.5, speed="v50")
    assert a.count("WaitTime 2.500;") == 1
    assert "v50, fine" in a
    b = rapid_module(q, zone="z10", robot="ABB IRB 120 #2")
    assert ", z10, tool0;" in b
    assert "ABB IRB 120 #2" in b


def test_one_pose_and_angle_conversion() -> None:
    q = np.radians([[10.0, -20.0, 30.5, -180.0, 0.00004, 359.99999]])
    text = rapid_module(q)
    np.testing.assert_allclose(targets(text), np.degrees(q), atol=1e-4, rtol=0)
    assert "path{1}" in text
    assert "FOR i FROM 1 TO 1 DO" in text


def test_times_give_move_durations(q: np.ndarray) -> None:
    t = np.linspace(0.0, 8.0, len(q))
    text = rapid_module(q, t=t)
    n = len(q)
    assert f"CONST num dur{{{n - 1}}} := [" in text
    durs = re.search(r"CONST num dur\{\d+\} := \[(.*?)\];", text, re.DOTALL).group(1)
    np.testing.assert_allclose([float(v) for v in durs.replace(",", " ").split()], np.diff(t))
    assert "MoveAbsJ path{1}\\NoEOffs, v100, fine, tool0;" in text
    assert f"FOR i FROM 2 TO {n} DO" in text
    assert executed(text) == {"MoveAbsJ": n}
    assert "MoveAbsJ path{i}\\NoEOffs, v100\\T:=dur{i-1}, z1, tool0;" in text
    np.testing.assert_allclose(targets(text), np.degrees(q), atol=1e-4, rtol=0)


def test_write_rapid(tmp_path, q: np.ndarray) -> None:
    out = write_rapid(tmp_path / "calib.mod", q, mode="stop")
    assert out.read_text() == rapid_module(q, mode="stop")
    assert [p.name for p in tmp_path.iterdir()] == ["calib.mod"]


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        ((np.zeros((4, 5)),), {}, "shape"),
        ((np.zeros((4, 7)),), {}, "shape"),
        ((np.zeros(6),), {}, "shape"),
        ((np.zeros((0, 6)),), {}, "at least one pose"),
        ((np.array([[0, 0, np.nan, 0, 0, 0.0]]),), {}, "finite"),
        ((np.array([[0, 0, np.inf, 0, 0, 0.0]]),), {}, "finite"),
        ((np.zeros((2, 6)),), {"name": "1calib"}, "identifier"),
        ((np.zeros((2, 6)),), {"name": "calib-yz"}, "identifier"),
        ((np.zeros((2, 6)),), {"name": "a" * 33}, "identifier"),
        ((np.zeros((2, 6)),), {"name": ""}, "identifier"),
        ((np.zeros((2, 6)),), {"name": "ENDFOR"}, "reserved"),
        ((np.zeros((2, 6)),), {"name": "main"}, "reserved"),
        ((np.zeros((2, 6)),), {"speed": "v 100"}, "identifier"),
        ((np.zeros((2, 6)),), {"mode": "fast"}, "mode"),
        ((np.zeros((2, 6)),), {"mode": "stop", "zone": "z1"}, "fine"),
        ((np.zeros((2, 6)),), {"mode": "stop", "wait": -1.0}, "wait"),
        ((np.zeros((2, 6)),), {"mode": "stop", "t": [0.0, 1.0]}, "continuous"),
        ((np.zeros((2, 6)),), {"t": [0.0, 0.0]}, "increase"),
        ((np.zeros((2, 6)),), {"t": [0.0, 1.0, 2.0]}, "shape"),
        ((np.zeros((2, 6)),), {"t": [0.0, np.nan]}, "finite"),
    ],
)
def test_bad_input(args: tuple, kwargs: dict, match: str) -> None:
    with pytest.raises(InputError, match=match):
        rapid_module(*args, **kwargs)
