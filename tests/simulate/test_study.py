"""Monte Carlo tolerance study: reproducibility across backends, statistics, failures."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from robocal.errors import InputError, RobocalError
from robocal.model.robots import irb120
from robocal.simulate.poses import irb120_plane_joints, irb120_validation_joints
from robocal.simulate.study import StudyResult, run_study


@pytest.fixture(scope="module")
def nominal():
    return irb120()


@pytest.fixture(scope="module")
def plans() -> dict[str, np.ndarray]:
    return {"xz": irb120_plane_joints("xz", 40), "yz": irb120_plane_joints("yz", 40)}


def assert_same(a: StudyResult, b: StudyResult) -> None:
    for field in (
        "deltas",
        "errors",
        "std",
        "rms_nominal",
        "rms_calibrated",
        "max3d_nominal",
        "max3d_calibrated",
        "failed",
    ):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    assert a.messages == b.messages
    assert a.to_dict() == b.to_dict()


def test_worker_processes_receive_the_whole_study(nominal, plans) -> None:
    """The study reaches worker processes pickled: the robot and every plan arrive intact,
    so the trials there are the ones run in this process."""
    tilted = nominal.shifted({"a2": 0.7, "alpha3": 1e-3})  # not a built-in robot's numbers
    kw = {"tolerance": 0.5, "n_trials": 4, "seed": 5}
    here = run_study(tilted, plans, **kw)
    assert_same(here, run_study(tilted, plans, processes=2, **kw))
    # and the plans matter to the result: the yz plan arrived, not a copy of the first
    other = {"xz": plans["xz"], "yz": plans["yz"][::-1][:20]}
    assert not np.array_equal(run_study(tilted, other, **kw).std, here.std)


def test_same_seed_same_result_on_every_backend(nominal, plans) -> None:
    from distributed import Client, LocalCluster

    kw = {"tolerance": 0.5, "n_trials": 12, "seed": 11}
    calls: list[tuple[int, int]] = []
    seq = run_study(nominal, plans, progress=lambda d, n: calls.append((d, n)), **kw)
    assert calls[0] == (0, 12)
    assert calls[-1] == (12, 12)
    assert [d for d, _ in calls] == sorted(d for d, _ in calls)
    assert_same(seq, run_study(nominal, plans, processes=1, **kw))
    assert_same(seq, run_study(nominal, plans, processes=2, **kw))
    with (
        LocalCluster(
            n_workers=1, processes=False, threads_per_worker=1, dashboard_address=None
        ) as cluster,
        Client(cluster, set_as_default=False) as client,
    ):
        done: list[int] = []
        run_study(
            nominal, plans, tolerance=0.1, scheduler=client, progress=lambda d, n: done.append(d)
        )
        dask = run_study(nominal, plans, scheduler=client, **kw)
        assert_same(seq, dask)
        assert_same(seq, run_study(nominal, plans, scheduler=cluster.scheduler_address, **kw))
    assert done[-1] == 100

    # trial i depends on (seed, i) only: the first trials of a longer study are the same
    longer = run_study(nominal, plans, tolerance=0.5, n_trials=15, seed=11)
    np.testing.assert_array_equal(longer.errors[:12], seq.errors)


def test_different_seed_differs(nominal, plans) -> None:
    a = run_study(nominal, plans, tolerance=0.5, n_trials=5, seed=1)
    b = run_study(nominal, plans, tolerance=0.5, n_trials=5, seed=2)
    assert not np.array_equal(a.deltas, b.deltas)
    assert not np.array_equal(a.errors, b.errors)


def test_paper_setup_statistics(nominal) -> None:
    plans = {"xz": irb120_plane_joints("xz", 80), "yz": irb120_plane_joints("yz", 80)}
    n = 150
    res = run_study(
        nominal,
        plans,
        tolerance=0.5,
        noise=0.05,
        n_trials=n,
        seed=5,
        validation_q=irb120_validation_joints(100),
    )
    assert res.names == ("d1", "a2", "a3", "d4", "d6")
    assert res.n_failed == 0
    assert res.errors.shape == (n, 5)
    assert np.all(np.abs(res.deltas) <= 0.5)
    summary = res.summary()
    for j, name in enumerate(res.names):
        e = res.errors[:, j]
        p = summary["parameters"][name]
        sem = np.std(e, ddof=1) / np.sqrt(n)
        assert abs(p["mean"]) < 4 * sem, name  # unbiased
        assert p["std"] == pytest.approx(p["mean_reported_std"], rel=0.25), name
        a = p["abs_error"]
        assert a["p50"] <= a["p90"] <= a["p95"] <= a["p99"] <= a["max"]
        assert a["max"] == pytest.approx(np.max(np.abs(e)))
    # calibration helps: the calibrated model predicts the validation set better
    assert np.all(res.rms_calibrated < res.rms_nominal)
    val = summary["validation"]
    assert val["calibrated"]["rms"]["mean"] < val["nominal"]["rms"]["mean"]
    assert val["calibrated"]["rms"]["mean"] == pytest.approx(0.05, rel=0.1)  # noise floor
    assert val["calibrated"]["max_3d"]["p95"] < val["nominal"]["max_3d"]["p95"]
    text = json.dumps(res.to_dict(), allow_nan=False)
    assert json.loads(text)["summary"] == json.loads(json.dumps(summary))


def test_unidentifiable_trials_are_recorded(nominal) -> None:
    q = irb120_plane_joints("xz", 30)
    q[:, 4] += np.pi / 2  # tool pointing down: d1 and d6 both move z only
    res = run_study(nominal, {"xz": q}, tolerance=0.5, n_trials=4, seed=0)
    assert res.n_failed == 4
    assert res.failed.all()
    assert all("d6 and d1 act identically" in m for m in res.messages)
    assert np.isnan(res.errors).all()
    assert np.isnan(res.rms_calibrated).all()
    assert np.isfinite(res.rms_nominal).all()  # the nominal validation does not need it
    summary = res.summary()
    assert summary["n_failed"] == 4
    assert sum(summary["failures"].values()) == 4
    assert summary["parameters"]["d1"]["mean"] is None
    assert summary["validation"]["calibrated"]["rms"]["mean"] is None
    data = json.loads(json.dumps(res.to_dict(), allow_nan=False))
    assert data["trials"][0]["errors"]["d1"] is None
    assert data["trials"][0]["validation"]["calibrated"] is None
    # fixing d6 makes the same plan identifiable
    ok = run_study(
        nominal,
        {"xz": q},
        tolerance=0.5,
        n_trials=2,
        identify_params=["d1", "a2", "a3", "d4"],
        perturb_names=["d1", "a2", "a3", "d4"],
    )
    assert ok.n_failed == 0


def test_mixed_failures_and_successes_summary(nominal, plans) -> None:
    res = run_study(nominal, plans, tolerance=0.0, noise=0.0, n_trials=3)
    # noise-free, no error: identification exact, std from residuals ~ 0
    assert res.n_failed == 0
    np.testing.assert_allclose(res.errors, 0.0, atol=1e-8)
    assert res.settings["validation"] == "plans"
    assert res.settings["n_validation_poses"] == 80


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_trials": 0}, "n_trials"),
        ({"n_trials": 2.5}, "n_trials"),
        ({"tolerance": -0.1}, "tolerance"),
        ({"tolerance": float("nan")}, "tolerance"),
        ({"noise": -1.0}, "noise"),
        ({"plans": {"xy": np.zeros((5, 6))}}, "unknown plane"),
        ({"plans": {}}, "at least one plan"),
        ({"plans": {"xz": np.zeros((5, 5))}}, "shape"),
        ({"plans": {"xz": np.full((5, 6), np.nan)}}, "finite"),
        ({"validation_q": np.zeros((3, 4))}, "shape"),
        ({"distribution": "cauchy"}, "distribution"),
        ({"perturb_names": ["d9"]}, "unknown parameter"),
        ({"identify_params": ["alpha2"]}, "lengths only"),
        ({"processes": 0}, "processes"),
        ({"processes": 2, "scheduler": "tcp://127.0.0.1:1"}, "not both"),
        ({"seed": -1}, "seed"),
        ({"scheduler": 123}, "scheduler must be"),
    ],
)
def test_bad_input(nominal, plans, kwargs, match) -> None:
    args = {"plans": plans, "tolerance": 0.5, "n_trials": 2} | kwargs
    with pytest.raises(InputError, match=match):
        run_study(nominal, **args)


def test_dask_missing_says_how_to_install(nominal, plans, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    with pytest.raises(RobocalError, match=r"pip install robocal\[dask\]"):
        run_study(nominal, plans, tolerance=0.5, n_trials=2, scheduler="tcp://127.0.0.1:8786")
