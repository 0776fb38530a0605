"""Is the reported std honest on rendered video? |identified − true| / std over seeds.

For each seed a robot with the paper's clearances (d1, d4, d6 + 0.5 mm) and random length
errors (±0.3 mm) — so the marker leaves the YZ plane by up to ~1 mm — is filmed in XZ and
YZ by the renderer with the camera aimed 1.0° / 0.7° off the plane, tracked, calibrated with
the homography through eight reference crosses (the README's project workflow) and
identified (``lengths``). ``--angles`` adds joint-offset errors (±0.05°) and identifies
``lengths,offsets``. Printed per seed: the largest error, the largest |error| / std, and the same
ratio with the noise-only std (``std_sigma``, what robocal reported before issue 11).
Target: every |error| / std below 3.

    python benchmarks/bench_honest_std.py [--seeds 1 2 3 4 5] [--full]
"""

from __future__ import annotations

import argparse
import os
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

from robocal.demo.inputs import demo_settings, make_plane_video
from robocal.model import builtin_robot
from robocal.pipeline import run_project
from robocal.simulate.perturb import PAPER_CLEARANCES


def session(
    seed: int, folder: Path, full: bool, angles: bool
) -> list[tuple[str, float, float, float]]:
    rng = np.random.default_rng(seed)
    nominal = builtin_robot("irb120")
    deltas = {
        n: PAPER_CLEARANCES.get(n, 0.0) + rng.uniform(-0.3, 0.3) for n in nominal.length_names
    }
    if angles:
        deltas |= {f"theta{i + 1}": np.radians(rng.uniform(-0.05, 0.05)) for i in range(5)}
    true = nominal.shifted(deltas)
    settings = replace(demo_settings(not full), tilt_deg=(1.0, 0.7))
    planes = []
    for k, plane in enumerate(("xz", "yz")):
        v = make_plane_video(
            f"s{seed}-{plane}", plane, true, nominal, settings, folder, seed * 100 + k
        )
        planes.append(
            {
                "name": plane,
                "plane": plane,
                "track_csv": os.path.relpath(v.auto_track_csv, folder),
                "video": os.path.relpath(v.video, folder),
                "calibration": os.path.relpath(v.calib["homography"], folder),
                "joints": os.path.relpath(v.joints_csv, folder),
                "sync": {"mode": "continuous"},
            }
        )
    project = folder / f"s{seed}.yaml"
    params = "lengths,offsets" if angles else "lengths"
    project.write_text(yaml.safe_dump({"robot": "irb120", "parameters": params, "planes": planes}))
    res = run_project(project, folder / f"run{seed}").result
    rows = zip(res.names, res.value, res.std, res.std_sigma, strict=True)
    return [(n, v - true.get(n), s, sn) for n, v, s, sn in rows if n in nominal.length_names]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    parser.add_argument("--full", action="store_true", help="1280×720 demo videos (slow)")
    parser.add_argument("--angles", action="store_true", help="joint-offset errors too")
    args = parser.parse_args()
    print(__doc__.splitlines()[0])
    worst = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in args.seeds:
            rows = session(seed, Path(tmp), args.full, args.angles)
            z = max(abs(e) / s for _, e, s, _ in rows)
            z_old = max(abs(e) / sn for _, e, _, sn in rows)
            err = max(abs(e) for _, e, _, _ in rows)
            worst.append(z)
            print(
                f"seed {seed}: max |error| {err:.4f} mm · max |error|/std {z:.2f} · with the "
                f"noise-only std {z_old:.1f} · "
                + " ".join(f"{n} {e:+.4f}±{s:.4f}" for n, e, s, _ in rows)
            )
    print(f"largest |error|/std over {len(worst)} seeds: {max(worst):.2f} (target < 3)")


if __name__ == "__main__":
    main()
