"""Command-line start-up: ``robocal --help`` and ``robocal identify`` against their baselines.

Wall time (best of ``--repeat``) of ``robocal --help`` against ``python -c pass`` (the
interpreter alone), and of ``robocal identify`` on 1,000 simulated poses (XZ + YZ, 0.05 mm
noise) against ``python -c pass`` and against the same identification as a library call in
one process; then ``robocal COMMAND --help`` for every command (which loads that command's
module and what it needs of the library). Targets (issue 13): ``--help`` ≤ 0.5 s, and any
command's overhead ≤ 0.5 s over ``python -c pass``.

    python benchmarks/bench_cli.py [--repeat 5] [--no-commands]
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from robocal.cli.app import COMMANDS
from robocal.identify import identify_lengths
from robocal.io import write_observations_csv
from robocal.model import builtin_robot
from robocal.simulate import simulate_observations
from robocal.simulate.poses import irb120_plane_joints
from timing import best_time

ROBOCAL = [sys.executable, "-m", "robocal"]
TARGET_S = 0.5


def wall(cmd: list[str], repeat: int) -> float:
    """Best wall time (s) of running ``cmd`` (after one warm-up run)."""
    return best_time(lambda: subprocess.run(cmd, capture_output=True, check=True), repeat)


def cpu(cmd: list[str], repeat: int) -> float:
    """Least CPU time (user + system, s) of ``cmd`` over ``repeat`` runs: on a shared, loaded
    machine the wall time includes waiting for a core, the CPU time does not."""
    times = []
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run(cmd, capture_output=True, check=True)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        times.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--no-commands", action="store_true", help="skip COMMAND --help")
    args = parser.parse_args()
    robot = builtin_robot("irb120")
    rng = np.random.default_rng(0)
    obs = [
        simulate_observations(robot.shifted({"d1": 0.5}), irb120_plane_joints(p, 500), p, 0.05, rng)
        for p in ("xz", "yz")
    ]
    with tempfile.TemporaryDirectory() as tmp:
        files = [str(write_observations_csv(Path(tmp) / f"{o.planes[0]}.csv", o)) for o in obs]
        out = str(Path(tmp) / "r.json")
        t_pass = wall([sys.executable, "-c", "pass"], args.repeat)
        t_help = wall([*ROBOCAL, "--help"], args.repeat)
        identify = [*ROBOCAL, "identify", "--robot", "irb120", *files, "--out", out]
        t_cli = wall(identify, args.repeat)
        c_pass = cpu([sys.executable, "-c", "pass"], args.repeat)
        c_help = cpu([*ROBOCAL, "--help"], args.repeat)
        c_cli = cpu(identify, args.repeat)
        per_command = (
            {}
            if args.no_commands
            else {
                name: (
                    wall([*ROBOCAL, name, "--help"], args.repeat),
                    cpu([*ROBOCAL, name, "--help"], args.repeat),
                )
                for name in COMMANDS
            }
        )
    t_lib = best_time(lambda: identify_lengths(robot, obs), args.repeat)
    print(__doc__.splitlines()[0])
    print(f"python -c pass {t_pass:.3f} s · library identify_lengths (1,000 poses) {t_lib:.4f} s")
    print(
        f"robocal --help {t_help:.3f} s = {t_help / t_pass:.1f}× python -c pass; overhead "
        f"{t_help - t_pass:.3f} s (target ≤ {TARGET_S} s)"
    )
    over = t_cli - t_pass - t_lib
    print(
        f"robocal identify (1,000 poses) {t_cli:.3f} s = {t_cli / t_pass:.1f}× python -c pass "
        f"= {t_cli / t_lib:.0f}× the library call; overhead beyond both {over:.3f} s "
        f"(target ≤ {TARGET_S} s)"
    )
    print(
        f"CPU time (user + system; immune to waiting for a core): python -c pass {c_pass:.3f} s, "
        f"--help {c_help:.3f} s (overhead {c_help - c_pass:.3f} s), identify {c_cli:.3f} s "
        f"(overhead beyond the library call {c_cli - c_pass - t_lib:.3f} s)"
    )
    if per_command:
        print("robocal COMMAND --help (loads the command's module): overhead over python -c pass")
        print(f"  {'command':<17} {'wall':>8} {'overhead':>9} {'CPU':>8} {'overhead':>9}")
        for name, (t, c) in per_command.items():
            flag = "" if min(t - t_pass, c - c_pass) <= TARGET_S else f"  > {TARGET_S} s"
            print(f"  {name:<17} {t:7.3f}s {t - t_pass:8.3f}s {c:7.3f}s {c - c_pass:8.3f}s{flag}")


if __name__ == "__main__":
    main()
