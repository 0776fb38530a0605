"""Inverse-kinematics throughput on random reachable IRB 120 targets.

Prints poses per second of the closed form (all 8 branches) and, as a baseline measured in
the same run, of the batched numerical solver (Levenberg–Marquardt, warm start 0.1 rad away),
with their ratio and the accuracy reached.

    python benchmarks/bench_ik.py [--n 100000] [--n-numerical 2000] [--repeat 5]
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.spatial.transform import Rotation

from robocal.model import builtin_robot, forward_kinematics
from robocal.model.ik import irb120_ik, solve_ik
from timing import best_time


def worst_errors(chain, q: np.ndarray, targets: np.ndarray) -> tuple[float, float]:
    reached = forward_kinematics(chain, q)
    pos = np.linalg.norm(reached[:, :3, 3] - targets[:, :3, 3], axis=1)
    rel = reached[:, :3, :3] @ np.transpose(targets[:, :3, :3], (0, 2, 1))
    rot = np.linalg.norm(Rotation.from_matrix(rel).as_rotvec(), axis=1)
    return float(pos.max(initial=0.0)), float(rot.max(initial=0.0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100_000)
    parser.add_argument("--n-numerical", type=int, default=2_000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()

    chain = builtin_robot("irb120")
    rng = np.random.default_rng(0)
    q_true = chain.random_joints(args.n, rng)
    targets = forward_kinematics(chain, q_true)

    t_cf = best_time(lambda: irb120_ik(chain, targets), args.repeat)
    qb, valid = irb120_ik(chain, targets)
    rate_cf = args.n / t_cf
    pos_cf = rot_cf = 0.0
    for b in range(qb.shape[1]):
        m = valid[:, b]
        p, r = worst_errors(chain, qb[m, b], targets[m])
        pos_cf, rot_cf = max(pos_cf, p), max(rot_cf, r)

    m = args.n_numerical
    q0 = np.clip(q_true[:m] + rng.uniform(-0.1, 0.1, (m, 6)), chain.qmin, chain.qmax)
    repeat_num = max(1, args.repeat // 2)
    t_num = best_time(lambda: solve_ik(chain, targets[:m], q0), repeat_num)
    res = solve_ik(chain, targets[:m], q0)
    rate_num = m / t_num
    pos_num, rot_num = worst_errors(chain, res.q[res.success], targets[:m][res.success])

    print("random reachable IRB 120 targets (FK of uniform in-limit joints), best of runs")
    print(f"{'solver':44s} {'targets':>8s} {'poses/s':>12s} {'max mm':>9s} {'max rad':>9s}")
    print(
        f"{'closed form irb120_ik (all 8 branches)':44s} {args.n:8d} {rate_cf:12,.0f} "
        f"{pos_cf:9.1e} {rot_cf:9.1e}"
    )
    print(
        f"{'numerical solve_ik (LM, batched SVD)':44s} {m:8d} {rate_num:12,.0f} "
        f"{pos_num:9.1e} {rot_num:9.1e}"
    )
    t_cold = best_time(lambda: solve_ik(chain, targets[:m], np.zeros(6)), repeat_num)
    cold = solve_ik(chain, targets[:m], np.zeros(6))
    rate_cold = m / t_cold
    print(
        f"{'numerical solve_ik, cold start q0 = 0':44s} {m:8d} {rate_cold:12,.0f} "
        f"{'':>9s} {'':>9s}   ({cold.success.mean():.1%} converged)"
    )
    print(f"closed form / numerical (warm) throughput: {rate_cf / rate_num:,.1f}x")
    print(f"closed form / numerical (cold) throughput: {rate_cf / rate_cold:,.1f}x")
    print(
        f"closed form: {valid.any(axis=1).mean():.1%} of targets with a valid branch, "
        f"{valid.sum(axis=1).mean():.2f} valid branches per target"
    )
    print(
        f"numerical: {res.success.mean():.1%} converged, "
        f"{res.iterations.mean():.1f} iterations on average (max {res.iterations.max()})"
    )


if __name__ == "__main__":
    main()
