"""The planner step on the thesis section 4.4.4 scenario and edge cases."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from shapely.geometry import LineString, Point
from shapely.ops import unary_union

from hmpc.config.planner import Planner as PlannerConfig
from hmpc.core.geometry import Zones, make_zones
from hmpc.planning.assignment_milp import assign_teams_milp
from hmpc.planning.heuristic import path_length, shortest_heuristic_path
from hmpc.planning.params import PathParams
from hmpc.planning.planner import (
    SHORTEST_PATHS,
    ExactShortestPath,
    HeuristicShortestPath,
    Plan,
    RolloutShortestPath,
    ShortestPathMatrix,
    build_planner,
    get_shortest_path,
    make_plan,
)

CIRCLES = [(13000.0, 17000.0, 5000.0), (20000.0, 17000.0, 5000.0), (8500.0, 28000.0, 4000.0)]
UAVS = np.array([(16000, 5000), (17000, 5000), (18000, 5000), (19000, 5000)], dtype=float)
TARGETS = np.array([(10000, 45000), (35000, 45000)], dtype=float)
# Thesis section 4.4.4, heuristic planner: path lengths of UAVs 1 to 4 (m).
THESIS_LENGTHS = [46288.0, 47772.0, 44115.0, 43445.0]


def zones() -> Zones:
    return make_zones([("NFZ1", CIRCLES[:2], []), ("NFZ2", CIRCLES[2:], [])])


def clear(path: np.ndarray) -> bool:
    shapes = unary_union([Point(cx, cy).buffer(r - 0.5, quad_segs=256) for cx, cy, r in CIRCLES])
    return not LineString(path).intersects(shapes)


def test_section_4_4_4_plan():
    plan = make_plan(0.0, UAVS, TARGETS, zones(), get_shortest_path("heuristic"))
    lengths = [path_length(p) for p in plan.paths if p is not None]
    print("\nSection 4.4.4 heuristic plan: targets", plan.assignment.tolist())
    print("  lengths (m):", [round(x) for x in lengths], "thesis:", THESIS_LENGTHS)
    # UAVs 1, 2 -> T1 and 3, 4 -> T2 (also the only reading under which the thesis's
    # rollout lengths are not below the true shortest distances).
    np.testing.assert_array_equal(plan.assignment, [0, 0, 1, 1])
    assert len(lengths) == 4
    for i, (path, thesis) in enumerate(zip(plan.paths, THESIS_LENGTHS, strict=True)):
        assert path is not None
        np.testing.assert_array_equal(path[0], UAVS[i])
        np.testing.assert_array_equal(path[-1], TARGETS[plan.assignment[i]])
        assert clear(path)
        length = path_length(path)
        assert length == pytest.approx(plan.lengths[i, plan.assignment[i]])
        assert abs(length - thesis) <= 0.05 * thesis or length < thesis
    assert plan.cost == pytest.approx(max(lengths[:2]) + max(lengths[2:]))


def test_plan_legs():
    plan = make_plan(60.0, UAVS, TARGETS, zones(), HeuristicShortestPath())
    assert isinstance(plan, Plan)
    assert plan.time == 60.0
    assert plan.legs.shape == (4, 2, 2)
    assert plan.lengths.shape == (4, 2)
    for i in range(4):
        leg = plan.leg(i)
        np.testing.assert_array_equal(leg[0], UAVS[i])
        assert np.hypot(*(leg[1] - leg[0])) == pytest.approx(2000.0)
        path = plan.paths[i]
        assert path is not None
        np.testing.assert_array_equal(leg, path[:2])


def test_plain_callable_gives_same_plan():
    def heuristic(start, target, z):
        return shortest_heuristic_path(start, target, z)

    assert not isinstance(heuristic, ShortestPathMatrix)
    assert isinstance(HeuristicShortestPath(), ShortestPathMatrix)
    a = make_plan(0.0, UAVS, TARGETS, zones(), heuristic)
    b = make_plan(0.0, UAVS, TARGETS, zones(), HeuristicShortestPath())
    np.testing.assert_array_equal(a.assignment, b.assignment)
    np.testing.assert_allclose(a.lengths, b.lengths)
    np.testing.assert_array_equal(a.legs, b.legs)


def test_unreachable_target_leaves_uavs_unassigned():
    # T2 inside a zone: nobody can reach it; a pair goes to T1, the others stay unassigned.
    z = make_zones(
        [("NFZ1", CIRCLES[:2], []), ("NFZ2", CIRCLES[2:], []), ("T2", [(35000, 45000, 3000)], [])]
    )
    t0 = time.perf_counter()
    plan = make_plan(0.0, UAVS, TARGETS, z, HeuristicShortestPath())
    assert time.perf_counter() - t0 < 1.0
    assert np.isinf(plan.lengths[:, 1]).all()
    assert sorted(plan.assignment.tolist()) == [-1, -1, 0, 0]
    for i in np.flatnonzero(plan.assignment < 0):
        assert plan.paths[i] is None
        assert np.isnan(plan.leg(i)).all()


def test_uav_at_target_gets_zero_length_leg():
    uavs = np.array([(10000.5, 45000.0), (12000.0, 45000.0)])
    plan = make_plan(0.0, uavs, TARGETS[:1], zones(), HeuristicShortestPath())
    np.testing.assert_array_equal(plan.assignment, [0, 0])
    np.testing.assert_array_equal(plan.leg(0), [uavs[0], uavs[0]])
    np.testing.assert_array_equal(plan.leg(1), [uavs[1], TARGETS[0]])


def test_excess_and_partial_teams():
    # 5 UAVs, 2 targets: two pairs, one spare. 3 UAVs, 2 targets: a pair and a single.
    uavs5 = np.vstack([UAVS, [(25000.0, 5000.0)]])
    plan = make_plan(0.0, uavs5, TARGETS, zones(), HeuristicShortestPath())
    assert sorted(np.bincount(plan.assignment[plan.assignment >= 0]).tolist()) == [2, 2]
    assert (plan.assignment == -1).sum() == 1
    plan3 = make_plan(0.0, UAVS[:3], TARGETS, zones(), HeuristicShortestPath())
    assert sorted(np.bincount(plan3.assignment).tolist()) == [1, 2]


def test_no_targets():
    plan = make_plan(0.0, UAVS, np.zeros((0, 2)), zones(), HeuristicShortestPath())
    np.testing.assert_array_equal(plan.assignment, [-1] * 4)
    assert plan.lengths.shape == (4, 0)
    assert np.isnan(plan.legs).all()
    assert plan.paths == (None,) * 4


def test_registry():
    assert "heuristic" in SHORTEST_PATHS
    sp = get_shortest_path("heuristic", PathParams(step=1000.0, margin=100.0))
    assert isinstance(sp, HeuristicShortestPath)
    assert sp.params.step == 1000.0 and sp.margin == 100.0
    path, length = sp(UAVS[0], TARGETS[0], zones())
    assert path is not None and math.isfinite(length)
    with pytest.raises(ValueError, match="known: exact, heuristic, rollout"):
        get_shortest_path("dijkstra")
    with pytest.raises(ValueError, match="bad parameters"):
        get_shortest_path("heuristic", stride=3.0)


def test_every_planner_on_section_4_4_4():
    """Rollout never longer than the heuristic; exact never longer than either; all clear."""
    z = zones()
    plans = {
        name: make_plan(0.0, UAVS, TARGETS, z, get_shortest_path(name))
        for name in ("heuristic", "rollout", "exact")
    }
    for plan in plans.values():
        np.testing.assert_array_equal(plan.assignment, [0, 0, 1, 1])
        for path in plan.paths:
            assert path is not None and clear(path)
    idx = (np.arange(4), [0, 0, 1, 1])
    h, r, e = (plans[n].lengths[idx] for n in ("heuristic", "rollout", "exact"))
    print("\nheuristic", h.round(), "rollout", r.round(), "exact", e.round())
    assert (r <= h).all() and (e <= r).all()
    assert (plans["exact"].lengths <= plans["rollout"].lengths + 1e-6).all()
    assert (plans["rollout"].lengths <= plans["heuristic"].lengths + 1e-6).all()


COMBINATIONS = [
    (name, variant, assignment)
    for name in ("heuristic", "rollout", "exact")
    for variant in (("best", "all", "assigned") if name == "rollout" else ("best",))
    for assignment in ("exhaustive", "milp")
]


@pytest.mark.parametrize(("name", "variant", "assignment"), COMBINATIONS)
def test_build_planner_every_combination(name, variant, assignment):
    cfg = PlannerConfig(name=name, rollout_variant=variant, assignment=assignment,
                        variable_last_step=variant == "all")
    step = build_planner(cfg)
    uavs, targets = UAVS[[0, 1, 3]], TARGETS
    plan = step(30.0, uavs, targets, zones())
    assert plan.time == 30.0
    assert sorted(np.bincount(plan.assignment).tolist()) == [1, 2]  # a pair and a single
    for i in range(3):
        path = plan.paths[i]
        assert path is not None and clear(path)
        assert plan.lengths[i, plan.assignment[i]] == pytest.approx(path_length(path), rel=2e-5)


def test_assigned_variant_rolls_out_only_the_assigned_paths():
    cfg = PlannerConfig(name="rollout", rollout_variant="assigned")
    plan = build_planner(cfg)(0.0, UAVS, TARGETS, zones())
    heuristic = make_plan(0.0, UAVS, TARGETS, zones(), HeuristicShortestPath())
    idx = (np.arange(4), plan.assignment)
    assert (plan.lengths[idx] < heuristic.lengths[idx]).all()
    other = (np.arange(4), 1 - plan.assignment)
    np.testing.assert_array_equal(plan.lengths[other], heuristic.lengths[other])
    assert plan.cost == pytest.approx(max(plan.lengths[idx][:2]) + max(plan.lengths[idx][2:]))


def test_milp_plan_matches_exhaustive_plan():
    a = make_plan(0.0, UAVS, TARGETS, zones(), ExactShortestPath())
    b = make_plan(0.0, UAVS, TARGETS, zones(), ExactShortestPath(), assign=assign_teams_milp)
    assert b.cost == pytest.approx(a.cost)


def test_unreachable_targets_are_reported():
    z = make_zones([("NFZ1", CIRCLES[:2], []), ("T2", [(35000, 45000, 3000)], [])])
    plan = make_plan(0.0, UAVS, TARGETS, z, HeuristicShortestPath())
    assert plan.unreachable == (1,)
    exact = make_plan(0.0, UAVS, TARGETS, z, ExactShortestPath())  # reaches the zone's edge
    assert exact.unreachable == ()
    end = exact.paths[int(np.flatnonzero(exact.assignment == 1)[0])]
    assert end is not None
    assert math.hypot(*(end[-1] - TARGETS[1])) == pytest.approx(3000.0, abs=1e-3)


def test_rollout_and_exact_registry_parameters():
    r = get_shortest_path("rollout", PathParams(step=1000.0, variable_last_step=True),
                          variant="all")
    assert isinstance(r, RolloutShortestPath) and r.variant == "all"
    assert r.params.variable_last_step
    with pytest.raises(ValueError, match="variant"):
        RolloutShortestPath(variant="some")
    e = get_shortest_path("exact", PathParams(step=2000.0, heading_step_deg=5.0, margin=10.0))
    assert isinstance(e, ExactShortestPath) and isinstance(e, ShortestPathMatrix)
    path, length = e(UAVS[0], TARGETS[0], zones())
    assert path is not None and length > 43803.5  # the 10 m margin lengthens the path
