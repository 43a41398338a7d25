"""The IMM's mode kinds (hmpc.tracking.imm.ImmMode, tracker.imm_models): cv, stop and known-rate
turn."""

from __future__ import annotations

import math

import numpy as np
import pytest

import hmpc
from hmpc.core.schema import ScenarioError
from hmpc.tracking.imm import (
    ImmMode,
    ImmTracker,
    _mix,
    mode_predict,
    mode_transition,
    mode_transition_matrix,
    transition_matrix,
)
from hmpc.tracking.kalman import predict, process_noise
from hmpc.tracking.tracker import KalmanTracker


def _rk4_turn(state: np.ndarray, w: float, t: float, n: int = 2000) -> np.ndarray:
    """Integrate x' = v, v' = w J v (J: +90 deg rotation) with RK4 over ``t``; state order
    [x, vx, y, vy]."""
    def f(s: np.ndarray) -> np.ndarray:
        return np.array([s[1], -w * s[3], s[3], w * s[1]])

    h = t / n
    s = state.astype(float).copy()
    for _ in range(n):
        k1 = f(s)
        k2 = f(s + 0.5 * h * k1)
        k3 = f(s + 0.5 * h * k2)
        k4 = f(s + h * k3)
        s = s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


@pytest.mark.parametrize("rate_deg_s", [1.5, -1.5, 20.0])
def test_turn_transition_is_the_constant_speed_turn(rate_deg_s: float) -> None:
    w = math.radians(rate_deg_s)
    mode = ImmMode("turn", 0.1, w)
    x0 = np.array([100.0, 3.0, -50.0, 4.0])
    for dt in (0.5, 5.0, 40.0):
        np.testing.assert_allclose(mode_transition(mode, dt) @ x0, _rk4_turn(x0, w, dt),
                                   rtol=0, atol=1e-8)
    # The velocity is rotated by w dt (speed kept); transitions compose.
    f = mode_transition(mode, 7.0)
    v = (f @ x0)[[1, 3]]
    assert math.hypot(*v) == pytest.approx(5.0, rel=1e-14)
    turned = math.atan2(v[1], v[0]) - math.atan2(4.0, 3.0)
    assert math.remainder(turned - w * 7.0, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(mode_transition(mode, 3.0) @ mode_transition(mode, 4.0), f,
                               atol=1e-12)


def test_stop_and_cv_transitions() -> None:
    x0 = np.array([100.0, 3.0, -50.0, 4.0])
    p0 = np.diag([400.0, 4.0, 900.0, 9.0]) + 1.0
    stop = ImmMode("stop", 0.05)
    np.testing.assert_array_equal(mode_transition(stop, 12.0) @ x0, [100.0, 0.0, -50.0, 0.0])
    xs, ps = mode_predict(stop, x0, p0, 12.0)
    f = np.diag([1.0, 0.0, 1.0, 0.0])
    np.testing.assert_allclose(ps, f @ p0 @ f.T + process_noise(12.0, 0.05), rtol=1e-14)
    # After a stop prediction the velocity's variance is the interval's noise alone.
    assert ps[1, 1] == pytest.approx((0.05 * 12.0) ** 2)
    # A cv mode is hmpc.tracking.kalman.predict, bit for bit.
    xc, pc = mode_predict(ImmMode("cv", 0.3), x0, p0, 12.0)
    xr, pr = predict(x0, p0, 12.0, 0.3)
    np.testing.assert_array_equal(xc, xr)
    np.testing.assert_array_equal(pc, pr)


def test_mode_validation() -> None:
    with pytest.raises(ValueError, match="rate"):
        ImmMode("turn", 0.1)
    with pytest.raises(ValueError, match="rate"):
        ImmMode("stop", 0.1, 0.02)
    with pytest.raises(ValueError, match="kind"):
        ImmMode("spin", 0.1)
    with pytest.raises(ValueError, match="sojourn_s"):
        ImmMode("cv", 0.1, sojourn_s=0.0)


def test_per_mode_sojourns() -> None:
    pij = mode_transition_matrix(10.0, (100.0, 1000.0, 20.0))
    np.testing.assert_allclose(pij.sum(axis=1), 1.0, rtol=1e-15)
    np.testing.assert_allclose(np.diag(pij), np.exp(-10.0 / np.array([100.0, 1000.0, 20.0])))
    assert pij[2, 0] == pij[2, 1] == pytest.approx((1 - math.exp(-0.5)) / 2)
    np.testing.assert_array_equal(mode_transition_matrix(10.0, (300.0,) * 3),
                                  transition_matrix(10.0, 3, 300.0))


def _fixes(seed: int) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """Fixes every 5 s of a target that drives east, turns north, stops and drives west."""
    rng = np.random.default_rng(seed)
    r = np.array([[300.0**2, 5000.0], [5000.0, 80.0**2]])
    pos = np.zeros(2)
    out = []
    for k in range(160):
        t = 5.0 * k
        if t < 200:
            vel = np.array([8.0, 0.0])
        elif t < 260:
            a = math.radians(1.5) * (t - 200)
            vel = 8.0 * np.array([math.cos(a), math.sin(a)])
        elif t < 500:
            vel = np.zeros(2)
        else:
            vel = np.array([-8.0, 0.0])
        pos = pos + 5.0 * vel
        out.append((t, pos + rng.multivariate_normal(np.zeros(2), r), r))
    return out


def _six_modes() -> tuple[ImmMode, ...]:
    w = math.radians(1.5)
    return (ImmMode("cv", 0.01), ImmMode("cv", 0.1), ImmMode("cv", 1.0),
            ImmMode("stop", 0.01, sojourn_s=100.0), ImmMode("turn", 0.1, w, 60.0),
            ImmMode("turn", 0.1, -w, 60.0))


def drive_checking_mixing(imm: ImmTracker, n: int = 3) -> None:
    """Feed ``imm`` track 1 ``n`` fixes; before each update, the mixing step's
    probabilities sum to 1 and every mixed and predicted covariance is symmetric positive
    definite; after it, the mode probabilities sum to 1 and every mode's and the mixture's
    covariance is positive definite."""
    for j, (t, z, r) in enumerate(_fixes(n)):
        if j == 0:
            imm.initiate(1, t, z, r)
            continue
        tr = imm.tracks[1]
        c, _, p0 = _mix(tr, t - tr.t, imm.sojourn_s, imm._sojourns, imm._exits)
        assert c.sum() == pytest.approx(1.0)
        for p in (*p0, imm.predicted(1, t)[1]):
            np.testing.assert_array_equal(p, p.T)
            assert np.linalg.eigvalsh(p).min() > 0
        imm.update(1, t, z, r)
        assert imm.mode_probabilities(1).sum() == pytest.approx(1.0)
        for p in (*imm.tracks[1].P, imm.estimate(1)[2]):
            assert np.linalg.eigvalsh(p).min() > 0


def test_mixing_keeps_covariances_positive_definite() -> None:
    imm = ImmTracker((), 300.0, 10.0, 60.0, modes=_six_modes())
    assert imm._exits is None  # the same mixing call as without exit_to
    drive_checking_mixing(imm)


def test_default_modes_and_one_cv_mode_are_exact() -> None:
    """modes=None and the same cv modes spelt out give identical numbers (the default is
    today's IMM); a single cv mode is the Kalman filter exactly (not merely to 1e-12)."""
    a = ImmTracker((0.01, 0.1, 1.0), 300.0, 10.0, 60.0)
    b = ImmTracker((), 300.0, 10.0, 60.0, modes=tuple(ImmMode("cv", s) for s in
                                                      (0.01, 0.1, 1.0)))
    kf = KalmanTracker(0.05, 10.0, 60.0)
    one = ImmTracker((), 300.0, 10.0, 60.0, modes=(ImmMode("cv", 0.05),))
    for j, (t, z, r) in enumerate(_fixes(5)):
        for trk in (a, b, kf, one):
            (trk.initiate if j == 0 else trk.update)(2, t, z, r)
        for x, y in zip(a.estimate(2), b.estimate(2), strict=True):
            np.testing.assert_array_equal(x, y)
        for x, y in zip(kf.estimate(2)[1:], one.estimate(2)[1:], strict=True):
            np.testing.assert_array_equal(x, y)
    for x, y in zip(kf.predicted(2, 900.0), one.predicted(2, 900.0), strict=True):
        np.testing.assert_array_equal(x, y)


def test_noiseless_stop_mode_is_the_weighted_mean_of_the_fixes() -> None:
    """A single stop mode with no noise tracks a static emitter: after fixes z_i with R_i its
    position is the information-weighted mean, covariance (sum R_i^-1)^-1."""
    rng = np.random.default_rng(8)
    imm = ImmTracker((), 300.0, 10.0, 60.0, modes=(ImmMode("stop", 0.0),))
    info, info_z = np.zeros((2, 2)), np.zeros(2)
    for k in range(30):
        a = rng.uniform(0, math.pi)
        rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        r = rot @ np.diag([rng.uniform(50, 500) ** 2, rng.uniform(10, 60) ** 2]) @ rot.T
        z = np.array([1000.0, 2000.0]) + rng.multivariate_normal(np.zeros(2), r)
        (imm.initiate if k == 0 else imm.update)(1, 4.0 * k, z, r)
        ri = np.linalg.inv(r)
        info += ri
        info_z += ri @ z
    _, x, p = imm.estimate(1)
    cov = np.linalg.inv(info)
    np.testing.assert_allclose(x[[0, 2]], cov @ info_z, rtol=1e-9)
    np.testing.assert_allclose(p[np.ix_([0, 2], [0, 2])], cov, rtol=1e-8)


def test_scenario_field() -> None:
    # Left out of dumps while unset (every other built-in); kept where set.
    assert "imm_models" not in hmpc.load_scenario("thesis-4.6.1").model_dump(mode="json")["tracker"]
    scn = hmpc.load_scenario("manoeuvring-emitters")
    dumped = scn.model_dump(mode="json")["tracker"]["imm_models"]
    assert [m["kind"] for m in dumped] == ["cv", "cv", "cv", "stop"]
    models = [{"kind": "cv", "accel_sigma": 0.01}, {"kind": "stop", "accel_sigma": 0.01},
              {"kind": "turn", "accel_sigma": 0.1, "rate_deg_s": -1.5, "sojourn_s": 60.0}]
    s2 = scn.with_overrides(**{"tracker.imm_models": models})
    trk = hmpc.assemble(s2).tracker
    assert isinstance(trk, ImmTracker)
    assert [m.kind for m in trk._modes] == ["cv", "stop", "turn"]
    assert trk._modes[2].rate == pytest.approx(math.radians(-1.5))
    assert trk._sojourns == (300.0, 300.0, 60.0)
    with pytest.raises(ScenarioError, match=r"tracker\.imm_models\.0.*rate_deg_s"):
        scn.with_overrides(**{"tracker.imm_models": [{"kind": "turn", "accel_sigma": 0.1}]})
    with pytest.raises(ScenarioError, match=r"tracker\.imm_models"):
        scn.with_overrides(**{"tracker.imm_models": []})
