"""Planners that never fail where a path exists, never cut a zone, and stay bounded (issue 10):
the rollout without circles, "all" against "best", the exact-planner fallback and budgets.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import unary_union

from hmpc.config.planner import Planner as PlannerConfig
from hmpc.core.geometry import Zones, make_zones
from hmpc.planning.clock import budget_clock
from hmpc.planning.heuristic import path_length, shortest_heuristic_path
from hmpc.planning.params import PathParams
from hmpc.planning.planner import (
    ExactShortestPath,
    HeuristicShortestPath,
    RolloutShortestPath,
    build_planner,
    make_plan,
)
from hmpc.planning.rollout import rollout_all_branches, rollout_paths

# A U open toward -x around (4000, 0): from inside, Algorithm 4.1 toward +x finds no way out.
U_POLY = [[0, -6000], [10000, -6000], [10000, 6000], [0, 6000], [0, 4000], [8000, 4000],
          [8000, -4000], [0, -4000]]
IN_POCKET = np.array([4000.0, 0.0])
BEYOND = np.array([30000.0, 0.0])
# The exact shortest length from IN_POCKET to BEYOND (m): out of the mouth at (0, +-4000),
# round the corner (0, 6000) and (10000, 6000), then straight on (tangent visibility graph).
U_EXACT_M = (math.hypot(4000, 4000) + 2000 + 10000 + math.hypot(20000, 6000))


def _star(cx: float, cy: float, n: int, r_out: float, r_in: float) -> np.ndarray:
    k = np.arange(2 * n)
    r = np.where(k % 2 == 0, r_out, r_in)
    return np.stack([cx + r * np.cos(np.pi * k / n), cy + r * np.sin(np.pi * k / n)], axis=1)


def _cuts(path: np.ndarray, zones: Zones) -> bool:
    """Independent check: does the path meet a zone's interior (shapely, 1 cm slack)?"""
    shapes = [Point(c[0], c[1]).buffer(c[2] - 0.01, quad_segs=256) for c in zones.circles]
    shapes += [Polygon(p).buffer(-0.01) for p in zones.polygons]
    return bool(LineString(path).intersects(unary_union(shapes)))


# -- item 2: rollout without circles ------------------------------------------------------


@pytest.mark.parametrize("fn", [rollout_paths, rollout_all_branches])
def test_rollout_without_circles(fn) -> None:
    starts = np.array([[0.0, 0.0], [0.0, 5000.0]])
    targets = np.array([[30000.0, 0.0], [30000.0, 5000.0]])
    # No zones at all (the closed-form base policy with zero circles used to crash).
    res = fn(starts, targets, make_zones([]))
    assert [r.length for r in res] == pytest.approx([30000.0, 30000.0])
    # Polygons only: a square across the first pair's line.
    z = make_zones([("P", [], [[[10000, -3000], [14000, -3000], [14000, 3000], [10000, 3000]]])])
    res = fn(starts, targets, z)
    exact = [ExactShortestPath()(s, t, z)[1] for s, t in zip(starts, targets, strict=True)]
    assert res[1].length == pytest.approx(30000.0)
    assert exact[0] <= res[0].length <= exact[0] * 1.05
    assert not any(_cuts(r.path, z) for r in res)


# -- item 4: "all" contains "best" ----------------------------------------------------------


def _all_vs_best(seed: int, shortcut: bool, polygons: bool) -> None:
    rng = np.random.default_rng(seed)
    spec = []
    for k in range(3):
        c = rng.uniform(8000, 32000, 2)
        r = float(rng.uniform(2000, 5000))
        if polygons and k == 0:
            spec.append((f"z{k}", [], [_star(c[0], c[1], 4, r, r / 2)]))
        else:
            spec.append((f"z{k}", [(c[0], c[1], r)], []))
    z = make_zones(spec)
    starts = np.array([[1000.0, 1000.0], [39000.0, 1000.0], [1000.0, 20000.0]])
    targets = np.array([[39000.0, 39000.0], [1000.0, 39000.0], [39000.0, 20000.0]])
    params = PathParams(step=4000.0, heading_step_deg=10.0, shortcut=shortcut)
    best = rollout_paths(starts, targets, z, params)
    every = rollout_all_branches(starts, targets, z, params)
    for b, a in zip(best, every, strict=True):
        assert a.length <= b.length + 1e-6
        assert math.isinf(a.length) == math.isinf(b.length)


@settings(max_examples=6, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), shortcut=st.booleans())
def test_all_branches_never_longer_than_best(seed: int, shortcut: bool) -> None:
    _all_vs_best(seed, shortcut, polygons=False)


@pytest.mark.slow
@settings(max_examples=3, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), shortcut=st.booleans())
def test_all_branches_never_longer_than_best_with_polygons(seed: int, shortcut: bool) -> None:
    _all_vs_best(seed, shortcut, polygons=True)


# -- item 3: the exact-planner fallback ------------------------------------------------------


def test_pocket_falls_back_to_the_exact_planner() -> None:
    z = make_zones([("U", [], [U_POLY])])
    assert shortest_heuristic_path(IN_POCKET, BEYOND, z)[0] is None  # Algorithm 4.1 fails
    uavs = np.array([IN_POCKET, [20000.0, -10000.0]])
    targets = BEYOND[None]
    for sp in (HeuristicShortestPath(), RolloutShortestPath()):
        literal = make_plan(0.0, uavs, targets, z, sp, team_size=2)
        assert math.isinf(literal.lengths[0, 0]) and literal.n_fallbacks == 0
        assert literal.assignment.tolist() == [-1, -1]  # the pair cannot be formed
        plan = make_plan(0.0, uavs, targets, z, sp, team_size=2, fallback=ExactShortestPath())
        assert plan.fallback is not None and plan.fallback.tolist() == [[True], [False]]
        assert plan.n_fallbacks == 1
        assert plan.lengths[0, 0] == pytest.approx(U_EXACT_M, rel=1e-6)
        assert plan.assignment.tolist() == [0, 0]
        assert plan.paths[0] is not None and not _cuts(plan.paths[0], z)


def test_no_fallback_where_no_path_exists() -> None:
    z = make_zones([("A", [(20000.0, 0.0, 3000.0)], [])])
    uavs = np.array([[0.0, 0.0], [0.0, 2000.0]])
    plan = make_plan(0.0, uavs, np.array([[20000.0, 0.0]]), z, HeuristicShortestPath(),
                     fallback=ExactShortestPath())  # the target is inside the zone
    assert plan.n_fallbacks == 0 and np.isinf(plan.lengths).all()


def test_build_planner_fallback_setting() -> None:
    z = make_zones([("U", [], [U_POLY])])
    uavs = np.array([IN_POCKET, [20000.0, -10000.0]])
    for name in ("heuristic", "rollout"):
        plan = build_planner(PlannerConfig(name=name))(0.0, uavs, BEYOND[None], z)
        assert plan.n_fallbacks == 1 and np.isfinite(plan.lengths).all()
        literal = build_planner(PlannerConfig(name=name, fallback="none"))(
            0.0, uavs, BEYOND[None], z)
        assert literal.n_fallbacks == 0 and math.isinf(literal.lengths[0, 0])
    assert PlannerConfig().fallback == "exact"
    assert PlannerConfig().time_budget_s == 600.0  # a safety net (issue 34 item 2)
    assert PlannerConfig().rollout_max_evaluations == 60000
    assert PlannerConfig().walk_work_budget == 100_000_000


# -- item 5: budgets ----------------------------------------------------------------------------


def test_expired_deadline_returns_the_base_path() -> None:
    """With the budget spent before the first step, rollout returns the best complete path
    found so far, the base policy's: deterministic, whatever the machine's speed.
    """
    z = make_zones([("A", [(13000.0, 17000.0, 5000.0), (20000.0, 17000.0, 5000.0)], [])])
    s, t = np.array([[16000.0, 5000.0]]), np.array([[10000.0, 45000.0]])
    res = rollout_paths(s, t, z, deadline=budget_clock() - 1.0)[0]
    base = shortest_heuristic_path(s[0], t[0], z)[1]
    assert res.fallback and res.evaluations == 0
    assert res.length == pytest.approx(base)
    free = rollout_paths(s, t, z)[0]
    assert free.length < base - 100.0  # without a budget, rollout improves on it


def test_expired_budget_with_polygons_falls_back_to_exact() -> None:
    z = make_zones([("S", [], [_star(20000.0, 0.0, 8, 9000.0, 2500.0)])])
    uavs = np.array([[0.0, 1000.0], [0.0, -2000.0]])
    targets = np.array([[40000.0, 500.0]])
    sp = RolloutShortestPath(time_budget_s=1e-9)  # spent before Algorithm 4.1's first round
    plan = make_plan(0.0, uavs, targets, z, sp, fallback=ExactShortestPath())
    exact = ExactShortestPath().matrix(uavs, targets, z)[1]
    assert plan.n_fallbacks == 2
    np.testing.assert_allclose(plan.lengths, exact)


@pytest.mark.slow
def test_star_polygon_completes_within_an_evaluation_budget() -> None:
    """The concave star that kept rollout busy for minutes: a small budget of base-policy
    evaluations ends it after the first step with a complete, admissible path.
    """
    z = make_zones([("S", [], [_star(12000.0, 0.0, 8, 5000.0, 1500.0)])])
    s, t = np.array([[0.0, 600.0]]), np.array([[24000.0, 300.0]])
    res = rollout_paths(s, t, z, PathParams(step=2000.0, max_evaluations=20))[0]
    exact = ExactShortestPath()(s[0], t[0], z)[1]
    assert res.path is not None and res.fallback
    assert res.evaluations <= 72  # one step's options at most
    assert exact <= res.length <= res.base_length + 1e-6
    assert not _cuts(res.path, z)
    assert path_length(res.path) == pytest.approx(res.length)


@pytest.mark.slow
def test_star_polygon_completes_within_the_time_budget() -> None:
    z = make_zones([("S", [], [_star(20000.0, 0.0, 8, 9000.0, 2500.0)])])
    uavs = np.array([[0.0, 1000.0], [0.0, -2000.0]])
    targets = np.array([[40000.0, 500.0], [40000.0, 3000.0]])
    t0 = time.perf_counter()
    plan = build_planner(PlannerConfig(name="rollout", time_budget_s=0.5))(0.0, uavs, targets, z)
    assert time.perf_counter() - t0 < 60.0  # generous: it used to run for minutes
    exact = ExactShortestPath().matrix(uavs, targets, z)[1]
    assert np.all(plan.lengths >= exact - 1e-6) and np.isfinite(plan.lengths).all()
    for p in plan.paths:
        assert p is not None and not _cuts(p, z)
