"""Scan-based localization: the beam-crossing sensor and its augmented-state EKF
(hmpc.sensors.scan.model, hmpc.sensors.scan.filter)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import hmpc
from hmpc.bounds.pcrlb import NEES_BAND_95
from hmpc.core.schema import ScenarioError
from hmpc.sensors.es.model import BearingOnlySensor, Measurement
from hmpc.sensors.scan.filter import ScanEkfTracker
from hmpc.sensors.scan.model import (
    ScanPrior,
    ScanSensor,
    augmented_transition,
    measurement_jacobian,
    scan_pcrlb,
)
from hmpc.sim.truth import build_truth
from invariants import assert_no_zone_entry

SIGMA = math.radians(5.0)
TIMING = 0.01
OMEGA = math.radians(72.0)
RATE_SD = math.radians(1.0)


def _sensor() -> ScanSensor:
    return ScanSensor(detection_range=40000.0, bearing_sigma=SIGMA, timing_sigma=TIMING,
                      scan_rate=OMEGA)


@pytest.mark.parametrize("n", [5, 6])
def test_jacobian_matches_finite_differences(n: int) -> None:
    x = np.array([12000.0, 3.0, -7000.0, -1.0, 2.9, OMEGA])[:n]
    s = np.array([1500.0, 2500.0])
    dt_rep = 0.013
    h, hj = measurement_jacobian(x, s, dt_rep, OMEGA)
    beta = math.atan2(s[1] - x[2], s[0] - x[0])
    assert h[0] == pytest.approx(math.atan2(x[2] - s[1], x[0] - s[0]))
    assert h[1] == pytest.approx(math.remainder(2.9 + OMEGA * dt_rep - beta, 2 * math.pi))
    for k, eps in enumerate([1e-2, 1e-3, 1e-2, 1e-3, 1e-6, 1e-6][:n]):
        dx = np.zeros(n)
        dx[k] = eps
        fd = (measurement_jacobian(x + dx, s, dt_rep, OMEGA)[0]
              - measurement_jacobian(x - dx, s, dt_rep, OMEGA)[0]) / (2 * eps)
        assert np.allclose(hj[:, k], fd, rtol=1e-6, atol=1e-12)
    # The phase follows the rate: F moves phi by omega dt (6-state).
    f = augmented_transition(4.0, 6)
    assert (f @ x if n == 6 else x)[4] == pytest.approx(2.9 + (4.0 * OMEGA if n == 6 else 0))


def test_information_is_the_bearing_and_the_beam_angle_across_the_line_of_sight() -> None:
    sensor = _sensor()
    delta = np.array([[3000.0, 4000.0], [-20000.0, 1000.0]])
    j = sensor.information(delta)
    sig_psi = OMEGA * TIMING
    assert sensor.angle_sigma == pytest.approx(math.radians(0.72))
    for d, jj in zip(delta, j, strict=True):
        r = np.hypot(*d)
        u = np.array([-d[1], d[0]]) / r  # across the line of sight
        assert u @ jj @ u == pytest.approx((1 / SIGMA**2 + 1 / sig_psi**2) / r**2, rel=1e-12)
        # nothing along it
        assert abs(d @ jj @ d) < 1e-12 * r**2 * (u @ jj @ u)
    assert np.allclose(sensor.covariance(delta),
                       BearingOnlySensor(40000.0, SIGMA).covariance(delta))


def test_crossing_times_put_the_beam_on_the_uav() -> None:
    """The implied beam angle phi0 + omega t_c equals the angle of the UAV seen from the
    emitter at every detection of a short run, to 1e-9 rad; the reported time differs by
    the timing error (sd 10 ms)."""
    scn = hmpc.load_scenario("scan-based").with_overrides(duration_s=40.0)
    res = hmpc.simulate(scn)
    truth = build_truth(scn)
    det = res.recording.detections
    assert len(det["t"]) > 20
    for t, k, ux, uy in zip(det["t"], det["emitter"], det["uav_x"], det["uav_y"],
                            strict=True):
        i = int(np.flatnonzero(truth.emitter_ids == k)[0])
        e = res.trajectories.positions_at(float(t))[i]
        beta = math.atan2(uy - e[1], ux - e[0])
        off = math.remainder(truth.phase0[i] + truth.omega[i] * t - beta, 2 * math.pi)
        assert abs(off) < 1e-9
    # The sensor's reported time: t + N(0, sigma_t^2).
    rng = np.random.default_rng(3)
    dt = np.array([_sensor().measure(5.0, 1, 1, np.zeros(2), np.array([0.0, 2e4]),
                                     rng).payload["crossing_time"] - 5.0 for _ in range(2000)])
    assert abs(dt.mean()) < 4 * TIMING / math.sqrt(2000)
    assert dt.std() == pytest.approx(TIMING, rel=0.08)


def _static_trials(n_trials: int, known: bool, fuse_bearings: bool = True,
                   iterations: int = 3) -> tuple[np.ndarray, ...]:
    """Four static UAVs 13-26 km from a static emitter, 12 scans (48 detections), the beam
    phase uniform and (estimated case) the rate drawn from the filter's prior: NEES of
    position, position errors, and the bound at the last detection."""
    emitter = np.array([0.0, 20000.0])
    uavs = np.array([[-8000.0, 0.0], [8000.0, 2000.0], [-12000.0, 8000.0], [5000.0, 12000.0]])
    sensor = _sensor()
    rng = np.random.default_rng(7)
    beta = np.arctan2(uavs[:, 1] - emitter[1], uavs[:, 0] - emitter[0])
    nees, err = np.empty(n_trials), np.empty((n_trials, 2))
    scans = 12
    for k in range(n_trials):
        phi0 = rng.uniform(0, 2 * math.pi)
        omega = OMEGA if known else OMEGA + RATE_SD * rng.standard_normal()
        first = np.mod(beta - phi0, 2 * math.pi) / omega
        t = (first[None, :] + np.arange(scans)[:, None] * 2 * math.pi / omega).ravel()
        who = np.tile(np.arange(4), scans)
        order = np.argsort(t)
        tr = ScanEkfTracker(1e-6, 1e-6, 1e9, bearing_sigma=SIGMA, timing_sigma=TIMING,
                            scan_rates=((1, omega),) if known else (), rate_prior=OMEGA,
                            rate_prior_sigma=RATE_SD, fuse_bearings=fuse_bearings,
                            iterations=iterations)
        for j in order:
            m = sensor.measure(float(t[j]), int(who[j]), 1, uavs[who[j]], emitter, rng)
            tr.fuse(1, m, uavs[who[j]], sensor)
        _, x, p = tr.estimate(1)
        e = x[[0, 2]] - emitter
        err[k] = e
        nees[k] = float(e @ np.linalg.solve(p[np.ix_([0, 2], [0, 2])], e))
    # The bound's geometry does not depend on phi0 or omega (only the order of the UAVs
    # within a scan does, which the static bound ignores: the phase has no noise).
    det_s = uavs[np.tile(np.arange(4), scans)]
    prior = ScanPrior(math.pi, None if known else RATE_SD, fuse_bearings)
    det_t = np.arange(len(det_s)) * (2 * math.pi / OMEGA / 4)
    bound = scan_pcrlb(det_t, emitter - det_s, det_t[-1:], 0.0, 1e-6, sensor, OMEGA, prior)[0]
    return nees, err, bound


def _check_trials(n: int, known: bool, fuse: bool, mean_tol: float, mse_tol: float) -> None:
    nees, err, bound = _static_trials(n, known, fuse)
    assert abs(nees.mean() - 2.0) < mean_tol
    lo, hi = NEES_BAND_95
    assert 0.85 <= np.mean((nees >= lo) & (nees <= hi)) <= 1.0
    mse = float(np.mean(np.sum(err**2, axis=1)))
    assert mse == pytest.approx(bound[0, 0] + bound[2, 2], rel=mse_tol)
    assert bound.shape == ((5, 5) if known else (6, 6))
    # The crossing times localize: ~160-200 m RMS, where the bearings alone give ~430 m.
    assert math.sqrt(bound[0, 0] + bound[2, 2]) < 250.0


@pytest.mark.slow
def test_iterated_ekf_on_a_static_emitter_is_consistent_and_reaches_the_bound() -> None:
    # Known rate, bearings fused.  Mean of 40 chi-square(2) draws: sd 0.32, 3 sd; MSE's
    # relative sd ~ sqrt(2 / 40) = 22 %, 2.7 sd.  (Without the filter's second-order R
    # term: mean NEES 2.6, MSE 1.44 x the bound over 100 trials.)
    _check_trials(40, True, True, 0.95, 0.6)


@pytest.mark.slow
@pytest.mark.parametrize("known,fuse", [(True, True), (False, True), (True, False)])
def test_static_monte_carlo_at_150_trials(known: bool, fuse: bool) -> None:
    # Estimated rate, and the crossing times alone after the first detection.  Means of
    # 150 chi-square(2) draws: sd 0.115, 3 sd; MSE relative sd 12 %, 2.5 sd.
    _check_trials(150, known, fuse, 0.35, 0.3)


def test_unknown_phase_and_rate_cost_information() -> None:
    """A tiny phase prior gives the C_E information's bound; the wide phase prior costs,
    and an unknown rate costs more."""
    sensor = _sensor()
    rng = np.random.default_rng(9)
    det_t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 3.0, 40))])
    delta = np.array([0.0, 25000.0]) - rng.uniform(-15000, 15000, (len(det_t), 2))
    samples = np.array([det_t[-1]])
    pos = np.ix_([0, 2], [0, 2])
    known = scan_pcrlb(det_t, delta, samples, 1e-4, 10.0, sensor, OMEGA,
                       ScanPrior(1e-9))[0]
    # With the phase known the information is the sum of C_E's (bearing + angle) terms
    # (the first detection's bearing is in the start covariance).
    info = np.linalg.inv(sensor.covariance(delta[0]))
    info += sensor.information(delta).sum(axis=0) - BearingOnlySensor(
        40000.0, SIGMA).information(delta[:1])[0]
    static = scan_pcrlb(det_t, delta, samples, 0.0, 1e-9, sensor, OMEGA, ScanPrior(1e-9))[0]
    assert np.allclose(static[pos], np.linalg.inv(info), rtol=1e-5)
    wide = scan_pcrlb(det_t, delta, samples, 1e-4, 10.0, sensor, OMEGA, ScanPrior(math.pi))[0]
    rate = scan_pcrlb(det_t, delta, samples, 1e-4, 10.0, sensor, OMEGA,
                      ScanPrior(math.pi, RATE_SD))[0]
    assert np.trace(wide[pos]) > np.trace(known[pos])
    assert np.all(np.linalg.eigvalsh(wide[pos] - known[pos]) > -1e-9 * np.trace(known[pos]))
    assert np.all(np.linalg.eigvalsh(rate[pos] - wide[pos]) > -1e-9 * np.trace(wide[pos]))
    assert rate[5, 5] < RATE_SD**2  # the rate is learnt


def test_tracker_starts_from_the_bearing_and_ties_the_phase_to_it() -> None:
    sensor = _sensor()
    tr = ScanEkfTracker(0.01, 10.0, 60.0, bearing_sigma=SIGMA, timing_sigma=TIMING,
                        scan_rates=((1, OMEGA),))
    rng = np.random.default_rng(2)
    uav, emitter = np.array([0.0, 0.0]), np.array([0.0, 20000.0])
    m = sensor.measure(0.0, 1, 1, uav, emitter, rng)
    tr.fuse(1, m, uav, sensor)
    t, x, _ = tr.estimate(1)
    assert t == 0.0 and np.hypot(x[0], x[2]) == pytest.approx(
        sensor.bearings.prior_range[0], rel=0.05)
    phase, var = tr.scan_phase(1)
    assert math.remainder(phase - (m.bearing + math.pi), 2 * math.pi) == pytest.approx(
        0.0, abs=0.05)
    assert var < (0.2 * SIGMA) ** 2 + (SIGMA * 1.5) ** 2 < math.pi**2
    # The phase advances with the known rate; the 4-state is the augmented marginal.
    x5, p5 = tr.augmented(1, 2.0)
    assert math.remainder(x5[4] - phase - 2.0 * OMEGA, 2 * math.pi) == pytest.approx(0.0)
    x4, p4 = tr.predicted(1, 2.0)
    assert np.array_equal(x4, x5[:4]) and np.array_equal(p4, p5[:4, :4])
    assert tr.scan_rate(1) == (OMEGA, 0.0)
    with pytest.raises(TypeError, match="crossing time"):
        tr.update(1, 1.0, np.zeros(2), np.eye(2))
    bad = Measurement(t=1.0, uav=1, emitter=1, z=m.z, R=m.R, bearing=m.bearing,
                      range=math.nan)
    with pytest.raises(ValueError, match="crossing"):
        tr.fuse(1, bad, uav, sensor)
    with pytest.raises(ValueError, match="timing_sigma"):
        ScanEkfTracker(0.01, 10.0, 60.0, bearing_sigma=SIGMA)


@pytest.mark.parametrize("field,value,needle", [
    ("sensor.scan_timing_sigma_s", 0.0, r"sensor\.scan_timing_sigma_s"),
    ("tracker.scan_rate_prior_sigma_deg_s", -1.0, r"tracker\.scan_rate_prior_sigma_deg_s"),
    ("tracker.model", "kalman", r"tracker\.model"),
    ("emitters", [{"id": 1, "x": 0.0, "y": 0.0, "kind": "comms"}], r"emitters\[0\]\.kind"),
])
def test_bad_config_names_the_field(field: str, value: object, needle: str) -> None:
    scn = hmpc.load_scenario("scan-based")
    with pytest.raises(ScenarioError, match=needle):
        scn.with_overrides(**{field: value})


def test_scan_filter_needs_the_scan_sensor() -> None:
    with pytest.raises(ScenarioError, match=r"tracker\.model.*scan-based"):
        hmpc.load_scenario("thesis-4.6.1").with_overrides(**{"tracker.model": "scan-ekf"})


@pytest.mark.slow
@pytest.mark.parametrize("known", [True, False])
def test_scan_based_run_localizes_every_emitter_near_the_bound(known: bool) -> None:
    scn = hmpc.load_scenario("scan-based")
    if not known:
        scn = scn.with_overrides(**{"tracker.scan_rate_known": False})
    res = hmpc.simulate(scn)
    s = res.summary()
    assert s["nfz_intrusions"] == 0
    assert_no_zone_entry(res.scenario.zones(), res.recording.uavs)
    det = res.tables()["detections"].to_pydict()
    assert all(math.isnan(r) for r in det["range"])  # no range reported
    for e in s["emitters"]:
        assert e["time_to_localize_s"] is not None
        assert e["rms_error_last_300s_m"] < 2.0 * e["pcrlb_rms_last_300s_m"]
        assert 1.0 < e["nees_mean"] < 4.5
        assert e["nees_in_band_frac"] > 0.8


def test_online_controller_takes_the_detection_time_as_the_crossing_time() -> None:
    """``hmpc serve``'s path: a scan-based detection's ``t`` is its crossing time, and the
    track's beam phase follows the truth's beam once two UAVs have seen it."""
    from hmpc.sim.online import OnlineController

    scn = hmpc.load_scenario("scan-based").with_overrides(duration_s=40.0)
    res = hmpc.simulate(scn, messages=True)
    assert res.messages is not None
    truth = build_truth(scn)
    ctrl = OnlineController(scn)
    for m in res.messages:
        if m["type"] == "detection":
            ctrl.observe_detection(m["t"], m["uav"], math.radians(m["bearing_deg"]),
                                   None, m["emitter"])
    tr = ctrl.mission.tracker
    assert isinstance(tr, ScanEkfTracker)
    for k, e in enumerate(scn.emitters):
        t, _, _ = tr.estimate(e.id)
        phase, var = tr.scan_phase(e.id)
        err = math.remainder(phase - (truth.phase0[k] + truth.omega[k] * t), 2 * math.pi)
        assert abs(err) < 4 * math.sqrt(var) and math.sqrt(var) < math.radians(5.0)
