"""Calibration-point bias: the symmetry snap vs the fitted pixel response (video.pointfit).

Independent images (``tests/video/area_shapes.py``: exact pixel-area coverage, not robocal's
renderer) of the renderer's reference cross — arm widths 0.8 … 6 px, six sub-pixel phases
along the pixel axes, six random ones turned by up to ±10° with a keystone, and 20 noisy
copies (σ = 2 grey levels) — and of its stick end (ring 4.5 mm, dot 2.5 mm, bar), then the
renderer's own static layer (supersample 4). Printed: the largest |error| (px, u or v) of
``snap_to_center`` and of ``locate_cross`` / ``locate_dot``; the target is 0.01 px.

    python benchmarks/bench_pointfit.py [--widths 0.8 1 1.5 ...]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests.video.area_shapes

from tests.video.area_shapes import cross_image, ring_end_image, similarity, tilted

from robocal.errors import TrackingError
from robocal.simulate import render as rd
from robocal.video.pointfit import locate_cross, locate_dot
from robocal.video.symmetry import snap_to_center

PHASES = [(0.0, 0.0), (0.25, 0.1), (0.5, 0.5), (0.1, 0.4), (0.37, 0.73), (0.8, 0.2)]


def _err(locate, img, c, guess, radius) -> float:
    try:
        return float(np.abs(locate(img, guess, radius)[0] - c).max())
    except TrackingError:
        return math.nan


def _shift(locate, img, c, radius) -> np.ndarray:
    try:
        return locate(img, c + 0.5, radius)[0] - c
    except TrackingError:
        return np.full(2, math.nan)


def _snap(img, guess, radius):
    return snap_to_center(img, guess, radius)


def crosses(widths: list[float], rng: np.random.Generator) -> None:
    print("cross: max |error| px — axis-aligned (6 phases) | rotated ±10° + keystone (6) | noisy")
    print("  width   snap: axes  rot   |mean|   pointfit: axes  rot   |mean|  std")
    for w in widths:
        back = w / 0.1875
        n = int(2 * back + 24)
        cases = [similarity((n // 2 + a, n // 2 + b), 1.0, 0.0) for a, b in PHASES]
        turned = []
        for _ in range(6):
            c = (n // 2 + rng.uniform(), n // 2 + rng.uniform())
            k = tuple(rng.uniform(-1, 1, 2) * 2e-3 / back)
            turned.append(tilted(c, math.radians(rng.uniform(-10, 10)), k))
        row = []
        for locate, radius in ((_snap, 0.7 * back), (locate_cross, 0.75 * back)):
            for group in (cases, turned):
                errs = []
                for h in group:
                    c = h[:2, 2]
                    img = cross_image((n, n), h, w)
                    errs.append(_err(locate, img, c, c + rng.uniform(-1, 1, 2), radius))
                row.append(np.nanmax(errs) if np.isfinite(errs).any() else math.nan)
            h = tilted((n // 2 + 0.3, n // 2 + 0.65), math.radians(3.0), (1e-3 / back, 0.0))
            clean = cross_image((n, n), h, w)
            noisy = np.array(
                [
                    _shift(locate, clean + rng.normal(0, 2.0, clean.shape), h[:2, 2], radius)
                    for _ in range(20)
                ]
            )
            row += [np.abs(np.nanmean(noisy, axis=0)).max(), np.nanstd(noisy, axis=0).max()]
        print(
            f"  {w:5.2f}   {row[0]:.4f} {row[1]:.4f} {row[2]:.4f}          "
            f"{row[4]:.4f} {row[5]:.4f} {row[6]:.4f} {row[7]:.4f}"
        )


def stick_ends(rng: np.random.Generator) -> None:
    print("stick end: max |error| px over 12 random phases and bar directions")
    for ppm in (0.667, 1.0, 1.5, 2.5):
        es, ed = [], []
        for _ in range(12):
            c = np.array([30.0, 30.0]) + rng.uniform(0, 1, 2)
            img = ring_end_image((61, 61), tuple(c), ppm, bar_angle=rng.uniform(-3.1, 3.1))
            g = c + rng.uniform(-1, 1, 2)
            es.append(_err(_snap, img, c, g, max(2.0, 0.7 * 4.5 * ppm)))
            ed.append(_err(locate_dot, img, c, g, 4.5 * ppm))
        print(
            f"  ring {4.5 * ppm:5.2f} px, dot {2.5 * ppm:4.2f} px: snap {max(es):.4f}  "
            f"locate_dot {max(ed):.4f}"
        )


def renderer() -> None:
    print("renderer (static layer, tilted 1.7°/1.1°, rolled 0.1 rad): max |error| px")
    t = np.linspace(0, 1, 3)
    xyz = np.column_stack([np.linspace(-150, 150, 3), np.zeros(3), np.linspace(250, 550, 3)])
    for width, height in ((1280, 720), (1920, 1080)):
        for size in (8.0, 12.0):
            cfg = rd.RenderConfig(
                width=width, height=height, reference_size=size, tilt=(0.03, -0.02), roll=0.1,
                exposure=0.0,
            )  # fmt: skip
            ren, _, sc = rd.prepare_scene(rd.point_motion(t, xyz), "xz", 0.0, cfg)
            ppm = sc.camera.focal / sc.distance
            img = ren.static
            snap = [_err(_snap, img, p, p, 0.7 * size * ppm) for p in sc.reference_pixel]
            fit = [_err(locate_cross, img, p, p, 0.75 * size * ppm) for p in sc.reference_pixel]
            dot = [_err(locate_dot, img, p, p, 4.5 * ppm) for p in sc.stick_pixel]
            ring = [_err(_snap, img, p, p, max(2.0, 3.15 * ppm)) for p in sc.stick_pixel]
            print(
                f"  {width}x{height}, crosses {size:g} mm (arms {0.1875 * size * ppm:.2f} px): "
                f"snap {max(snap):.4f}  locate_cross {max(fit):.4f} | stick ends: snap "
                f"{max(ring):.4f}  locate_dot {max(dot):.4f}"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--widths", type=float, nargs="+", default=[0.8, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.5, 6.0]
    )
    args = parser.parse_args()
    print(__doc__.splitlines()[0])
    rng = np.random.default_rng(1)
    crosses(args.widths, rng)
    stick_ends(rng)
    renderer()


if __name__ == "__main__":
    main()
