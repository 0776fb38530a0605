"""Identification from pixels through a projective camera (issue 12's core).

The pixels come from the renderer's camera model (robocal.camera.pinhole, its own
pinhole and distortion code); the fit projects with OpenCV — two implementations of one
projection that must agree. The robot's errors push the marker out of each filmed plane and
the camera is aimed 1° off it: what the plane method turns into length errors.
"""

from __future__ import annotations

import numpy as np
import pytest

import robocal
from robocal.camera.pinhole import PosedCamera, camera_matrix, look_at_plane, project
from robocal.identify.projective import PixelView, identify_from_pixels
from robocal.model.kinematics import tcp_position
from robocal.plan.paths import named_plane
from robocal.simulate.perturb import PAPER_CLEARANCES
from robocal.simulate.poses import irb120_plane_joints, irb120_validation_joints

NOISE_PX = 0.05


@pytest.fixture(scope="module")
def nominal():
    return robocal.builtin_robot("irb120")


def _camera(plane, centre, tilt_deg, focal=1450.0, k1=-0.03):
    rot, t = look_at_plane(plane, centre, 1450.0, tilt=np.radians(tilt_deg))
    dist = np.array([k1, 0.0, 0.0, 0.0, 0.0])
    return PosedCamera(1920, 1080, camera_matrix(1920, 1080, focal), dist, rot, t)


def _view(name, true, q, plane, tilt, rng, *, focal_guess=None, refs=None):
    tcp = tcp_position(true, q)
    centre = tcp.mean(axis=0)
    cam = _camera(plane, centre, tilt)
    if refs is None:  # eight reference marks around the work area, in the plane
        uv = np.column_stack([tcp @ plane.u, tcp @ plane.v])
        lo, hi = uv.min(axis=0) - 30, uv.max(axis=0) + 30
        grid = [(a, b) for a in (0, 0.5, 1) for b in (0, 0.5, 1) if (a, b) != (0.5, 0.5)]
        refs = plane.to_base(np.array([lo + (hi - lo) * np.array(g) for g in grid]))
    px = project(cam, tcp) + rng.normal(0, NOISE_PX, (len(q), 2))
    ref_px = project(cam, refs) + rng.normal(0, NOISE_PX, (len(refs), 2))
    k = cam.K.copy()
    if focal_guess is not None:
        k[0, 0] = k[1, 1] = focal_guess
    view = PixelView(name, q, px, k, cam.dist, refs, ref_px, NOISE_PX, NOISE_PX)
    return view, cam


def test_two_planes_through_the_camera_recover_every_length(nominal):
    rng = np.random.default_rng(3)
    deltas = {
        n: PAPER_CLEARANCES.get(n, 0.0) + rng.uniform(-0.3, 0.3) for n in nominal.length_names
    }
    deltas["theta1"] = np.radians(0.08)  # the marker leaves both planes by ~0.7 mm
    true = nominal.shifted(deltas)
    views = []
    for name, tilt in (("xz", (1.0, 0.7)), ("yz", (-0.8, 1.2))):
        q = irb120_plane_joints(name, 250)
        off_plane = tcp_position(true, q) @ named_plane(name).normal
        assert np.ptp(off_plane) > 0.3 or abs(off_plane).max() > 0.5
        views.append(_view(name, true, q, named_plane(name), tilt, rng)[0])
    fit = identify_from_pixels(nominal, views, "lengths,theta1")
    assert fit.termination == "converged"
    for name in nominal.length_names:
        k = fit.names.index(name)
        err = fit.value[k] - true.get(name)
        assert abs(err) < 0.03, (name, err)
        assert abs(err) < 3 * fit.std[k], (name, err, fit.std[k])
    assert all(c.reprojection_rms_px < 2 * NOISE_PX for c in fit.cameras.values())
    assert fit.std_from == "sigma"  # the model fits: nothing systematic left


def test_a_3d_path_seen_by_one_phone_with_unknown_focal_length(nominal):
    rng = np.random.default_rng(4)
    true = nominal.shifted({n: rng.uniform(-0.5, 0.5) for n in nominal.length_names})
    q = irb120_validation_joints(400)
    plane = named_plane("xz")
    view, cam = _view("phone", true, q, plane, (0.5, 0.5), rng, focal_guess=1400.0)
    fit = identify_from_pixels(nominal, [view], "lengths", focal="each")
    for name in fit.names:
        if name in nominal.length_names:
            k = fit.names.index(name)
            assert abs(fit.value[k] - true.get(name)) < 0.05, name
            assert abs(fit.value[k] - true.get(name)) < 3 * fit.std[k] + 1e-3, name
    assert fit.cameras["phone"].camera_matrix[0, 0] == pytest.approx(cam.focal, rel=1e-3)
