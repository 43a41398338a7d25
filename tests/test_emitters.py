from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from hmpc.world.emitters import (
    EmitterTrajectories,
    next_crossings,
    simulate_trajectories,
)

OMEGA = np.deg2rad(72.0)
PERIOD = 2 * np.pi / OMEGA


# ---------------------------------------------------------------- trajectories


def _rngs(seed: int, n: int) -> list[np.random.Generator]:
    return [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(n)]


def _moving(seed: int = 0, sigma: float = 1.0) -> EmitterTrajectories:
    rng = np.random.default_rng(seed)
    n = 3
    p0 = rng.uniform(-10e3, 10e3, (n, 2))
    v0 = rng.normal(0, 5, (n, 2))
    return simulate_trajectories(p0, v0, np.full(n, sigma), 200.0, 1.0, _rngs(seed, n))


def test_grid_values_and_c1_continuity() -> None:
    tr = _moving(1)
    k = np.arange(1, 200)
    tk = tr.times[k]
    pos, vel = tr.state(np.broadcast_to(tk, (3, len(k))))
    np.testing.assert_allclose(pos, tr.positions[:, k], rtol=0, atol=1e-9)
    np.testing.assert_allclose(vel, tr.velocities[:, k], rtol=0, atol=1e-12)
    d = 1e-7
    pl, vl = tr.state(np.broadcast_to(tk - d, (3, len(k))))
    pr, vr = tr.state(np.broadcast_to(tk + d, (3, len(k))))
    assert np.max(np.abs(pr - pl - 2 * d * vel)) < 1e-8  # C0 and matching slope
    assert np.max(np.abs(vr - vl)) < 1e-6  # C1 (a jumps, but over 2e-7 s only)
    # acceleration really is piecewise constant with jumps at the grid points
    assert np.max(np.abs(np.diff(tr.accelerations, axis=1))) > 0.5


def test_velocity_is_derivative_of_position_and_segments_are_quadratic() -> None:
    tr = _moving(2)
    rng = np.random.default_rng(2)
    t = rng.uniform(0, 199, (3, 50))
    h = 1e-4
    p_plus, _ = tr.state(t + h)
    p_minus, _ = tr.state(t - h)
    _, v = tr.state(t)
    # central difference is exact for a quadratic unless a grid point lies in [t-h, t+h]
    safe = np.floor((t - h) / 1.0) == np.floor((t + h) / 1.0)
    fd = (p_plus - p_minus) / (2 * h)
    np.testing.assert_allclose(fd[safe], v[safe], atol=1e-6)
    # independent integration: p(t) = p_k + v_k tau + a_k tau^2 / 2
    k = np.floor(t).astype(int)
    tau = (t - k)[..., None]
    e = np.arange(3)[:, None]
    expect = tr.positions[e, k] + tr.velocities[e, k] * tau + 0.5 * tr.accelerations[e, k] * tau**2
    np.testing.assert_allclose(tr.state(t)[0], expect, rtol=0, atol=1e-9)


def test_acceleration_statistics_and_velocity_recursion() -> None:
    tr = simulate_trajectories(
        np.zeros((2, 2)), np.zeros((2, 2)), np.array([0.5, 2.0]), 5000.0, 1.0, _rngs(3, 2)
    )
    std = tr.accelerations.reshape(2, -1).std(axis=1)
    # 10000 samples each: std relative error ~ 1/sqrt(2 * 10000) = 0.7 %
    np.testing.assert_allclose(std, [0.5, 2.0], rtol=0.03)
    np.testing.assert_allclose(np.diff(tr.velocities, axis=1), tr.accelerations * 1.0, atol=1e-9)


def test_stationary_emitter_stays_exactly_still() -> None:
    p0 = np.array([[1234.5, -678.9], [0.1, 0.2]])
    tr = simulate_trajectories(p0, np.zeros((2, 2)), np.zeros(2), 100.0, 1.0, _rngs(4, 2))
    for t in [-5.0, 0.0, 0.37, 50.0, 99.999, 100.0, 1e4]:
        assert np.array_equal(tr.positions_at(t), p0)
    pos, vel = tr.state(np.random.default_rng(4).uniform(-10, 300, (2, 7, 3)))
    assert pos.shape == (2, 7, 3, 2)
    assert np.array_equal(pos, np.broadcast_to(p0[:, None, None], pos.shape))
    assert np.all(vel == 0)


def test_moving_emitter_mean_speed_and_extrapolation() -> None:
    v0 = np.array([[3.0, 4.0], [-5.0, 0.0]])
    tr = simulate_trajectories(np.zeros((2, 2)), v0, np.full(2, 0.01), 600.0, 1.0, _rngs(5, 2))
    steps = np.linalg.norm(np.diff(tr.positions, axis=1), axis=-1)
    mean_speed = steps.sum(axis=1) / 600.0
    np.testing.assert_allclose(mean_speed, [5.0, 5.0], rtol=0.05)
    # beyond the grid: straight line with the last velocity
    pos, vel = tr.state(np.full((2, 1), 700.0))
    np.testing.assert_allclose(pos[:, 0], tr.positions[:, -1] + 100.0 * tr.velocities[:, -1])
    np.testing.assert_allclose(vel[:, 0], tr.velocities[:, -1])


def test_each_emitter_depends_only_on_its_own_stream() -> None:
    p0 = np.zeros((2, 2))
    a = simulate_trajectories(p0, p0, np.ones(2), 50.0, 1.0, _rngs(6, 2))
    b = simulate_trajectories(p0[:1], p0[:1], np.ones(1), 50.0, 1.0, _rngs(6, 2)[:1])
    assert np.array_equal(a.positions[0], b.positions[0])


def test_trajectory_validation() -> None:
    z = np.zeros((2, 2))
    with pytest.raises(ValueError, match="accel_sigma"):
        simulate_trajectories(z, z, np.array([1.0, -1.0]), 10.0, 1.0, _rngs(0, 2))
    with pytest.raises(ValueError, match="one Generator per emitter"):
        simulate_trajectories(z, z, np.ones(2), 10.0, 1.0, _rngs(0, 1))
    with pytest.raises(ValueError, match="dt"):
        simulate_trajectories(z, z, np.ones(2), 10.0, 0.0, _rngs(0, 2))
    tr = simulate_trajectories(z, z, np.ones(2), 10.0, 1.0, _rngs(0, 2))
    with pytest.raises(ValueError, match="shape"):
        tr.state(np.zeros((3, 4)))


# ---------------------------------------------------------------- detection times


class Turning:
    """UAVs at constant speed and turn rate (0: straight line); t (E, U, ...) -> (E, U, ..., 2)."""

    def __init__(
        self,
        p0: np.ndarray,
        heading0: np.ndarray,
        speed: np.ndarray,
        turn_rate: np.ndarray,
        t_ref: float,
    ) -> None:
        self.p0, self.h0, self.v, self.w, self.t_ref = p0, heading0, speed, turn_rate, t_ref

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        shape = (1, len(self.v)) + (1,) * (t.ndim - 2)
        h0, v, w = (a.reshape(shape) for a in (self.h0, self.v, self.w))
        px, py = (self.p0[:, i].reshape(shape) for i in range(2))
        tau = t - self.t_ref
        h = h0 + w * tau
        straight = w == 0
        ws = np.where(straight, 1.0, w)
        dx = np.where(straight, v * np.cos(h0) * tau, v / ws * (np.sin(h) - np.sin(h0)))
        dy = np.where(straight, v * np.sin(h0) * tau, v / ws * (np.cos(h0) - np.cos(h)))
        pos = np.stack([px + dx, py + dy], axis=-1)
        vel = np.stack([v * np.cos(h), v * np.sin(h)], axis=-1)
        return pos, vel


def _bearing(t: np.ndarray, em, uav) -> np.ndarray:
    pe, _ = em(t)
    pu, _ = uav(t)
    return np.arctan2(pu[..., 1] - pe[..., 1], pu[..., 0] - pe[..., 0])


def brute_force(
    t_now, phase0, omega, em, uav, step: float = 1e-5, window: float = 15.0, chunk: int = 40000
) -> np.ndarray:
    """First time after t_now (E, U) at which beam direction = bearing (mod 2 pi).

    Independent of the library: starting 1e-6 s after t_now (skipping a crossing at t_now),
    bearings on a fine grid (step s) unwrapped with np.unwrap, the first sample at which
    floor(g / 2 pi) changes (in either direction), then brentq on the bracketing step.
    """
    t0 = np.asarray(t_now, dtype=float) + 1e-6
    n_e, n_u = t0.shape
    ph, om = phase0[:, None], omega[:, None]
    b_raw = _bearing(t0, em, uav)
    b_unw = b_raw.copy()
    n_prev = np.floor((ph + om * t0 - b_raw) / (2 * np.pi))
    out = np.full((n_e, n_u), np.nan)
    k0 = 0
    while np.isnan(out).any() and k0 * step < window:
        t = t0[..., None] + step * np.arange(k0 + 1, k0 + chunk + 1)
        b = _bearing(t, em, uav)
        cat = np.concatenate([b_raw[..., None], b], axis=-1)
        unw = np.unwrap(cat, axis=-1)[..., 1:] + (b_unw - b_raw)[..., None]
        n_k = np.floor((ph[..., None] + om[..., None] * t - unw) / (2 * np.pi))
        hit = n_k != n_prev[..., None]
        for e, u in zip(*np.nonzero(np.isnan(out) & hit.any(axis=-1)), strict=True):
            k = int(np.argmax(hit[e, u]))
            ta = t0[e, u] + step * k0 if k == 0 else t[e, u, k - 1]
            ba_raw = b_raw[e, u] if k == 0 else b[e, u, k - 1]
            ba_unw = b_unw[e, u] if k == 0 else unw[e, u, k - 1]
            level = 2 * np.pi * max(n_prev[e, u], n_k[e, u, k])

            def f(
                x: float,
                e: int = e,
                u: int = u,
                br: float = ba_raw,
                bu: float = ba_unw,
                level: float = level,
            ) -> float:
                bx = _bearing(np.full((n_e, n_u), x), em, uav)[e, u]
                d = (bx - br + np.pi) % (2 * np.pi) - np.pi
                return float(ph[e, 0] + om[e, 0] * x - (bu + d) - level)

            out[e, u] = brentq(f, ta, t[e, u, k], xtol=1e-13, rtol=1e-15)
        b_raw, b_unw = b[..., -1], unw[..., -1]
        k0 += chunk
    return out


def _scene(seed: int):
    rng = np.random.default_rng(seed)
    n_e, n_u = 2, 4
    p0 = rng.uniform(-15e3, 15e3, (n_e, 2))
    v0 = rng.normal(0, 5, (n_e, 2))
    tr = simulate_trajectories(p0, v0, np.ones(n_e), 200.0, 1.0, _rngs(seed, n_e))
    phase0 = rng.uniform(0, 2 * np.pi, n_e)
    omega = np.array([OMEGA, -OMEGA])
    t_now = float(rng.uniform(0, 100))
    uav = Turning(
        rng.uniform(-20e3, 20e3, (n_u, 2)),
        rng.uniform(-np.pi, np.pi, n_u),
        np.full(n_u, 30.0),
        np.array([0.0, 0.0, 0.1, -0.05]),
        t_now,
    )
    return tr, phase0, omega, t_now, uav


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_next_crossings_match_brute_force_random_geometry(seed: int) -> None:
    tr, phase0, omega, t_now, uav = _scene(seed)
    t1 = next_crossings(t_now, phase0, omega, tr.state, uav, n_uavs=4)
    ref = brute_force(np.full((2, 4), t_now), phase0, omega, tr.state, uav)
    assert np.all(t1 > t_now) and np.all(t1 < t_now + 1.1 * PERIOD)
    assert np.max(np.abs(t1 - ref)) < 1e-6  # typically ~1e-12 s; spec: < 1 ms
    # beam direction equals the bearing at the returned times
    beam = phase0[:, None] + omega[:, None] * t1
    res = (beam - _bearing(t1, tr.state, uav) + np.pi) % (2 * np.pi) - np.pi
    assert np.max(np.abs(res)) < 1e-9
    # passing the result back gives the following crossing, about one period later
    t2 = next_crossings(t1, phase0, omega, tr.state, uav)
    assert np.all(np.abs((t2 - t1) - PERIOD) < 0.05 * PERIOD)
    ref2 = brute_force(t1, phase0, omega, tr.state, uav)
    assert np.max(np.abs(t2 - ref2)) < 1e-6


@pytest.mark.slow
def test_next_crossings_close_passes_and_fast_bearing() -> None:
    rng = np.random.default_rng(7)
    p0 = np.array([[0.0, 0.0], [5000.0, 2000.0]])
    v0 = np.array([[4.0, 3.0], [0.0, 0.0]])
    tr = simulate_trajectories(p0, v0, np.array([1.0, 0.0]), 200.0, 1.0, _rngs(7, 2))
    t_now = 50.0
    e0, _ = tr.state(np.full((2, 1), t_now + 2.0))
    c = e0[0, 0]
    # UAV 0: passes 30 m from emitter 0 (|beta'| up to ~1 rad/s, omega = 1.26 rad/s)
    # UAV 1: passes 3 m from emitter 0 (|beta'| ~ 10 rad/s, turning against the beam)
    # UAV 2: orbits emitter 1 at 400 m; UAV 3: far away, turning
    p_u = np.array([c + [-60.0, 30.0], c + [-60.0, 3.0], [5400.0, 2000.0], [-20e3, 9e3]])
    uav = Turning(
        p_u,
        np.array([0.0, 0.0, np.pi / 2, 1.0]),
        np.array([30.0, 30.0, 30.0, 30.0]),
        np.array([0.0, 0.0, 30.0 / 400.0, 0.02]),
        t_now,
    )
    phase0 = rng.uniform(0, 2 * np.pi, 2)
    omega = np.array([OMEGA, OMEGA])
    t = np.full((2, 4), t_now)
    for _ in range(4):  # successive crossings across the close pass
        t_next = next_crossings(t, phase0, omega, tr.state, uav)
        assert np.all(t_next > t)
        ref = brute_force(t, phase0, omega, tr.state, uav)
        np.testing.assert_allclose(t_next, ref, rtol=0, atol=1e-6)
        t = t_next


def test_bearing_overtaking_the_beam_gives_three_crossings() -> None:
    """UAV 3 m from the emitter at 30 m/s: the bearing turns at 10 rad/s > omega = 1.26 rad/s."""
    em = lambda t: (np.zeros(t.shape + (2,)), np.zeros(t.shape + (2,)))  # noqa: E731
    t_pass = 10.0
    # moving west along y = 3 m: the bearing rises from ~0 to ~pi, fastest at t_pass
    uav = Turning(
        np.array([[0.0, 3.0], [0.0, 20e3]]),
        np.full(2, np.pi),
        np.full(2, 30.0),
        np.zeros(2),
        t_pass,
    )
    phase0 = np.array([np.pi / 2 - OMEGA * t_pass])  # beam on the UAV at t_pass
    omega = np.array([OMEGA])
    t = np.full((1, 2), 7.0)
    seq = []
    for _ in range(5):
        t_next = next_crossings(t, phase0, omega, em, uav)
        ref = brute_force(t, phase0, omega, em, uav, window=8.0)
        np.testing.assert_allclose(t_next, ref, rtol=0, atol=1e-6)
        assert np.all(t_next > t)
        seq.append(t_next[0, 0])
        t = t_next
    # up-crossing before the pass, the down-crossing at t_pass (bearing overtakes), up after
    assert seq[1] == pytest.approx(t_pass, abs=1e-9)
    assert t_pass - 2.0 < seq[0] < t_pass < seq[2] < t_pass + 2.0
    assert seq[4] - seq[3] == pytest.approx(PERIOD, rel=0.01)


def test_next_crossing_at_t_now_is_not_returned_again() -> None:
    em = lambda t: (np.zeros(t.shape + (2,)), np.zeros(t.shape + (2,)))  # noqa: E731
    uav = Turning(np.array([[1000.0, 0.0]]), np.zeros(1), np.zeros(1), np.zeros(1), 0.0)
    # beam points at the UAV (bearing 0) at t = 0, 5, 10, ...
    t1 = next_crossings(0.0, np.zeros(1), np.array([OMEGA]), em, uav, n_uavs=1)
    assert t1[0, 0] == pytest.approx(PERIOD, abs=1e-12)
    t2 = next_crossings(t1, np.zeros(1), np.array([OMEGA]), em, uav)
    assert t2[0, 0] == pytest.approx(2 * PERIOD, abs=1e-12)
    t3 = next_crossings(1.0, np.array([0.5]), np.array([-OMEGA]), em, uav, n_uavs=1)
    assert t3[0, 0] == pytest.approx(0.5 / OMEGA + PERIOD, abs=1e-12)


def test_next_crossings_validation() -> None:
    em = lambda t: (np.zeros(t.shape + (2,)), np.zeros(t.shape + (2,)))  # noqa: E731
    with pytest.raises(ValueError, match="n_uavs"):
        next_crossings(0.0, np.zeros(1), np.ones(1), em, em)
    with pytest.raises(ValueError, match="non-zero"):
        next_crossings(0.0, np.zeros(1), np.zeros(1), em, em, n_uavs=1)
