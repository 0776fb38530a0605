"""Wall time of a Monte Carlo tolerance study on the IRB 120 paper setup, 1 vs k processes.

Setup: XZ + YZ plans of 80 poses each (robocal.simulate.poses.irb120_plane_joints), every length
perturbed uniformly within ±0.5 mm, 0.05 mm measurement noise, validation on the 3-D
trajectory of robocal.simulate.poses.irb120_validation_joints (100 poses). The pool's time includes
starting its worker processes. Both runs must give identical results; the script checks it.

    python benchmarks/bench_study.py [--trials 1000] [--processes 2] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from robocal.model.robots import irb120
from robocal.simulate.poses import irb120_plane_joints, irb120_validation_joints
from robocal.simulate.study import StudyResult, run_study


def timed(repeat: int, **kw) -> tuple[float, StudyResult]:
    best, result = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = run_study(**kw)
        best = min(best, time.perf_counter() - t0)
    assert result is not None
    return best, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=1000)
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=3, help="best of REPEAT runs")
    args = parser.parse_args()

    setup = {
        "nominal": irb120(),
        "plans": {"xz": irb120_plane_joints("xz", 80), "yz": irb120_plane_joints("yz", 80)},
        "tolerance": 0.5,
        "noise": 0.05,
        "validation_q": irb120_validation_joints(100),
        "n_trials": args.trials,
        "seed": 2024,
    }
    print(
        f"tolerance study, IRB 120 XZ+YZ 2x80 poses, {args.trials} trials, "
        f"{os.cpu_count()} CPUs, best of {args.repeat}"
    )
    t1, r1 = timed(args.repeat, **setup)
    tk, rk = timed(args.repeat, processes=args.processes, **setup)
    same = np.array_equal(r1.errors, rk.errors, equal_nan=True) and np.array_equal(
        r1.rms_calibrated, rk.rms_calibrated, equal_nan=True
    )
    print(f"  1 process  : {t1:8.3f} s  ({t1 / args.trials * 1e3:.2f} ms/trial)")
    print(f"  {args.processes} processes: {tk:8.3f} s  ({tk / args.trials * 1e3:.2f} ms/trial)")
    print(f"  speed-up   : {t1 / tk:8.2f}x   identical results: {same}")
    s = r1.summary()
    worst = max(p["abs_error"]["p95"] for p in s["parameters"].values())
    print(
        f"  largest p95 |error| over lengths: {worst * 1e3:.1f} µm; validation rms mean "
        f"nominal {s['validation']['nominal']['rms']['mean']:.3f} mm, calibrated "
        f"{s['validation']['calibrated']['rms']['mean']:.3f} mm"
    )
    if not same:
        raise SystemExit("results differ between backends")


if __name__ == "__main__":
    main()
