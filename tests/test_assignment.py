"""Team assignment (thesis section 4.4.1) against an independent brute force."""

from __future__ import annotations

import itertools
import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hmpc.planning.assignment import assign_teams, n_assignments
from hmpc.planning.assignment_milp import assign_teams_milp


def brute_force(d: np.ndarray, team_size: int) -> tuple[tuple[int, ...], float, int]:
    """Best (target vector, cost, covered) over every map UAV -> target or -1 that obeys
    the documented rules, by plain enumeration."""
    n_u, n_t = d.shape
    p = min(n_t, n_u // team_size)
    partial = n_u - p * team_size if p < n_t else 0
    best_key = None
    best = None
    for target in itertools.product(range(-1, n_t), repeat=n_u):
        sizes = [target.count(k) for k in range(n_t)]
        n_partial = sum(1 for s in sizes if s and s != team_size)
        if any(s not in (0, team_size, partial) for s in sizes) or n_partial > 1:
            continue
        if partial == 0 and n_partial:
            continue
        cost = 0.0
        for k in range(n_t):
            members = [i for i in range(n_u) if target[i] == k]
            if members:
                cost += max(d[i, k] for i in members)
        if math.isinf(cost):
            continue
        covered = sum(1 for s in sizes if s)
        key = (-covered, cost, tuple(t if t >= 0 else n_t for t in target))
        if best_key is None or key < best_key:
            best_key, best = key, (target, cost, covered)
    assert best is not None
    return best


def random_matrix(rng: np.random.Generator, n_u: int, n_t: int) -> np.ndarray:
    # Small integers (exact sums, many ties) and some unreachable entries.
    d = rng.integers(1, 8, size=(n_u, n_t)).astype(float)
    d[rng.random((n_u, n_t)) < 0.2] = np.inf
    return d


@pytest.mark.parametrize("team_size", [1, 2, 3])
def test_matches_brute_force_seeded(team_size):
    rng = np.random.default_rng(team_size)
    for _ in range(60):
        n_u = int(rng.integers(1, 7))
        n_t = int(rng.integers(1, 4))
        d = random_matrix(rng, n_u, n_t)
        target, cost, covered = brute_force(d, team_size)
        got = assign_teams(d, team_size)
        np.testing.assert_array_equal(got.target, target, err_msg=f"d=\n{d}")
        assert got.cost == cost
        assert got.n_covered == covered


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 6).flatmap(
        lambda n_u: st.integers(1, 3).flatmap(
            lambda n_t: st.lists(
                st.one_of(st.floats(0.0, 1e5), st.just(math.inf)),
                min_size=n_u * n_t,
                max_size=n_u * n_t,
            ).map(lambda v: np.array(v).reshape(n_u, n_t))
        )
    )
)
def test_matches_brute_force_hypothesis(d):
    target, cost, covered = brute_force(d, 2)
    got = assign_teams(d, 2)
    # Real-valued costs: compare the objective; the target vector where it is unique.
    assert got.n_covered == covered
    assert got.cost == pytest.approx(cost, rel=1e-12, abs=1e-9)
    for k in range(d.shape[1]):
        members = got.team(k)
        if len(members):
            assert np.isfinite(d[members, k]).all()


@pytest.mark.parametrize(("n_u", "n_t"), [(2, 1), (4, 1), (4, 2), (6, 2), (6, 3), (8, 2), (8, 3)])
def test_count_matches_thesis_formula(n_u, n_t):
    # Every target gets exactly one pair, the others stay unassigned.
    count = sum(
        1
        for target in itertools.product(range(-1, n_t), repeat=n_u)
        if all(target.count(k) == 2 for k in range(n_t))
    )
    assert n_assignments(n_u, n_t) == count
    expected = math.factorial(n_u) // (2**n_t * math.factorial(n_u - 2 * n_t))
    assert n_assignments(n_u, n_t) == expected


def test_count_values():
    assert n_assignments(4, 2) == 6
    assert n_assignments(8, 4) == 2520
    assert n_assignments(3, 2) == 0
    assert n_assignments(6, 2, team_size=3) == 20


def test_thesis_case_section_4_4_4():
    # Heuristic lengths of this implementation for the section 4.4.4 scenario (m).
    d = np.array([[46616.1, 45851.0], [47999.5, 45026.9], [50060.9, 44315.7], [50664.3, 43503.0]])
    a = assign_teams(d)
    np.testing.assert_array_equal(a.target, [0, 0, 1, 1])
    assert a.cost == pytest.approx(47999.5 + 44315.7)


def test_three_uavs_two_targets_pair_and_single():
    d = np.array([[1.0, 10.0], [2.0, 10.0], [10.0, 3.0]])
    a = assign_teams(d)
    np.testing.assert_array_equal(a.target, [0, 0, 1])
    assert a.cost == 5.0
    np.testing.assert_array_equal(a.team(0), [0, 1])
    np.testing.assert_array_equal(a.team(1), [2])


def test_excess_uav_unassigned():
    d = np.array([[1.0], [2.0], [9.0]])
    a = assign_teams(d)
    np.testing.assert_array_equal(a.target, [0, 0, -1])
    assert a.cost == 2.0


def test_unreachable_uav_stays_unassigned():
    d = np.array([[1.0, 2.0], [np.inf, np.inf], [3.0, 1.0], [2.0, 2.0], [4.0, 4.0]])
    a = assign_teams(d)
    assert a.target[1] == -1
    assert a.n_covered == 2
    assert np.isfinite(a.cost)


def test_all_unreachable():
    a = assign_teams(np.full((3, 2), np.inf))
    np.testing.assert_array_equal(a.target, [-1, -1, -1])
    assert a.cost == 0.0


def test_ties_go_to_lowest_indices():
    a = assign_teams(np.ones((4, 2)))
    np.testing.assert_array_equal(a.target, [0, 0, 1, 1])
    b = assign_teams(np.ones((5, 1)))
    np.testing.assert_array_equal(b.target, [0, 0, -1, -1, -1])


def test_team_size_one_is_classic_assignment():
    d = np.array([[4.0, 1.0, 3.0], [2.0, 0.0, 5.0], [3.0, 2.0, 2.0]])
    a = assign_teams(d, team_size=1)
    best = min(itertools.permutations(range(3)), key=lambda p: sum(d[i, p[i]] for i in range(3)))
    np.testing.assert_array_equal(a.target, best)


def test_empty():
    assert assign_teams(np.zeros((0, 2))).target.shape == (0,)
    np.testing.assert_array_equal(assign_teams(np.zeros((3, 0))).target, [-1, -1, -1])


def test_fast_enough_for_thesis_sizes():
    rng = np.random.default_rng(7)
    d = rng.uniform(1e4, 6e4, size=(8, 4))
    t0 = time.perf_counter()
    a = assign_teams(d)
    assert time.perf_counter() - t0 < 0.1
    assert a.n_covered == 4
    assert sorted(np.bincount(a.target[a.target >= 0])) == [2, 2, 2, 2]


def test_bad_input():
    with pytest.raises(ValueError, match="N_U, N_T"):
        assign_teams(np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        assign_teams(np.array([[np.nan]]))
    with pytest.raises(ValueError, match="team_size"):
        assign_teams(np.zeros((2, 1)), team_size=0)


# -- the integer program (not in the thesis) against the exhaustive search -------------------


@pytest.mark.parametrize("team_size", [1, pytest.param(2, marks=pytest.mark.slow),
                                       pytest.param(3, marks=pytest.mark.slow)])
def test_milp_equals_exhaustive_seeded(team_size):
    rng = np.random.default_rng(100 + team_size)
    for _ in range(40):
        n_u = int(rng.integers(1, 8))
        n_t = int(rng.integers(1, 4))
        d = random_matrix(rng, n_u, n_t)
        ref = assign_teams(d, team_size)
        got = assign_teams_milp(d, team_size)
        assert got.n_covered == ref.n_covered, f"d=\n{d}"
        assert got.cost == ref.cost, f"d=\n{d}"
        _check_rules(d, got.target, team_size)


def _check_rules(d, target, team_size):
    """The team structure of the module docstring, checked directly."""
    n_u, n_t = d.shape
    p = min(n_t, n_u // team_size)
    partial = n_u - p * team_size if p < n_t else 0
    sizes = [int((target == k).sum()) for k in range(n_t)]
    assert all(s in (0, team_size, partial) for s in sizes)
    assert sum(1 for s in sizes if s and s != team_size) <= 1
    for k in range(n_t):
        assert np.isfinite(d[target == k, k]).all()


@settings(max_examples=40, deadline=None)
@given(
    st.integers(1, 3).flatmap(
        lambda team: st.integers(1, 7).flatmap(
            lambda n_u: st.integers(1, 3).flatmap(
                lambda n_t: st.tuples(
                    st.just(team),
                    st.lists(
                        st.one_of(st.floats(0.0, 1e5), st.just(math.inf)),
                        min_size=n_u * n_t,
                        max_size=n_u * n_t,
                    ).map(lambda v: np.array(v).reshape(n_u, n_t)),
                )
            )
        )
    )
)
def test_milp_equals_exhaustive_hypothesis(case):
    team_size, d = case
    ref = assign_teams(d, team_size)
    got = assign_teams_milp(d, team_size)
    assert got.n_covered == ref.n_covered
    assert got.cost == pytest.approx(ref.cost, rel=1e-9, abs=1e-6)
    _check_rules(d, got.target, team_size)


def test_milp_larger_case_matches_exhaustive():
    # 10 UAVs, 4 targets in the plane: 18,900 pair assignments for the exhaustive search.
    rng = np.random.default_rng(5)
    u, e = rng.uniform(0, 6e4, (10, 2)), rng.uniform(0, 6e4, (4, 2))
    d = np.hypot(*(u[:, None, :] - e[None, :, :]).transpose(2, 0, 1))
    assert assign_teams_milp(d).cost == pytest.approx(assign_teams(d).cost, rel=1e-12)


def test_milp_edge_cases():
    assert assign_teams_milp(np.zeros((3, 0))).target.tolist() == [-1, -1, -1]
    a = assign_teams_milp(np.full((3, 2), np.inf))
    assert a.target.tolist() == [-1, -1, -1] and a.cost == 0.0
    with pytest.raises(ValueError, match="team_size"):
        assign_teams_milp(np.ones((2, 1)), 0)


def test_large_problems_go_to_the_integer_program():
    """Beyond EXHAUSTIVE_MAX_ASSIGNMENTS the exhaustive assigner solves by integer program
    (same cost as the enumeration where that still finishes)."""
    from hmpc.planning.assignment import EXHAUSTIVE_MAX_ASSIGNMENTS, _search_size

    assert _search_size(4, 2, 2) == 6 and _search_size(8, 4, 2) == 2520
    assert _search_size(12, 6, 2) > EXHAUSTIVE_MAX_ASSIGNMENTS
    rng = np.random.default_rng(4)
    d = rng.uniform(1e3, 5e4, (8, 4))
    ref = assign_teams(d, 2, max_assignments=None)
    via = assign_teams(d, 2, max_assignments=100)
    assert via.cost == pytest.approx(ref.cost, rel=1e-12)
    big = assign_teams(rng.uniform(1e3, 5e4, (40, 20)), 2)  # would never finish enumerated
    assert (np.bincount(big.target[big.target >= 0], minlength=20) == 2).all()


def _finite_random(rng: np.random.Generator, n_u: int, n_t: int, holes: float) -> np.ndarray:
    d = rng.random((n_u, n_t)) * 6e4
    d[rng.random((n_u, n_t)) < holes] = np.inf
    return d


def _check_feasible(a, d: np.ndarray, team_size: int) -> None:
    n_u, n_t = d.shape
    p = min(n_t, n_u // team_size)
    partial = n_u - p * team_size if p < n_t else 0
    sizes = [int((a.target == k).sum()) for k in range(n_t)]
    assert all(s in (0, team_size, partial) for s in sizes)
    assert sum(1 for s in sizes if s and s != team_size) <= (1 if partial else 0)
    used = a.target >= 0
    assert np.isfinite(d[np.flatnonzero(used), a.target[used]]).all()
    cost = sum(d[a.target == k, k].max() for k in range(n_t) if sizes[k])
    assert a.cost == pytest.approx(cost, rel=1e-12)


@pytest.mark.parametrize("gap", [0.01, 0.05, 0.5])
def test_gap_certificate_on_random_instances(gap):
    rng = np.random.default_rng(int(gap * 1000))
    for n_u, n_t, team_size, holes in [(6, 3, 2, 0.0), (9, 4, 2, 0.2), (10, 5, 2, 0.0),
                                       (12, 4, 3, 0.1), (7, 5, 1, 0.2), (14, 7, 2, 0.1)]:
        d = _finite_random(rng, n_u, n_t, holes)
        exact = assign_teams_milp(d, team_size)
        got = assign_teams_milp(d, team_size, gap=gap)
        _check_feasible(got, d, team_size)
        assert got.n_covered == exact.n_covered
        assert got.cost <= (1 + gap) * exact.cost + 1e-6


def test_gap_rounding_is_used_and_certified_at_scale():
    # 24 UAVs, 12 targets: the rounding is certified (no fallback) with a generous gap.
    from hmpc.planning import assignment_milp as mod

    rng = np.random.default_rng(5)
    d = _finite_random(rng, 24, 12, 0.0)
    calls = []
    orig = mod._round_lp
    def spy(*args, **kw):
        out = orig(*args, **kw)
        calls.append(out)
        return out
    mod._round_lp = spy
    try:
        got = assign_teams_milp(d, 2, gap=0.1)
    finally:
        mod._round_lp = orig
    assert calls and calls[0][0] is not None
    _check_feasible(got, d, 2)


@pytest.mark.slow
def test_failed_certificate_skips_the_cover_solve_with_the_same_result():
    """When the rounding covers the cover LP's bound but its cost misses the gap, the exact
    solve that follows takes that bound as the most targets coverable (one integer solve
    fewer) and returns what the exact solver returns (unreachable pairs present)."""
    import scipy.optimize

    from hmpc.planning import assignment_milp as mod

    cases = []
    for seed in (1, 3):
        rng = np.random.default_rng(seed)
        cases += [_finite_random(rng, n_u, n_t, 0.3) for n_u, n_t in [(13, 6), (20, 10), (25, 12)]]
    seen = []
    for d in cases:
        n_u, n_t = d.shape
        rounded, known = mod._round_lp(mod._LeaderModel(d, 2, mod._team_structure(
            n_u, n_t, 2)[1]), d, 2, mod._team_structure(n_u, n_t, 2)[1], 0.0,
            {"disp": False, "mip_rel_gap": 0.0, "time_limit": 60.0})
        exact = assign_teams_milp(d, 2)
        if known is not None:
            assert known == exact.n_covered
        solves: list[bool] = []
        orig = scipy.optimize.milp

        def spy(c, solves=solves, orig=orig, **kw):
            solves.append(bool(kw["integrality"].any()))
            return orig(c, **kw)

        scipy.optimize.milp = spy
        try:
            got = assign_teams_milp(d, 2, gap=1e-12)
        finally:
            scipy.optimize.milp = orig
        if rounded is None:  # not certified: the exact program ran
            assert got.target.tolist() == exact.target.tolist() and got.cost == exact.cost
            assert solves.count(True) == (1 if known is not None else 2)
            seen.append(known is not None)
    assert True in seen and False in seen  # both ways of the exact solve were exercised


def test_gap_zero_is_the_exact_solver():
    rng = np.random.default_rng(11)
    for n_u, n_t in [(8, 4), (9, 4), (12, 6)]:
        d = _finite_random(rng, n_u, n_t, 0.15)
        a, b = assign_teams_milp(d, 2), assign_teams_milp(d, 2, gap=0.0)
        assert a.target.tolist() == b.target.tolist() and a.cost == b.cost
    with pytest.raises(ValueError):
        assign_teams_milp(d, 2, gap=-0.1)


def test_exhaustive_passes_gap_to_the_integer_program():
    rng = np.random.default_rng(3)
    d = _finite_random(rng, 16, 8, 0.0)
    exact = assign_teams_milp(d, 2)
    got = assign_teams(d, 2, gap=0.05)
    _check_feasible(got, d, 2)
    assert got.cost <= 1.05 * exact.cost + 1e-6


def test_planner_assignment_gap_wiring():
    from hmpc.config.load import load_scenario
    from hmpc.planning.planner import build_planner

    scn = load_scenario("thesis-4.4.4")
    uavs = np.array([[u.x, u.y] for u in scn.uavs])
    targets = np.array([[e.x, e.y] for e in scn.emitters])
    for assignment in ("milp", "exhaustive"):
        cfg = scn.with_overrides(**{"planner.assignment": assignment}).planner
        ref = build_planner(cfg)(0.0, uavs, targets, scn.zones())
        cfg = scn.with_overrides(**{"planner.assignment": assignment,
                                    "planner.assignment_gap": 0.05}).planner
        got = build_planner(cfg)(0.0, uavs, targets, scn.zones())
        assert got.cost <= 1.05 * ref.cost + 1e-6
