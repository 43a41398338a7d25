"""The one (iterated) EKF update (hmpc.tracking.iekf) and the trackers built on it."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from hmpc.core.components import FixTracker, Tracker
from hmpc.core.measurement import Measurement
from hmpc.sensors.bearing import filter as bearing_filter
from hmpc.sensors.power import filter as power_filter
from hmpc.sensors.scan import filter as scan_filter
from hmpc.sensors.tdoa import filter as tdoa_filter
from hmpc.sensors.tdoa.model import C
from hmpc.tracking import iekf
from hmpc.tracking.association import GnnTracker
from hmpc.tracking.ekf import EkfTracker, NoFixUpdateError
from hmpc.tracking.iekf import iekf_update, joint_model
from hmpc.tracking.imm import ImmTracker
from hmpc.tracking.kalman import H, update
from hmpc.tracking.tracker import KalmanTracker, TrackerBase

GAINS = ("solve", "cholesky", "inverse")


def _spd(rng: np.random.Generator, n: int, scale: float = 1.0) -> np.ndarray:
    a = rng.standard_normal((n, n)) * scale
    return np.asarray(a @ a.T + 0.1 * scale**2 * np.eye(n))


def _linear(hm: np.ndarray) -> tuple[Any, Any]:
    return (lambda x: hm), (lambda x: hm @ x)


def test_a_scalar_linear_update_by_hand() -> None:
    # x = 2, P = 3, z = 5, H = 1, R = 1: S = 4, W = 3/4, x = 2 + 3/4 3, P = 3/16 + 9/16.
    for r in (1.0, np.array([[1.0]])):
        for gain in GAINS:
            x, p, y, s = iekf_update(np.array([2.0]), np.array([[3.0]]), np.array([5.0]),
                                     *_linear(np.array([[1.0]])), r, gain=gain)  # type: ignore[arg-type]
            assert x.tolist() == [4.25] and p.tolist() == [[0.75]]
            assert y.tolist() == [3.0] and s.tolist() == [[4.0]]


def test_a_linear_h_is_the_kalman_update_of_tracking_kalman() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        x = rng.normal(0.0, 1e4, 4)
        p = _spd(rng, 4, 300.0)
        p = 0.5 * (p + p.T)
        r = _spd(rng, 2, 100.0)
        r = 0.5 * (r + r.T)
        z = x[[0, 2]] + rng.normal(0.0, 100.0, 2)
        xk, pk, nu, s = update(x, p, z, r)
        for iterations in (1, 3):  # linear h: every iterate is the Kalman update
            xi, pi, yi, si = iekf_update(x, p, z, *_linear(H), r, iterations=iterations)
            assert np.allclose(xi, xk, rtol=1e-12, atol=1e-9)
            assert np.allclose(pi, pk, rtol=1e-10, atol=1e-9)
            assert np.allclose(yi, nu, rtol=0, atol=1e-9) and np.allclose(si, s, rtol=1e-12)


def test_one_iteration_is_the_plain_ekf() -> None:
    # h(x) = |x - s| (a range), linearised once at the prediction, written out with numpy.
    rng = np.random.default_rng(4)
    site = np.array([100.0, -50.0])

    def model(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = x - site
        r = math.hypot(d[0], d[1])
        return np.array([r]), (d / r)[None, :]

    for _ in range(20):
        x = rng.normal(0.0, 1e3, 2)
        p = _spd(rng, 2, 50.0)
        z = model(x)[0] + rng.normal(0.0, 20.0, 1)
        hx, hj = joint_model(model)
        xe, pe, _, _ = iekf_update(x, p, z, hj, hx, np.array([[25.0]]))
        h, hm = model(x)
        s = hm @ p @ hm.T + 25.0
        w = p @ hm.T / s
        a = np.eye(2) - w @ hm
        assert np.allclose(xe, x + w @ (z - h), rtol=1e-12)
        assert np.allclose(pe, a @ p @ a.T + 25.0 * w @ w.T, rtol=1e-10)


def test_the_iterated_form_converges_to_the_posterior_mode_in_1d() -> None:
    # Prior N(1, 0.5^2), z = x^3 + w, w ~ N(0, 0.3^2), z = 8: the MAP point solves
    # (x - m) / p - 3 x^2 (z - x^3) / r = 0.  Gauss-Newton (Bell and Cathey) gets there.
    m, p, r, z = 1.0, 0.25, 0.09, 8.0
    hx, hj = joint_model(lambda x: (x**3, np.array([[3.0 * x[0] ** 2]])))
    x, _, _, _ = iekf_update(np.array([m]), np.array([[p]]), np.array([z]), hj, hx,
                             np.array([[r]]), iterations=60)
    grid = np.linspace(0.5, 3.0, 2_000_001)
    cost = (grid - m) ** 2 / p + (z - grid**3) ** 2 / r
    assert x[0] == pytest.approx(grid[np.argmin(cost)], abs=2e-6)
    assert (x[0] - m) / p - 3 * x[0] ** 2 * (z - x[0] ** 3) / r == pytest.approx(0.0, abs=1e-8)
    one, _, _, _ = iekf_update(np.array([m]), np.array([[p]]), np.array([z]), hj, hx,
                               np.array([[r]]))
    assert abs(one[0] - x[0]) > 0.05  # one linearisation at the prior misses it


def test_the_posterior_covariance_is_symmetric_positive_definite() -> None:
    rng = np.random.default_rng(5)
    for _ in range(100):
        n, m = int(rng.integers(2, 7)), int(rng.integers(1, 3))
        x = rng.normal(0.0, 1e3, n)
        p = _spd(rng, n, float(rng.uniform(1.0, 1e3)))
        hm = rng.standard_normal((m, n))
        r = _spd(rng, m, float(rng.uniform(0.01, 10.0)))
        z = hm @ x + rng.standard_normal(m)
        hx, hj = joint_model(lambda xi, hm=hm: (np.sin(hm @ xi * 1e-3) * 1e3, hm
                                                * np.cos(hm @ xi * 1e-3)[:, None]))
        posts = [iekf_update(x, p, z, hj, hx, r, iterations=3, gain=g).P for g in GAINS]
        for pu in posts:
            assert np.array_equal(pu, pu.T)
            assert np.all(np.linalg.eigvalsh(pu) > 0.0)
        assert np.allclose(posts[0], posts[1], rtol=1e-8) and np.allclose(posts[0], posts[2],
                                                                          rtol=1e-8)


def test_the_residual_wraps_the_angle() -> None:
    # z = -pi + 0.01 against h = pi - 0.01: the wrapped innovation is +0.02 rad.
    hx, hj = joint_model(lambda x: (np.array([math.pi - 0.01]), np.array([[1.0]])))
    out = iekf_update(np.zeros(1), np.eye(1), np.array([-math.pi + 0.01]), hj, hx, 1.0,
                      residual=lambda a, b: np.remainder(a - b + math.pi, 2 * math.pi) - math.pi)
    assert out.y[0] == pytest.approx(0.02) and out.x[0] == pytest.approx(0.01)


def test_bad_options_are_refused() -> None:
    hx, hj = _linear(np.eye(1))
    with pytest.raises(ValueError, match="iterations"):
        iekf_update(np.zeros(1), np.eye(1), np.zeros(1), hj, hx, np.eye(1), iterations=0)
    with pytest.raises(ValueError, match="gain"):
        iekf_update(np.zeros(1), np.eye(1), np.zeros(1), hj, hx, np.eye(1),
                    gain="qr")  # type: ignore[arg-type]


# -- the trackers -----------------------------------------------------------------------
UAV, UAV2, EMITTER = np.array([0.0, 0.0]), np.array([8000.0, 0.0]), np.array([3000.0, 20000.0])


def _detection(t: float, uav_pos: np.ndarray, uav: int = 1) -> Measurement:
    d = EMITTER - uav_pos
    rng_m = float(np.hypot(*d))
    b = math.atan2(d[1], d[0])
    return Measurement(t=t, uav=uav, emitter=1, z=EMITTER.copy(), R=np.diag([4e6, 4e6]),
                       bearing=b, range=rng_m,
                       payload={"power_dbm": -10.0, "crossing_time": t + 0.01,
                                "arrival_time_s": t + rng_m / C})


class _FixSensor:
    def covariance(self, delta: np.ndarray) -> np.ndarray:
        return np.diag([4e6, 4e6])


def _ekf_trackers() -> list[tuple[EkfTracker, Any]]:
    s = 0.01
    return [
        (bearing_filter.BearingEkfTracker(0.01, 10.0, 60.0, bearing_sigma=s), bearing_filter),
        (power_filter.PowerEkfTracker(0.01, 10.0, 60.0, bearing_sigma=s, shadowing_db=4.0),
         power_filter),
        (scan_filter.ScanEkfTracker(0.01, 10.0, 60.0, bearing_sigma=s, timing_sigma=1e-3,
                                    scan_rates=((1, 1.2),)), scan_filter),
        (tdoa_filter.TdoaEkfTracker(0.01, 10.0, 60.0, bearing_sigma=s, tdoa_sigma=1e-8),
         tdoa_filter),
    ]


def _use(tracker: TrackerBase) -> None:
    """What the mission and the wrappers do with any tracker (the base's interface)."""
    sensor: Any = _FixSensor()
    tracker.fuse(1, _detection(0.0, UAV), UAV, sensor)
    tracker.fuse(1, _detection(2.0, UAV2, 2), UAV2, sensor)
    tracker.fuse(1, _detection(2.0, UAV, 1), UAV, sensor)
    assert 1 in tracker and tracker.ids() == [1] and tracker.active(3.0) == [1]
    x, p = tracker.predicted(1, 3.0)
    pos, cov = tracker.position(1, 3.0)
    assert np.array_equal(pos, x[[0, 2]]) and np.array_equal(cov, p[np.ix_([0, 2], [0, 2])])
    t, x, p = tracker.estimate(1)
    assert t == 2.0 and np.all(np.isfinite(x))  # (the scan detections here are not its model's)
    assert np.all(np.linalg.eigvalsh(p) > 0.0)


def test_every_tracker_stands_in_for_the_base() -> None:
    kalman = KalmanTracker(0.01, 10.0, 60.0)
    _use(kalman)
    assert isinstance(kalman, FixTracker)
    for tracker, _ in _ekf_trackers():
        assert isinstance(tracker, TrackerBase) and isinstance(tracker, Tracker)
        _use(tracker)
        assert not isinstance(tracker, FixTracker) and not hasattr(tracker, "update")
        with pytest.raises(NoFixUpdateError, match="no Cartesian-fix update"):
            tracker.update(1, 3.0, np.zeros(2), np.eye(2))  # type: ignore[attr-defined]
    assert isinstance(ImmTracker((0.01, 1.0), 60.0, 10.0, 60.0), FixTracker)
    with pytest.raises(TypeError, match="abstract"):
        TrackerBase(0.01, 10.0, 60.0)  # type: ignore[abstract]


def test_fixes_reach_only_a_tracker_that_takes_them() -> None:
    gnn = GnnTracker(bearing_filter.BearingEkfTracker(0.01, 10.0, 60.0, bearing_sigma=0.01))
    with pytest.raises(TypeError, match="no Cartesian fixes"):
        gnn.initiate(1, 0.0, EMITTER, np.eye(2))
    assert 1 not in gnn
    gnn.fuse(1, _detection(0.0, UAV), UAV, _FixSensor())  # type: ignore[arg-type]
    assert 1 in gnn
    fix = GnnTracker(KalmanTracker(0.01, 10.0, 60.0))
    fix.initiate(1, 0.0, EMITTER, np.eye(2))
    fix.update(1, 1.0, EMITTER, np.eye(2))
    assert fix.inner.estimate(1)[0] == 1.0


@pytest.mark.parametrize("index", range(4))
def test_every_ekf_updates_through_the_shared_function(index: int,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    tracker, module = _ekf_trackers()[index]
    assert module.iekf_update is iekf.iekf_update
    calls: list[int] = []

    def spy(*args: Any, **kwargs: Any) -> iekf.IekfResult:
        calls.append(1)
        return iekf.iekf_update(*args, **kwargs)

    monkeypatch.setattr(module, "iekf_update", spy)
    _use(tracker)
    assert len(calls) >= 2
    # and nothing else updates: with the shared update gone, no track moves past its start
    monkeypatch.setattr(module, "iekf_update", lambda *a, **k: (_ for _ in ()).throw(
        RuntimeError("shared update")))
    fresh = _ekf_trackers()[index][0]
    with pytest.raises(RuntimeError, match="shared update"):
        _use(fresh)


def test_augmented_states_live_in_the_track_table() -> None:
    trackers = _ekf_trackers()
    for tracker, _ in trackers:
        _use(tracker)
        track = tracker.table[1]
        n = len(track.x)
        assert n == {"PowerEkfTracker": 5, "ScanEkfTracker": 5}.get(type(tracker).__name__, 4)
        assert track.P.shape == (n, n) and not hasattr(tracker, "power")
        assert not hasattr(tracker, "nuisance")
        t, x, p = tracker.estimate(1)
        assert x.shape == (4,) and p.shape == (4, 4)
        xa, pa = tracker.augmented(1, t)
        assert np.array_equal(xa, track.x) and np.array_equal(pa, track.P)
    power = trackers[1][0]
    assert power.transmit_power(1) == (float(power.table[1].x[4]), float(power.table[1].P[4, 4]))
    table = KalmanTracker(0.01, 10.0, 60.0).table
    table.initiate(1, 0.0, EMITTER, np.eye(2), 10.0)
    table.augment(1, np.array([7.0]), np.array([[2.0]]))
    assert table[1].x.tolist()[4:] == [7.0] and table[1].P[4].tolist() == [0.0] * 4 + [2.0]
    with pytest.raises(ValueError, match="augmented"):
        table.update(1, 1.0, EMITTER, np.eye(2))
