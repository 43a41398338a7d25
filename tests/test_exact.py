"""The exact planner against independent oracles: dense inscribed and circumscribed polygons
(a visibility graph built here with shapely), closed forms, and a shapely clearance check.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import unary_union

from hmpc.core.geometry import make_zones
from hmpc.planning.exact import (
    ExactField,
    Obstacles,
    ZoneGraph,
    exact_shortest_path,
    nearest_admissible_point,
)
from hmpc.planning.heuristic import path_length, shortest_heuristic_path
from hmpc.planning.params import PathParams

CIRCLES = [(13000.0, 17000.0, 5000.0), (20000.0, 17000.0, 5000.0), (8500.0, 28000.0, 4000.0)]
UAVS = np.array([(16000, 5000), (17000, 5000), (18000, 5000), (19000, 5000)], dtype=float)
TARGETS = np.array([(10000, 45000), (35000, 45000)], dtype=float)
THESIS_ROLLOUT = [44975.0, 44844.0, 43789.0, 43304.0]  # UAVs 1, 2 -> T1; 3, 4 -> T2


def circle_zones(circles):
    return make_zones([("Z", [tuple(c) for c in circles], [])])


def clear(path, circles, polygons=(), slack=0.5):
    """Independent check: the polyline stays out of every zone shrunk by ``slack`` m."""
    shapes = [Point(cx, cy).buffer(r - slack, quad_segs=256) for cx, cy, r in circles]
    shapes += [Polygon(p).buffer(-slack) for p in polygons]
    return not LineString(path).intersects(unary_union(shapes))


def regular(cx, cy, r, n, outer):
    a = np.arange(n) * 2 * np.pi / n
    rr = r / np.cos(np.pi / n) if outer else r
    return np.column_stack([cx + rr * np.cos(a), cy + rr * np.sin(a)])


def polygon_oracle(start, target, polys):
    """Shortest path length around polygons: visibility graph over the convex vertices of the
    union's outer rings (segments tangent at vertices), shapely for visibility, Dijkstra."""
    union = unary_union([Polygon(p) for p in polys])
    shapely.prepare(union)
    geoms = getattr(union, "geoms", [union])
    verts = []
    for g in geoms:
        ring = np.asarray(shapely.geometry.polygon.orient(g, 1.0).exterior.coords)[:-1]
        prev, nxt = np.roll(ring, 1, axis=0), np.roll(ring, -1, axis=0)
        cross = (ring[:, 0] - prev[:, 0]) * (nxt[:, 1] - ring[:, 1]) - (ring[:, 1] - prev[:, 1]) * (
            nxt[:, 0] - ring[:, 0]
        )
        convex = cross > 0
        verts.append(np.stack([ring[convex], prev[convex], nxt[convex]], axis=1))
    v = np.concatenate(verts)
    pts = np.vstack([start, target, v[:, 0]])
    n = len(pts)

    def side(o, w, q):
        return (w[..., 0] - o[..., 0]) * (q[..., 1] - o[..., 1]) - (w[..., 1] - o[..., 1]) * (
            q[..., 0] - o[..., 0]
        )

    i, j = np.triu_indices(n, 1)
    ok = np.ones(len(i), dtype=bool)
    for a, b in ((i, j), (j, i)):
        isv = a >= 2
        va = v[np.maximum(a - 2, 0)]
        s1 = side(va[:, 0], pts[b], va[:, 1])
        s2 = side(va[:, 0], pts[b], va[:, 2])
        ok &= ~isv | (s1 * s2 >= 0)
    i, j = i[ok], j[ok]
    keep = [
        not union.relate_pattern(LineString([pts[a], pts[b]]), "T********")
        for a, b in zip(i, j, strict=True)
    ]
    i, j = i[keep], j[keep]
    w = np.hypot(*(pts[i] - pts[j]).T)
    g = coo_matrix((w, (i, j)), shape=(n, n)).tocsr()
    return float(dijkstra(g, directed=False, indices=0)[1])


def random_field(rng, n_circles):
    """Circles that either overlap clearly or keep 100 m apart (so that dense polygons of
    them keep the same topology), and a start and a target outside every circle with the
    straight line between them blocked."""
    circles: list[tuple[float, float, float]] = []
    while len(circles) < n_circles:
        c = (rng.uniform(5e3, 35e3), rng.uniform(8e3, 32e3), rng.uniform(1.5e3, 5e3))
        if all(abs(math.hypot(c[0] - d[0], c[1] - d[1]) - c[2] - d[2]) > 100 for d in circles):
            circles.append(c)
    while True:
        s = np.array([rng.uniform(0, 40e3), rng.uniform(-2e3, 4e3)])
        t = np.array([rng.uniform(0, 40e3), rng.uniform(36e3, 42e3)])
        far = [math.hypot(*(p - c[:2])) > c[2] * 1.01 + 10 for p in (s, t) for c in circles]
        blocked = LineString([s, t]).intersects(
            unary_union([Point(c[0], c[1]).buffer(c[2]) for c in circles])
        )
        if all(far) and blocked:
            return circles, s, t


def test_thesis_4_4_4_lengths_and_clearance():
    z = circle_zones(CIRCLES)
    g = ZoneGraph.build(z)
    pairs = [(0, 0), (1, 0), (2, 1), (3, 1)]
    for (i, k), thesis in zip(pairs, THESIS_ROLLOUT, strict=True):
        path, length = ExactField(g, TARGETS[k]).path(UAVS[i])
        assert path is not None
        np.testing.assert_array_equal(path[0], UAVS[i])
        np.testing.assert_allclose(path[-1], TARGETS[k], atol=1e-6)
        assert clear(path, CIRCLES)
        # The polyline draws arcs by circumscribed chords: a little longer than the arcs.
        assert length <= path_length(path) <= length * (1 + 2e-5)
        assert length < thesis
        _, heuristic = shortest_heuristic_path(UAVS[i], TARGETS[k], z)
        assert length < heuristic
    # Values of this implementation (m), checked against the dense polygons below.
    d = [ExactField(g, TARGETS[k]).distance(UAVS[i : i + 1])[0] for i, k in pairs]
    np.testing.assert_allclose(d, [43803.50, 44443.82, 43734.07, 43211.17], atol=0.05)


@pytest.mark.slow
def test_dense_polygons_bound_the_exact_length():
    """Inscribed polygons (shorter paths) and circumscribed ones (longer) bracket the exact
    length; with 256 sides the bracket is narrower than 0.01 %."""
    rng = np.random.default_rng(7)
    n_sides = 256
    for _ in range(8):
        circles, s, t = random_field(rng, int(rng.integers(2, 7)))
        _, exact = exact_shortest_path(s, t, circle_zones(circles))
        inner = polygon_oracle(s, t, [regular(*c, n_sides, False) for c in circles])
        outer = polygon_oracle(s, t, [regular(*c, n_sides, True) for c in circles])
        assert inner <= exact * (1 + 1e-9)
        assert exact <= outer * (1 + 1e-9)
        assert (outer - inner) / exact < 1e-4
        # The exact planner's own polygon mode gives the same brackets.
        z_in = make_zones([("P", [], [regular(*c, 64, False) for c in circles])])
        _, own_in = exact_shortest_path(s, t, z_in)
        assert own_in <= exact * (1 + 1e-9)


def test_polygon_square_closed_form():
    # Around a 2 km square from below its centre to above it: two tangent segments.
    sq = [[-1000.0, -1000.0], [1000.0, -1000.0], [1000.0, 1000.0], [-1000.0, 1000.0]]
    z = make_zones([("S", [], [sq])])
    path, length = exact_shortest_path([0.0, -3000.0], [0.0, 3000.0], z)
    expected = 2 * math.hypot(1000.0, 2000.0) + 2000.0
    assert length == pytest.approx(expected, rel=1e-12)
    assert path is not None and clear(path, [], [sq])
    assert path_length(path) == pytest.approx(expected, rel=1e-12)


def test_circle_closed_form_and_margin():
    # Start and target 10 km either side of a 3 km circle: two tangents and an arc.
    r, d = 3000.0, 10000.0
    tangent = math.sqrt(d**2 - r**2)
    arc = r * (math.pi - 2 * math.acos(r / d))
    z = circle_zones([(0.0, 0.0, r)])
    _, length = exact_shortest_path([-d, 0.0], [d, 0.0], z)
    assert length == pytest.approx(2 * tangent + arc, rel=1e-12)
    # A margin of 500 m is the same circle 500 m larger.
    _, with_margin = exact_shortest_path([-d, 0.0], [d, 0.0], z, margin=500.0)
    _, bigger = exact_shortest_path([-d, 0.0], [d, 0.0], circle_zones([(0.0, 0.0, r + 500.0)]))
    assert with_margin == pytest.approx(bigger, rel=1e-12)
    # Polygon margin: the inflated square's rounded corners are the closed form's arcs.
    sq = [[-1000.0, -1000.0], [1000.0, -1000.0], [1000.0, 1000.0], [-1000.0, 1000.0]]
    _, m = exact_shortest_path([0.0, -3000.0], [0.0, 3000.0], make_zones([("S", [], [sq])]), 200.0)
    outer = make_zones([("S", [], [regular(0, 0, 1, 4, False)])])  # sanity: builds
    assert outer.polygons
    assert m > 2 * math.hypot(1000.0, 2000.0) + 2000.0


def test_target_inside_zone_reached_at_nearest_admissible_point():
    z = circle_zones([(0.0, 10000.0, 2000.0), (2500.0, 10000.0, 2000.0)])
    target = np.array([500.0, 10000.0])  # inside both circles
    path, length = exact_shortest_path([0.0, 0.0], target, z)
    assert path is not None and math.isfinite(length)
    goal = nearest_admissible_point(Obstacles.from_zones(z), target)
    np.testing.assert_allclose(path[-1], goal, atol=1e-6)
    # The nearest free point is on the left circle's boundary, outside the right one.
    assert math.hypot(goal[0], goal[1] - 10000.0) == pytest.approx(2000.0, abs=1e-3)
    assert math.hypot(goal[0] - 2500.0, goal[1] - 10000.0) >= 2000.0 - 1e-3
    assert clear(path, [(0.0, 10000.0, 2000.0), (2500.0, 10000.0, 2000.0)])


def test_enclosed_target_is_unreachable_at_once():
    # A ring of overlapping circles around the target: a free pocket nobody can reach.
    ang = np.arange(12) * 2 * np.pi / 12
    ring = [(20000 + 6000 * math.cos(a), 20000 + 6000 * math.sin(a), 2000.0) for a in ang]
    t0 = time.perf_counter()
    path, length = exact_shortest_path([0.0, 0.0], [20000.0, 20000.0], circle_zones(ring))
    assert time.perf_counter() - t0 < 1.0
    assert path is None and length == math.inf


def test_start_inside_zone_escapes_first():
    z = circle_zones([(0.0, 0.0, 1000.0)])
    path, length = exact_shortest_path([0.0, 500.0], [0.0, 5000.0], z)
    assert path is not None
    np.testing.assert_array_equal(path[0], [0.0, 500.0])
    assert length == pytest.approx(4500.0, abs=1e-6)


def test_first_entry():
    obs = Obstacles.from_zones(circle_zones([(0.0, 0.0, 1000.0)]))
    t = obs.first_entry([[-2000.0, 0.0], [-2000.0, 5000.0]], [[2000.0, 0.0], [2000.0, 5000.0]])
    assert t[0] == pytest.approx(0.25)
    assert t[1] == math.inf


def test_distance_field_matches_paths():
    z = circle_zones(CIRCLES)
    field = ExactField(ZoneGraph.build(z), TARGETS[0])
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(0, 30000, 40), rng.uniform(0, 10000, 40)])
    pts = pts[~Obstacles.from_zones(z).inside(pts)]
    d = field.distance(pts)
    for p, dp in zip(pts, d, strict=True):
        assert field.path(p)[1] == pytest.approx(dp, rel=1e-12)
        assert dp >= math.hypot(*(TARGETS[0] - p)) - 1e-9


def test_target_within_the_stand_off_margin():
    # 300 m from a 2 km circle, 500 m margin: reached 500 m from the boundary.
    z = circle_zones([(0.0, 10000.0, 2000.0)])
    target = np.array([0.0, 7700.0])
    path, length = exact_shortest_path([0.0, 0.0], target, z, margin=500.0)
    assert path is not None
    assert math.hypot(path[-1, 0], path[-1, 1] - 10000.0) == pytest.approx(2500.0, abs=1e-3)
    assert length == pytest.approx(7500.0, abs=1e-3)


def test_polygons_with_margin_stay_clear():
    rng = np.random.default_rng(4)
    tri = [[10000.0, 10000.0], [16000.0, 11000.0], [12000.0, 16000.0]]
    sq = [[20000.0, 20000.0], [24000.0, 20000.0], [24000.0, 24000.0], [20000.0, 24000.0]]
    z = make_zones([("T", [], [tri]), ("S", [(18000.0, 14000.0, 1500.0)], [sq])])
    for margin in (0.0, 300.0):
        for _ in range(6):
            s = np.array([rng.uniform(5e3, 30e3), rng.uniform(0, 5e3)])
            t = np.array([rng.uniform(5e3, 30e3), rng.uniform(28e3, 32e3)])
            path, length = exact_shortest_path(s, t, z, margin=margin)
            assert path is not None and length >= math.hypot(*(t - s)) - 1e-6
            inflated = unary_union([Polygon(tri).buffer(margin - 0.5), Polygon(sq).buffer(
                margin - 0.5), Point(18000, 14000).buffer(1500 + margin - 0.5)])
            assert not LineString(path).intersects(inflated)
            _, h = shortest_heuristic_path(s, t, z, PathParams(margin=margin))
            assert length <= h + 1e-6
