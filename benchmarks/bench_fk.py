"""Batched FK and regressor throughput on random IRB 120 poses.

Prints poses per second and ratios against baselines measured in the same run:
a plain chained 4 × 4 product (robocal.model.joint_frames, the textbook eq. (2)) and,
when installed (``pip install -e '.[bench]'``), roboticstoolbox-python's ETS ``fkine``.

    python benchmarks/bench_fk.py [--n 100000] [--repeat 5]
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

import numpy as np

from robocal.model import (
    builtin_robot,
    forward_kinematics,
    joint_frames,
    length_regressor,
    position_jacobian,
    tcp_position,
)
from timing import best_time


def rtb_fkine(chain):
    """An ETS built from the same DH table, or None when roboticstoolbox is absent."""
    try:
        import roboticstoolbox as rtb
    except ImportError:
        return None
    links = [
        rtb.RevoluteDH(d=d, a=a, alpha=al, offset=th)
        for th, d, a, al in zip(chain.theta, chain.d, chain.a, chain.alpha, strict=True)
    ]
    return rtb.DHRobot(links).ets()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100_000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()

    chain = builtin_robot("irb120")
    q = chain.random_joints(args.n, np.random.default_rng(0))
    cases: dict[str, Callable[[], object]] = {
        "robocal tcp_position": lambda: tcp_position(chain, q),
        "robocal forward_kinematics (n,4,4)": lambda: forward_kinematics(chain, q),
        "robocal length_regressor (5 lengths)": lambda: length_regressor(
            chain, q, chain.length_names
        ),
        "robocal position_jacobian (27 params)": lambda: position_jacobian(chain, q),
        "baseline: chained 4x4 matmul": lambda: joint_frames(chain, q),
    }
    ets = rtb_fkine(chain)
    if ets is not None:
        cases["roboticstoolbox ETS fkine"] = lambda: ets.fkine(q)
        diff = np.abs(ets.fkine(q).A - forward_kinematics(chain, q)).max()
        print(f"roboticstoolbox vs robocal transforms: max |difference| = {diff:.2e}")
    else:
        print("roboticstoolbox-python not installed: its column is skipped")

    rates = {name: args.n / best_time(fn, args.repeat) for name, fn in cases.items()}
    fk = rates["robocal forward_kinematics (n,4,4)"]
    print(f"\n{args.n} random IRB 120 poses, best of {args.repeat}")
    print(f"{'case':40s} {'poses/s':>14s} {'robocal FK / this':>18s}")
    for name, rate in rates.items():
        print(f"{name:40s} {rate:14,.0f} {fk / rate:18.2f}")


if __name__ == "__main__":
    main()
