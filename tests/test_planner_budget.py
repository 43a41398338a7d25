"""A deterministic planner budget (issue 34, item 2): the heuristic and the rollout stop on
counted work (``planner.walk_work_budget``, ``planner.rollout_max_evaluations``), the same
on any machine and under any load; the wall clock (``planner.time_budget_s``) is a safety
net only, and each time it fires it is counted (``planner_budget_hits`` in summary.json and
the campaign rows, beside ``planner_work_limit_hits``).
"""

from __future__ import annotations

import numpy as np
import pytest

from hmpc.analysis.montecarlo import flatten_summary
from hmpc.config.load import load_scenario
from hmpc.config.planner import Planner as PlannerConfig
from hmpc.core.errors import ScenarioError
from hmpc.core.geometry import Zones, make_zones
from hmpc.planning import algorithms, clock, rollout, walk
from hmpc.planning.algorithms import BudgetHits
from hmpc.planning.params import PathParams
from hmpc.planning.planner import Plan, build_planner
from hmpc.sim.simulation import simulate

#: The clock of the "slow machine": budget seconds per real second.
SLOW = 60.0


def _star(cx: float, cy: float, n: int, r_out: float, r_in: float) -> np.ndarray:
    k = np.arange(2 * n)
    r = np.where(k % 2 == 0, r_out, r_in)
    return np.stack([cx + r * np.cos(np.pi * k / n), cy + r * np.sin(np.pi * k / n)], axis=1)


#: A concave star between two UAVs and their emitter: rollout works for about 0.5 s.
STAR = make_zones([("S", [], [_star(12000.0, 0.0, 5, 5000.0, 2000.0)])])
UAVS = np.array([[0.0, 600.0], [0.0, -1500.0]])
TARGETS = np.array([[24000.0, 300.0]])


def _slow_clock(monkeypatch: pytest.MonkeyPatch, factor: float = SLOW) -> None:
    """Make the budget clock run ``factor`` times fast (a machine ``factor`` times slower, as
    far as the wall clock can tell), in every module that reads it."""
    real = clock.budget_clock
    t0 = real()

    def fast() -> float:
        return t0 + factor * (real() - t0)

    for mod in (clock, algorithms, rollout, walk):
        monkeypatch.setattr(mod, "budget_clock", fast)


def _step(zones: Zones = STAR, **cfg: object) -> Plan:
    return build_planner(PlannerConfig(name="rollout", **cfg))(0.0, UAVS, TARGETS, zones)


def _same(a: Plan, b: Plan) -> None:
    np.testing.assert_array_equal(a.assignment, b.assignment)
    np.testing.assert_array_equal(a.lengths, b.lengths)
    assert len(a.paths) == len(b.paths)
    for p, q in zip(a.paths, b.paths, strict=True):
        assert (p is None) == (q is None)
        if p is not None and q is not None:
            np.testing.assert_array_equal(p, q)


def test_a_slowed_clock_gives_the_same_plan(monkeypatch: pytest.MonkeyPatch) -> None:
    """The default budgets: a rollout step that works for about half a second plans the same
    under a clock 60 times fast (its 600 s safety net is then 10 s of real time; the old 20 s
    wall-clock budget was 0.3 s and cut this step short), and no budget fired."""
    free = _step(heading_step_deg=15.0)
    _slow_clock(monkeypatch)
    slowed = _step(heading_step_deg=15.0)
    _same(free, slowed)
    assert free.budget_hits == slowed.budget_hits == BudgetHits(clock=0, work=0)


def test_the_work_budget_stops_at_the_same_count(monkeypatch: pytest.MonkeyPatch) -> None:
    """A rollout the walk work budget stops: the same base-policy evaluations, the same plan,
    twice and under the slowed clock; counted as a work stop, not a clock one.  Without
    budgets it runs on (more evaluations, a shorter path)."""
    spent = rollout.rollout_paths
    evals: list[int] = []

    def counted(*args: object, **kw: object) -> list[rollout.RolloutResult]:
        res = spent(*args, **kw)  # type: ignore[arg-type]
        evals.append(sum(r.evaluations for r in res))
        return res

    monkeypatch.setattr(algorithms, "rollout_paths", counted)
    cfg = {"heading_step_deg": 10.0, "walk_work_budget": 200_000}
    first, second = _step(**cfg), _step(**cfg)
    _slow_clock(monkeypatch)
    slowed = _step(**cfg)
    for plan in (first, second, slowed):
        _same(first, plan)
        assert plan.budget_hits == BudgetHits(clock=0, work=1)
    assert evals[0] == evals[1] == evals[2] > 0
    free = _step(heading_step_deg=10.0, walk_work_budget=None, rollout_max_evaluations=None)
    assert free.budget_hits == BudgetHits(clock=0, work=0)
    assert evals[3] > evals[0]
    assert free.lengths.sum() < first.lengths.sum()


def test_the_heuristic_stops_on_work_too() -> None:
    """Algorithm 4.1's walk starts no round once the budget is spent (here at its starts:
    no path, so the exact fallback); the plan says so."""
    cfg = PlannerConfig(name="heuristic", walk_work_budget=1)
    plan = build_planner(cfg)(0.0, UAVS, TARGETS, STAR)
    assert plan.budget_hits == BudgetHits(clock=0, work=1)
    assert plan.n_fallbacks == 2 and np.isfinite(plan.lengths).all()
    free = build_planner(PlannerConfig(name="heuristic"))(0.0, UAVS, TARGETS, STAR)
    assert free.budget_hits == BudgetHits(clock=0, work=0) and free.n_fallbacks == 0


def test_walk_work_is_counted_alike_by_both_walks() -> None:
    """The work unit: vertices times the zones' pieces (circles and polygon edges)."""
    assert walk.work_per_vertex(STAR) == 10
    assert walk.work_per_vertex(make_zones([])) == 1
    z = make_zones([("A", [(0.0, 0.0, 1.0), (5.0, 0.0, 1.0)], [[[10, 0], [11, 0], [11, 1]]])])
    assert walk.work_per_vertex(z) == 5


@pytest.mark.parametrize("max_work", [1, 3_000, 12_000])  # the walk takes 17,770 units
def test_both_walks_stop_on_the_same_work(max_work: int) -> None:
    """The numpy and the compiled walk stop at the same round: the same tree, bit for bit,
    and the same stop ("work"), so the budget does not depend on ``numerics.kernels``."""
    pytest.importorskip("numba")
    starts, targets = np.repeat(UAVS, 3, axis=0), np.tile([[24000.0, 300.0], [20000.0, 6000.0],
                                                          [26000.0, -4000.0]], (2, 1))
    trees = [walk.walk(starts, targets, STAR, PathParams(kernels=k), max_work=max_work)[2:]
             for k in ("numpy", "numba")]
    (ref, ref_found), (got, got_found) = trees
    assert ref.stopped == got.stopped == "work"
    assert got.parent == ref.parent and got.length == ref.length and got_found == ref_found
    assert len(ref) * walk.work_per_vertex(STAR) >= max_work  # a round starts below it
    free = walk.walk(starts, targets, STAR, PathParams())[2]
    assert free.stopped is None and len(free) > len(ref)


def _run(**planner: object) -> tuple[int, dict[str, object]]:
    """A 120 s run of thesis-4.6.1: its planner steps and its summary."""
    scn = load_scenario("thesis-4.6.1").with_overrides(
        duration_s=120.0, **{f"planner.{k}": v for k, v in planner.items()})
    result = simulate(scn)
    return len(result.plans), result.summary()


def test_the_safety_net_is_counted() -> None:
    """A time budget spent at once cuts every planner step of a 120 s run short (their
    pairs then take the exact fallback): planner_budget_hits in summary.json and in the
    campaign row; a work budget spent at once is counted apart."""
    steps, clocked = _run(time_budget_s=1e-9)
    assert steps >= 2
    assert clocked["planner_budget_hits"] == steps
    assert clocked["planner_work_limit_hits"] == 0
    assert clocked["planner_fallbacks"] >= steps  # the pairs the cut left without a path
    row = flatten_summary(clocked)
    assert row["planner_budget_hits"] == steps and row["planner_work_limit_hits"] == 0
    _, worked = _run(walk_work_budget=1)
    assert worked["planner_budget_hits"] == 0 and worked["planner_work_limit_hits"] == steps
    _, free = _run()
    assert free["planner_budget_hits"] == 0 and free["planner_work_limit_hits"] == 0
    assert free["planner_fallbacks"] == 0


@pytest.mark.parametrize("value", [0, 10**16, "1000", 1.5, True])
def test_the_budget_field_is_strict(value: object) -> None:
    with pytest.raises(ScenarioError, match="walk_work_budget"):
        load_scenario("thesis-4.6.1").with_overrides(**{"planner.walk_work_budget": value})


def test_the_budget_field_takes_null_and_large_counts() -> None:
    for value in (None, 10**15):
        cfg = PlannerConfig.model_validate({"walk_work_budget": value})
        assert cfg.walk_work_budget == value
    scn = load_scenario("thesis-4.6.1").with_overrides(**{"planner.walk_work_budget": 10**15})
    assert scn.planner.walk_work_budget == 10**15
