"""Eq. (7): perturb-then-recover against the Cramér–Rao bound, identifiability, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from robocal.errors import IdentifiabilityError, InputError
from robocal.identify import identify_lengths, resolve_parameters
from robocal.model import builtin_robot, length_regressor
from robocal.observations import Observations
from robocal.simulate import simulate_observations
from robocal.simulate.poses import irb120_plane_joints

SIGMA = 0.05  # mm
NAMES = ("d1", "a2", "a3", "d4", "d6")


@pytest.fixture
def nominal():
    return builtin_robot("irb120")


@pytest.fixture
def planes():
    return {"xz": irb120_plane_joints("xz", 150), "yz": irb120_plane_joints("yz", 150)}


def cramer_rao(chain, planes, sigma):
    """σ² (AᵀA)⁻¹ from the measured rows of the regressor — an independent route (inv)."""
    rows = []
    for plane, q in planes.items():
        a = length_regressor(chain, q, NAMES)
        rows.append(a[:, [0, 2] if plane == "xz" else [1, 2], :].reshape(-1, len(NAMES)))
    a = np.concatenate(rows)
    return sigma**2 * np.linalg.inv(a.T @ a)


def simulate(true, planes, rng, sigma=SIGMA, with_sigma=False):
    return [
        simulate_observations(true, q, p, sigma, rng, with_sigma=with_sigma, source=p)
        for p, q in planes.items()
    ]


@pytest.mark.parametrize("with_sigma", [False, True])
def test_recovers_perturbed_lengths_within_cramer_rao(nominal, planes, rng, with_sigma):
    deltas = dict(zip(NAMES, rng.uniform(-0.5, 0.5, len(NAMES)), strict=True))
    true = nominal.shifted(deltas)
    result = identify_lengths(nominal, simulate(true, planes, rng, with_sigma=with_sigma))
    bound = np.sqrt(np.diag(cramer_rao(nominal, planes, SIGMA)))
    truth = np.array([true.get(n) for n in NAMES])
    assert result.names == NAMES
    assert np.all(np.abs(result.value - truth) < 4 * bound)
    np.testing.assert_allclose(result.std / bound, 1.0, atol=0.2)
    if with_sigma:
        assert result.std_from == "sigma"
        np.testing.assert_allclose(result.std, bound, rtol=1e-9)
        assert result.reduced_chi2 == pytest.approx(1.0, abs=0.15)
    assert result.n_equations == 4 * 150
    assert result.rms_residual == pytest.approx(SIGMA, rel=0.1)
    # the calibrated robot carries the estimate
    assert result.robot.get("d4") == result.value[3]


def test_estimator_spread_matches_cramer_rao_monte_carlo(nominal, planes):
    """The estimator is efficient: its Monte Carlo covariance equals the bound."""
    rng = np.random.default_rng(7)
    true = nominal.shifted({"d1": 0.3, "a2": -0.2, "d6": 0.4})
    estimates = np.array(
        [identify_lengths(nominal, simulate(true, planes, rng)).value for _ in range(300)]
    )
    bound = np.sqrt(np.diag(cramer_rao(nominal, planes, SIGMA)))
    truth = np.array([true.get(n) for n in NAMES])
    np.testing.assert_allclose(estimates.std(axis=0, ddof=1) / bound, 1.0, atol=0.15)
    # unbiased: the mean error is within 4 standard errors of the mean
    assert np.all(np.abs(estimates.mean(axis=0) - truth) < 4 * bound / np.sqrt(300))


def test_noise_free_recovery_is_exact(nominal, planes, rng):
    true = nominal.shifted({"d1": 0.5, "d4": 0.5, "d6": 0.5})
    result = identify_lengths(nominal, simulate(true, planes, rng, sigma=0.0))
    np.testing.assert_allclose(result.value, [290.5, 270.0, 70.0, 302.5, 224.5], atol=1e-9)


def test_subset_keeps_the_others_at_nominal(nominal, planes, rng):
    true = nominal.shifted({"d1": 0.4})
    result = identify_lengths(nominal, simulate(true, planes, rng, sigma=0.0), "d1,a3")
    np.testing.assert_allclose(result.value, [290.4, 70.0], atol=1e-9)
    assert result.robot.get("a2") == 270.0


def test_condition_number_is_of_the_unscaled_matrix(nominal, planes, rng):
    obs = simulate(nominal, {"xz": planes["xz"]}, rng)
    result = identify_lengths(nominal, obs)
    a = length_regressor(nominal, planes["xz"], NAMES)[:, [0, 2], :].reshape(-1, 5)
    assert result.condition_number == pytest.approx(np.linalg.cond(a), rel=1e-12)
    assert 1 < result.condition_number < 20  # same order as the paper's 9.7


def test_weighted_rows_count_by_their_sigma(nominal, planes, rng):
    """A row with sigma s weighs like (1/s)²; giving all rows sigma 1 equals no weights."""
    obs = simulate(nominal.shifted({"a2": 0.2}), planes, rng)
    unweighted = identify_lengths(nominal, obs)
    weighted = identify_lengths(nominal, [o.with_sigma(1.0) for o in obs])
    np.testing.assert_allclose(weighted.value, unweighted.value, rtol=0, atol=1e-10)
    # scaling every sigma scales the reported std, not the estimate
    w2 = identify_lengths(nominal, [o.with_sigma(2.0) for o in obs])
    np.testing.assert_allclose(w2.std, 2 * weighted.std)
    np.testing.assert_allclose(w2.value, weighted.value, atol=1e-10)


def test_one_plane_with_tool_pointing_down_names_the_inseparable_pair(nominal, rng):
    q = irb120_plane_joints("xz", 100)
    q[:, 4] += np.pi / 2  # tool vertical: d1 and d6 both only shift z
    obs = simulate_observations(nominal, q, "xz", SIGMA, rng)
    with pytest.raises(IdentifiabilityError, match="d6 and d1 act identically") as info:
        identify_lengths(nominal, obs, strict=True)
    (combo,) = info.value.combinations
    assert set(combo) == {"d1", "d6"}
    assert abs(combo["d1"]) == pytest.approx(1.0)
    assert abs(combo["d6"]) == pytest.approx(1.0)
    # by default the later one (d6) is held at nominal and reported, the rest identified
    fit = identify_lengths(nominal, obs)
    assert fit.names == ("d1", "a2", "a3", "d4")
    assert [f.name for f in fit.fixed] == ["d6"]
    assert fit.fixed[0].confounded_with == {"d1": pytest.approx(-1.0)}  # d6 ↑ = z ↓ = d1 ↓
    assert fit.robot.get("d6") == nominal.get("d6")
    # without one of them the rest is identifiable
    assert identify_lengths(nominal, obs, "d1,a2,a3,d4").names == ("d1", "a2", "a3", "d4")


def test_parameter_without_effect_is_named(nominal, planes, rng):
    obs = simulate_observations(nominal, planes["xz"], "xz", SIGMA, rng)
    with pytest.raises(IdentifiabilityError, match="d2 has no effect"):
        identify_lengths(nominal, obs, "d1,d2,a2", strict=True)
    fit = identify_lengths(nominal, obs, "d1,d2,a2")
    assert [f.name for f in fit.fixed] == ["d2"]


def test_too_few_equations(nominal, planes, rng):
    obs = simulate_observations(nominal, planes["xz"][:2], "xz", SIGMA, rng)
    with pytest.raises(IdentifiabilityError, match=r"4 measured coordinates .* no residual"):
        identify_lengths(nominal, obs)
    with pytest.raises(IdentifiabilityError, match="cannot determine 5 parameters"):
        identify_lengths(nominal, Observations(obs.q[:1], obs.position[:1], sigma=[0.1]))


def test_angles_and_unknown_names_are_refused(nominal, planes, rng):
    obs = simulate_observations(nominal, planes["xz"], "xz", SIGMA, rng)
    with pytest.raises(InputError, match="theta2: the linear model"):
        identify_lengths(nominal, obs, "d1,theta2")
    with pytest.raises(InputError, match="unknown parameter 'l1'"):
        identify_lengths(nominal, obs, "l1")
    with pytest.raises(InputError, match="joints"):
        identify_lengths(nominal, Observations(np.zeros((3, 5)), np.zeros((3, 3))))


def test_resolve_parameters():
    chain = builtin_robot("irb120")
    assert resolve_parameters(chain, "lengths") == NAMES
    assert resolve_parameters(chain, "d1, lengths, tool_x") == (*NAMES, "tool_x")
    with pytest.raises(InputError, match="expected at least one"):
        resolve_parameters(chain, " , ")
