"""Stand-off goals (issue 34, item 1): an emitter inside a zone keeps its pair, which the
planner sends to two observation points outside the zones, about 90 degrees apart at the
emitter (hmpc.planning.standoff)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import hmpc
from hmpc.core.geometry import Zones, contains, segments_intersect
from hmpc.planning.params import PathParams
from hmpc.planning.planner import get_shortest_path, make_plan
from hmpc.planning.standoff import (
    RANGE_SLACK_M,
    RAY_TOL_M,
    Standoff,
    observation_points,
    pair_points,
)

SAM = Zones(circles=np.array([[22000.0, 28000.0, 6000.0]]), circle_zone=np.array([0]),
            names=("SAM",))
CENTRE = np.array([22000.0, 28000.0])
STANDOFF = Standoff(margin_m=10.0, clearance_m=180.0, min_range_m=500.0, max_range_m=40000.0)


def test_points_of_a_centred_target_ring_the_zone_at_the_keep_out_distance() -> None:
    """Target at the centre of a 6 km circle: every ray's point lies at 6000 + 190 m (the
    margin and the clearance), to the bisection's tolerance, on the free side."""
    pts, ang = observation_points(CENTRE, SAM, STANDOFF)
    assert len(pts) == STANDOFF.n_directions
    r = np.hypot(*(pts - CENTRE).T)
    assert np.all(r >= 6190.0) and np.all(r <= 6190.0 + RAY_TOL_M)
    assert not contains(SAM, pts, STANDOFF.keep_out_m).any()
    assert np.allclose(np.arctan2(*(pts - CENTRE).T[::-1]) % (2 * math.pi), ang)


def test_points_keep_the_minimum_range_and_the_near_side() -> None:
    """A target 80 m inside the zone's edge: the rays through the zone end ~12 km away, on
    its far side, and are dropped (RANGE_SLACK_M); the near side's points keep at least
    the minimum range from the target."""
    edge = CENTRE + np.array([0.0, -5920.0])
    pts, _ = observation_points(edge, SAM, STANDOFF)
    r = np.hypot(*(pts - edge).T)
    assert len(pts) >= 8
    assert r.min() >= STANDOFF.min_range_m - 1e-9 * STANDOFF.min_range_m  # to rounding
    assert r.max() <= r.min() + max(RANGE_SLACK_M, 0.5 * r.min())
    assert np.all(pts[:, 1] < CENTRE[1] - 5000.0)  # all south of the zone: the near side
    assert not contains(SAM, pts, STANDOFF.keep_out_m).any()


def _sep_deg(a: float, b: float) -> float:
    return math.degrees(abs((a - b + math.pi) % (2 * math.pi) - math.pi))


def test_a_pair_takes_points_about_90_degrees_apart() -> None:
    """Both UAVs nearest the points near 0 rad: the pair takes points 60-120 deg apart
    (to rounding), the admissible pair with the least longer path (brute force)."""
    ang = np.radians(np.arange(0, 360, 15.0))
    lengths = np.vstack([np.abs(ang - 0.2), np.abs(ang - 0.4)]) * 1e4
    a, b = pair_points(lengths, ang)
    tol = 1e-9
    assert 60.0 - tol <= _sep_deg(ang[a], ang[b]) <= 120.0 + tol
    best = min(max(lengths[0, i], lengths[1, j]) for i in range(len(ang))
               for j in range(len(ang))
               if i != j and 60.0 - tol <= _sep_deg(ang[i], ang[j]) <= 120.0 + tol)
    assert max(lengths[0, a], lengths[1, b]) == pytest.approx(best)
    assert pair_points(lengths[:1], ang) == [int(np.argmin(lengths[0]))]


@pytest.mark.parametrize("name", ["heuristic", "rollout", "exact"])
def test_every_planner_keeps_the_pair_of_an_emitter_inside_its_zone(name: str) -> None:
    """Without stand-off (the thesis) no path reaches the target and both UAVs stay
    unassigned (the exact planner: both to the one nearest reachable point); with it both
    are assigned, each path ends on its observation point outside the inflated zone, cuts
    no zone, and the two points are 60-120 deg apart at the target."""
    uavs = np.array([[10000.0, 5000.0], [14000.0, 5000.0]])
    sp = get_shortest_path(name, PathParams())
    fb = get_shortest_path("exact", PathParams())
    plain = make_plan(0.0, uavs, CENTRE[None], SAM, sp, fallback=fb)
    if name != "exact":
        assert plain.assignment.tolist() == [-1, -1]
    else:  # the exact planner plans to the nearest reachable point: one point for both
        ends = [p[-1] for p in plain.paths if p is not None]
        assert len(ends) == 2 and np.allclose(ends[0], ends[1], atol=1.0)
    plan = make_plan(0.0, uavs, CENTRE[None], SAM, sp, fallback=fb, standoff=STANDOFF)
    assert plan.assignment.tolist() == [0, 0]
    assert plan.goals is not None
    assert not contains(SAM, plan.goals, STANDOFF.keep_out_m).any()
    for i, path in enumerate(plan.paths):
        assert path is not None
        assert np.allclose(path[-1], plan.goals[i], atol=1e-6)
        assert not segments_intersect(SAM, path[:-1], path[1:]).any()
        assert plan.lengths[i, 0] == pytest.approx(np.hypot(*np.diff(path, axis=0).T).sum())
    d = plan.goals - CENTRE
    a = np.arctan2(d[:, 1], d[:, 0])
    sep = math.degrees(abs((a[0] - a[1] + math.pi) % (2 * math.pi) - math.pi))
    assert 60.0 - 1e-9 <= sep <= 120.0 + 1e-9


def test_targets_outside_the_keep_out_are_planned_as_the_thesis_does() -> None:
    """A target clear of every zone by more than margin + clearance: the same plan with and
    without stand-off, and no goals."""
    uavs = np.array([[10000.0, 5000.0], [14000.0, 5000.0]])
    free = np.array([[40000.0, 10000.0]])
    sp = get_shortest_path("heuristic", PathParams())
    a = make_plan(0.0, uavs, free, SAM, sp)
    b = make_plan(0.0, uavs, free, SAM, sp, standoff=STANDOFF)
    assert b.goals is None
    assert np.array_equal(a.assignment, b.assignment) and np.array_equal(a.legs, b.legs)


@pytest.mark.slow
def test_defended_emitter_is_observed_from_outside_and_localized() -> None:
    """The built-in: a radar at the centre of its 6 km zone.  The pair stays assigned,
    holds outside the zone (0 intrusions, never nearer than the zone's radius), sees the
    emitter from directions 45-135 deg apart over the last 300 s, and localizes it.  The
    thesis's planner (standoff = "none") leaves the pair unassigned."""
    scn = hmpc.load_scenario("defended-emitter")
    res = hmpc.simulate(scn)
    s = res.summary()
    assert s["nfz_intrusions"] == 0 and s["trapped_uavs"] == []
    assert [u["final_assignment"] for u in s["uavs"]] == [1, 1]
    assert s["emitters"][0]["time_to_localize_s"] is not None
    u = res.recording.uavs
    late = u["t"] >= scn.duration_s - 300.0
    assert np.all(u["assigned_emitter"][u["t"] >= 60.0] == 1)
    ang, dist = {}, {}
    for uid in (1, 2):
        m = late & (u["uav"] == uid)
        ang[uid] = np.arctan2(u["y"][m] - CENTRE[1], u["x"][m] - CENTRE[0])
        dist[uid] = np.hypot(u["x"][m] - CENTRE[0], u["y"][m] - CENTRE[1])
    sep = np.degrees(np.abs((ang[1] - ang[2] + np.pi) % (2 * np.pi) - np.pi))
    assert 45.0 <= sep.mean() <= 135.0
    assert all(d.min() > 6000.0 and d.mean() < 8000.0 for d in dist.values())
    thesis = hmpc.simulate(scn.with_overrides(**{"planner.standoff": "none"})).summary()
    assert [u["final_assignment"] for u in thesis["uavs"]] == [None, None]
