"""A robust loss through the camera model on tracks with glitches, against the clean fit.

The session of ``bench_projective.py`` (two 1080p cameras aimed ~1° off the XZ and YZ
planes, 0.05 px noise, eight reference marks each); then a fraction of every view's samples
is replaced by pixels 20–60 px off in each coordinate (a hand in front of the marker, a
reflection). Printed per loss: the largest length difference from the clean data's
linear-loss fit in units of that fit's std (target for huber and soft_l1: < 3), the
reduced χ², and the time as a ratio to the clean fit's. The linear loss runs with the
determinability bounds lifted (it would otherwise hold every length at nominal).

    python benchmarks/bench_projective_robust.py [--n 1000] [--fraction 0.03] [--seeds 1 2 3]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from bench_projective import session
from robocal.identify.identifiability import DeterminabilityRule
from robocal.identify.projective import identify_from_pixels


def glitched(views, fraction, rng):
    out = []
    for v in views:
        uv = v.uv.copy()
        k = rng.choice(len(uv), round(fraction * len(uv)), replace=False)
        uv[k] += rng.choice([-1.0, 1.0], (len(k), 2)) * rng.uniform(20.0, 60.0, (len(k), 2))
        out.append(replace(v, uv=uv))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1000, help="samples per view")
    parser.add_argument("--fraction", type=float, default=0.03, help="share of glitches")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    args = parser.parse_args()
    print(__doc__.splitlines()[0])
    loose = DeterminabilityRule(1e3, 1e3, 1e3, 90.0)
    for seed in args.seeds:
        nominal, _, views, _ = session(seed, args.n)
        lengths = nominal.length_names
        t0 = time.perf_counter()
        clean = identify_from_pixels(nominal, views, "lengths,theta1")
        t_clean = time.perf_counter() - t0
        ref = np.array([clean.value[clean.names.index(k)] for k in lengths])
        std = np.array([clean.std[clean.names.index(k)] for k in lengths])
        bad = glitched(views, args.fraction, np.random.default_rng(seed + 100))
        parts = []
        for loss in ("linear", "huber", "soft_l1"):
            t0 = time.perf_counter()
            fit = identify_from_pixels(
                nominal,
                bad,
                "lengths,theta1",
                loss=loss,  # type: ignore[arg-type]
                rule=loose if loss == "linear" else None,
            )
            dt = time.perf_counter() - t0
            got = np.array([fit.value[fit.names.index(k)] for k in lengths])
            parts.append(
                f"{loss} {np.max(np.abs(got - ref) / std):.2f} std, χ² {fit.reduced_chi2:.3g}, "
                f"{dt / t_clean:.1f}× time"
            )
        head = f"seed {seed}, {2 * args.n} samples, {args.fraction:.0%} glitches: "
        print(head + " · ".join(parts))


if __name__ == "__main__":
    main()
