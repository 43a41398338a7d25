"""Policy rollout (thesis section 4.4.3) on the section 4.4.4 scenario and random fields."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import LineString, Point
from shapely.ops import unary_union

from hmpc.core.geometry import make_zones
from hmpc.planning.circle_walk import circle_walk
from hmpc.planning.exact import exact_shortest_path
from hmpc.planning.heuristic import (
    heuristic_search,
    path_length,
    shortest_heuristic_path_matrix,
)
from hmpc.planning.params import PathParams
from hmpc.planning.rollout import rollout_all_branches, rollout_paths
from hmpc.planning.shortcut import shortcut_path

CIRCLES = [(13000.0, 17000.0, 5000.0), (20000.0, 17000.0, 5000.0), (8500.0, 28000.0, 4000.0)]
UAVS = np.array([(16000, 5000), (17000, 5000), (18000, 5000), (19000, 5000)], dtype=float)
TARGETS = np.array([(10000, 45000), (35000, 45000)], dtype=float)
# The assignment of section 4.4.4: UAVs 1, 2 -> T1 and 3, 4 -> T2.
STARTS = UAVS
GOALS = TARGETS[[0, 0, 1, 1]]
THESIS_HEURISTIC = [46288.0, 47772.0, 44115.0, 43445.0]
THESIS_ROLLOUT = [44975.0, 44844.0, 43789.0, 43304.0]


def zones():
    return make_zones([("NFZ1", CIRCLES[:2], []), ("NFZ2", CIRCLES[2:], [])])


def clear(path, circles=CIRCLES, slack=0.5):
    shapes = unary_union([Point(cx, cy).buffer(r - slack, quad_segs=256) for cx, cy, r in circles])
    return not LineString(path).intersects(shapes)


@pytest.fixture(scope="module")
def rollout_4_4_4():
    return rollout_paths(STARTS, GOALS, zones())


def test_never_longer_than_base_and_clear(rollout_4_4_4):
    _, heuristic = shortest_heuristic_path_matrix(UAVS, TARGETS, zones())
    print("\nrollout (m):", [round(r.length) for r in rollout_4_4_4], "thesis:", THESIS_ROLLOUT)
    for i, r in enumerate(rollout_4_4_4):
        assert r.path is not None
        np.testing.assert_array_equal(r.path[0], STARTS[i])
        np.testing.assert_array_equal(r.path[-1], GOALS[i])
        assert r.length == pytest.approx(path_length(r.path))
        assert r.base_length == pytest.approx(heuristic[i, [0, 0, 1, 1][i]])
        assert r.length < r.base_length  # strictly better here (Prop. 6.3.1: never worse)
        assert not r.fallback  # the plain rollout needed no fortification here
        assert clear(r.path)
        steps = np.hypot(*np.diff(r.path, axis=0).T)
        np.testing.assert_allclose(steps[:-1], 2000.0)  # 2000 m steps except the last
        assert steps[-1] <= 2000.0 + 1e-9
        _, exact = exact_shortest_path(STARTS[i], GOALS[i], zones())
        assert exact < r.length
    # This implementation's lengths (m): segment-tested steps, so a little above the
    # thesis's for UAVs 2-4 (its steps tested only end points; see the next test).
    np.testing.assert_allclose([r.length for r in rollout_4_4_4], [44300, 45331, 43835, 43327],
                               atol=1.0)


@pytest.mark.slow
def test_endpoint_test_reproduces_the_thesis_numbers():
    """Testing only step end points reproduces all eight published lengths to the metre."""
    z = zones()
    _, h = shortest_heuristic_path_matrix(UAVS, TARGETS, z, PathParams(step_test="endpoint"))
    np.testing.assert_allclose(h[[0, 1, 2, 3], [0, 0, 1, 1]], THESIS_HEURISTIC, atol=0.5)
    r = rollout_paths(STARTS, GOALS, z, PathParams(step_test="endpoint", fortified=False))
    np.testing.assert_allclose([x.length for x in r], THESIS_ROLLOUT, atol=0.5)
    assert not all(clear(x.path) for x in r)  # those paths cut the zones' edges


def test_plain_and_unpruned_rollout_agree(rollout_4_4_4):
    plain = rollout_paths(STARTS[[1, 3]], GOALS[[1, 3]], zones(), PathParams(fortified=False))
    full = rollout_paths(STARTS[[1]], GOALS[[1]], zones(), PathParams(prune=False))
    for a, b in zip(plain, [rollout_4_4_4[1], rollout_4_4_4[3]], strict=True):
        np.testing.assert_array_equal(a.path, b.path)
    np.testing.assert_array_equal(full[0].path, rollout_4_4_4[1].path)
    assert full[0].evaluations > rollout_4_4_4[1].evaluations


def test_variants_never_longer_than_base():
    z = zones()
    vls = rollout_paths(STARTS, GOALS, z, PathParams(variable_last_step=True))
    every = rollout_all_branches(STARTS[[1]], GOALS[[1]], z)
    for r in [*vls, *every]:
        assert r.path is not None
        assert r.length <= r.base_length + 1e-6
        assert clear(r.path)
    _, vls_base = shortest_heuristic_path_matrix(UAVS, TARGETS, z,
                                                 PathParams(variable_last_step=True))
    for i, r in enumerate(vls):
        assert r.base_length == pytest.approx(vls_base[i, [0, 0, 1, 1][i]])


def test_unreachable_and_degenerate():
    z = make_zones([("Z", [(0.0, 10000.0, 3000.0)], [])])
    res = rollout_paths([[0.0, 0.0], [5.0, 5.0]], [[0.0, 10000.0], [5.0, 5.0]], z)
    assert res[0].path is None and res[0].length == math.inf
    assert res[1].length == 0.0
    with pytest.raises(ValueError, match="step_test"):
        rollout_paths(STARTS, GOALS, z, PathParams(step_test="corner"))
    with pytest.raises(ValueError, match="shape"):
        rollout_paths(STARTS, GOALS[:2], z)


@pytest.mark.parametrize("variable_last_step", [False, True])
def test_closed_form_base_policy_matches_algorithm_4_1(variable_last_step):
    """The rollout's closed-form Algorithm 4.1 (circles) finds the same shortest path
    (length and branch label) as the general implementation."""
    rng = np.random.default_rng(11)
    for _ in range(12):
        n = int(rng.integers(1, 7))
        c = np.column_stack([rng.uniform(0, 4e4, n), rng.uniform(5e3, 35e3, n),
                             rng.uniform(1e3, 6e3, n)])
        s = np.column_stack([rng.uniform(0, 4e4, 12), rng.uniform(-5e3, 3e3, 12)])
        t = np.column_stack([rng.uniform(0, 4e4, 12), rng.uniform(38e3, 45e3, 12)])
        z = make_zones([("Z", [tuple(x) for x in c], [])])
        params = PathParams(variable_last_step=variable_last_step)
        gen = heuristic_search(s, t, z, params)
        limit = (4 * np.hypot(*(t - s).T) / 2000).astype(np.int64) + 50
        fast = circle_walk(s, t, c, params, limit)
        for p in range(len(s)):
            g = np.flatnonzero(gen.pair == p)
            f = np.flatnonzero(fast.pair == p)
            assert len(g) > 0 or len(f) == 0
            if not len(g):
                continue
            gi, fi = g[np.argmin(gen.length[g])], f[np.argmin(fast.length[f])]
            assert fast.length[fi] == pytest.approx(gen.length[gi], abs=1e-6)
            n_lab = int(fast.lab_n[fi])
            bits = int(fast.lab_bits[fi])
            label = tuple(1 if (bits >> (n_lab - 1 - j)) & 1 else -1 for j in range(n_lab))
            assert label == gen.label[gi]


def test_shortcut_removes_kinks_below_the_thesis(rollout_4_4_4):
    """String pulling (not in the thesis) on the rollout paths: shorter, still clear, and at
    or below the thesis's rollout lengths for every UAV."""
    short = rollout_paths(STARTS, GOALS, zones(), PathParams(shortcut=True))
    for r, plain, thesis in zip(short, rollout_4_4_4, THESIS_ROLLOUT, strict=True):
        assert r.path is not None and clear(r.path)
        assert r.length <= plain.length and r.length < thesis
        _, exact = exact_shortest_path(r.path[0], r.path[-1], zones())
        assert exact <= r.length
    np.testing.assert_allclose([r.length for r in short], [44111, 44666, 43744, 43260], atol=1.0)
    # A straight clear path stays one segment; the ends never move.
    p = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    np.testing.assert_array_equal(shortcut_path(p, zones()), p[[0, 2]])


@pytest.mark.slow
def test_variable_last_step_with_polygons_stays_clear():
    """The kink remedy's partial step stops just short of a polygon zone (with a margin
    too); the rollout on polygons (the general base policy) stays clear."""
    sq = [[-3000.0, 8000.0], [3000.0, 8000.0], [3000.0, 14000.0], [-3000.0, 14000.0]]
    z = make_zones([("S", [], [sq])])
    from shapely.geometry import Polygon

    for margin in (0.0, 200.0):
        params = PathParams(margin=margin, variable_last_step=True)
        res = rollout_paths([[500.0, 0.0]], [[0.0, 22000.0]], z, params)[0]
        assert res.path is not None and res.length <= res.base_length + 1e-6
        assert not LineString(res.path).intersects(Polygon(sq).buffer(margin - 0.5))
        base = heuristic_search([[500.0, 0.0]], [[0.0, 22000.0]], z, params)
        p = base.path(int(base.best(1)[0]))
        # The vertex where the remedy branched lies a millimetre from the (inflated) zone.
        gap = min(Polygon(sq).exterior.distance(Point(v)) for v in p) - margin
        assert 0 < gap < 0.01


def test_fortified_fallback_keeps_the_incumbent():
    """With the kink remedy the plain rollout would get longer for two pairs here; the
    fortified rollout finishes along its best complete path instead (regression values)."""
    s, t = np.repeat(UAVS, 2, axis=0), np.tile(TARGETS, (4, 1))
    res = rollout_paths(s, t, zones(), PathParams(variable_last_step=True))
    assert [r.fallback for r in res] == [True, False, False, False, True, False, False, False]
    for r in res:
        assert r.path is not None and clear(r.path)
        assert r.length == pytest.approx(path_length(r.path))
        assert r.length < r.base_length
    np.testing.assert_allclose([r.length for r in res],
                               [46081, 45288, 45037, 44625, 47347, 43937, 45677, 43421], atol=1.0)


def test_base_policy_uses_the_step_cap_of_algorithm_4_1():
    """PathParams.max_steps caps the base policy as it caps Algorithm 4.1 itself (the
    closed-form base policy for circles included); rollout_max_steps is the rollout's own.
    """
    for cap in (8, 12):
        params = PathParams(max_steps=cap)
        res = rollout_paths(STARTS, GOALS, zones(), params)
        _, h = shortest_heuristic_path_matrix(UAVS, TARGETS, zones(), params)
        expected = [h[i, [0, 0, 1, 1][i]] for i in range(4)]
        assert [r.base_length for r in res] == pytest.approx(expected, rel=1e-12)
        assert math.isinf(expected[1])  # the cap binds for UAV 2 at 8 and at 12 steps
        assert all(r.length <= r.base_length for r in res)


def test_budget_spent_at_once_returns_each_pairs_own_base_path_with_polygons():
    """With no evaluation to spend every rollout falls back to its base path, which the
    rollout keeps from its first run over all pairs (rollout._base_from_starts): it must be,
    vertex for vertex, the shortest Algorithm 4.1 path of a run over that pair alone."""
    sq = [[-3000.0, 8000.0], [3000.0, 8000.0], [3000.0, 14000.0], [-3000.0, 14000.0]]
    z = make_zones([("S", [(9000.0, 20000.0, 3000.0)], [sq])])
    starts = np.array([[500.0, 0.0], [-4000.0, 1000.0], [12000.0, 30000.0], [0.0, 10000.0]])
    goals = np.array([[0.0, 22000.0], [9500.0, 27000.0], [-1000.0, 3000.0], [0.0, 30000.0]])
    params = PathParams(max_evaluations=0)
    res = rollout_paths(starts, goals, z, params)
    assert res[3].path is None and res[3].length == math.inf  # the start is in the square
    for i in range(3):
        alone = heuristic_search(starts[i : i + 1], goals[i : i + 1], z, params)
        best = int(alone.best(1)[0])
        assert res[i].fallback and res[i].evaluations == 0
        np.testing.assert_array_equal(res[i].path, alone.path(best))
        assert res[i].base_length == alone.length[best]
        assert res[i].length == pytest.approx(alone.length[best], rel=1e-12)
