"""Stone Soup cross-validation (issue 32, item 1, in part): on identical fixes, Stone Soup's
own KalmanPredictor and KalmanUpdater with hmpc's motion model give hmpc's filter, and
Stone Soup's OSPAMetric gives hmpc's OSPA.

Tolerances.  Both run the same equations in double precision but not the same arithmetic:
hmpc updates the covariance in Joseph form and symmetrises it, Stone Soup uses
``P - K S K^T``; each update loses about 1e-16 relative per operation, amplified by the
condition number of S (the 2 km prior against a 50 m cross-range sigma: up to about 1e6
here), so each update may differ by ~1e-10 of the covariance's scale sqrt(P_ii P_jj), and
40 updates by a few 1e-9 (measured: 2.4e-9; an entry near zero by cancellation agrees in
absolute terms, not relative ones); the tests allow 1e-7 of the scale, and rtol 1e-9 with
atol 1e-6 m on the states (positions of 1e4 m).
"""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest

pytest.importorskip("stonesoup")

from stonesoup.metricgenerator.ospametric import OSPAMetric  # noqa: E402
from stonesoup.predictor.kalman import KalmanPredictor  # noqa: E402
from stonesoup.types.groundtruth import GroundTruthState  # noqa: E402
from stonesoup.types.hypothesis import SingleHypothesis  # noqa: E402
from stonesoup.types.state import State  # noqa: E402
from stonesoup.updater.kalman import KalmanUpdater  # noqa: E402

from hmpc.interop import stonesoup as ss  # noqa: E402
from hmpc.metrics.ospa import ospa  # noqa: E402
from hmpc.tracking.kalman import predict, update  # noqa: E402


def _fixes(rng: np.random.Generator, n: int) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(t, z, R): a bearing-range-like fix every 1-6 s, elongated R (range 20 %)."""
    out, t = [], 0.0
    truth = np.array([20000.0, 3.0, 30000.0, -2.0])
    for _ in range(n):
        t += float(rng.uniform(1.0, 6.0))
        pos = truth[[0, 2]] + t * truth[[1, 3]]
        ang = rng.uniform(0, np.pi)
        rot = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
        R = rot @ np.diag([rng.uniform(500, 3000) ** 2, rng.uniform(50, 300) ** 2]) @ rot.T
        out.append((t, pos + rng.multivariate_normal([0, 0], R), R))
    return out


@pytest.mark.parametrize("sigma_a", [0.01, 1.0])
def test_stone_soup_kalman_with_hmpcs_model_is_hmpcs_filter(sigma_a: float) -> None:
    rng = np.random.default_rng(7)
    fixes = _fixes(rng, 40)
    x = np.array([19000.0, 0.0, 31000.0, 0.0])
    P = np.diag([2000.0**2, 20.0**2, 2000.0**2, 20.0**2])
    predictor = KalmanPredictor(ss.transition_model(sigma_a))
    updater = KalmanUpdater(measurement_model=None)
    state = ss.to_state(x, P, 0.0)
    t_prev = 0.0
    for t, z, R in fixes:
        x, P = predict(x, P, t - t_prev, sigma_a)
        x, P, _, _ = update(x, P, z, R)
        t_prev = t
        det = ss.to_detection(z, R, t, uav=1)
        pred = predictor.predict(state, timestamp=det.timestamp)
        state = updater.update(SingleHypothesis(pred, det))
        xs, ps, ts = ss.from_state(state)
        assert ts == pytest.approx(t, abs=1e-6)
        np.testing.assert_allclose(xs, x, rtol=1e-9, atol=1e-6)
        scale = np.sqrt(np.outer(np.diag(P), np.diag(P)))  # |P_ij| <= sqrt(P_ii P_jj)
        assert np.max(np.abs(ps - P) / scale) < 1e-7


def test_stone_soups_constant_velocity_differs_by_design() -> None:
    """Stone Soup's ConstantVelocity is continuous white-noise acceleration: for the same
    sigma_a^2 its position variance grows as T^3/3 where hmpc's grows as T^4/4, so the two
    differ (by T / 4 - 1 / 3 relative at T = 1 s, not a bug): what the adapter's model is for."""
    from stonesoup.models.transition.linear import (
        CombinedLinearGaussianTransitionModel,
        ConstantVelocity,
    )

    cwna = CombinedLinearGaussianTransitionModel([ConstantVelocity(1.0), ConstantVelocity(1.0)])
    q_ss = cwna.covar(time_interval=dt.timedelta(seconds=2.0))
    q_hmpc = ss.transition_model(1.0).covar(time_interval=dt.timedelta(seconds=2.0))
    assert q_ss[0, 0] == pytest.approx(2.0**3 / 3) and q_hmpc[0, 0] == pytest.approx(2.0**4 / 4)
    np.testing.assert_array_equal(
        ss.transition_model(1.0).matrix(time_interval=dt.timedelta(seconds=2.0)),
        cwna.matrix(time_interval=dt.timedelta(seconds=2.0)))


def test_conversions_round_trip() -> None:
    x = np.array([1.0, 2.0, 3.0, 4.0])
    P = np.diag([5.0, 6.0, 7.0, 8.0])
    back = ss.from_state(ss.to_state(x, P, 12.5))
    assert np.array_equal(back[0], x) and np.array_equal(back[1], P) and back[2] == 12.5
    det = ss.to_detection([10.0, 20.0], np.eye(2) * 4.0, 3.0, uav=2, emitter=1)
    assert det.metadata == {"uav": 2, "emitter": 1}
    assert det.measurement_model.mapping == (0, 2)
    np.testing.assert_array_equal(det.measurement_model.matrix(),
                                  [[1, 0, 0, 0], [0, 0, 1, 0]])
    tracks = {"t": np.array([0.0, 1.0, 2.0]), "emitter": np.array([1, 2, 1]),
              "x": np.array([1.0, 9.0, 2.0]), "vx": np.zeros(3), "y": np.array([3.0, 9.0, 4.0]),
              "vy": np.zeros(3), "pxx": np.ones(3), "pxy": np.zeros(3), "pyy": np.ones(3)}
    track = ss.track_of(tracks, 1)
    assert len(track) == 2 and track.id == "1"
    assert ss.from_state(track[-1])[0][0] == 2.0


@pytest.mark.parametrize("p", [1.0, 2.0])
def test_ospa_equals_stone_soups(p: float) -> None:
    """hmpc's OSPA against Stone Soup's OSPAMetric.compute_OSPA_distance on random sets of
    different sizes (the cutoff binds for some pairs)."""
    rng = np.random.default_rng(3)
    metric = OSPAMetric(c=500.0, p=p)
    when = ss.EPOCH
    for n, m in [(3, 3), (2, 4), (4, 1), (0, 2)]:
        a = rng.uniform(0, 1500, (n, 2))
        b = rng.uniform(0, 1500, (m, 2))
        tracks = [State(np.array([[u[0]], [0.0], [u[1]], [0.0]]), timestamp=when) for u in a]
        truths = [GroundTruthState(np.array([[v[0]], [0.0], [v[1]], [0.0]]), timestamp=when)
                  for v in b]
        # Stone Soup measures on the whole state vector: the velocities are zero in both
        got = metric.compute_OSPA_distance(tracks, truths).value
        assert ospa(a, b, 500.0, p) == pytest.approx(got, rel=1e-12, abs=1e-12)


@pytest.mark.slow
def test_stone_soup_tracker_flies_thesis_4_6_1_as_hmpcs_kalman() -> None:
    """Issue 32's "Done when": StoneSoupTracker (Stone Soup's KalmanPredictor and
    KalmanUpdater with hmpc's model, R at the predicted geometry) flies thesis-4.6.1 within
    5 % of hmpc's own Kalman RMSE on the same seed; measured: equal to 1e-8 m, and the same
    times to localize (the same filter, so the controller makes the same choices)."""
    import dataclasses

    import hmpc

    scn = hmpc.load_scenario("thesis-4.6.1")
    parts = hmpc.assemble(scn)
    own = parts.tracker
    tracker = ss.StoneSoupTracker(sigma_a=own.sigma_a, init_velocity_sigma=own.init_velocity_sigma,
                                  timeout_s=own.timeout_s, init_r_scale=own.init_r_scale)
    theirs = hmpc.simulate(scn, parts=dataclasses.replace(parts, tracker=tracker)).summary()
    ours = hmpc.simulate(scn).summary()
    assert theirs["user_parts"] == {"tracker": "hmpc.interop.stonesoup.StoneSoupTracker"}
    assert theirs["nfz_intrusions"] == 0
    for a, b in zip(theirs["emitters"], ours["emitters"], strict=True):
        assert a["rms_error_last_300s_m"] == pytest.approx(b["rms_error_last_300s_m"], rel=0.05)
        assert a["time_to_localize_s"] == b["time_to_localize_s"]
