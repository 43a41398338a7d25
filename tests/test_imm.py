"""The IMM tracker (hmpc.tracking.imm, tracker.model = "imm")."""

from __future__ import annotations

import numpy as np
import pytest

import hmpc
from hmpc.tracking.imm import ImmTracker, combine, transition_matrix
from hmpc.tracking.tracker import KalmanTracker


def _fixes(n: int, seed: int, turn_at: float | None = None) -> list[tuple[float, np.ndarray,
                                                                          np.ndarray, np.ndarray]]:
    """Position fixes every 5 s of a target at 10 m/s east; it turns north at ``turn_at``."""
    rng = np.random.default_rng(seed)
    out = []
    pos, vel = np.array([0.0, 0.0]), np.array([10.0, 0.0])
    r = np.array([[400.0**2, 0.0], [0.0, 100.0**2]])
    for k in range(n):
        t = 5.0 * k
        if k:
            if turn_at is not None and t > turn_at:
                vel = np.array([0.0, 10.0])
            pos = pos + 5.0 * vel
        z = pos + rng.multivariate_normal(np.zeros(2), r)
        out.append((t, z, r, pos.copy()))
    return out


def test_one_model_imm_is_the_kalman_filter() -> None:
    kf = KalmanTracker(0.05, 5.0, 60.0)
    imm = ImmTracker((0.05,), 600.0, 5.0, 60.0)
    for j, (t, z, r, _) in enumerate(_fixes(40, 1)):
        for trk in (kf, imm):
            (trk.initiate if j == 0 else trk.update)(7, t, z, r)
        a, b = kf.estimate(7), imm.estimate(7)
        np.testing.assert_allclose(b[1], a[1], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(b[2], a[2], rtol=1e-12, atol=1e-9)
    xa, pa = kf.predicted(7, 400.0)
    xb, pb = imm.predicted(7, 400.0)
    np.testing.assert_allclose(xb, xa, rtol=1e-12)
    np.testing.assert_allclose(pb, pa, rtol=1e-12)


def test_mixture_moments_and_transitions() -> None:
    x = np.array([[0.0, 1.0], [2.0, 3.0]])
    p = np.array([np.eye(2), 2 * np.eye(2)])
    mean, cov = combine(x, p, np.array([0.25, 0.75]))
    np.testing.assert_allclose(mean, [1.5, 2.5])
    # E[P] + spread: 0.25*1 + 0.75*2 = 1.75 on the diagonal, plus 0.25*0.75*2^2 = 0.75.
    np.testing.assert_allclose(cov, [[2.5, 0.75], [0.75, 2.5]])
    pij = transition_matrix(10.0, 3, 100.0)
    np.testing.assert_allclose(pij.sum(axis=1), 1.0)
    assert pij[0, 0] == pytest.approx(np.exp(-0.1))
    with pytest.raises(ValueError, match="sojourn_s"):
        ImmTracker((0.1, 1.0), 0.0, 5.0, 60.0)
    with pytest.raises(ValueError, match="initial_probs"):
        ImmTracker((0.1, 1.0), 10.0, 5.0, 60.0, initial_probs=(0.5, 0.6))


def test_imm_follows_a_turn_that_a_quiet_filter_misses() -> None:
    """A 10 m/s target turns through 90 deg at 600 s.  Over the 300 s after the turn a
    low-noise Kalman filter (0.01 m/s^2) lags by kilometres; the IMM's manoeuvre model takes
    over (its probability rises) and its error stays at the fix accuracy's scale, while on
    the straight part it is as good as the quiet filter."""
    quiet = KalmanTracker(0.01, 15.0, 60.0)
    imm = ImmTracker((0.01, 0.3, 3.0), 600.0, 15.0, 60.0)
    err_q, err_i, mu_fast = [], [], []
    for j, (t, z, r, truth) in enumerate(_fixes(181, 4, turn_at=600.0)):
        for trk in (quiet, imm):
            (trk.initiate if j == 0 else trk.update)(1, t, z, r)
        err_q.append(np.hypot(*(quiet.estimate(1)[1][[0, 2]] - truth)))
        err_i.append(np.hypot(*(imm.estimate(1)[1][[0, 2]] - truth)))
        mu_fast.append(imm.mode_probabilities(1)[1:].sum())
        p = imm.estimate(1)[2]
        assert np.allclose(p, p.T) and np.linalg.eigvalsh(p).min() > 0
    t = 5.0 * np.arange(181)
    after = (t > 600.0) & (t <= 900.0)
    before = (t > 300.0) & (t <= 600.0)
    rms = {k: float(np.sqrt(np.mean(np.square(v)[after])))
           for k, v in (("quiet", err_q), ("imm", err_i))}
    assert rms["quiet"] > 3 * rms["imm"], rms
    assert rms["imm"] < 400.0
    assert max(np.array(mu_fast)[after]) > 0.5 > np.mean(np.array(mu_fast)[before])
    assert np.sqrt(np.mean(np.square(err_i)[before])) < 1.3 * np.sqrt(
        np.mean(np.square(err_q)[before]))


@pytest.mark.slow
def test_imm_in_a_run_feeds_the_controller() -> None:
    """tracker.model = imm assembles an ImmTracker (the mission's context, hence C_E, asks the
    tracker protocol for the mixture's prediction); its covariances stay positive definite
    and the run's summary carries the bound."""
    scn = hmpc.load_scenario("thesis-4.6.1").with_overrides(
        duration_s=120.0, **{"tracker.model": "imm"})
    parts = hmpc.assemble(scn)
    assert isinstance(parts.tracker, ImmTracker)
    res = hmpc.simulate(scn, parts=parts)
    s = res.summary()
    assert all(e["pcrlb_rms_last_300s_m"] is not None for e in s["emitters"])
    trk = res.recording.tracks
    p = np.stack([np.stack([trk["pxx"], trk["pxy"]], -1), np.stack([trk["pxy"], trk["pyy"]], -1)],
                 -1)
    assert np.all(np.linalg.eigvalsh(p).min(axis=-1) > 0)
