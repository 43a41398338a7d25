"""The event loop's cheaper per-event paths give the reference's numbers bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from hmpc.core.geometry import Zones, contains
from hmpc.sim.truth import Truth
from hmpc.world import emitters
from hmpc.world.dynamics import IdealizedDynamics, UavState, velocity
from hmpc.world.emitters import in_windows, simulate_trajectories


def _traj(n_e: int, seed: int = 3) -> emitters.EmitterTrajectories:
    rng = np.random.default_rng(seed)
    return simulate_trajectories(rng.uniform(-3e4, 3e4, (n_e, 2)), rng.normal(0, 8, (n_e, 2)),
                                 np.full(n_e, 0.5), 200.0, 1.0,
                                 [np.random.default_rng(seed + k) for k in range(n_e)])


@pytest.mark.parametrize("n_e", [1, 2, 16, 17])
def test_positions_at_is_state_bit_for_bit(n_e: int) -> None:
    traj = _traj(n_e)
    # inside the grid, on grid times, before it and after it (straight-line extrapolation)
    for t in [0.0, 0.3, 1.0, 57.123456789, 199.999, 200.0, 250.5, -7.25]:
        ref = traj.state(np.full(n_e, t))[0]
        got = traj.positions_at(t)
        assert got.shape == (n_e, 2)
        assert np.array_equal(got.view(np.int64), np.ascontiguousarray(ref).view(np.int64))


def test_cached_velocity_is_read_only_and_kept_by_advance() -> None:
    rng = np.random.default_rng(1)
    s = UavState(pos=rng.normal(0, 1e4, (4, 2)), heading=rng.uniform(-np.pi, np.pi, 4),
                 speed=np.array([30.0, 30.0, 0.0, 25.0]))
    assert np.array_equal(s.vel, velocity(s.heading, s.speed))
    with pytest.raises(ValueError):
        s.vel[0, 0] = 1.0
    dyn = IdealizedDynamics(cruise_speed=np.full(4, 30.0), heading_increment=np.deg2rad(5))
    a = dyn.advance(s, 2.5)
    assert np.array_equal(a.pos, s.pos + velocity(s.heading, s.speed) * 2.5)
    assert np.array_equal(a.vel, velocity(a.heading, a.speed))


def test_contains_matches_the_squared_distance_rule() -> None:
    c = np.array([[0.0, 0.0, 5000.0], [9000.0, 1000.0, 3000.0]])
    zones = Zones(circles=c, circle_zone=np.array([0, 0]), names=("z",))
    rng = np.random.default_rng(2)
    p = rng.uniform(-9000, 15000, (500, 2))
    p[:2] = [[5000.0, 0.0], [4999.999, 0.0]]  # on the boundary (outside), just inside
    for margin in (0.0, 10.0):
        d2 = (p[:, None, 0] - c[:, 0]) ** 2 + (p[:, None, 1] - c[:, 1]) ** 2
        ref = np.any(d2 < (c[:, 2] + margin) ** 2, axis=-1)
        assert np.array_equal(contains(zones, p, margin), ref)
    assert list(contains(zones, p[:2])) == [False, True]
    assert contains(zones, p[1]).shape == ()


def test_window_columns_match_in_windows() -> None:
    inf = np.inf
    starts = np.array([[0.0, 100.0, inf], [50.0, inf, inf], [0.0, 20.0, 40.0]])
    ends = np.array([[30.0, inf, inf], [60.0, inf, inf], [10.0, 30.0, 45.0]])
    truth = Truth(trajectories=_traj(3), phase0=np.zeros(3), omega=np.ones(3),
                  win_start=starts, win_end=ends, emitter_ids=np.arange(3),
                  uav_ids=np.arange(4), meas_rng=[])
    rng = np.random.default_rng(4)
    tc = rng.uniform(-5, 130, (3, 4))
    tc[0, 0], tc[1, 1], tc[2, 2], tc[0, 3] = inf, 50.0, 10.0, np.nan  # edges, none, NaN
    assert np.array_equal(truth._on(tc), in_windows(tc, starts, ends))


@pytest.mark.parametrize("n_e", [0, 2, 17])
def test_recorder_columns_left_to_finish_are_the_per_sample_values(n_e: int) -> None:
    """The recorder's in-zone and emitter-truth columns, evaluated once at finish(), hold the
    per-sample values bit for bit (circle and polygon zones, a replaced sample included)."""
    from hmpc.io.recorder import Recorder

    traj = _traj(max(n_e, 1))
    truth_ids = np.arange(n_e) + 10
    zones = Zones(circles=np.array([[0.0, 0.0, 5000.0]]), circle_zone=np.array([0]),
                  polygons=(np.array([[6000.0, -2000.0], [9000.0, -2000.0], [7500.0, 3000.0]]),),
                  polygon_zone=np.array([1]), names=("c", "p"))
    uav_ids = np.array([1, 2, 3])
    lazy = Recorder(uav_ids, truth_ids, zone_test=lambda p: contains(zones, p),
                    emitter_truth=lambda ts: np.stack([traj.positions_at(t)[:n_e] for t in ts]))
    eager = Recorder(uav_ids, truth_ids)
    rng = np.random.default_rng(5)
    times = [0.0, 1.0, 1.0, 2.5, 7.0, 199.0, 230.0]  # 1.0 twice: the second replaces the first
    for t in times:
        pos = rng.uniform(-6000, 10000, (3, 2))
        pos[0] = [7500.0, 0.0] if t == 2.5 else pos[0]  # inside the polygon
        vel, head, asg = rng.normal(0, 30, (3, 2)), rng.uniform(-3, 3, 3), np.array([0, -1, 1])
        eager.sample(t, pos, vel, head, asg, contains(zones, pos), traj.positions_at(t)[:n_e])
        lazy.sample(t, pos, vel, head, asg, None, None)
    a, b = eager.finish(), lazy.finish()
    for table in ("uavs", "emitters"):
        ta, tb = getattr(a, table), getattr(b, table)
        assert ta.keys() == tb.keys()
        for k in ta:
            assert ta[k].dtype == tb[k].dtype and np.array_equal(ta[k], tb[k]), (table, k)
    assert len(a.uavs["t"]) == 3 * (len(times) - 1) and len(a.emitters["t"]) == n_e * 6
    assert a.uavs["in_zone"].sum() >= 1


def test_recorder_uav_rows_are_the_arrays_given() -> None:
    """The recorder keeps each sample's arrays and stacks them at finish(): the columns are
    the values given, sample by sample (a replaced sample dropped, a scalar heading and
    in-zone flag broadcast as the per-sample rows did)."""
    from hmpc.io.recorder import Recorder

    rng = np.random.default_rng(6)
    uav_ids = np.array([4, 7, 9])
    rec = Recorder(uav_ids, np.arange(0))
    kept = []
    for k, t in enumerate([0.0, 2.0, 2.0, 3.5, 9.0]):
        pos, vel = rng.normal(0, 1e4, (3, 2)), rng.normal(0, 30, (3, 2))
        head = np.float64(0.25) if k == 3 else rng.uniform(-3, 3, 3)
        asg, zone = rng.integers(-1, 3, 3), (rng.uniform(size=3) < 0.5 if k != 4 else True)
        rec.sample(t, pos, vel, head, asg, zone, np.zeros((0, 2)))  # type: ignore[arg-type]
        if k != 1:
            kept.append((t, pos, vel, np.broadcast_to(head, 3), asg, np.broadcast_to(zone, 3)))
    u = rec.finish().uavs
    assert len(u["t"]) == 3 * len(kept)
    assert np.array_equal(u["t"], np.repeat([r[0] for r in kept], 3))
    assert np.array_equal(u["uav"], np.tile(uav_ids, len(kept)))
    assert np.array_equal(u["x"], np.concatenate([r[1][:, 0] for r in kept]))
    assert np.array_equal(u["y"], np.concatenate([r[1][:, 1] for r in kept]))
    assert np.array_equal(u["vx"], np.concatenate([r[2][:, 0] for r in kept]))
    assert np.array_equal(u["vy"], np.concatenate([r[2][:, 1] for r in kept]))
    assert np.array_equal(u["heading"], np.concatenate([r[3] for r in kept]))
    assert np.array_equal(u["assigned_emitter"], np.concatenate([r[4] for r in kept]))
    assert np.array_equal(u["in_zone"], np.concatenate([r[5] for r in kept]))
    assert u["uav"].dtype == np.int64 and u["in_zone"].dtype == bool
    assert len(Recorder(uav_ids, np.arange(0)).finish().uavs["t"]) == 0


def test_truth_positions_over_is_positions_at_bit_for_bit() -> None:
    from hmpc.config.load import load_scenario
    from hmpc.sim.truth import build_truth

    truth = build_truth(load_scenario("manoeuvring-emitters").with_overrides(duration_s=120))
    ts = np.array([0.0, 0.5, 33.3, 119.9])
    got = truth.positions_over(ts)
    ref = np.stack([truth.trajectories.positions_at(t) for t in ts])
    assert got.shape == ref.shape and np.array_equal(got, ref)


def test_coordinated_turn_on_floats_is_the_array_path_bit_for_bit() -> None:
    """Eq. (5.1) for one state of up to 16 UAVs runs on Python floats (dynamics._turn_floats):
    the same bits as the array arithmetic, straight legs, tiny and hard turns included."""
    from hmpc.world import dynamics

    rng = np.random.default_rng(11)
    for trial in range(3000):
        n = int(rng.integers(1, 17))
        p, v = rng.normal(0, 2e4, (n, 2)), rng.normal(0, 30, (n, 2))
        if trial % 3 == 0:
            om = np.full(n, rng.choice([0.0, 1e-12, -1e-9, 5 / 30, -5 / 30]))
        else:
            om = rng.normal(0, 0.1, n)
        t = float(rng.choice([0.0, 1e-6, 0.5, 3.0, 21.0, rng.uniform(0, 300)]))
        wt = om * np.asarray(t)
        s, c = dynamics.turn_coefficients(wt)
        ref_p = np.stack([p[:, 0] + t * (s * v[:, 0] - c * v[:, 1]),
                          p[:, 1] + t * (c * v[:, 0] + s * v[:, 1])], axis=-1)
        ref_v = np.stack([np.cos(wt) * v[:, 0] - np.sin(wt) * v[:, 1],
                          np.sin(wt) * v[:, 0] + np.cos(wt) * v[:, 1]], axis=-1)
        got_p, got_v = dynamics._turn(p, v, om, t)
        assert np.array_equal(got_p, ref_p) and np.array_equal(got_v, ref_v), trial
    empty = dynamics._turn(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), 3.0)
    assert empty[0].shape == empty[1].shape == (0, 2)
    # 17 UAVs, or per-UAV times, take the array path: the same function either way
    p, v, om = rng.normal(0, 1e4, (17, 2)), rng.normal(0, 30, (17, 2)), rng.normal(0, 0.1, 17)
    a = dynamics._turn(p, v, om, 2.5)
    b = dynamics._turn(p[:16], v[:16], om[:16], 2.5)
    assert np.array_equal(a[0][:16], b[0]) and np.array_equal(a[1][:16], b[1])
