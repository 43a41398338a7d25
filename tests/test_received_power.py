"""The received-power sensor and its augmented-state EKF (hmpc.sensors.power.model,
hmpc.sensors.power.filter)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import hmpc
from hmpc.bounds.pcrlb import NEES_BAND_95, pcrlb
from hmpc.core.measurement import Measurement
from hmpc.core.schema import ScenarioError
from hmpc.sensors.es.model import SensorModel
from hmpc.sensors.power.filter import PowerEkfTracker, power_update
from hmpc.sensors.power.model import (
    ReceivedPowerSensor,
    mean_power,
    measurement_jacobian,
    power_pcrlb,
    power_slope,
)
from hmpc.tracking.kalman import initial_state
from invariants import assert_no_zone_entry
from serve_check import assert_serve_reproduces

SIGMA = math.radians(2.0)
PRIOR_DBM, PRIOR_SD = 80.0, 12.0


def _sensor(n: float = 2.0, shadowing: float = 4.0, power: float = 77.0,
            bearing_sigma: float = SIGMA) -> ReceivedPowerSensor:
    return ReceivedPowerSensor(detection_range=40000.0, bearing_sigma=bearing_sigma,
                               path_loss_exponent=n, shadowing_db=shadowing,
                               powers=((1, power),))


@pytest.mark.parametrize("n", [2.0, 3.5])
def test_jacobian_matches_finite_differences(n: float) -> None:
    x = np.array([12000.0, 3.0, -7000.0, -1.0, 81.5])
    s = np.array([1500.0, 2500.0])
    h, hj = measurement_jacobian(x, s, n)
    r = math.hypot(x[0] - s[0], x[2] - s[1])
    assert h[0] == pytest.approx(math.atan2(x[2] - s[1], x[0] - s[0]))
    assert h[1] == pytest.approx(81.5 - 10 * n * math.log10(r), rel=1e-12)
    for k, eps in enumerate([1e-2, 1e-3, 1e-2, 1e-3, 1e-4]):
        dx = np.zeros(5)
        dx[k] = eps
        fd = (measurement_jacobian(x + dx, s, n)[0] - measurement_jacobian(x - dx, s, n)[0]) / (
            2 * eps)
        assert np.allclose(hj[:, k], fd, rtol=1e-6, atol=1e-12)


def test_simulated_power_follows_the_path_loss_and_the_shadowing() -> None:
    rng = np.random.default_rng(11)
    for n, sig in [(2.0, 4.0), (3.0, 8.0)]:
        sensor = _sensor(n, sig, power=85.0)
        for r in (5000.0, 30000.0):
            uav = np.array([100.0, -200.0])
            emitter = uav + r * np.array([0.6, 0.8])
            draws = [sensor.measure(0.0, 7, 1, uav, emitter, rng) for _ in range(2500)]
            p = np.array([m.payload["power_dbm"] for m in draws])
            b = np.array([m.bearing for m in draws]) - math.atan2(0.8, 0.6)
            want = 85.0 - 10 * n * math.log10(r)  # r_ref = 1 m
            resid = p - want
            # Mean of 2500 draws: sd sig / 50; allow 4 sd.  SD: relative sd 1 / sqrt(5000).
            assert abs(resid.mean()) < 4 * sig / math.sqrt(2500)
            assert resid.std() == pytest.approx(sig, rel=0.05)
            assert b.std() == pytest.approx(SIGMA, rel=0.05)
            assert all(math.isnan(m.range) for m in draws[:5])
    # Ten times the range costs 10 n dB.
    d = np.array([[3000.0, 4000.0], [30000.0, 40000.0]])
    assert np.diff(mean_power(d, 80.0, 2.7))[0] == pytest.approx(-27.0, rel=1e-12)


def test_information_is_bearing_plus_the_power_range_term() -> None:
    sensor = _sensor(2.5, 5.0)
    delta = np.array([[3000.0, 4000.0], [-2.0e4, 1.0e3]])
    info = sensor.information(delta)
    k = power_slope(2.5)
    for d, j in zip(delta, info, strict=True):
        r = float(np.hypot(*d))
        u_r, u_t = d / r, np.array([-d[1], d[0]]) / r
        want = np.outer(u_t, u_t) / (r * SIGMA) ** 2 + np.outer(u_r, u_r) * (k / (5.0 * r)) ** 2
        assert np.allclose(j, want, rtol=1e-10, atol=0)
    # It is an ES sensor's with range error sigma_s ln 10 / (10 n) of the range.
    es = SensorModel(40000.0, SIGMA, 5.0 * math.log(10) / 25.0)
    assert np.allclose(es.information(delta), info, rtol=1e-12, atol=0)


def test_bound_recursion_equals_the_batch_information() -> None:
    """No process noise: the recursion's bound at t is F(t) J^-1 F(t)^T with J the batch
    Fisher information of the state at the first detection."""
    sensor = _sensor()
    rng = np.random.default_rng(5)
    det_t = np.concatenate([[0.0], np.cumsum(rng.uniform(1.0, 8.0, 30))])
    emitter0, vel = np.array([1000.0, 25000.0]), np.array([3.0, -2.0])
    uavs = rng.uniform(-15000, 15000, (len(det_t), 2))
    delta = emitter0 + det_t[:, None] * vel - uavs
    t_s = det_t[-1] + 20.0
    got = power_pcrlb(det_t, delta, np.array([t_s]), 0.0, 10.0, sensor, PRIOR_SD)[0]
    p0 = np.diag([0.0, 100.0, 0.0, 100.0, PRIOR_SD**2])
    p0[np.ix_([0, 2], [0, 2])] = sensor.covariance(delta[0])
    j = np.linalg.inv(p0)
    r_inv = np.diag([1 / SIGMA**2, 1 / 16.0])
    for k, (t, d) in enumerate(zip(det_t, delta, strict=True)):
        _, h = measurement_jacobian(np.array([d[0], 0, d[1], 0, 0]), np.zeros(2), 2.0)
        phi = np.eye(5)
        phi[0, 1] = phi[2, 3] = t
        rr = r_inv if k else r_inv[1:, 1:]
        hh = h @ phi if k else (h @ phi)[1:]
        j += hh.T @ rr @ hh
    f = np.eye(5)
    f[0, 1] = f[2, 3] = t_s
    want = f @ np.linalg.inv(j) @ f.T
    assert np.allclose(got, want, rtol=1e-6, atol=1e-9)


def test_unknown_power_bound_is_above_the_known_power_one() -> None:
    """With P_t known (a tiny prior) the augmented bound's position block is the 4-state
    bound with C_E's information; with the wide prior it is larger (the nuisance costs)."""
    sensor = _sensor()
    rng = np.random.default_rng(9)
    det_t = np.concatenate([[0.0], np.cumsum(rng.uniform(1.0, 8.0, 40))])
    delta = np.array([0.0, 25000.0]) - rng.uniform(-15000, 15000, (len(det_t), 2))
    samples = np.linspace(0.0, det_t[-1], 7)
    known = power_pcrlb(det_t, delta, samples, 1e-4, 10.0, sensor, 1e-6)
    # The 4-state bound: the first detection's start covariance is the range-prior fix with
    # that detection's power information (bearing already in the fix), then C_E's J.
    j_bearing = _sensor(shadowing=1e9).information(delta[:1])[0]
    cov0 = np.linalg.inv(np.linalg.inv(sensor.covariance(delta[0]))
                         + sensor.information(delta[:1])[0] - j_bearing)
    four = pcrlb(det_t, np.concatenate([cov0[None], sensor.covariance(delta[1:])]), samples,
                 1e-4, 10.0, det_info=sensor.information(delta))
    assert np.allclose(known[:, :4, :4], four, rtol=1e-5, atol=1e-6)
    wide = power_pcrlb(det_t, delta, samples, 1e-4, 10.0, sensor, PRIOR_SD)
    for a, b in zip(wide, known, strict=True):
        pos = np.ix_([0, 2], [0, 2])
        assert np.all(np.linalg.eigvalsh(a[pos] - b[pos]) > -1e-9 * np.trace(b[pos]))
        assert np.trace(a[pos]) > np.trace(b[pos])


def _static_trials(n_trials: int, iterations: int) -> tuple[np.ndarray, ...]:
    """UAVs at four ranges (9-22 km) from a static emitter, 30 detections per trial, the
    true P_t drawn from the filter's prior: NEES (position, and position with P_t), errors,
    P_t errors, and the bound."""
    truth = np.array([0.0, 20000.0])
    sensors = np.array([[-8000.0, 0.0], [8000.0, 2000.0], [-4000.0, 8000.0], [4000.0, 12000.0]])
    rng = np.random.default_rng(7)
    n_det = 30
    nees2, nees3 = np.empty(n_trials), np.empty(n_trials)
    err, perr = np.empty((n_trials, 2)), np.empty(n_trials)
    for k in range(n_trials):
        p_true = PRIOR_DBM + PRIOR_SD * rng.standard_normal()
        model = _sensor(power=p_true)
        m = model.measure(0.0, 1, 1, sensors[0], truth, rng)
        x4, p4 = initial_state(m.z, m.R, 1e-6)  # a (nearly) static prior
        x = np.append(x4, PRIOR_DBM)
        p = np.zeros((5, 5))
        p[:4, :4], p[4, 4] = p4, PRIOR_SD**2
        z = np.array([m.bearing, m.payload["power_dbm"]])
        x, p, _, _ = power_update(x, p, z, sensors[0], SIGMA, 4.0, 2.0, iterations, (1,))
        for j in range(1, n_det):
            s = sensors[j % 4]
            m = model.measure(0.0, 1, 1, s, truth, rng)
            z = np.array([m.bearing, m.payload["power_dbm"]])
            x, p, _, _ = power_update(x, p, z, s, SIGMA, 4.0, 2.0, iterations)
        e = x[[0, 2, 4]] - np.append(truth, p_true)
        pp = p[np.ix_([0, 2, 4], [0, 2, 4])]
        nees2[k] = float(e[:2] @ np.linalg.solve(pp[:2, :2], e[:2]))
        nees3[k] = float(e @ np.linalg.solve(pp, e))
        err[k], perr[k] = e[:2], e[2]
    det_s = sensors[np.arange(n_det) % 4]
    bound = power_pcrlb(np.zeros(n_det), truth - det_s, np.zeros(1), 0.0, 1e-6, _sensor(),
                        PRIOR_SD)[0]
    return nees2, nees3, err, perr, bound


@pytest.mark.slow
def test_iterated_ekf_on_a_static_emitter_is_consistent_and_reaches_the_bound() -> None:
    # The iterated EKF (3 iterations, as the built-in scenario): the plain EKF, linearised
    # at the 27 km prior range on the first updates, is overconfident here (mean position
    # NEES ~3.1, MSE ~1.45 x the bound); two iterations or more are consistent.
    n = 120
    nees2, nees3, err, perr, bound = _static_trials(n, 3)
    # Means of 120 chi-square draws: sd sqrt(2 dof / 120): 0.13 (2 dof), 0.16 (3); 3 sd.
    assert abs(nees2.mean() - 2.0) < 0.39
    assert abs(nees3.mean() - 3.0) < 0.47
    lo, hi = NEES_BAND_95
    assert 0.88 <= np.mean((nees2 >= lo) & (nees2 <= hi)) <= 1.0
    # Mean square error against the bound: relative sd ~ sqrt(2 / 120) = 13 % (one axis
    # dominates the trace; P_t is one dof); allow 35 %, ~2.7 sd.
    mse = float(np.mean(np.sum(err**2, axis=1)))
    assert mse == pytest.approx(bound[0, 0] + bound[2, 2], rel=0.35)
    assert float(np.mean(perr**2)) == pytest.approx(bound[4, 4], rel=0.35)
    assert abs(perr.mean()) < 4 * math.sqrt(bound[4, 4] / n)
    assert np.all(np.abs(err.mean(axis=0)) < 4 * np.sqrt(np.diag(bound)[[0, 2]] / n) + 1.0)
    # The power is learnt: its bound is well inside the 12 dB prior.
    assert math.sqrt(bound[4, 4]) < 0.5 * PRIOR_SD


def test_tracker_starts_from_the_range_prior_and_learns_the_power() -> None:
    sensor = _sensor()
    tr = PowerEkfTracker(0.01, 10.0, 60.0, bearing_sigma=SIGMA, shadowing_db=4.0,
                         path_loss_exponent=2.0, power_prior_dbm=PRIOR_DBM,
                         power_prior_sigma=PRIOR_SD)
    rng = np.random.default_rng(2)
    uav, emitter = np.array([0.0, 0.0]), np.array([0.0, 20000.0])
    m = sensor.measure(0.0, 1, 1, uav, emitter, rng)
    tr.fuse(1, m, uav, sensor)
    t, x, p = tr.estimate(1)
    r0 = sensor.bearings.prior_range[0]
    assert t == 0.0 and np.hypot(x[0], x[2]) == pytest.approx(r0, rel=0.05)
    pt, var = tr.transmit_power(1)
    assert var < PRIOR_SD**2  # one power reading: P_t and range now correlated
    _, pa = tr.augmented(1, 0.0)
    assert abs(pa[2, 4]) > 0.1 * math.sqrt(pa[2, 2] * pa[4, 4])
    with pytest.raises(TypeError, match="bearing and power"):
        tr.update(1, 1.0, np.zeros(2), np.eye(2))
    bad = Measurement(t=1.0, uav=1, emitter=1, z=m.z, R=m.R, bearing=m.bearing,
                      range=math.nan)
    with pytest.raises(ValueError, match="power"):
        tr.fuse(1, bad, uav, sensor)
    # The protocol's 4-state is the augmented state's marginal, predicted consistently.
    x4, p4 = tr.predicted(1, 30.0)
    x5, p5 = tr.augmented(1, 30.0)
    assert np.array_equal(x4, x5[:4]) and np.array_equal(p4, p5[:4, :4])
    with pytest.raises(ValueError, match="shadowing_db"):
        PowerEkfTracker(0.01, 10.0, 60.0, bearing_sigma=SIGMA)


@pytest.mark.parametrize("field,value,needle", [
    ("sensor.path_loss_exponent", 0.0, "sensor.path_loss_exponent"),
    ("sensor.shadowing_db", -1.0, "sensor.shadowing_db"),
    ("tracker.power_prior_sigma_db", 0.0, "tracker.power_prior_sigma_db"),
    ("tracker.model", "kalman", "tracker.model"),
    ("emitters", [{"id": 1, "x": 0.0, "y": 0.0, "power_dbm": "loud"}], "power_dbm"),
])
def test_bad_config_names_the_field(field: str, value: object, needle: str) -> None:
    scn = hmpc.load_scenario("received-power")
    with pytest.raises(ScenarioError, match=needle.replace(".", r"\.")):
        scn.with_overrides(**{field: value})


def test_power_filter_needs_the_power_sensor() -> None:
    with pytest.raises(ScenarioError, match=r"tracker\.model.*received-power"):
        hmpc.load_scenario("thesis-4.6.1").with_overrides(**{"tracker.model": "power-ekf"})


@pytest.mark.slow
def test_received_power_run_localizes_every_emitter_near_the_bound() -> None:
    res = hmpc.simulate(hmpc.load_scenario("received-power"))
    s = res.summary()
    assert s["nfz_intrusions"] == 0
    assert_no_zone_entry(res.scenario.zones(), res.recording.uavs)
    det = res.tables()["detections"].to_pydict()
    assert all(math.isnan(r) for r in det["range"])  # no range reported
    assert all(math.isfinite(p) for p in det["power_dbm"])
    for e in s["emitters"]:
        assert e["time_to_localize_s"] is not None
        # One seed: RMS over the last 300 s against the bound's (both ~50-80 m).
        assert e["rms_error_last_300s_m"] < 2.0 * e["pcrlb_rms_last_300s_m"]
        assert 1.0 < e["nees_mean"] < 4.0
        assert e["nees_in_band_frac"] > 0.8


@pytest.mark.slow
def test_serve_reproduces_a_received_power_run(tmp_path: Path) -> None:
    scn = hmpc.load_scenario("received-power").with_overrides(duration_s=300.0)
    res = hmpc.simulate(scn, messages=True)
    assert res.messages is not None
    dets = [m for m in res.messages if m["type"] == "detection"]
    assert dets and all("power_dbm" in m and "range_m" not in m for m in dets)
    assert_serve_reproduces(scn, res.messages, tmp_path)
