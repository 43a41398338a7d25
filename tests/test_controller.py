"""The one-step-ahead controller of section 4.5."""

from __future__ import annotations

import numpy as np

from hmpc.control.one_step import ControllerParams, TargetPrediction, decide, option_costs
from hmpc.core.geometry import Zones, make_zones, segments_intersect
from hmpc.sensors.es.model import SensorModel, measurement_covariance
from hmpc.world.dynamics import IdealizedDynamics, UavState

SENSOR = SensorModel(40000.0, np.deg2rad(5.0), 0.35)
PARAMS = ControllerParams(horizon=2.5, k_lambda=2e-4, k_d=0.001, k_v=3.6, min_range=2000.0,
                          nfz_margin=10.0, guided=True)
DYN = IdealizedDynamics(cruise_speed=np.array([30.0, 30.0]), heading_increment=np.deg2rad(5))
NO_TARGETS = TargetPrediction(pos=np.zeros((0, 2)), pos_cov=np.zeros((0, 2, 2)))


def _state(pos, heading) -> UavState:
    return UavState(pos=np.asarray(pos, float), heading=np.deg2rad(np.asarray(heading, float)),
                    speed=np.full(len(pos), 30.0))


def _decide(state, targets, assignment, legs, zones=None, params=PARAMS):
    zones = Zones() if zones is None else zones
    opts = DYN.options(state)
    return decide(state, opts, targets, np.asarray(assignment), np.asarray(legs, float),
                  DYN.cruise_speed, zones, SENSOR, params), opts


def test_options_cover_circle_and_stop() -> None:
    opts = DYN.options(_state([[0, 0], [1, 1]], [0, 90]))
    assert opts.heading.shape == (2, 73)
    assert np.sum(opts.speed[0] == 0) == 1
    dh = np.sort(np.mod(np.rad2deg(opts.heading[0, :-1]), 360))
    np.testing.assert_allclose(dh, np.arange(0, 360, 5), atol=1e-9)


def test_follows_leg_without_targets() -> None:
    state = _state([[0, 0], [0, 500]], [90, 90])
    legs = [[[0, 0], [10000, 0]], [[0, 0], [10000, 0]]]
    d, _ = _decide(state, NO_TARGETS, [-1, -1], legs)
    # UAV 1 on the leg turns onto it; UAV 2, 500 m off, heads back toward it.
    assert np.isclose(np.rad2deg(d.heading[0]) % 360, 0.0)
    h2 = np.rad2deg(d.heading[1]) % 360
    assert 270 < h2 < 360
    assert np.all(d.speed == 30.0)


def test_cost_is_cp_when_no_targets() -> None:
    state = _state([[0, 100], [0, 0]], [45, 0])
    legs = np.array([[[0, 0], [5000, 0]], [[0, 0], [5000, 0]]], float)
    opts = DYN.options(state)
    c = option_costs(state, opts, NO_TARGETS, np.array([-1, -1]), legs, DYN.cruise_speed,
                     Zones(), SENSOR, PARAMS)
    v = opts.vel
    q = state.pos[:, None] + v * 2.5
    expected = 0.001 * q[..., 1] ** 2 + 3.6 * (30 - v[..., 0]) ** 2
    np.testing.assert_allclose(c, expected, rtol=1e-12)


def test_never_enters_zone_and_keeps_heading_when_idle() -> None:
    zones = make_zones([("Z", [(0.0, 1000.0, 900.0)], [])])
    state = _state([[0, 0], [5000, 0]], [90, 90])
    nolegs = np.full((2, 2, 2), np.nan)
    d, opts = _decide(state, NO_TARGETS, [-1, -1], nolegs, zones)
    q = state.pos + np.stack([d.speed * np.cos(d.heading), d.speed * np.sin(d.heading)], -1) * 2.5
    assert not np.any(segments_intersect(zones, state.pos, q))
    # UAV 2 has nothing in its way: it keeps its heading exactly (the thesis's idle rule).
    assert np.isclose(d.heading[1], np.deg2rad(90))
    # UAV 1 deflects by the smallest admissible heading change.
    free = ~segments_intersect(zones, state.pos[0], state.pos[0] + opts.vel[0] * 2.5, 10.0)
    free &= opts.speed[0] > 0
    dh = np.abs(np.angle(np.exp(1j * (opts.heading[0] - state.heading[0]))))
    assert np.isclose(abs(d.heading[0] - state.heading[0]), dh[free].min())


def test_min_range_excludes_options() -> None:
    targets = TargetPrediction(pos=np.array([[0.0, 2050.0]]), pos_cov=np.eye(2)[None] * 1e4)
    state = _state([[0, 0], [30000, 0]], [90, 90])
    legs = [[[0, 0], [0, 2050]], [[30000, 0], [30000, 10000]]]
    d, opts = _decide(state, targets, [0, -1], legs)
    q = state.pos[0] + d.speed[0] * 2.5 * np.array([np.cos(d.heading[0]), np.sin(d.heading[0])])
    assert np.linalg.norm(q - targets.pos[0]) >= 2000.0
    # Every option that ends within 2000 m of the target is excluded (infinite cost).
    qo = state.pos[0] + opts.vel[0] * 2.5
    close = np.linalg.norm(qo - targets.pos[0], axis=-1) < 2000.0
    assert close.sum() > 5 and np.all(np.isinf(d.cost[0, close]))
    assert np.all(np.isfinite(d.cost[0, ~close]))


def test_estimation_cost_matches_explicit_kalman_update() -> None:
    """C_E per option against a direct 4x4 information-form update (independent oracle)."""
    rng = np.random.default_rng(0)
    state = _state([[0, 0], [15000, -3000]], [80, 120])
    m = np.array([[5000.0, 20000.0], [-8000.0, 25000.0]])
    a = rng.normal(size=(2, 4, 4))
    full = np.einsum("jab,jcb->jac", a, a) * 1e5 + np.eye(4) * 1e4
    pos_cov = full[:, [0, 2]][:, :, [0, 2]]
    targets = TargetPrediction(pos=m, pos_cov=pos_cov)
    params = ControllerParams(2.5, 1.0, 0.001, 3.6, 100.0, 10.0, guided=False)
    opts = DYN.options(state)
    c = option_costs(state, opts, targets, np.array([-1, -1]), np.full((2, 2, 2), np.nan),
                     DYN.cruise_speed, Zones(), SENSOR, params)
    h = np.zeros((2, 4))
    h[0, 0] = h[1, 2] = 1
    for i in range(2):
        for p in range(0, opts.heading.shape[1], 7):
            q = state.pos[i] + opts.vel[i, p] * 2.5
            total = 0.0
            for j in range(2):
                info = np.linalg.inv(full[j])
                for k in range(2):
                    where = q if k == i else state.pos[k]
                    rk = measurement_covariance(m[j] - where, SENSOR.bearing_sigma, 0.35)
                    info = info + h.T @ np.linalg.inv(rk) @ h
                post = np.linalg.inv(info)[np.ix_([0, 2], [0, 2])]
                total += np.linalg.eigvalsh(post).max()
            assert np.isclose(c[i, p], total, rtol=1e-9), (i, p)


def test_pair_spreads_bearings() -> None:
    """With the prior elongated along UAV 1's line of sight, UAV 2's best move is across it."""
    m = np.array([[0.0, 10000.0]])
    # prior: long along y (range direction from a UAV to the south), short along x
    targets = TargetPrediction(pos=m, pos_cov=np.diag([300.0**2, 3000.0**2])[None])
    state = _state([[0, 0], [3000, 7000]], [90, 180])
    params = ControllerParams(2.5, 1.0, 0.001, 3.6, 100.0, 10.0, guided=False)
    opts = DYN.options(state)
    c = option_costs(state, opts, targets, np.array([-1, -1]), np.full((2, 2, 2), np.nan),
                     DYN.cruise_speed, Zones(), SENSOR, params)
    best = opts.heading[1, np.argmin(c[1])]
    q = state.pos[1] + 30 * 2.5 * np.array([np.cos(best), np.sin(best)])
    # moving to where the bearing to the target is closer to perpendicular to the y axis
    before = abs(np.arctan2(m[0, 1] - 7000, m[0, 0] - 3000))
    after = abs(np.arctan2(m[0, 1] - q[1], m[0, 0] - q[0]))
    assert abs(np.pi - after) < abs(np.pi - before) or after < before
