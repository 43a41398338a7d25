"""The PCRLB and NEES of every run (hmpc.bounds.pcrlb, issue 12)."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest

import hmpc
from hmpc.bounds.pcrlb import (
    NEES_BAND_95,
    pcrlb,
    position_nees,
    transition,
    white_noise_covariance,
)
from hmpc.sensors.es.model import SensorModel
from hmpc.tracking.kalman import nees, process_noise


def _info(sensor: SensorModel, emitter: np.ndarray, uavs: np.ndarray) -> np.ndarray:
    return sensor.information(emitter[None, :] - uavs)


def _cov(sensor: SensorModel, emitter: np.ndarray, uavs: np.ndarray) -> np.ndarray:
    return sensor.covariance(emitter[None, :] - uavs)


def test_bound_equals_batch_fisher_information_on_a_static_emitter() -> None:
    """No process noise: the recursion is the batch Fisher information of the initial state
    ``x0`` (prior: velocity N(0, s^2 I)), ``J = J0 + sum A_j^T H^T R_j^-1 H A_j`` with
    ``A_j = F(t_j - t_0)``, mapped to each sample time by ``F(t - t_0)``."""
    rng = np.random.default_rng(3)
    sensor = SensorModel(40e3, np.deg2rad(5.0), 0.1)
    emitter = np.array([1000.0, -2000.0])
    t = np.sort(rng.uniform(0.0, 600.0, 40))
    t[5] = t[4]  # two UAVs detect at the same instant
    uavs = rng.uniform(-20e3, 20e3, (40, 2))
    info = _info(sensor, emitter, uavs)
    sigma_v = 5.0
    samples = np.array([t[0], t[10], 333.0, 700.0])
    got = pcrlb(t, _cov(sensor, emitter, uavs), samples, q=0.0, velocity_sigma=sigma_v)
    h = np.zeros((2, 4))
    h[0, 0] = h[1, 2] = 1.0
    j = np.diag([0.0, sigma_v**-2, 0.0, sigma_v**-2])
    for tj, ij in zip(t, info, strict=True):
        a = transition(tj - t[0])
        j = j + a.T @ h.T @ ij @ h @ a
    for ts, g in zip(samples, got, strict=True):
        used = t <= ts
        jj = np.diag([0.0, sigma_v**-2, 0.0, sigma_v**-2])
        for tj, ij in zip(t[used], info[used], strict=True):
            a = transition(tj - t[0])
            jj = jj + a.T @ h.T @ ij @ h @ a
        f = transition(ts - t[0])
        want = f @ np.linalg.inv(jj) @ f.T
        np.testing.assert_allclose(g, want, rtol=1e-8, atol=1e-9 * np.abs(want).max())
        assert np.allclose(g, g.T) and np.all(np.linalg.eigvalsh(g) > 0)
    # More detections never loosen the bound: dropping some leaves it larger (Loewner order).
    keep = np.arange(len(t)) % 3 != 1
    fewer = pcrlb(t[keep], _cov(sensor, emitter, uavs)[keep], samples, q=0.0,
                  velocity_sigma=sigma_v)
    for a, b in zip(fewer, got, strict=True):
        assert np.linalg.eigvalsh(a - b).min() >= -1e-9 * np.abs(b).max()


def _sensor_run(seed: int) -> tuple[np.ndarray, np.ndarray, SensorModel]:
    rng = np.random.default_rng(seed)
    sensor = SensorModel(40e3, np.deg2rad(5.0), 0.1)
    t = np.round(np.sort(rng.uniform(0.0, 600.0, 30)), 1)
    uavs = rng.uniform(-20e3, 20e3, (30, 2))
    return t, _cov(sensor, np.array([1000.0, -2000.0]), uavs), sensor


def test_manoeuvre_window_over_the_whole_run_adds_its_density() -> None:
    """White noises add: a window covering every gap is the bound with ``q + q_m``."""
    t, cov, _ = _sensor_run(5)
    samples = np.array([t[3], 250.0, 599.0, 650.0])
    got = pcrlb(t, cov, samples, 1e-4, 5.0, q_windows=[(-1.0, 1e4, 0.3)])
    want = pcrlb(t, cov, samples, 1e-4 + 0.3, 5.0)
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-8)


def test_manoeuvre_windows_match_a_stepped_recursion() -> None:
    """Oracle: the covariance recursion stepped on a 0.1 s grid, the noise density switched
    to ``q + q_m`` on the window's grid steps (exact, since the window's ends and every
    detection lie on the grid and white noise composes over sub-intervals)."""
    t, cov, _ = _sensor_run(6)
    q, windows = 1e-4, [(100.0, 160.0, 0.4), (300.05, 310.0, 5.0)]
    samples = np.array([120.0, 305.0, 599.9])
    got = pcrlb(t, cov, samples, q, 5.0, q_windows=windows)
    dt = 0.05  # half the grid of the times, so 300.05 lies on it
    h = [0, 2]
    p = np.diag([0.0, 25.0, 0.0, 25.0])
    p[np.ix_(h, h)] = cov[0]
    f, want = transition(dt), {}
    tk, j = t[0], 1
    while tk < 600.0 - 1e-9:
        mid = tk + dt / 2
        qk = q + sum(qm for s, e, qm in windows if s < mid < e)
        p = f @ p @ f.T + white_noise_covariance(dt, qk)
        tk = round(tk + dt, 6)
        while j < len(t) and abs(t[j] - tk) < 1e-6:
            s_ = p[np.ix_(h, h)] + cov[j]
            p = p - p[:, h] @ np.linalg.solve(s_, p[h, :])
            j += 1
        for ts in samples:
            if abs(ts - tk) < 1e-6:
                want[ts] = p.copy()
    np.testing.assert_allclose(got, np.stack([want[ts] for ts in samples]), rtol=1e-6)


def test_manoeuvre_aware_bound_is_never_below_the_bound() -> None:
    t, cov, _ = _sensor_run(7)
    samples = np.linspace(t[0], 600.0, 25)
    plain = pcrlb(t, cov, samples, 1e-4, 5.0)
    aware = pcrlb(t, cov, samples, 1e-4, 5.0, q_windows=[(200.0, 230.0, 1.0)])
    assert np.all(np.linalg.eigvalsh(aware - plain) > -1e-9)
    before = samples < 200.0
    np.testing.assert_array_equal(aware[before], plain[before])
    assert np.trace(aware[-1]) > np.trace(plain[-1])


def test_white_noise_covariance_is_the_integral_of_the_held_noise() -> None:
    """Over one truth interval Delta, piecewise-constant acceleration of variance sigma^2 gives
    the tracker's Q(Delta); the white-noise model with q = sigma^2 Delta has the same velocity
    variance sigma^2 Delta^2 and the position variance within its 4/3 factor."""
    sigma, delta = 0.3, 1.0
    q = white_noise_covariance(delta, sigma**2 * delta)
    held = process_noise(delta, sigma)  # [x, x', y, y'] order, as the bound's
    assert q[1, 1] == pytest.approx(held[1, 1])
    assert q[0, 0] == pytest.approx(held[0, 0] * 4 / 3)
    assert np.all(white_noise_covariance(np.array([0.0, 2.0]), 1.0)[0] == 0)


def test_position_nees_is_the_2dof_statistic() -> None:
    rng = np.random.default_rng(5)
    a = rng.normal(size=(50, 2, 2))
    p = a @ np.swapaxes(a, -1, -2) + 0.1 * np.eye(2)
    e = rng.normal(size=(50, 2))
    got = position_nees(e, p[:, 0, 0], p[:, 0, 1], p[:, 1, 1])
    np.testing.assert_allclose(got, nees(e, np.zeros_like(e), p), rtol=1e-10)
    lo, hi = NEES_BAND_95  # chi2_2 quantiles 0.025 and 0.975
    assert lo == pytest.approx(0.050636, abs=1e-6) and hi == pytest.approx(7.377759, abs=1e-6)


@pytest.mark.slow
def test_a_matched_kalman_filter_sits_on_the_bound() -> None:
    """thesis-4.6.1 with the tracker's process noise matched to the truth's (0.01 m/s^2): the
    filter's own covariance is the bound up to R at the predicted (not true) geometry and the
    held-vs-white noise model, so sqrt(trace P) / PCRLB stays within a few per cent after the
    first minutes; the summary and tracks.parquet carry both.  That is the bound of the
    filter's own information, R^-1 (``pcrlb = "mean"``); the exact bound (the default, issue
    31) adds the information in R's dependence on the range, which the filter does not use,
    so the filter sits 2-5 % above it."""
    scn = hmpc.load_scenario("thesis-4.6.1").with_overrides(
        duration_s=400.0, pcrlb="mean", **{"tracker.accel_sigma": 0.01})
    res = hmpc.simulate(scn)
    trk = res.track_columns()
    exact = hmpc.simulate(scn.with_overrides(pcrlb="exact")).track_columns()
    for eid in (1, 2):
        sel = (trk["emitter"] == eid) & ~trk["update"] & (trk["t"] > 200.0)
        ratio = np.sqrt(trk["pxx"][sel] + trk["pyy"][sel]) / trk["pcrlb_m"][sel]
        assert np.all((ratio > 0.95) & (ratio < 1.10)), (ratio.min(), ratio.max())
        assert abs(np.median(ratio) - 1) < 0.03
        to_exact = np.sqrt(trk["pxx"][sel] + trk["pyy"][sel]) / exact["pcrlb_m"][sel]
        assert 1.02 < np.median(to_exact) - np.median(ratio) + 1 < 1.05
    s = res.summary()
    for e in s["emitters"]:
        assert e["pcrlb_rms_last_300s_m"] > 0
        assert 0 < e["nees_mean"] < 10 and 0 <= e["nees_in_band_frac"] <= 1


def test_run_directory_carries_bound_and_nees(tmp_path) -> None:
    scn = hmpc.load_scenario("thesis-4.6.1").with_overrides(duration_s=120.0)
    res = hmpc.simulate(scn)
    res.write(tmp_path / "run", plots=False)
    trk = pq.read_table(tmp_path / "run" / "tracks.parquet").to_pydict()
    det = pq.read_table(tmp_path / "run" / "detections.parquet").to_pydict()
    assert {"pcrlb_m", "nees"} <= set(trk) and {"uav_x", "uav_y"} <= set(det)
    pcrlb_m = np.array(trk["pcrlb_m"])
    assert len(pcrlb_m) and np.all(np.isfinite(pcrlb_m)) and np.all(pcrlb_m > 0)
    # The detecting UAV's true position is a recorded UAV position at that time's sample.
    uavs = pq.read_table(tmp_path / "run" / "uavs.parquet").to_pydict()
    t0, u0 = det["t"][0], det["uav"][0]
    k = [i for i, (t, u) in enumerate(zip(uavs["t"], uavs["uav"], strict=True))
         if u == u0 and t <= t0][-1]
    speed = 30.0 * (t0 - uavs["t"][k]) + 1e-6
    assert np.hypot(det["uav_x"][0] - uavs["x"][k], det["uav_y"][0] - uavs["y"][k]) <= speed


def test_track_start_at_the_upper_range_is_not_overconfident() -> None:
    """The fix's R at the measured range is overconfident when the range came out short
    (NEES mean ~3 instead of 2, a heavy tail); tracker.init_range_sigmas = 2 (R at the
    two-sigma upper range) makes the first fix's NEES at most chi2_2's in the mean and at
    its 95th percentile.  Monte Carlo over 20,000 fixes from 30 km, 5 deg, 20 % range,
    drawn as hmpc.sensors.es.model.measure draws them (noise from R at the true geometry)."""
    from hmpc.sim.assembly import build_tracker

    sensor = SensorModel(40e3, np.deg2rad(5.0), 0.2)
    rng = np.random.default_rng(11)
    delta = np.array([0.0, 30e3])
    w = rng.standard_normal((20000, 2)) @ np.linalg.cholesky(sensor.covariance(delta)).T
    r_measured = sensor.covariance(delta + w)  # what the tracker is given
    stats = {}
    for k in (0.0, 2.0):
        scn = hmpc.load_scenario("thesis-4.6.1").with_overrides(
            **{"tracker.init_range_sigmas": k})
        trk = build_tracker(scn)
        trk.initiate(1, 0.0, delta + w[0], r_measured[0])
        _, x, p = trk.estimate(1)
        scale = p[0, 0] / r_measured[0][0, 0]  # the tracker's R of a new track / the fix's
        assert np.allclose(p[np.ix_([0, 2], [0, 2])], scale * r_measured[0])
        vals = nees(w, np.zeros_like(w), scale * r_measured)
        stats[k] = (float(np.mean(vals)), float(np.percentile(vals, 95)))
    assert stats[0.0][0] > 2.6, stats  # overconfident
    assert stats[2.0][0] < 2.0 and stats[2.0][1] < 5.99, stats  # chi2_2: mean 2, p95 5.99
