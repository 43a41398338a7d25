"""Algorithm 4.1 (heuristic shortest path) against the thesis and independent oracles.

Oracles: clearance by shapely polygons and by an analytic distance written here; the true
shortest path by a visibility graph on densely sampled circle boundaries (Dijkstra); and a
literal, step-by-step recursive transcription of Algorithm 4.1.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import unary_union

from hmpc.core.geometry import Zones, make_zones, segments_intersect
from hmpc.planning.heuristic import (
    heuristic_paths,
    heuristic_paths_many,
    path_length,
    shortest_heuristic_path,
    shortest_heuristic_path_matrix,
)
from hmpc.planning.params import PathParams

FIG_4_1_CIRCLES = [
    (21500.0, 15000.0, 6500.0),
    (28500.0, 15000.0, 6500.0),
    (25000.0, 35000.0, 8000.0),
]
FIG_4_1_START = (19000.0, 1000.0)
FIG_4_1_TARGET = (25000.0, 50000.0)


def fig_4_1_zones() -> Zones:
    return make_zones([("NFZ1", FIG_4_1_CIRCLES[:2], []), ("NFZ2", FIG_4_1_CIRCLES[2:], [])])


# --- independent oracles ---------------------------------------------------------------


def shapely_clear(path: np.ndarray, circles, polygons=(), shrink: float = 0.5) -> bool:
    """No part of the polyline lies in a zone shrunk by ``shrink`` m (shapely)."""
    shapes = [Point(cx, cy).buffer(r - shrink, quad_segs=256) for cx, cy, r in circles]
    shapes += [Polygon(p).buffer(-shrink) for p in polygons]
    return not LineString(path).intersects(unary_union(shapes))


def min_clearance(path: np.ndarray, circles) -> float:
    """Least (distance to centre - radius) over the polyline's segments, m (analytic)."""
    a, b = path[:-1], path[1:]
    best = math.inf
    for cx, cy, r in circles:
        for (ax, ay), (bx, by) in zip(a.tolist(), b.tolist(), strict=True):
            dx, dy = bx - ax, by - ay
            l2 = dx * dx + dy * dy
            t = 0.0 if l2 == 0 else max(0.0, min(1.0, ((cx - ax) * dx + (cy - ay) * dy) / l2))
            best = min(best, math.dist((ax + t * dx, ay + t * dy), (cx, cy)) - r)
    return best


def geodesic_length(start, target, circles, n: int = 180, pad: float = 1.0) -> float:
    """Length (m) of the shortest path around the circles: visibility graph + Dijkstra.

    Nodes: start, target and n points per circle on a circle of radius slightly above
    r + pad, so that chords between neighbours stay outside; the result is an upper bound
    within a few metres of the true shortest length.
    """
    circles = np.asarray(circles, dtype=float)
    nodes = [np.asarray(start, float)[None], np.asarray(target, float)[None]]
    th = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    for cx, cy, r in circles:
        rr = (r + pad) / np.cos(np.pi / n)
        p = np.c_[cx + rr * np.cos(th), cy + rr * np.sin(th)]
        inside = np.any(
            np.hypot(p[:, :1] - circles[:, 0], p[:, 1:] - circles[:, 1]) < circles[:, 2], axis=1
        )
        nodes.append(p[~inside])
    pts = np.concatenate(nodes)
    i, j = np.triu_indices(len(pts), 1)
    a, d = pts[i], pts[j] - pts[i]
    l2 = np.sum(d * d, axis=1)
    ok = np.ones(len(i), dtype=bool)
    for cx, cy, r in circles:
        t = np.clip(((cx - a[:, 0]) * d[:, 0] + (cy - a[:, 1]) * d[:, 1]) / l2, 0.0, 1.0)
        ok &= np.hypot(a[:, 0] + t * d[:, 0] - cx, a[:, 1] + t * d[:, 1] - cy) >= r
    w = np.sqrt(l2)
    graph = sp.coo_matrix((w[ok], (i[ok], j[ok])), shape=(len(pts), len(pts))).tocsr()
    return float(dijkstra(graph, directed=False, indices=0)[1])


def reference_algorithm_4_1(start, target, zones, step=2000.0, heading_step_deg=5.0, margin=0.0):
    """Literal recursive Algorithm 4.1: one step at a time, every heading tested each step."""
    t = np.asarray(target, float)
    n_head = int(math.ceil(360.0 / heading_step_deg - 1e-9))
    max_steps = int(4 * math.dist(start, target) / step) + 50
    found: list[np.ndarray] = []
    counter = {"branches": 1}

    def clear(p, q) -> bool:
        return not bool(segments_intersect(zones, p, q, margin))

    def straight(path, n):
        while True:
            p = path[-1]
            d = math.dist(p, t)
            q = t if d <= step else p + step * (t - p) / d
            if clear(p, q):
                path = [*path, q]
                if d <= step:
                    found.append(np.array(path))
                    return
                n += 1
                continue
            if n > max_steps:
                return
            counter["branches"] += 2
            bypass(path, n, +1)
            bypass(path, n, -1)
            return

    def bypass(path, n, sign):
        while True:
            p = path[-1]
            d = math.dist(p, t)
            base = math.atan2(t[1] - p[1], t[0] - p[0])
            ang = base + sign * np.deg2rad(np.arange(n_head) * heading_step_deg)
            length = np.full(n_head, step)
            length[0] = min(step, d)
            ends = p + length[:, None] * np.c_[np.cos(ang), np.sin(ang)]
            free = ~segments_intersect(zones, np.broadcast_to(p, ends.shape), ends, margin)
            if not free.any():
                return
            k = int(np.argmax(free))
            n += 1
            if k == 0 and d <= step:
                found.append(np.array([*path, t]))
                return
            path = [*path, ends[k]]
            if n > max_steps:
                return
            if k == 0:
                straight(path, n)
                return

    if not segments_intersect(zones, np.asarray(start, float), np.asarray(start, float), margin):
        straight([np.asarray(start, float)], 0)
    return found, counter["branches"]


# --- helpers ---------------------------------------------------------------------------


def assert_valid_path(path, start, target, step, circles, polygons=()):
    assert path.ndim == 2 and path.shape[1] == 2
    np.testing.assert_array_equal(path[0], start)
    np.testing.assert_array_equal(path[-1], target)
    seg = np.hypot(*np.diff(path, axis=0).T)
    np.testing.assert_allclose(seg[:-1], step, rtol=1e-9)
    assert 0 < seg[-1] <= step * (1 + 1e-9)
    assert shapely_clear(path, circles, polygons)
    if circles:
        assert min_clearance(path, circles) >= -1e-6


# --- Figure 4.1 ------------------------------------------------------------------------


def test_figure_4_1_gives_four_clear_paths():
    paths = heuristic_paths(FIG_4_1_START, FIG_4_1_TARGET, fig_4_1_zones())
    lengths = sorted(path_length(p) for p in paths)
    print("\nFigure 4.1 path lengths (m):", [round(x, 1) for x in lengths])
    assert len(paths) == 4
    for p in paths:
        assert_valid_path(p, FIG_4_1_START, FIG_4_1_TARGET, 2000.0, FIG_4_1_CIRCLES)
    path, length = shortest_heuristic_path(FIG_4_1_START, FIG_4_1_TARGET, fig_4_1_zones())
    assert path is not None
    assert length == pytest.approx(lengths[0], abs=1e-6)
    assert length == pytest.approx(54086.9, abs=1.0)  # regression value of this implementation
    optimum = geodesic_length(FIG_4_1_START, FIG_4_1_TARGET, FIG_4_1_CIRCLES)
    print(f"Figure 4.1 true shortest length (visibility graph): {optimum:.1f} m")
    assert optimum * (1 - 1e-3) <= length <= optimum * 1.06


def test_figure_4_1_paths_go_both_ways_round_each_zone():
    paths = heuristic_paths(FIG_4_1_START, FIG_4_1_TARGET, fig_4_1_zones())
    # Side of zone 1 (x at y = 15000) and of zone 2 (x at y = 35000) for each path.
    sides = set()
    for p in paths:
        by_zone1 = (p[:, 1] > 12000.0) & (p[:, 1] < 18000.0)
        by_zone2 = (p[:, 1] > 32000.0) & (p[:, 1] < 38000.0)
        sides.add((np.median(p[by_zone1, 0]) < 25000.0, np.median(p[by_zone2, 0]) < 25000.0))
    assert sides == {(True, True), (True, False), (False, True), (False, False)}


# --- Section 4.4.4 ---------------------------------------------------------------------

S444_CIRCLES = [(13000.0, 17000.0, 5000.0), (20000.0, 17000.0, 5000.0), (8500.0, 28000.0, 4000.0)]
S444_UAVS = np.array([(16000, 5000), (17000, 5000), (18000, 5000), (19000, 5000)], dtype=float)
S444_TARGETS = np.array([(10000, 45000), (35000, 45000)], dtype=float)


def s444_zones() -> Zones:
    return make_zones([("NFZ1", S444_CIRCLES[:2], []), ("NFZ2", S444_CIRCLES[2:], [])])


def test_section_4_4_4_matrix_is_clear_and_near_optimal():
    paths, lengths = shortest_heuristic_path_matrix(S444_UAVS, S444_TARGETS, s444_zones())
    assert lengths.shape == (4, 2)
    for i in range(4):
        for k in range(2):
            p = paths[i][k]
            assert p is not None
            assert_valid_path(p, S444_UAVS[i], S444_TARGETS[k], 2000.0, S444_CIRCLES)
            assert lengths[i, k] == pytest.approx(path_length(p), rel=1e-12)
            opt = geodesic_length(S444_UAVS[i], S444_TARGETS[k], S444_CIRCLES, n=120)
            assert opt * (1 - 1e-3) <= lengths[i, k] <= opt * 1.15


# --- against the literal transcription -------------------------------------------------


def random_case(rng: np.random.Generator):
    n_c = int(rng.integers(1, 4))
    circles = [
        (float(rng.uniform(5e3, 25e3)), float(rng.uniform(8e3, 30e3)), float(rng.uniform(2e3, 6e3)))
        for _ in range(n_c)
    ]
    zones = make_zones([(f"z{i}", [c], []) for i, c in enumerate(circles)])
    while True:
        start = rng.uniform([0, 0], [30e3, 3e3])
        target = rng.uniform([0, 35e3], [30e3, 40e3])
        if not segments_intersect(zones, start, start) and not segments_intersect(
            zones, target, target
        ):
            return circles, zones, start, target


def test_matches_literal_recursive_transcription():
    rng = np.random.default_rng(0)
    compared = 0
    for _ in range(25):
        circles, zones, start, target = random_case(rng)
        ref, n_branches = reference_algorithm_4_1(start, target, zones)
        if n_branches > 64:
            continue
        got = heuristic_paths(start, target, zones)
        assert len(got) == len(ref)
        for a, b in zip(sorted(got, key=path_length), sorted(ref, key=path_length), strict=True):
            assert a.shape == b.shape
            np.testing.assert_allclose(a, b, atol=1e-6)
        for p in got:
            assert_valid_path(p, start, target, 2000.0, circles)
        compared += 1
    assert compared >= 20


def test_many_equals_one_by_one():
    rng = np.random.default_rng(1)
    cases = [random_case(rng) for _ in range(6)]
    zones = cases[0][1]
    starts = np.array([c[2] for c in cases])
    targets = np.array([c[3] for c in cases])
    many = heuristic_paths_many(starts, targets, zones)
    for s, t, got in zip(starts, targets, many, strict=True):
        one = heuristic_paths(s, t, zones)
        assert len(one) == len(got)
        for a, b in zip(one, got, strict=True):
            np.testing.assert_array_equal(a, b)


# --- other zones, margin, edge cases ---------------------------------------------------


def test_no_zones_is_straight():
    path, length = shortest_heuristic_path((0.0, 0.0), (3000.0, 4000.0), Zones(),
                                           PathParams(step=2000.0))
    assert path is not None
    np.testing.assert_allclose(path, [[0, 0], [1200, 1600], [2400, 3200], [3000, 4000]])
    assert length == pytest.approx(5000.0)


def test_target_within_one_step():
    path, length = shortest_heuristic_path((0.0, 0.0), (300.0, 400.0), Zones())
    assert path is not None
    np.testing.assert_array_equal(path, [[0, 0], [300, 400]])
    assert length == pytest.approx(500.0)


def test_margin_keeps_inflated_distance():
    margin = 700.0
    zones = s444_zones()
    for k in range(2):
        params = PathParams(margin=margin)
        path, _ = shortest_heuristic_path(S444_UAVS[0], S444_TARGETS[k], zones, params)
        assert path is not None
        assert min_clearance(path, S444_CIRCLES) >= margin - 1e-6


def test_polygon_zone_is_avoided():
    square = [(8000.0, 10000.0), (22000.0, 10000.0), (22000.0, 20000.0), (8000.0, 20000.0)]
    zones = make_zones([("box", [], [square])])
    paths = heuristic_paths((15000.0, 0.0), (16000.0, 30000.0), zones)
    # One path each side; a branch that resumes straight at a corner and is blocked again by
    # the same zone branches again (literal Algorithm 4.1), giving longer extra paths.
    sides = {bool(np.median(p[(p[:, 1] > 11000) & (p[:, 1] < 19000), 0]) < 15000) for p in paths}
    assert sides == {True, False}
    for p in paths:
        assert_valid_path(p, (15000.0, 0.0), (16000.0, 30000.0), 2000.0, [], [square])
    _, length = shortest_heuristic_path((15000.0, 0.0), (16000.0, 30000.0), zones)
    assert length == pytest.approx(min(path_length(p) for p in paths))
    assert length < 42000.0


def test_target_inside_zone_is_unreachable_quickly():
    t0 = time.perf_counter()
    path, length = shortest_heuristic_path((19000.0, 1000.0), (25000.0, 35000.0), fig_4_1_zones())
    assert path is None and length == math.inf
    assert heuristic_paths((25000.0, 35000.0), (0.0, 0.0), fig_4_1_zones()) == []
    assert time.perf_counter() - t0 < 0.5


def test_enclosed_target_terminates():
    # A ring of overlapping circles around the target: no zone contains it, no path exists.
    th = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    ring = [(20000 + 8000 * math.cos(a), 30000 + 8000 * math.sin(a), 2500.0) for a in th]
    zones = make_zones([("ring", ring, [])])
    t0 = time.perf_counter()
    path, length = shortest_heuristic_path((20000.0, 0.0), (20000.0, 30000.0), zones)
    assert path is None and length == math.inf
    assert time.perf_counter() - t0 < 2.0


def test_branch_budget_bounds_the_search():
    paths = heuristic_paths(FIG_4_1_START, FIG_4_1_TARGET, fig_4_1_zones(),
                            PathParams(max_branches=3))
    assert len(paths) <= 2


def test_path_length():
    assert path_length([[0, 0], [3, 4], [3, 10]]) == pytest.approx(11.0)
    assert path_length([[1, 1]]) == 0.0


def test_bad_points():
    with pytest.raises(ValueError, match="start and target"):
        heuristic_paths((0, 0, 0), (1, 1), Zones())
    with pytest.raises(ValueError, match="finite"):
        heuristic_paths_many([[0, np.nan]], [[1, 1]], Zones())
    with pytest.raises(ValueError, match="same shape"):
        heuristic_paths_many([[0, 0]], [[1, 1], [2, 2]], Zones())
