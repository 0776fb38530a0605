"""Identification on data like a real robot's: a draw-wire session whose noise and
unmodelled compliance leave ~1.8 mm after any fit, with the wrist nearly still."""

from __future__ import annotations

import numpy as np
import pytest

from robocal.identify import identify
from robocal.identify.parameters import file_unit_factor
from robocal.model.kinematics import tcp_position
from robocal.observations import Observations
from robocal.simulate.realistic import draw_wire_session
from robocal.validate import compare_distance_models


@pytest.fixture(scope="module", params=[3, 11])
def session(request):
    return draw_wire_session(request.param)


def test_the_full_fit_converges_and_validates_better_than_nominal(session):
    fit = identify(session.nominal, session.calibration, "all")
    assert fit.termination == "converged"
    assert fit.njev < 100
    # what the data cannot determine (most of the still wrist) is held at nominal, named
    assert len(fit.fixed) > 10
    assert all("fixed at nominal" in f.reason for f in fit.fixed)
    report = compare_distance_models(
        session.nominal, fit.robot, session.validation, fit.pivot, fit.distance_offset
    )
    assert report["calibrated"]["rms"] < 0.85 * report["nominal"]["rms"]
    assert report["verdict"]["improved"]
    # the std is honest about the noise and the compliance: no std from a perfect model
    n = session.nominal.n_joints
    for name, value, std, nominal in zip(fit.names, fit.value, fit.std, fit.nominal, strict=True):
        if name.startswith(("pivot", "distance")):
            continue
        f = file_unit_factor(name, n)
        assert std * f <= (0.5 if f == 1.0 else 0.05) + 1e-12, name
        assert abs(value - nominal) * f < (50 if f == 1.0 else 10), name


def test_lengths_alone_do_not_absorb_what_the_model_lacks(session):
    """Only five lengths against data with an unknown tool offset: whatever is reported is
    plausible (within ±50 mm), and what is not determined is held at nominal."""
    fit = identify(session.nominal, session.calibration, "lengths")
    lengths = [n for n in fit.names if n in session.nominal.length_names]
    assert all(abs(fit.estimate(n) - session.nominal.get(n)) < 50 for n in lengths)
    assert set(lengths) | {f.name for f in fit.fixed} >= set(session.nominal.length_names)


def test_position_data_with_millimetre_noise_converge(session):
    """The same robot measured in 3-D (a cheap tracker: 1.5 mm noise) with the compliance."""
    rng = np.random.default_rng(4)
    q = session.calibration.q
    reach = np.hypot(*tcp_position(session.nominal, q)[:, :2].T)
    bent = q.copy()
    bent[:, 1] += np.radians(session.compliance_deg) * reach / 500.0
    p = tcp_position(session.true, bent) + rng.normal(0, 1.5, (len(q), 3))
    fit = identify(session.nominal, Observations(q, p), "all")
    assert fit.termination == "converged"
    assert fit.njev < 100
    for name in ("a2", "a3", "d4"):
        if name in fit.names:
            k = fit.names.index(name)
            assert abs(fit.value[k] - session.true.get(name)) < 4 * fit.std[k] + 0.2
