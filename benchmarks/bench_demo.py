"""Wall time of ``robocal demo`` (quick and full), split by stage.

Each run is a fresh ``python -m robocal demo`` process in a temporary folder; the stage times
come from its ``results.json`` (render + track run in two worker processes, so their CPU sums
exceed the wall time). The baseline of the ratios is the run's own total wall time.

Run: ``python benchmarks/bench_demo.py [--quick-only]``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run(quick: bool) -> tuple[float, dict]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "demo"
        args = [sys.executable, "-m", "robocal", "demo", "--quiet", "--out", str(out)]
        if quick:
            args.append("--quick")
        t0 = time.perf_counter()
        subprocess.run(args, check=True, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        return wall, json.loads((out / "results.json").read_text())


def main() -> None:
    modes = [True] if "--quick-only" in sys.argv else [True, False]
    for quick in modes:
        wall, data = run(quick)
        name = "quick" if quick else "full"
        frames = sum(v["frames"] for v in data["videos"].values())
        print(
            f"robocal demo ({name}): {wall:.1f} s wall, {len(data['videos'])} videos, "
            f"{frames} frames, {len(data['scenarios'])} scenarios"
        )
        for stage, seconds in data["timings_s"].items():
            print(f"  {stage:<18} {seconds:7.2f} s   {seconds / wall:6.1%} of the wall time")
        rest = wall - sum(v for k, v in data["timings_s"].items() if not k.endswith("_cpu"))
        print(f"  {'start-up + rest':<18} {rest:7.2f} s   {rest / wall:6.1%} of the wall time")
        best = next(s for s in data["scenarios"] if s["name"] == "clearances-homography")
        worst = max(abs(p["value"] - p["true"]) for p in best["parameters"])
        print(f"  clearances-homography: max |length error| {worst:.4f} mm")


if __name__ == "__main__":
    main()
