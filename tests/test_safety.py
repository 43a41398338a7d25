"""The no-fly-zone guarantee: loiter terminal set, recursive feasibility, starts, fallbacks."""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import Point
from shapely.ops import unary_union

from hmpc.config.scenario import parse_scenario
from hmpc.control.fixed_wing import LookaheadParams, admissible_options
from hmpc.control.one_step import ControllerParams, TargetPrediction, decide
from hmpc.control.safety import narrow_passages
from hmpc.control.terminal import (
    LoiterSet,
    chord_sagitta,
    circle_curve_clear,
    loiter_accelerations,
    loiter_centres,
)
from hmpc.core.geometry import contains, distance_to_zones, make_zones
from hmpc.core.schema import ScenarioError
from hmpc.sensors.es.model import SensorModel
from hmpc.sim.simulation import RunResult, simulate
from hmpc.world.dynamics import (
    FIXED_WING_ACCELERATIONS,
    LOOKAHEAD_ACCELERATIONS,
    FixedWingDynamics,
    IdealizedDynamics,
    UavState,
    coordinated_turn,
)

V, T, A_MAX, MARGIN = 30.0, 3.0, 5.0, 10.0
R_TURN = V**2 / A_MAX  # 180 m
LOITER = LoiterSet(loiter_accelerations(LOOKAHEAD_ACCELERATIONS), chord_time=1.0)
SAFE = LookaheadParams("dfs", 7, LOOKAHEAD_ACCELERATIONS, LOITER)
LITERAL = LookaheadParams("dfs", 7, LOOKAHEAD_ACCELERATIONS, None)

# A notch where two overlapping circles meet; the myopic fixed-wing UAV, lured by an
# emitter beyond it, is led into it step by step by Algorithm 5.1 as written.
NOTCH: dict[str, Any] = {
    "name": "notch", "duration_s": 600, "seed": 14,
    "dynamics": {"model": "fixed-wing"}, "controller": {"name": "myopic"},
    "uavs": [{"id": 1, "x": 10586.0, "y": 9664.6, "heading_deg": -179.57}],
    "emitters": [{"id": 1, "x": -3467.8, "y": 2240.5}],
    "no_fly_zones": [{"name": "Z", "circles": [{"x": 0, "y": 0, "radius": 3804.9},
                                               {"x": -3363.9, "y": 6367.8, "radius": 3804.9}]}],
}


def _notch(terminal: str) -> dict[str, Any]:
    d: dict[str, Any] = {**NOTCH, "dynamics": {"model": "fixed-wing", "terminal": terminal}}
    return d


@cache
def _notch_run(terminal: str) -> RunResult:
    return simulate(parse_scenario(_notch(terminal)))


def _positions(res: RunResult) -> np.ndarray:
    u = res.recording.uavs
    return np.stack([np.asarray(u["x"]), np.asarray(u["y"])], axis=-1)


# -- the terminal set ------------------------------------------------------------------------
def test_loiter_centre_is_on_the_turning_side_at_the_turn_radius() -> None:
    pos, vel = np.array([100.0, 50.0]), np.array([0.0, V])  # heading north
    c_left, r = loiter_centres(pos, vel, 5.0)
    np.testing.assert_allclose(c_left, [100.0 - R_TURN, 50.0])
    assert r == pytest.approx(R_TURN)
    c_right, _ = loiter_centres(pos, vel, -5.0)
    np.testing.assert_allclose(c_right, [100.0 + R_TURN, 50.0])
    # and equation 5.1 flies round exactly that circle
    p, _ = coordinated_turn(pos, vel, 5.0, np.linspace(0, 2 * np.pi * R_TURN / V, 50))
    np.testing.assert_allclose(np.linalg.norm(p - c_left, axis=-1), R_TURN, atol=1e-6)


def test_circle_curve_test_matches_shapely() -> None:
    """Exact for the curve: compared with shapely's distance from a fine ring to the zones."""
    rng = np.random.default_rng(3)
    zones = make_zones([("Z", [(0.0, 0.0, 400.0), (500.0, 200.0, 250.0)],
                         [[(-900, -900), (-300, -900), (-300, -600), (-600, -600),
                           (-600, -300), (-900, -300)], [(800, -700), (830, -700), (815, -660)]])])
    shape = unary_union([Point(0, 0).buffer(400, 128), Point(500, 200).buffer(250, 128),
                         shapely.Polygon([(-900, -900), (-300, -900), (-300, -600), (-600, -600),
                                          (-600, -300), (-900, -300)]),
                         shapely.Polygon([(800, -700), (830, -700), (815, -660)])])
    centres = rng.uniform(-1400, 1400, size=(200, 2))
    radii = rng.uniform(50, 400, size=200)
    margin = 10.0
    ours = circle_curve_clear(zones, centres, radii, margin)
    decided = 0
    for c, r, ok in zip(centres, radii, ours, strict=True):
        d = Point(*c).buffer(r, 128).exterior.distance(shape)
        if abs(d - margin) < 2.0:  # polygonal approximation of the circles: skip near ties
            continue
        decided += 1
        assert ok == (d > margin), (c, r, d)
    assert decided > 150 and 0 < ours.sum() < len(ours)
    # a zone wholly inside the loiter loop is clear; a loop wholly inside a zone is not
    assert circle_curve_clear(zones, np.array([[815.0, -680.0]]), np.array([150.0]), 10.0)[0]
    assert not circle_curve_clear(zones, np.array([[0.0, 0.0]]), np.array([100.0]), 10.0)[0]


def test_chord_sagitta_of_a_one_second_hard_turn() -> None:
    # R (1 - cos(v t / 2R)) at R = 180 m, 30 m/s, 1 s: 0.625 m
    assert chord_sagitta(R_TURN, V, 1.0) == pytest.approx(180 * (1 - np.cos(30 / 360)))
    assert 0.62 < chord_sagitta(R_TURN, V, 1.0) < 0.63


# -- recursive feasibility -------------------------------------------------------------------
notch_fields = st.tuples(
    st.floats(800, 3000),  # radius
    st.floats(1.3, 1.97),  # centre separation / radius: shallow to very sharp notches
    st.floats(0, 2 * np.pi),  # direction of the second circle
    st.floats(-1500, 1500),  # UAV offset along the notch's mouth, m
    st.floats(15, 1500),  # UAV distance outside the zone, m
    st.floats(-np.pi, np.pi),  # heading
)


@pytest.mark.slow
@settings(max_examples=80, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(case=notch_fields)
def test_an_admissible_step_always_leaves_the_next_tick_an_admissible_step(case) -> None:
    """The shifted-plan argument: whichever admissible first step the controller takes, the
    state it reaches has an admissible first step again (so none ever runs out)."""
    r, sep, ang, along, out, heading = case
    c2 = sep * r * np.array([np.cos(ang), np.sin(ang)])
    zones = make_zones([("Z", [(0.0, 0.0, r), (c2[0], c2[1], r)], [])])
    # a start above the notch (where the circles' boundaries meet), ``out`` m outside
    mid, normal = c2 / 2, np.array([-np.sin(ang), np.cos(ang)])
    h = np.sqrt(max(r**2 - (sep * r / 2) ** 2, 0.0))
    guess = mid + normal * (h + out) + along * c2 / np.linalg.norm(c2)
    if contains(zones, guess, MARGIN + 1.0):
        return
    dyn = FixedWingDynamics(np.array([V]), FIXED_WING_ACCELERATIONS, T)
    state = UavState(pos=guess[None], heading=np.array([heading]), speed=np.array([V]),
                     accel=np.zeros(1))
    q, v, ok = admissible_options(state, dyn, zones, MARGIN, SAFE)
    for j in np.flatnonzero(ok[0]):
        nxt = UavState(pos=q[0, j][None], heading=np.arctan2(v[0, j, 1:], v[0, j, :1]),
                       speed=np.array([V]), accel=np.zeros(1))
        assert admissible_options(nxt, dyn, zones, MARGIN, SAFE)[2].any(), (case, j)


def _oracle_exists(shape: Any, pos: np.ndarray, vel: np.ndarray, depth: int) -> bool:
    """Independent check: some sequence of (0, +5, -5) for ``depth`` updates followed by a
    hard-turn loiter circle stays out of the zones (shapely, arcs sampled every 0.25 s)."""
    times = np.linspace(0.0, T, 13)[1:]
    for a in (5.0, -5.0, 0.0):
        pts, _ = coordinated_turn(pos, vel, a, times)
        if shapely.contains_xy(shape, pts[:, 0], pts[:, 1]).any():
            continue
        p1, v1 = coordinated_turn(pos, vel, a, T)
        if depth > 1:
            if _oracle_exists(shape, p1, v1, depth - 1):
                return True
            continue
        for la in (5.0, -5.0):
            ring, _ = coordinated_turn(p1, v1, la, np.linspace(0, 2 * np.pi * R_TURN / V,
                                                                721))
            if not shapely.contains_xy(shape, ring[:, 0], ring[:, 1]).any():
                return True
    return False


@pytest.mark.slow
def test_notch_every_tick_state_has_a_zone_free_infinite_continuation() -> None:
    """Algorithm 5.1 as written flies into the notch and through the zone; with the loiter
    terminal set the UAV keeps out, and from every state it reaches at a controller tick an
    independent search finds a continuation that never enters the zone."""
    literal = _notch_run("none")
    zones = literal.scenario.zones()
    depth = float(-distance_to_zones(zones, _positions(literal)).min())
    assert contains(zones, _positions(literal)).sum() > 10 and depth > 100.0  # ~200 m deep
    res = _notch_run("loiter")
    pos = _positions(res)
    assert not contains(zones, pos).any()
    assert distance_to_zones(zones, pos).min() >= MARGIN - 0.63 - 1e-6  # margin - sagitta
    u = res.recording.uavs
    t = np.asarray(u["t"])
    tick = np.isclose(np.mod(t, T), 0.0) | np.isclose(np.mod(t, T), T)
    vel = np.stack([np.asarray(u["vx"]), np.asarray(u["vy"])], axis=-1)
    shape = unary_union([Point(c[0], c[1]).buffer(c[2], 256) for c in zones.circles])
    near = tick & (distance_to_zones(zones, pos) < 7 * V * T + 2 * R_TURN)
    assert near.sum() > 20  # the UAV does spend time by the notch
    for i in np.flatnonzero(near):
        assert _oracle_exists(shape, pos[i], vel[i], 6), t[i]


# -- idealized UAVs --------------------------------------------------------------------------
def _idealized_decide(pos, heading_deg: float, allow_stop: bool) -> Any:
    zones = make_zones([("Z", [(0.0, 0.0, 1000.0)], [])])
    state = UavState(pos=np.atleast_2d(np.asarray(pos, float)),
                     heading=np.deg2rad([heading_deg]), speed=np.array([V]))
    dyn = IdealizedDynamics(np.array([V]), np.deg2rad(5.0), allow_stop)
    params = ControllerParams(horizon=2.5, k_lambda=1e-3, k_d=0.001, k_v=3.6,
                              min_range=2000.0, nfz_margin=MARGIN, guided=False)
    targets = TargetPrediction(pos=np.array([[-3000.0, 0.0]]),
                               pos_cov=np.diag([1e6, 1e6])[None])
    d = decide(state, dyn.options(state), targets, np.array([-1]), np.full((1, 2, 2), np.nan),
               np.array([V]), zones, SensorModel(40000.0, np.deg2rad(5.0), 0.2), params)
    return d, zones, state


@pytest.mark.parametrize("allow_stop", [True, False])
def test_idealized_uav_with_no_admissible_option_stops(allow_stop: bool) -> None:
    """On the boundary (inside the 10 m margin) every segment enters the inflated zone: the
    UAV stops instead of flying option 0 straight across the zone (~2 km deep here)."""
    d, zones, state = _idealized_decide([1000.0, 0.0], 180.0, allow_stop)
    assert d.speed[0] == 0.0 and d.choice[0] == -1
    assert d.heading[0] == state.heading[0]


def test_idealized_uav_just_outside_the_margin_turns_away() -> None:
    d, zones, state = _idealized_decide([1012.0, 0.0], 180.0, False)
    end = state.pos + 2.5 * d.speed[:, None] * np.stack([np.cos(d.heading),
                                                        np.sin(d.heading)], -1)
    assert d.speed[0] == V and not contains(zones, end, MARGIN).any()


def test_idealized_check_covers_the_longest_flight_between_ticks(minimal) -> None:
    """With ticks 10 s apart but a 2.5 s horizon the segment checked is still 10 s long."""
    minimal.update(duration_s=400.0, controller={"max_interval_s": 10.0, "name": "myopic"},
                   uavs=[{"id": 1, "x": 5000.0, "y": 11000.0, "heading_deg": 90.0}])
    res = simulate(parse_scenario(minimal))
    pos = _positions(res)
    assert distance_to_zones(res.scenario.zones(), pos).min() >= MARGIN - 1e-6


# -- starts ---------------------------------------------------------------------------------
def _fixed_wing(minimal, x: float, y: float, heading: float, **dyn: Any) -> dict[str, Any]:
    minimal.update(dynamics={"model": "fixed-wing", **dyn},
                   uavs=[{"id": 7, "x": x, "y": y, "heading_deg": heading}])
    return minimal


def test_fixed_wing_start_that_cannot_turn_away_is_rejected(minimal) -> None:
    # 100 m south of the 2 km circle at (5000, 15000), heading at it: radius 180 m
    with pytest.raises(ScenarioError) as err:
        parse_scenario(_fixed_wing(minimal, 5000.0, 12900.0, 90.0))
    msg = str(err.value)
    assert "uavs[0] (id 7)" in msg and "'Z'" in msg and "180 m radius" in msg
    # the same spot heading away, or 600 m out heading at it, is fine
    parse_scenario(_fixed_wing(json_copy(minimal), 5000.0, 12900.0, -90.0))
    parse_scenario(_fixed_wing(json_copy(minimal), 5000.0, 12400.0, 90.0))


def json_copy(d: dict[str, Any]) -> dict[str, Any]:
    import json

    return json.loads(json.dumps(d))


def test_start_inside_the_margin_or_on_a_vertex_is_rejected(minimal) -> None:
    minimal["uavs"] = [{"id": 1, "x": 5000.0, "y": 12995.0}]  # 5 m outside, margin 10 m
    with pytest.raises(ScenarioError, match=r"uavs\[0\] \(id 1\): starts 5.0 m from no-fly "
                                            r"zone 'Z', within its 10 m margin"):
        parse_scenario(minimal)
    minimal["no_fly_zones"] = [{"name": "P", "polygons": [[[0, 5000], [2000, 5000],
                                                          [2000, 7000], [0, 7000]]]}]
    minimal["uavs"] = [{"id": 1, "x": 2000.0, "y": 5000.0}]
    with pytest.raises(ScenarioError, match="starts on the boundary of no-fly zone 'P'"):
        parse_scenario(minimal)


# -- warnings --------------------------------------------------------------------------------
def test_narrow_passages_name_notches_and_gaps(minimal) -> None:
    minimal["dynamics"] = {"model": "fixed-wing"}
    minimal["uavs"] = [{"id": 1, "x": 0.0, "y": -5000.0}]
    minimal["no_fly_zones"] = [
        {"name": "twin", "circles": [{"x": 0, "y": 0, "radius": 1000},
                                     {"x": 1500, "y": 0, "radius": 1000}]},
        {"name": "A", "circles": [{"x": 10000, "y": 0, "radius": 1000}]},
        {"name": "B", "circles": [{"x": 12200, "y": 0, "radius": 1000}]},  # 200 m gap
        {"name": "far", "circles": [{"x": 30000, "y": 0, "radius": 1000}]},
    ]
    warnings = narrow_passages(parse_scenario(minimal))
    assert len(warnings) == 2
    assert "2 concavities of no-fly zone 'twin'" in warnings[1]
    assert "1 gap between no-fly zones 'A', 'B'" in warnings[0]
    assert all("360 m" in w for w in warnings) and not any("far" in w for w in warnings)
    minimal["dynamics"] = {"model": "idealized"}
    assert narrow_passages(parse_scenario(minimal)) == []
