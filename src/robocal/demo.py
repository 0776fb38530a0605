"""The paper's experiment in silico (kinematic core version).

Until the video pipeline exists, the measurement is simulated directly in the plane: an
"automatic" tracker gives each coordinate with Gaussian noise, a "manual" user clicks with
about 1 mm (≈ 1 px at the paper's set-up) scatter and 1 mm quantisation. Three scenarios
follow the paper: XZ only (Table 2), XZ + YZ (Table 3) and the robot with 0.5 mm clearances
at d1, d4, d6 (Table 4); each is validated on a different, 3-D trajectory (Fig. 10's role).

The trajectories are the default plans of :mod:`robocal.plan.defaults` (constant-orientation
rasters in XZ and YZ, a Lissajous validation path in a third plane). Everything is generated
from a seeded generator on every run — nothing is stored.
"""

from __future__ import annotations

import html
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robocal.identify.linear import identify_lengths
from robocal.io import atomic_write_text, write_json
from robocal.model.chain import SerialChain
from robocal.model.robots import irb120
from robocal.observations import Observations
from robocal.plan.defaults import default_spec, plan_from_spec
from robocal.simulate.observe import simulate_observations
from robocal.simulate.perturb import PAPER_CLEARANCES
from robocal.validate import compare_models

__all__ = [
    "PAPER_TABLES",
    "DemoScenario",
    "irb120_plane_joints",
    "irb120_validation_joints",
    "run_demo",
]

#: The paper's published values (mm) for d1, a2, a3, d4, d6 (l1, l2, l3, l4, l5 + lh).
PAPER_TABLES: dict[str, dict[str, list[float]]] = {
    "table2": {
        "manual": [289.7964, 270.7448, 69.9620, 302.5973, 224.3394],
        "automatic": [289.9840, 270.1027, 69.8843, 302.3615, 224.3323],
    },
    "table3": {"automatic": [290.0406, 269.6773, 69.9104, 302.0298, 224.2168]},
    "table4": {"automatic": [290.426, 270.050, 69.9875, 302.3841, 224.5037]},
}
PAPER_LINK_NAMES = ("L1", "L2", "L3", "L4", "L5+Lh")
AUTOMATIC_NOISE_MM = 0.05
MANUAL_NOISE_MM = 1.0
MANUAL_QUANTUM_MM = 1.0


def irb120_plane_joints(plane: str, n: int, *, phase: float = 0.0) -> NDArray[np.float64]:
    """A smooth IRB 120 trajectory in the XZ (y = 0) or YZ (x = 0) plane, constant orientation.

    With q4 = q6 = 0 the axes of joints 2, 3 and 5 are parallel, so the tool stays in the
    vertical plane of joint 1 and keeps its orientation when q5 = −(q2 + q3) (the tool
    horizontal, as at HOME). q1 = 0 gives the XZ plane, q1 = 90° the YZ plane.

    Parameters
    ----------
    plane : {"xz", "yz"}
    n : int
        Number of poses.
    phase : float
        Phase shift (radians) to make a different trajectory of the same family.

    Returns
    -------
    ndarray of shape (n, 6)
        Radians.
    """
    s = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    q = np.zeros((n, 6))
    q[:, 0] = 0.0 if plane == "xz" else np.pi / 2
    q[:, 1] = np.radians(5.0 + 30.0 * np.sin(s + phase))
    q[:, 2] = np.radians(-20.0 + 28.0 * np.sin(2.0 * s + 0.7 + phase))
    q[:, 4] = -(q[:, 1] + q[:, 2])
    return q


def irb120_validation_joints(n: int) -> NDArray[np.float64]:
    """A 3-D validation trajectory that moves every joint (the role of the paper's Fig. 10).

    Returns
    -------
    ndarray of shape (n, 6)
        Radians.
    """
    s = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    mid = np.radians([0.0, 10.0, -15.0, 0.0, 30.0, 0.0])
    amp = np.radians([40.0, 25.0, 25.0, 60.0, 40.0, 90.0])
    freq = np.array([1.0, 2.0, 3.0, 1.0, 2.0, 1.0])
    phase = np.array([0.0, 0.4, 1.1, 2.0, 0.3, 1.5])
    return mid + amp * np.sin(freq * s[:, None] + phase)


@dataclass(frozen=True)
class DemoScenario:
    """One identification of the demo, with its validation."""

    name: str
    title: str
    measurement: str
    planes: tuple[str, ...]
    paper_values: list[float] | None
    names: tuple[str, ...]
    nominal: list[float]
    true: list[float]
    value: list[float]
    std: list[float]
    condition_number: float
    plane_condition_numbers: dict[str, float]
    rms_residual: float
    n_equations: int
    validation: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        """The scenario entry of results.json (INTERFACE.md)."""
        params = [
            {"name": n, "nominal": nom, "true": tru, "value": val, "std": sd}
            for n, nom, tru, val, sd in zip(
                self.names, self.nominal, self.true, self.value, self.std, strict=True
            )
        ]
        return {
            "name": self.name,
            "title": self.title,
            "measurement": self.measurement,
            "planes": list(self.planes),
            "parameters": params,
            "paper_values": self.paper_values,
            "condition_number": self.condition_number,
            "plane_condition_numbers": self.plane_condition_numbers,
            "rms_residual": self.rms_residual,
            "n_equations": self.n_equations,
            "validation": self.validation,
        }


def _measure(
    true_robot: SerialChain, q: NDArray, plane: str, mode: str, rng: np.random.Generator
) -> Observations:
    if mode == "automatic":
        return simulate_observations(true_robot, q, plane, AUTOMATIC_NOISE_MM, rng, source=plane)
    obs = simulate_observations(true_robot, q, plane, MANUAL_NOISE_MM, rng, source=plane)
    clicked = np.round(obs.position / MANUAL_QUANTUM_MM) * MANUAL_QUANTUM_MM
    return Observations(obs.q, clicked, source=f"{plane} (manual)")


def _scenario(
    name: str,
    title: str,
    nominal: SerialChain,
    true_robot: SerialChain,
    planes: tuple[str, ...],
    mode: str,
    paper: list[float] | None,
    joints: dict[str, NDArray[np.float64]],
    rng: np.random.Generator,
) -> DemoScenario:
    obs = [_measure(true_robot, joints[p], p, mode, rng) for p in planes]
    result = identify_lengths(nominal, obs, "lengths")
    plane_cond = {
        p: identify_lengths(nominal, o, "lengths").condition_number
        for p, o in zip(planes, obs, strict=True)
        if len(planes) > 1
    }
    val_obs = simulate_observations(
        true_robot, joints["validation"], "3d", AUTOMATIC_NOISE_MM, rng, source="validation"
    )
    return DemoScenario(
        name=name,
        title=title,
        measurement=mode,
        planes=planes,
        paper_values=paper,
        names=result.names,
        nominal=result.nominal.tolist(),
        true=[true_robot.get(n) for n in result.names],
        value=result.value.tolist(),
        std=result.std.tolist(),
        condition_number=result.condition_number,
        plane_condition_numbers=plane_cond,
        rms_residual=result.rms_residual,
        n_equations=result.n_equations,
        validation=compare_models(nominal, result.robot, val_obs),
    )


def run_demo(
    out_dir: str | Path | None = None, *, quick: bool = False, seed: int = 20250101
) -> list[DemoScenario]:
    """Run the paper's three identifications in silico and (optionally) write the results.

    Parameters
    ----------
    out_dir : path-like, optional
        Folder for ``results.json`` and ``report.html``; created if needed.
    quick : bool
        Fewer poses (for tests).
    seed : int
        Seed of the random generator (noise).

    Returns
    -------
    list of DemoScenario
    """
    rng = np.random.default_rng(seed)
    n = 120 if quick else 400
    nominal = irb120()
    # the default plans: XZ and YZ rasters, a Lissajous validation path in another plane
    joints = {
        p: plan_from_spec(nominal, default_spec(nominal, p), n).poses
        for p in ("xz", "yz", "validation")
    }
    clear = nominal.shifted(PAPER_CLEARANCES)
    t2, t3, t4 = PAPER_TABLES["table2"], PAPER_TABLES["table3"], PAPER_TABLES["table4"]
    scenarios = [
        _scenario("xz-manual", "XZ plane only, manual (paper Table 2)", nominal, nominal,
                  ("xz",), "manual", t2["manual"], joints, rng),
        _scenario("xz-automatic", "XZ plane only, automatic (paper Table 2)", nominal, nominal,
                  ("xz",), "automatic", t2["automatic"], joints, rng),
        _scenario("xz+yz-automatic", "XZ + YZ planes, automatic (paper Table 3)", nominal,
                  nominal, ("xz", "yz"), "automatic", t3["automatic"], joints, rng),
        _scenario("clearances-automatic", "0.5 mm clearances at d1, d4, d6 (paper Table 4)",
                  nominal, clear, ("xz", "yz"), "automatic", t4["automatic"], joints, rng),
    ]  # fmt: skip
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        results = {"seed": seed, "quick": quick, "scenarios": [s.to_dict() for s in scenarios]}
        write_json(out / "results.json", results)
        atomic_write_text(out / "report.html", _html(scenarios))
    return scenarios


def _html(scenarios: list[DemoScenario]) -> str:
    """A small self-contained HTML page with one table per scenario."""
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>robocal demo</title>",
        "<style>body{font-family:sans-serif;margin:2em;max-width:60em}"
        "table{border-collapse:collapse;margin-bottom:1.5em}"
        "td,th{border:1px solid #bbb;padding:.3em .6em;text-align:right}"
        "th{background:#eee}</style></head><body>",
        "<h1>robocal demo — the paper's IRB 120 experiment in silico</h1>",
    ]
    for s in scenarios:
        parts.append(f"<h2>{html.escape(s.title)}</h2><table><tr><th>link</th><th>parameter</th>"
                     "<th>nominal</th><th>true</th><th>identified</th><th>std</th>"
                     "<th>error</th><th>paper</th></tr>")  # fmt: skip
        paper = s.paper_values or [None] * len(s.names)
        for i, name in enumerate(s.names):
            pv = "" if paper[i] is None else f"{paper[i]:.4f}"
            parts.append(
                f"<tr><td>{PAPER_LINK_NAMES[i]}</td><td>{name}</td><td>{s.nominal[i]:.4f}</td>"
                f"<td>{s.true[i]:.4f}</td><td>{s.value[i]:.4f}</td><td>{s.std[i]:.4f}</td>"
                f"<td>{s.value[i] - s.true[i]:+.4f}</td><td>{pv}</td></tr>"
            )
        v = s.validation
        parts.append(
            f"</table><p>condition number {s.condition_number:.3g}; residual RMS "
            f"{s.rms_residual:.3f} mm over {s.n_equations} equations; validation RMS nominal "
            f"{v['nominal']['rms']:.3f} mm → calibrated {v['calibrated']['rms']:.3f} mm "
            f"(relative error {v['calibrated']['relative_error_percent']:.4f} %).</p>"
        )
    parts.append("</body></html>")
    return "\n".join(parts)
