"""Emitters that manoeuvre (hmpc.world.manoeuvres) and the manoeuvring-emitters scenario."""

from __future__ import annotations

import numpy as np
import pytest

import hmpc
from hmpc.config.scenario import parse_scenario
from hmpc.config.world import Manoeuvre
from hmpc.core.schema import ScenarioError
from hmpc.world.emitters import simulate_trajectories
from hmpc.world.manoeuvres import nominal_accelerations, nominal_velocity, white_noise_equivalents


def test_turn_and_ramp_velocity() -> None:
    turn = Manoeuvre(kind="turn", start_s=10.0, duration_s=60.0, rate_deg_s=-1.5)
    stop = Manoeuvre(kind="velocity", start_s=100.0, duration_s=20.0, vx=0.0, vy=0.0)
    go = Manoeuvre(kind="velocity", start_s=200.0, duration_s=10.0, vx=-8.0, vy=0.0)
    t = np.array([0.0, 10.0, 40.0, 70.0, 90.0, 110.0, 150.0, 205.0, 300.0])
    v = nominal_velocity([0.0, 5.0], [turn, stop, go], t)
    np.testing.assert_allclose(v[0], [0, 5]) and np.testing.assert_allclose(v[1], [0, 5])
    # Half the turn: -45 deg at constant speed; the whole turn: north -> east.
    np.testing.assert_allclose(v[2], 5 * np.array([np.sin(np.pi / 4), np.cos(np.pi / 4)]),
                               atol=1e-12)
    np.testing.assert_allclose(v[3:5], [[5, 0], [5, 0]], atol=1e-12)
    np.testing.assert_allclose(v[5], [2.5, 0], atol=1e-12)  # half-way through the stop
    np.testing.assert_allclose(v[6], [0, 0], atol=1e-12)
    np.testing.assert_allclose(v[7:], [[-4, 0], [-8, 0]], atol=1e-12)
    assert np.allclose(np.hypot(*nominal_velocity([0, 5], [turn], np.linspace(0, 80, 81)).T), 5)


def test_white_noise_equivalents_match_the_velocity_change() -> None:
    """``q = |dv|^2 / (2 d)``: a 90 deg turn at 5 m/s (|dv|^2 = 50) over 60 s, a stop from
    (5, 0) over 20 s, a go to (-8, 0) over 30 s."""
    turn = Manoeuvre(kind="turn", start_s=10.0, duration_s=60.0, rate_deg_s=-1.5)
    stop = Manoeuvre(kind="velocity", start_s=100.0, duration_s=20.0, vx=0.0, vy=0.0)
    go = Manoeuvre(kind="velocity", start_s=200.0, duration_s=30.0, vx=-8.0, vy=0.0)
    got = white_noise_equivalents([0.0, 5.0], [turn, stop, go])
    np.testing.assert_allclose(got, [(10.0, 70.0, 50.0 / 120.0), (100.0, 120.0, 25.0 / 40.0),
                                     (200.0, 230.0, 64.0 / 60.0)], rtol=1e-12)


def test_noise_free_truth_follows_the_nominal_velocity_at_grid_times() -> None:
    ms = [Manoeuvre(kind="turn", start_s=5.0, duration_s=30.0, rate_deg_s=3.0),
          Manoeuvre(kind="velocity", start_s=50.0, duration_s=4.0, vx=0.0, vy=0.0)]
    traj = simulate_trajectories([[0.0, 0.0]], [[10.0, 0.0]], [0.0], 100.0, 1.0,
                                 [np.random.default_rng(0)],
                                 nominal=[lambda t0, dt, n: nominal_accelerations(
                                     [10.0, 0.0], ms, t0, dt, n)])
    want = nominal_velocity([10.0, 0.0], ms, traj.times)
    np.testing.assert_allclose(traj.velocities[0], want, atol=1e-9)
    # Stopped from 54 s on: the position no longer changes.
    pos, _ = traj.state(np.array([[60.0, 99.0]]))
    np.testing.assert_allclose(pos[0, 0], pos[0, 1], atol=1e-9)
    # A quarter turn at 10 m/s: radius r = 10 / (3 deg/s) = 191 m, so y gains r (the chord
    # polygon of 1 s steps, 3 deg each, is within (1 - cos 1.5 deg) ~ 3e-4 of the arc).
    assert traj.positions[0, 35, 1] == pytest.approx(10 / np.radians(3.0), rel=1e-3)


def test_manoeuvres_validated() -> None:
    base = {"uavs": [{"id": 1, "x": 0, "y": 0}], "emitters": [{"id": 1, "x": 9e3, "y": 9e3}]}

    def with_m(ms: list[dict[str, object]]) -> object:
        data = {**base, "emitters": [{"id": 1, "x": 9e3, "y": 9e3, "manoeuvres": ms}]}
        return parse_scenario(data)

    with pytest.raises(ScenarioError, match="before manoeuvre 0 ends"):
        with_m([{"kind": "turn", "start_s": 0, "duration_s": 20, "rate_deg_s": 1},
                {"kind": "velocity", "start_s": 10, "duration_s": 5}])
    with pytest.raises(ScenarioError, match="non-zero rate_deg_s"):
        with_m([{"kind": "turn", "start_s": 0, "duration_s": 20}])
    with pytest.raises(ScenarioError, match="duration_s"):
        with_m([{"kind": "velocity", "start_s": 0, "duration_s": 0}])
    with pytest.raises(ScenarioError, match="finite"):
        with_m([{"kind": "velocity", "start_s": 0, "duration_s": 1, "vx": float("nan")}])


@pytest.mark.slow
def test_imm_follows_the_manoeuvres_a_quiet_kalman_filter_loses() -> None:
    """manoeuvring-emitters: the quiet Kalman filter (0.01 m/s^2, the emitters' own noise)
    is inconsistent after the manoeuvres (mean NEES far above 2) and far off the bound over
    the last 300 s; the IMM stays consistent (mean NEES near 2) and closer to the bound.
    No UAV enters the zone and both emitters are localized in either case."""
    scn = hmpc.load_scenario("manoeuvring-emitters")
    out = {}
    for label, ov in (("imm", {}), ("quiet", {"tracker.model": "kalman",
                                              "tracker.accel_sigma": 0.01})):
        s = hmpc.simulate(scn.with_overrides(**ov)).summary()
        assert s["nfz_intrusions"] == 0
        e = s["emitters"]
        assert all(x["time_to_localize_s"] is not None for x in e)
        out[label] = (max(x["nees_mean"] for x in e),
                      max(x["rms_error_last_300s_m"] / x["pcrlb_rms_last_300s_m"] for x in e))
    assert out["quiet"][0] > 5 and out["imm"][0] < 3, out
    assert out["quiet"][1] > 2 * out["imm"][1], out
