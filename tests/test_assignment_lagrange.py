"""The Lagrangian team assignment (issue 34, item 5): its bound is a true lower bound, its
assignment a feasible one, its gap certified, and the planner reports it."""

from __future__ import annotations

import numpy as np
import pytest

from hmpc.planning.assignment import assign_teams
from hmpc.planning.assignment_lagrange import assign_teams_lagrange
from hmpc.planning.assignment_milp import assign_teams_milp
from hmpc.planning.team_search import local_search, lsa_teams, team_cost
from hmpc.planning.teams import _team_structure

#: Relative slack for comparing costs summed in different orders (about 100 terms of
#: <= 1e5 m at 1e-16 relative each: far below this).
REL = 1e-9


def _field(rng: np.random.Generator, n_u: int, n_t: int) -> np.ndarray:
    """Euclidean distances (m) of n_u UAVs to n_t targets at random in a 60 km square."""
    u, e = rng.uniform(0.0, 6e4, (n_u, 2)), rng.uniform(0.0, 6e4, (n_t, 2))
    return np.asarray(np.hypot(*(u[:, None, :] - e[None, :, :]).transpose(2, 0, 1)))


def _check_structure(target: np.ndarray, n_u: int, n_t: int, team_size: int) -> None:
    """Teams as :mod:`hmpc.planning.assignment` allows: P full, at most one partial."""
    p, partial = _team_structure(n_u, n_t, team_size)
    sizes = sorted(np.bincount(target[target >= 0], minlength=n_t)[
        np.unique(target[target >= 0])].tolist())
    assert sizes == sorted([team_size] * p + ([partial] if partial else []))


def test_bound_below_the_optimum_and_cost_above_it_on_small_fields() -> None:
    """200 small fields (2-10 UAVs, 1-5 targets, teams of 1-3) against the exhaustive
    search: bound <= optimum <= cost, the same coverage, the teams the rules allow, and
    cost <= (1 + gap) bound (the certificate)."""
    rng = np.random.default_rng(11)
    for _ in range(200):
        n_u, n_t = int(rng.integers(2, 11)), int(rng.integers(1, 6))
        t = int(rng.choice([1, 2, 2, 2, 3]))
        d = _field(rng, n_u, n_t)
        best = assign_teams(d, t, max_assignments=None)
        a = assign_teams_lagrange(d, t)
        assert a.n_covered == best.n_covered
        _check_structure(a.target, n_u, n_t, t)
        assert a.cost >= best.cost * (1 - REL)
        bound = a.cost if a.bound is None else a.bound
        assert bound <= best.cost * (1 + REL)
        assert a.cost <= (1 + a.gap) * bound * (1 + REL)
        # the cost it reports is the cost of the teams it returns
        cost = sum(d[a.target == k, k].max() for k in range(n_t) if (a.target == k).any())
        assert a.cost == pytest.approx(cost, rel=REL)


def test_teams_of_one_are_solved_exactly() -> None:
    rng = np.random.default_rng(3)
    d = _field(rng, 9, 5)
    a = assign_teams_lagrange(d, 1)
    assert a.bound is None and a.gap == 0.0
    assert a.cost == pytest.approx(assign_teams(d, 1, max_assignments=None).cost, rel=REL)


@pytest.mark.parametrize("n_u, n_t", [(24, 12), (32, 16)])
def test_certified_gap_against_the_integer_program(n_u: int, n_t: int) -> None:
    """Mid-size fields where the exact integer program takes about a second: the bound
    lies below its optimum, the cost above, and the certified gap is the 0-3 % seen on
    such fields (a regression check on the relaxation's strength, not a tolerance)."""
    rng = np.random.default_rng(34)
    for _ in range(2):
        d = _field(rng, n_u, n_t)
        opt = assign_teams_milp(d, 2).cost
        a = assign_teams_lagrange(d, 2)
        _check_structure(a.target, n_u, n_t, 2)
        assert a.bound is not None and a.bound <= opt * (1 + REL) <= a.cost * (1 + 2 * REL)
        assert a.gap <= 0.03
        assert a.cost <= opt * 1.01


def test_unreachable_pairs_go_to_the_exact_program() -> None:
    rng = np.random.default_rng(5)
    d = _field(rng, 10, 4)
    d[0, :] = np.inf
    d[3, 2] = np.inf
    a = assign_teams_lagrange(d, 2)
    assert a.bound is None
    assert a.cost == pytest.approx(assign_teams(d, 2, max_assignments=None).cost, rel=REL)
    assert a.target[0] == -1 and a.target[3] != 2


def test_warm_start_from_the_optimum_keeps_it_and_bad_starts_are_ignored() -> None:
    rng = np.random.default_rng(8)
    d = _field(rng, 24, 12)
    opt = assign_teams_milp(d, 2)
    a = assign_teams_lagrange(d, 2, previous=opt.target)
    assert a.cost == pytest.approx(opt.cost, rel=REL)
    for bad in (opt.target[:-1], np.full(24, 99), np.zeros(24, dtype=np.int64),
                opt.target.astype(float)):
        b = assign_teams_lagrange(d, 2, previous=bad)
        _check_structure(b.target, 24, 12, 2)
        assert b.cost == assign_teams_lagrange(d, 2).cost


def test_same_result_every_time_and_early_stop_at_the_requested_gap() -> None:
    rng = np.random.default_rng(21)
    d = _field(rng, 64, 32)
    a, b = assign_teams_lagrange(d, 2), assign_teams_lagrange(d, 2)
    assert np.array_equal(a.target, b.target) and a.cost == b.cost and a.bound == b.bound
    loose = assign_teams_lagrange(d, 2, gap=0.2)
    assert loose.gap <= 0.2
    _check_structure(a.target, 64, 32, 2)


def test_large_assignments_default_to_the_lagrangian_and_milp_stays_exact() -> None:
    rng = np.random.default_rng(13)
    d = _field(rng, 14, 7)  # 14 UAVs, 7 targets: beyond the enumeration limit
    fast = assign_teams(d, 2)
    exact = assign_teams(d, 2, large="milp")
    assert exact.bound is None
    assert fast.bound is not None and fast.bound <= exact.cost * (1 + REL) <= fast.cost * (
        1 + 2 * REL)
    with pytest.raises(ValueError, match="large-size assignment"):
        assign_teams(d, 2, large="greedy")


def test_local_search_never_worsens_and_keeps_teams_finite() -> None:
    rng = np.random.default_rng(2)
    for _ in range(30):
        n_u, n_t = int(rng.integers(4, 40)), int(rng.integers(2, 12))
        d = _field(rng, n_u, n_t)
        d[rng.uniform(size=d.shape) < 0.1] = np.inf
        p = min(n_t, n_u // 2)
        slots = [int(k) for k in rng.permutation(n_t)[:p]]
        start = lsa_teams(d, slots, [2] * p)
        if start is None:
            continue
        members, ks = local_search(d, *start)
        assert team_cost(d, members, ks) <= team_cost(d, *start) * (1 + REL)
        assert np.isfinite(team_cost(d, members, ks))
        flat = [i for m in members for i in m]
        assert len(flat) == len(set(flat)) == 2 * p and len(set(ks)) == p


def test_planner_reports_the_gap_of_a_large_step() -> None:
    """A 14-UAV, 7-emitter step with the default (exhaustive) assignment goes to the
    Lagrangian and the plan carries its certified gap; the thesis's 4 / 2 is exact."""
    from hmpc.config.load import load_scenario
    from hmpc.planning.planner import build_planner

    scn = load_scenario("thesis-4.4.4")
    step = build_planner(scn.planner.model_copy(update={"name": "exact"}))
    rng = np.random.default_rng(4)
    uavs = rng.uniform([0.0, -3e4], [5e4, -2e4], (14, 2))
    targets = rng.uniform([0.0, 2e4], [5e4, 3e4], (7, 2))
    plan = step(0.0, uavs, targets, scn.zones())
    _check_structure(plan.assignment, 14, 7, 2)
    assert 0.0 < plan.assignment_gap < 0.1  # 0.04 %: the Lagrangian, not proved optimal
    small = step(0.0, uavs[:4], targets[:2], scn.zones())
    assert small.assignment_gap == 0.0
