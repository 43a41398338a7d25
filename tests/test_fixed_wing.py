"""Fixed-wing UAVs (chapter 5): equation 5.1, Algorithms 5.1 and 5.2, closed-loop invariants."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, find, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from hmpc.config.load import load_scenario
from hmpc.control.evaluation import OptionSet, evaluate_options
from hmpc.control.fixed_wing import LookaheadParams, admissible_options, decide_fixed_wing
from hmpc.control.lookahead import can_avoid
from hmpc.control.one_step import ControllerParams, TargetPrediction
from hmpc.core.geometry import Zones, contains, distance_to_zones, make_zones
from hmpc.metrics.metrics import pair_geometry
from hmpc.sensors.es.model import SensorModel
from hmpc.sim.simulation import RunResult, simulate
from hmpc.world.dynamics import (
    FIXED_WING_ACCELERATIONS,
    LOOKAHEAD_ACCELERATIONS,
    FixedWingDynamics,
    UavState,
    coordinated_turn,
    heading_of,
)
from invariants import assert_no_zone_entry

V, T, A_MAX = 30.0, 3.0, 5.0
SENSOR = SensorModel(40000.0, np.deg2rad(5.0), 0.2)
PARAMS = ControllerParams(horizon=T, k_lambda=1e-3, k_d=0.001, k_v=3.6, min_range=2000.0,
                          nfz_margin=10.0, guided=True, range_cost_k=1e5)
NO_TARGETS = TargetPrediction(pos=np.zeros((0, 2)), pos_cov=np.zeros((0, 2, 2)))


def _look(variant: str = "dfs") -> LookaheadParams:
    return LookaheadParams(variant=variant, n_steps=7, subset=LOOKAHEAD_ACCELERATIONS)  # type: ignore[arg-type]


def _dyn(n: int = 1) -> FixedWingDynamics:
    return FixedWingDynamics(np.full(n, V), FIXED_WING_ACCELERATIONS, T)


def _state(pos, heading_deg) -> UavState:
    pos = np.atleast_2d(np.asarray(pos, float))
    h = np.deg2rad(np.atleast_1d(np.asarray(heading_deg, float)))
    return UavState(pos=pos, heading=h, speed=np.full(len(pos), V), accel=np.zeros(len(pos)))


# -- equation 5.1 ---------------------------------------------------------------------------
def test_coordinated_turn_matches_ode_and_circle() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        p0, h = rng.uniform(-1000, 1000, 2), rng.uniform(-np.pi, np.pi)
        a, dt = rng.uniform(-5, 5), rng.uniform(0.1, 40)
        v0 = V * np.array([np.cos(h), np.sin(h)])
        w = a / V

        def rhs(_t, s, w=w):
            return [s[2], s[3], -w * s[3], w * s[2]]

        sol = solve_ivp(rhs, (0, dt), [*p0, *v0], rtol=1e-11, atol=1e-9)
        p, v = coordinated_turn(p0, v0, a, dt)
        np.testing.assert_allclose(p, sol.y[:2, -1], atol=1e-5)
        np.testing.assert_allclose(v, sol.y[2:, -1], atol=1e-7)
        assert np.isclose(np.hypot(*v), V)
    # a 5 m/s^2 turn at 30 m/s has radius v^2/a = 180 m: half a turn ends 360 m to the left
    p, _ = coordinated_turn(np.zeros(2), np.array([V, 0.0]), 5.0, np.pi * V / 5.0)
    np.testing.assert_allclose(p, [0.0, 360.0], atol=1e-9)


def test_straight_line_limit_is_exact_and_continuous() -> None:
    p0, v0 = np.array([10.0, -5.0]), np.array([18.0, 24.0])
    p, v = coordinated_turn(p0, v0, 0.0, 3.0)
    np.testing.assert_array_equal(p, p0 + 3.0 * v0)
    np.testing.assert_array_equal(v, v0)
    for a in (1e-12, 1e-8, 1e-5):
        pa, _ = coordinated_turn(p0, v0, a, 3.0)
        # first-order deviation: (a / v) T^2 v / 2 sideways
        assert np.linalg.norm(pa - p) <= 0.6 * a * 9 + 1e-12


# -- Algorithm 5.1 --------------------------------------------------------------------------
def _literal_dfs(zones: Zones, pos, vel, depth: int, margin: float) -> bool:
    """Algorithm 5.1's RecursiveNoFlyZoneTest, written literally (the independent oracle)."""
    if depth == 0:
        return True
    for a in LOOKAHEAD_ACCELERATIONS:
        ok = True
        p_prev = pos
        for k in (1, 2, 3):
            p_k, _ = coordinated_turn(pos, vel, a, T * k / 3)
            from hmpc.core.geometry import segments_intersect

            if segments_intersect(zones, p_prev, p_k, margin):
                ok = False
                break
            p_prev = p_k
        if ok:
            p1, v1 = coordinated_turn(pos, vel, a, T)
            if _literal_dfs(zones, p1, v1, depth - 1, margin):
                return True
    return False


def test_vectorized_search_equals_literal_depth_first_search() -> None:
    rng = np.random.default_rng(1)
    zones = make_zones([("Z", [(0.0, 0.0, 800.0), (900.0, 300.0, 500.0)], [])])
    pos = rng.uniform(-1500, 1800, size=(150, 2))
    pos = pos[~contains(zones, pos, 10.0)]
    h = rng.uniform(-np.pi, np.pi, len(pos))
    vel = V * np.stack([np.cos(h), np.sin(h)], axis=-1)
    ours = can_avoid(zones, pos, vel, LOOKAHEAD_ACCELERATIONS, 6, T, 10.0, "dfs")
    oracle = np.array([_literal_dfs(zones, pos[i], vel[i], 6, 10.0) for i in range(len(pos))])
    np.testing.assert_array_equal(ours, oracle)
    assert 0 < ours.sum() < len(ours)  # both outcomes occur


def test_figure_5_1_straight_excluded_turns_allowed() -> None:
    """Heading north at a wide zone: far away everything is admissible; close enough only
    turns remain (figure 5.1: zero turn excluded, left and right allowed)."""
    zones = make_zones([("wall", [(0.0, 2000.0, 1500.0)], [])])
    far = admissible_options(_state([0, -2000], 90), _dyn(), zones, 10.0, _look())[2][0]
    assert far.all()
    # 240 m short of the zone: a U-turn (radius 180 m) after a straight 90 m no longer fits
    ok = admissible_options(_state([0, 260], 90), _dyn(), zones, 10.0, _look())[2][0]
    straight = FIXED_WING_ACCELERATIONS == 0
    assert not ok[straight].any()
    assert ok[FIXED_WING_ACCELERATIONS == 5.0].all() and ok[FIXED_WING_ACCELERATIONS == -5.0].all()
    # 100 m short: too late for anything, the state the look-ahead keeps UAVs out of
    late = admissible_options(_state([0, 400], 90), _dyn(), zones, 10.0, _look())[2][0]
    assert not late.any()


def _fly(zones: Zones, start, heading_deg: float, goal, variant: str, steps: int = 40) -> float:
    """Fly one UAV guided by a leg straight at ``goal`` (through the zones) with Algorithm 5.1
    of ``variant``; return the smallest signed distance to the zones sampled every 0.5 s."""
    dyn = _dyn()
    state = _state(start, heading_deg)
    worst = np.inf
    goal = np.asarray(goal, float)
    for _ in range(steps):
        legs = np.array([[state.pos[0], goal]])
        d = decide_fixed_wing(state, dyn, NO_TARGETS, np.array([-1]), legs, zones, SENSOR,
                              PARAMS, _look(variant))
        state = UavState(pos=state.pos, heading=state.heading, speed=state.speed, accel=d.accel)
        ts = np.arange(1, 7) * T / 6
        p, _ = coordinated_turn(state.pos[0], state.vel[0], d.accel[0], ts[:, None])
        worst = min(worst, float(np.min(distance_to_zones(zones, p))))
        p1, v1 = coordinated_turn(state.pos[0], state.vel[0], d.accel[0], T)
        state = UavState(pos=p1[None], heading=heading_of(v1)[None], speed=state.speed,
                         accel=d.accel)
    return worst


circle = st.tuples(st.floats(-2500, 2500), st.floats(1000, 5000), st.floats(250, 1500))
field = st.lists(circle, min_size=1, max_size=4)


def _zones_of(circles) -> Zones:
    return make_zones([("Z", [tuple(c) for c in circles], [])])


TURN_DIAMETER = 2 * V**2 / A_MAX  # 360 m


def _field_ok(circles) -> bool:
    """No gap narrower than a turn diameter (plus the margins) between two disjoint circles
    and no hairline overlap: the thesis's stated limit of Algorithm 5.1 (section 5.2: a
    concavity narrower than the turn can trap it; such zones are excluded by design)."""
    for i in range(len(circles)):
        for j in range(i + 1, len(circles)):
            (x1, y1, r1), (x2, y2, r2) = circles[i], circles[j]
            gap = np.hypot(x2 - x1, y2 - y1) - r1 - r2
            if -200.0 < gap < TURN_DIAMETER + 40.0:
                return False
    return True


def _start_ok(zones: Zones, start) -> bool:
    # outside every zone with room to turn: two turn diameters (2 * 360 m) of clearance
    return bool(distance_to_zones(zones, np.asarray(start, float)) > 2 * TURN_DIAMETER)


@pytest.mark.slow
@settings(max_examples=200, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(circles=field, x0=st.floats(-2000, 2000), heading=st.floats(0, 360),
       gx=st.floats(-3000, 3000))
def test_lookahead_never_enters_a_zone(circles, x0, heading, gx) -> None:
    zones = _zones_of(circles)
    start = (x0, -1000.0)
    assume(_field_ok(circles) and _start_ok(zones, start))
    assert _fly(zones, start, heading, (gx, 8000.0), "dfs") >= 0.0


@pytest.mark.slow
def test_without_lookahead_intrusions_are_found() -> None:
    """The same generator, look-ahead off: hypothesis finds a field the UAV flies into."""
    cases = st.tuples(field, st.floats(-2000, 2000), st.floats(0, 360), st.floats(-3000, 3000))

    def intrudes(case) -> bool:
        circles, x0, heading, gx = case
        zones = _zones_of(circles)
        start = (x0, -1000.0)
        return (_field_ok(circles) and _start_ok(zones, start)
                and _fly(zones, start, heading, (gx, 8000.0), "none") < 0.0)

    example = find(cases, intrudes, settings=settings(max_examples=300, deadline=None,
                                                      derandomize=True, database=None))
    circles, x0, heading, gx = example
    zones = _zones_of(circles)
    # and with the look-ahead the very same case stays clear
    assert _fly(zones, (x0, -1000.0), heading, (gx, 8000.0), "dfs") >= 0.0


# -- Algorithm 5.2 --------------------------------------------------------------------------
def test_algorithm_5_2_uses_extrapolated_then_chosen_states() -> None:
    """UAV 2's costs are evaluated with UAV 1 at its *chosen* state and itself at its
    zero-turn reference (Algorithm 5.2), not with UAV 1 at its current state."""
    state = _state([[0, 0], [3000, 500]], [80, 120])
    targets = TargetPrediction(pos=np.array([[2000.0, 12000.0]]),
                               pos_cov=np.diag([500.0**2, 3000.0**2])[None])
    legs = np.full((2, 2, 2), np.nan)
    dyn = _dyn(2)
    params = ControllerParams(T, 1.0, 0.001, 3.6, 500.0, 10.0, guided=False, range_cost_k=1e5)
    d = decide_fixed_wing(state, dyn, targets, np.array([-1, -1]), legs, Zones(), SENSOR,
                          params, _look(), extrapolate=True)
    q, v = dyn.option_states(state, T)
    ref, _ = coordinated_turn(state.pos, state.vel, 0.0, T)
    ref[0] = q[0, d.choice[0]]
    dev = np.broadcast_to(np.abs(FIXED_WING_ACCELERATIONS), (1, 11))
    opts = OptionSet(q=q[1:], v=v[1:], deviation=dev, admissible=np.ones((1, 11), bool))
    expected = evaluate_options(np.array([1]), opts, ref, targets, np.array([-1, -1]), legs,
                                dyn.cruise_speed, SENSOR, params)[0]
    np.testing.assert_allclose(d.cost[1], expected)
    held = decide_fixed_wing(state, dyn, targets, np.array([-1, -1]), legs, Zones(), SENSOR,
                             params, _look(), extrapolate=False)
    assert not np.allclose(held.cost[1], d.cost[1])


# -- closed loop on thesis-5.5 --------------------------------------------------------------
@cache
def run_55(planner: str) -> RunResult:
    return simulate(load_scenario("thesis-5.5").with_overrides(**{"planner.name": planner}))


@pytest.mark.slow
@pytest.mark.parametrize("planner", ["heuristic", "rollout"])
def test_thesis_55_invariants(planner: str) -> None:
    """On every recorded step: speed 30 m/s, heading rate at most a_max / v = 0.1667 rad/s,
    no sample inside a zone and no straight flight between samples crossing one."""
    res = run_55(planner)
    u = res.recording.uavs
    assert_no_zone_entry(res.scenario.zones(), u)
    for uid in np.unique(u["uav"]):
        sel = u["uav"] == uid
        t, vx, vy = u["t"][sel], u["vx"][sel], u["vy"][sel]
        np.testing.assert_allclose(np.hypot(vx, vy), V, rtol=1e-9)
        dh = np.abs(np.angle(np.exp(1j * np.diff(np.arctan2(vy, vx)))))
        dt = np.diff(t)
        assert np.all(dh <= A_MAX / V * dt + 1e-9)
        assert np.max(dh / dt) > 0.99 * A_MAX / V  # hard turns are used


@pytest.mark.slow
def test_thesis_55_terminal_geometry() -> None:
    """Section 5.5: over the last 10 minutes each pair keeps a mean subtended angle of
    90 +- 20 deg and a mean range within 25 % of R_min."""
    res = run_55("heuristic")
    scn = res.scenario
    r_min = scn.controller.min_range_m
    for e in scn.emitters:
        g = pair_geometry(res.recording, e.id)
        last = g.t >= scn.duration_s - 600.0
        assert last.sum() > 500
        angle = np.degrees(np.mean(g.angle[last]))
        rng = np.mean(g.ranges[last])
        assert 70.0 <= angle <= 110.0, (e.id, angle)
        assert abs(rng - r_min) <= 0.25 * r_min, (e.id, rng)
