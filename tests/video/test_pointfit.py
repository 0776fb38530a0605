"""Reference crosses and stick ends located to 0.01 px, checked on an independent generator.

The images come from ``area_shapes`` (exact pixel-area coverage, not robocal's renderer) and
from the renderer's static layer; the symmetry snap, biased by aliasing and resampling on thin
sharp lines, is shown to fail the same bar.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from robocal.errors import TrackingError
from robocal.simulate import render as rd
from robocal.video.pointfit import band_coverage, locate_cross, locate_dot
from robocal.video.symmetry import snap_to_center
from tests.video.area_shapes import cross_image, ring_end_image, similarity, tilted

BAR = 0.01  # px


def _cross(rng: np.random.Generator, width: float, angle_deg: float, keystone: bool):
    """A cross of arm width ``width`` px at a random sub-pixel phase: image, centre, radius."""
    back = width / 0.1875
    n = int(2 * back + 24)
    c = (n // 2 + rng.uniform(), n // 2 + rng.uniform())
    k = tuple(rng.uniform(-1.0, 1.0, 2) * 2e-3 / back) if keystone else (0.0, 0.0)
    img = cross_image((n, n), tilted(c, math.radians(angle_deg), k), width)
    return img, np.asarray(c), 0.75 * back


def test_band_coverage_is_the_band_area_in_the_pixel() -> None:
    f = (np.arange(200) + 0.5) / 200 - 0.5
    xx, yy = np.meshgrid(f, f)
    d = np.linspace(-1.6, 1.6, 17)
    for angle in (0.0, 0.4, 1.3):
        along = -math.sin(angle) * xx + math.cos(angle) * yy
        for width in (0.6, 1.5):
            brute = [np.mean(np.abs(along + di) <= width / 2) for di in d]
            np.testing.assert_allclose(band_coverage(d, width, angle, 0.0), brute, atol=6e-3)


@pytest.mark.parametrize("width", [1.0, 1.25, 1.5, 2.25, 3.5, 5.0])
def test_cross_centre_within_a_hundredth_of_a_pixel(width: float) -> None:
    """Any phase, along the axes and turned by up to ±10° with a keystone."""
    rng = np.random.default_rng(int(width * 100))
    for angle, keystone in ((0.0, False), (0.0, False), (rng.uniform(-10, 10), True)):
        img, c, radius = _cross(rng, width, angle, keystone)
        found, rms = locate_cross(img, c + rng.uniform(-1.5, 1.5, 2), radius)
        assert np.abs(found - c).max() <= BAR, (angle, found - c)
        assert rms < 1.0


def test_cross_with_sensor_noise_is_unbiased() -> None:
    rng = np.random.default_rng(7)
    img, c, radius = _cross(rng, 1.5, 4.0, True)
    errs = []
    for _ in range(12):
        noisy = img + rng.normal(0.0, 2.0, img.shape)
        errs.append(locate_cross(noisy, c + rng.uniform(-1, 1, 2), radius)[0] - c)
    errs = np.asarray(errs)
    assert np.abs(errs.mean(axis=0)).max() <= BAR
    assert errs.std(axis=0).max() < 0.02


def test_the_symmetry_snap_fails_the_bar_on_thin_arms() -> None:
    """The old way (a click snapped to the centre of symmetry) misses by ~0.05 px: caught."""
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(4):
        img, c, radius = _cross(rng, 1.5, 0.0, False)
        worst = max(worst, np.abs(snap_to_center(img, c, 0.7 * radius / 0.75)[0] - c).max())
    assert worst > 3 * BAR


@pytest.mark.parametrize("px_per_mm", [0.667, 1.0, 2.0])
def test_stick_end_dot_within_a_hundredth_of_a_pixel(px_per_mm: float) -> None:
    rng = np.random.default_rng(int(px_per_mm * 1000))
    snap_worst = 0.0
    for _ in range(3):
        c = np.array([30.0, 30.0]) + rng.uniform(0.0, 1.0, 2)
        img = ring_end_image((61, 61), tuple(c), px_per_mm, bar_angle=rng.uniform(-3.0, 3.0))
        guess = c + rng.uniform(-1.5, 1.5, 2)
        found, _ = locate_dot(img, guess, 4.5 * px_per_mm)
        assert np.abs(found - c).max() <= BAR
        snap = snap_to_center(img, guess, max(2.0, 0.7 * 4.5 * px_per_mm))[0]
        snap_worst = max(snap_worst, np.abs(snap - c).max())
    if px_per_mm < 1.5:  # the symmetry snap misses these small stick ends by 0.02–0.04 px
        assert snap_worst > BAR


def test_renderer_crosses_and_stick_ends() -> None:
    """The renderer's static layer, its crosses' arms 1.5 px wide, tilted and rolled."""
    t = np.linspace(0.0, 1.0, 3)
    xyz = np.column_stack([np.linspace(-80, 80, 3), np.zeros(3), np.linspace(320, 480, 3)])
    cfg = rd.RenderConfig(
        width=960, height=540, distance=1100.0, reference_size=12.0, tilt=(0.03, -0.02),
        roll=0.1, exposure=0.0, texture_contrast=25.0,
    )  # fmt: skip
    renderer, _, scene = rd.prepare_scene(rd.point_motion(t, xyz), "xz", 0.0, cfg)
    px_per_mm = scene.camera.focal / scene.distance
    assert 0.1875 * 12.0 * px_per_mm == pytest.approx(1.5, abs=0.1)
    for p in scene.reference_pixel:
        found, _ = locate_cross(renderer.static, p + 1.0, 0.75 * 12.0 * px_per_mm)
        assert np.abs(found - p).max() <= BAR
    for p in scene.stick_pixel:
        found, _ = locate_dot(renderer.static, p - 1.0, 4.5 * px_per_mm)
        assert np.abs(found - p).max() <= BAR


def test_no_cross_or_dot_is_refused() -> None:
    flat = np.full((60, 60), 120.0)
    with pytest.raises(TrackingError):
        locate_cross(flat, (30.0, 30.0), 8.0)
    with pytest.raises(TrackingError):
        locate_dot(flat, (30.0, 30.0), 5.0)
    disc = cross_image((60, 60), similarity((30.2, 29.7), 1.0, 0.0), 2.0)
    with pytest.raises(TrackingError, match="border"):
        locate_cross(disc, (5.0, 30.0), 8.0)


def test_the_wrong_feature_is_refused_by_its_misfit() -> None:
    # a cross taken for a dot is point-symmetric, so the symmetry check passes; the fit's
    # residual, a large part of the contrast, gives it away (a dot taken for a cross has no
    # two arms)
    rng = np.random.default_rng(7)
    img, c, radius = _cross(rng, 1.5, 0.0, keystone=False)
    found, _ = locate_cross(img, c + 0.5, radius)
    assert np.abs(found - c).max() <= BAR
    with pytest.raises(TrackingError, match="of its contrast"):
        locate_dot(img, c + 0.5, radius)
    dot = ring_end_image((61, 61), (30.3, 30.6), 1.2, bar_angle=0.0)
    locate_dot(dot, (30.0, 30.0), 4.5 * 1.2)
    with pytest.raises(TrackingError, match="no cross"):
        locate_cross(dot, (30.0, 30.0), 4.5 * 1.2)
