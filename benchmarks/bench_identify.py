"""Full-parameter identification: time and accuracy, analytic Jacobian vs finite differences.

The IRB 120 with every kind of error (joint offsets ±0.1°, twists ±0.05°, lengths ±0.5 mm,
the joint 2–3 Hayati tilt, base 2 mm / 2 mrad, tool 0.5 mm) is observed in 3-D with 0.05 mm
noise at N random poses; ``robocal.identify.identify(..., "all")`` fits every identifiable
parameter (the rest are fixed automatically). The baseline is a plain
``scipy.optimize.least_squares`` on the *same* residual function and the same free set, with
the default 2-point finite-difference Jacobian and no column scaling — what one writes first.
Accuracy: RMS of the calibrated robot's true position error on 2,000 fresh poses.

    python benchmarks/bench_identify.py [--n 1000 10000] [--repeat 3]

Set ``OPENBLAS_NUM_THREADS=1`` on a busy machine: multi-threaded BLAS on few shared cores
can slow the small SVDs down a hundred-fold. pybotics (a common calibration baseline) is not
installable here: it requires numpy < 2.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.optimize import least_squares

from robocal.identify import identify
from robocal.identify.residual_model import ResidualModel, measurement_data, split_observations
from robocal.identify.start_values import nominal_values
from robocal.model import builtin_robot, tcp_position
from robocal.simulate import simulate_observations
from timing import best_time


def truth(rng: np.random.Generator):
    nominal = builtin_robot("irb120")
    d = {}
    for i in range(6):
        d[f"theta{i + 1}"] = np.radians(rng.uniform(-0.1, 0.1))
        d[f"alpha{i + 1}"] = np.radians(rng.uniform(-0.05, 0.05))
    d.update({n: rng.uniform(-0.5, 0.5) for n in nominal.length_names})
    d.update({n: rng.uniform(-2.0, 2.0) for n in ("base_x", "base_y", "base_z")})
    d.update({n: rng.uniform(-2e-3, 2e-3) for n in ("base_rx", "base_ry", "base_rz")})
    d.update({n: rng.uniform(-0.5, 0.5) for n in ("tool_x", "tool_y", "tool_z")})
    d["beta2"] = np.radians(0.05)
    return nominal, nominal.shifted(d)


def finite_difference_fit(nominal, obs, names):
    """The baseline: same residuals and free parameters, 2-point Jacobian, no scaling."""
    pos, dist = split_observations(obs)
    model = ResidualModel(nominal, measurement_data(pos, dist, 6), names, {})
    x0 = nominal_values(nominal, names, {})
    res = least_squares(lambda x: model.evaluate(x, jac=False)[0], x0, method="trf")
    return model.robot(res.x), res


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, nargs="+", default=[1000, 10000])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    rng = np.random.default_rng(2024)
    nominal, true = truth(rng)
    q_test = nominal.random_joints(2000, rng)
    p_test = tcp_position(true, q_test)

    def accuracy(robot):
        return float(np.sqrt(np.mean((tcp_position(robot, q_test) - p_test) ** 2)))

    print(f"nominal model error on test poses: {accuracy(nominal):.4f} mm RMS")
    header = f"{'poses':>6} {'method':<26} {'time s':>8} {'nfev':>5} {'test RMS mm':>12}"
    print(header)
    for n in args.n:
        obs = simulate_observations(
            true, nominal.random_joints(n, rng), "3d", 0.05, rng, with_sigma=True
        )
        result = identify(nominal, obs, "all")
        t_an = best_time(lambda obs=obs: identify(nominal, obs, "all"), args.repeat)
        t0 = time.perf_counter()
        fd_robot, fd = finite_difference_fit(nominal, obs, result.names)
        t_fd = time.perf_counter() - t0
        print(
            f"{n:>6} {'robocal (analytic, scaled)':<26} {t_an:>8.3f} {result.nfev:>5} "
            f"{accuracy(result.robot):>12.4f}"
        )
        print(
            f"{n:>6} {'least_squares 2-point FD':<26} {t_fd:>8.3f} {fd.nfev:>5} "
            f"{accuracy(fd_robot):>12.4f}"
        )
        print(
            f"       {len(result.names)} free parameters, {len(result.fixed)} fixed; "
            f"speed-up ×{t_fd / t_an:.1f}"
        )
    print("pybotics: not installable with numpy 2 (requires numpy < 2) — not compared")


if __name__ == "__main__":
    main()
