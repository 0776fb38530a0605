"""Identification on realistic draw-wire data: robocal against a plain Levenberg–Marquardt.

The session (:func:`robocal.simulate.realistic.draw_wire_session`): an IRB 120 with
kinematic errors and an unknown tool offset, a draw-wire sensor with 1.8 mm noise, joint-2
compliance no model has, the wrist nearly still — 700 calibration and 341 validation poses.
robocal fits ``--params all`` (the undetermined parameters held at nominal by its rule).
The baseline is what one writes first: ``scipy.optimize.least_squares(method="lm")`` with a
finite-difference Jacobian on every joint, base and tool parameter plus pivot and offset.
Printed: wall time, residual and Jacobian evaluations, validation RMS (nominal with its
pivot fitted to the validation data, as ``robocal validate`` does), as ratios to the
baseline of the same run. Targets (issue 11): < 100 Jacobian evaluations and < 5 s for 700
poses; validation better than the nominal model's.

    python benchmarks/bench_realistic.py [--seeds 3 11 17]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.optimize import least_squares

from robocal.identify import identify, resolve_parameters
from robocal.model import tcp_position
from robocal.simulate.realistic import draw_wire_session
from robocal.validate import compare_distance_models


def plain_lm(session):
    """Every parameter at once, finite differences, no selection, no scaling."""
    nominal, obs = session.nominal, session.calibration
    names = [n for n in resolve_parameters(nominal, "joints,tool") if n != "beta2"]
    x0 = np.array([nominal.get(n) for n in names])
    p0 = tcp_position(nominal, obs.q)
    start = np.r_[x0, [*p0.mean(axis=0), 0.0, 0.0, 500.0], 0.0]

    def residual(x):
        robot = nominal.with_parameters(dict(zip(names, x[: len(names)], strict=True)))
        p = tcp_position(robot, obs.q)
        pivot, offset = x[len(names) : len(names) + 3], x[-1]
        return np.linalg.norm(p - pivot, axis=1) + offset - obs.distance

    res = least_squares(residual, start, method="lm", max_nfev=20000)
    robot = nominal.with_parameters(dict(zip(names, res.x[: len(names)], strict=True)))
    return robot, res.x[len(names) : len(names) + 3], res.x[-1], res


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[3, 11, 17])
    args = parser.parse_args()
    print(__doc__.splitlines()[0])
    for seed in args.seeds:
        s = draw_wire_session(seed)
        t0 = time.perf_counter()
        fit = identify(s.nominal, s.calibration, "all")
        t_robocal = time.perf_counter() - t0
        t0 = time.perf_counter()
        robot_lm, pivot_lm, offset_lm, res_lm = plain_lm(s)
        t_lm = time.perf_counter() - t0
        ours = compare_distance_models(
            s.nominal, fit.robot, s.validation, fit.pivot, fit.distance_offset
        )
        base = compare_distance_models(s.nominal, robot_lm, s.validation, pivot_lm, offset_lm)
        print(
            f"seed {seed}: robocal {t_robocal:.2f} s, {fit.nfev} residual / {fit.njev} "
            f"Jacobian evaluations ({fit.termination}, {len(fit.names)} estimated, "
            f"{len(fit.fixed)} held at nominal); plain LM {t_lm:.2f} s, {res_lm.nfev} "
            f"evaluations (status {res_lm.status}) — time ratio {t_robocal / t_lm:.3f}, "
            f"evaluation ratio {fit.nfev / res_lm.nfev:.3f}"
        )
        nom, cal, lm = (
            ours["nominal"]["rms"],
            ours["calibrated"]["rms"],
            base["calibrated"]["rms"],
        )
        print(
            f"    validation RMS (mm): nominal {nom:.3f}, robocal {cal:.3f} ({cal / nom:.3f} "
            f"of nominal), plain LM {lm:.3f} ({lm / nom:.3f} of nominal)"
        )


if __name__ == "__main__":
    main()
