"""The bearing-only sensor and EKF (hmpc.sensors.es.model.BearingOnlySensor,
hmpc.sensors.bearing.filter)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import hmpc
from hmpc.bounds.pcrlb import NEES_BAND_95, pcrlb
from hmpc.core.schema import ScenarioError
from hmpc.sensors.bearing.filter import BearingEkfTracker, bearing_jacobian, bearing_update
from hmpc.sensors.es.model import BearingOnlySensor, SensorModel
from hmpc.tracking.kalman import initial_state
from serve_check import assert_serve_reproduces

SIGMA = math.radians(2.0)


def test_jacobian_matches_finite_differences() -> None:
    x = np.array([12000.0, 3.0, -7000.0, -1.0])
    s = np.array([1500.0, 2500.0])
    h, hj = bearing_jacobian(x, s)
    assert h == pytest.approx(math.atan2(x[2] - s[1], x[0] - s[0]))
    eps = 1e-3
    for k in range(4):
        dx = np.zeros(4)
        dx[k] = eps
        fd = (bearing_jacobian(x + dx, s)[0] - bearing_jacobian(x - dx, s)[0]) / (2 * eps)
        assert hj[k] == pytest.approx(fd, rel=1e-6, abs=1e-12)


def test_information_is_rank_one_across_the_line_of_sight() -> None:
    sensor = BearingOnlySensor(detection_range=40000.0, bearing_sigma=SIGMA)
    delta = np.array([[3000.0, 4000.0], [-2.0e4, 1.0e3]])
    info = sensor.information(delta)
    for d, j in zip(delta, info, strict=True):
        r = float(np.hypot(*d))
        u = np.array([-d[1], d[0]]) / r  # across the line of sight
        assert np.allclose(j, np.outer(u, u) / (r * SIGMA) ** 2, rtol=1e-12, atol=0)
        assert abs(float(j @ d @ d)) < 1e-12 * float(np.trace(j)) * r * r  # none along it
    # The ES sensor's information is R^-1; the bearing-only one is its range-free limit.
    es = SensorModel(40000.0, SIGMA, 1e6)
    assert np.allclose(es.information(delta), info, rtol=1e-9, atol=1e-18)


def test_range_prior_is_the_area_uniform_disc() -> None:
    sensor = BearingOnlySensor(detection_range=30000.0, bearing_sigma=SIGMA)
    rng = np.random.default_rng(0)
    r = 30000.0 * np.sqrt(rng.random(400_000))  # uniform over the disc's area
    r0, s0 = sensor.prior_range
    assert r0 == pytest.approx(r.mean(), rel=3e-3)
    assert s0 == pytest.approx(r.std(), rel=3e-3)


def _static_trials(n_trials: int, iterations: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two sensors 10 km apart bearing a static emitter 20 km away: NEES, errors, bound."""
    truth = np.array([0.0, 20000.0])
    sensors = np.array([[-5000.0, 0.0], [5000.0, 0.0]])
    model = BearingOnlySensor(detection_range=40000.0, bearing_sigma=SIGMA)
    rng = np.random.default_rng(7)
    n_det = 40
    nees, err = np.empty(n_trials), np.empty((n_trials, 2))
    for k in range(n_trials):
        s0 = sensors[0]
        theta = math.atan2(truth[1] - s0[1], truth[0] - s0[0]) + SIGMA * rng.standard_normal()
        z, r = model.fix(s0, theta)
        x, p = initial_state(z, r, 1e-6)  # a (nearly) static prior: velocity 1e-6 m/s
        for j in range(1, n_det):
            s = sensors[j % 2]
            theta = math.atan2(truth[1] - s[1], truth[0] - s[0]) + SIGMA * rng.standard_normal()
            x, p, _, _ = bearing_update(x, p, theta, s, SIGMA, iterations)
        e = x[[0, 2]] - truth
        pp = p[np.ix_([0, 2], [0, 2])]
        nees[k] = float(e @ np.linalg.solve(pp, e))
        err[k] = e
    # The bound on the same geometry: the range prior at the true geometry, then bearings.
    det_s = sensors[np.arange(n_det) % 2]
    delta = truth - det_s
    bound = pcrlb(np.zeros(n_det), model.covariance(delta), np.zeros(1), 0.0, 1e-6,
                  det_info=model.information(delta))[0]
    return nees, err, bound


@pytest.mark.parametrize("iterations", [1, pytest.param(5, marks=pytest.mark.slow)])
def test_ekf_on_a_static_emitter_is_consistent_and_reaches_the_bound(iterations: int) -> None:
    nees, err, bound = _static_trials(300, iterations)
    # Mean of 300 chi-square(2) draws: sd 2 / sqrt(300) = 0.115; allow 3 sd.
    assert abs(nees.mean() - 2.0) < 0.35
    lo, hi = NEES_BAND_95
    assert 0.90 <= np.mean((nees >= lo) & (nees <= hi)) <= 0.99
    # Mean square error against the bound's trace: its relative sd over 300 trials is
    # about sqrt(2 / 300) ~ 8 % per axis; allow 25 %.
    mse = float(np.mean(np.sum(err**2, axis=1)))
    assert mse == pytest.approx(bound[0, 0] + bound[2, 2], rel=0.25)
    assert np.all(np.abs(err.mean(axis=0)) < 4 * np.sqrt(np.diag(bound)[[0, 2]] / 300) + 1.0)


def test_information_update_of_the_bound_equals_the_covariance_one() -> None:
    es = SensorModel(40000.0, math.radians(5.0), 0.2)
    rng = np.random.default_rng(3)
    det_t = np.cumsum(rng.uniform(0.5, 6.0, 60))
    delta = rng.uniform(-3e4, 3e4, (60, 2))
    cov = es.covariance(delta)
    samples = np.linspace(det_t[0], det_t[-1] + 30, 25)
    a = pcrlb(det_t, cov, samples, 1e-4, 10.0)
    b = pcrlb(det_t, cov, samples, 1e-4, 10.0, det_info=es.information(delta))
    assert np.allclose(a, b, rtol=1e-8, atol=1e-9)


def test_tracker_refuses_cartesian_updates_and_a_zero_sigma() -> None:
    with pytest.raises(ValueError, match="bearing_sigma"):
        BearingEkfTracker(0.01, 10.0, 60.0)
    tr = BearingEkfTracker(0.01, 10.0, 60.0, bearing_sigma=SIGMA)
    tr.initiate(1, 0.0, np.array([0.0, 1e4]), np.diag([1e6, 1e6]))
    with pytest.raises(TypeError, match="bearings"):
        tr.update(1, 1.0, np.zeros(2), np.eye(2))
    nu, s = tr.update_bearing(1, 2.0, math.pi / 2 + 0.01, np.array([0.0, 0.0]))
    assert nu == pytest.approx(0.01) and s > SIGMA**2
    t, x, p = tr.estimate(1)
    assert t == 2.0 and np.allclose(p, p.T) and np.all(np.linalg.eigvalsh(p) > 0)


def test_bearing_only_sensor_needs_the_bearing_filter() -> None:
    with pytest.raises(ScenarioError, match=r"tracker\.model.*bearing-ekf"):
        hmpc.load_scenario("thesis-4.6.1").with_overrides(**{"sensor.model": "bearing-only"})


def _bearing_only(duration: float) -> hmpc.Scenario:
    return hmpc.load_scenario("thesis-4.6.1").with_overrides(**{
        "sensor.model": "bearing-only", "tracker.model": "bearing-ekf",
        "tracker.accel_sigma": 0.01, "duration_s": duration})


@pytest.mark.slow
def test_bearing_only_run_localizes_every_emitter_at_the_bound() -> None:
    res = hmpc.simulate(_bearing_only(1500.0))
    s = res.summary()
    assert s["nfz_intrusions"] == 0
    det = res.tables()["detections"].to_pydict()
    assert all(math.isnan(r) for r in det["range"])  # no range reported
    for e in s["emitters"]:
        assert e["time_to_localize_s"] is not None
        # One seed: the RMS error over the last 300 s against the bound's (both ~70-110 m).
        assert e["rms_error_last_300s_m"] < 2.0 * e["pcrlb_rms_last_300s_m"]
        assert 1.0 < e["nees_mean"] < 4.0
        assert e["nees_in_band_frac"] > 0.8


@pytest.mark.slow
def test_serve_reproduces_a_bearing_only_run(tmp_path: Path) -> None:
    scn = _bearing_only(300.0)
    res = hmpc.simulate(scn, messages=True)
    assert res.messages is not None
    dets = [m for m in res.messages if m["type"] == "detection"]
    assert dets and all("range_m" not in m for m in dets)
    assert_serve_reproduces(scn, res.messages, tmp_path)
