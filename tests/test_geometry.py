"""Vectorized zone tests against shapely (an independent implementation)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, MultiPoint, Point, Polygon
from shapely.ops import unary_union

from hmpc.core.geometry import contains, distance_to_zones, make_zones, segments_intersect

POLY = [[0.0, 0.0], [4000.0, 0.0], [4000.0, 3000.0], [2000.0, 1000.0], [0.0, 3000.0]]  # concave


def _zones():
    return make_zones(
        [
            ("A", [(10000.0, 10000.0, 3000.0), (14000.0, 10000.0, 2500.0)], []),
            ("B", [], [POLY]),
        ]
    )


def _shapely():
    a = unary_union([Point(10000, 10000).buffer(3000, quad_segs=512),
                     Point(14000, 10000).buffer(2500, quad_segs=512)])
    return unary_union([a, Polygon(POLY)])


def test_contains_matches_shapely() -> None:
    rng = np.random.default_rng(0)
    pts = rng.uniform([-1000, -1000], [18000, 14000], size=(4000, 2))
    ours = contains(_zones(), pts)
    geom = _shapely()
    dist = np.array([geom.boundary.distance(Point(p)) for p in pts])
    theirs = np.array([geom.contains(Point(p)) for p in pts])
    far = dist > 1.0  # shapely's circles are polygons; compare away from the boundary
    assert np.array_equal(ours[far], theirs[far])
    assert ours.sum() > 300


def test_segments_match_shapely() -> None:
    rng = np.random.default_rng(1)
    a = rng.uniform([-1000, -1000], [18000, 14000], size=(3000, 2))
    b = a + rng.normal(0, 3000, size=a.shape)
    ours = segments_intersect(_zones(), a, b)
    geom = _shapely()
    inner = geom.buffer(-1.0)
    outer = geom.buffer(1.0)
    for k in range(len(a)):
        seg = LineString([a[k], b[k]])
        if seg.intersects(inner):
            assert ours[k], k
        elif not seg.intersects(outer):
            assert not ours[k], k


def test_margin_inflates() -> None:
    z = make_zones([("A", [(-5000.0, 0.0, 1000.0)], []), ("B", [], [POLY])])
    assert not contains(z, np.array([-5000.0, 1050.0]))
    assert contains(z, np.array([-5000.0, 1050.0]), margin=100.0)
    # 50 m below the polygon's bottom edge
    assert not contains(z, np.array([2000.0, -50.0]))
    assert contains(z, np.array([2000.0, -50.0]), margin=100.0)
    a, b = np.array([-7000.0, 1050.0]), np.array([-3000.0, 1050.0])
    assert not segments_intersect(z, a, b)
    assert segments_intersect(z, a, b, 100.0)
    a, b = np.array([1000.0, -50.0]), np.array([3000.0, -50.0])
    assert not segments_intersect(z, a, b)
    assert segments_intersect(z, a, b, 100.0)


def test_tangent_segment_is_outside() -> None:
    z = make_zones([("A", [(0.0, 0.0, 1000.0)], [])])
    assert not segments_intersect(z, np.array([-5000.0, 1000.0]), np.array([5000.0, 1000.0]))
    assert segments_intersect(z, np.array([-5000.0, 999.0]), np.array([5000.0, 999.0]))


def test_segment_through_concavity_of_polygon() -> None:
    z = make_zones([("B", [], [POLY])])
    # Across both arms of the V-shaped notch.
    assert segments_intersect(z, np.array([-500.0, 2000.0]), np.array([4500.0, 2000.0]))
    # Inside the notch (outside the polygon), no crossing.
    assert not segments_intersect(z, np.array([1500.0, 2000.0]), np.array([2500.0, 2000.0]))
    # Ends exactly on two vertices, the segment running through the interior.
    assert segments_intersect(z, np.array([0.0, 0.0]), np.array([4000.0, 3000.0]))


def test_signed_distance() -> None:
    z = make_zones([("A", [(0.0, 0.0, 1000.0)], [])])
    d = distance_to_zones(z, np.array([[0.0, 0.0], [3000.0, 0.0]]))
    np.testing.assert_allclose(d, [-1000.0, 2000.0])


# -- vertex and boundary cases: exact, against shapely ------------------------------------

SQUARE = [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]]
L_SHAPE = [[0.0, 0.0], [6.0, 0.0], [6.0, 2.0], [2.0, 2.0], [2.0, 6.0], [0.0, 6.0]]


@pytest.mark.parametrize(
    ("a", "b", "expected"),
    [
        ((-2.0, -2.0), (6.0, 6.0), True),  # the diagonal: in and out through two vertices
        ((-1.0, -1.0), (12.0, 12.0), True),  # the same, ends and midpoint all outside
        ((0.0, 0.0), (4.0, 4.0), True),  # the diagonal itself, ends on the vertices
        ((-2.0, 2.0), (2.0, 6.0), False),  # grazes the vertex (0, 4) from outside
        ((-2.0, 0.0), (6.0, 0.0), False),  # runs along the bottom edge, beyond both ends
        ((1.0, 0.0), (3.0, 0.0), False),  # lies inside the bottom edge
        ((0.0, 0.0), (4.0, 0.0), False),  # is the bottom edge
        ((2.0, -3.0), (2.0, 0.0), False),  # ends on the boundary
        ((0.0, 0.0), (-3.0, -1.0), False),  # leaves a vertex outward
        ((4.0, 0.0), (0.0, 4.0), True),  # the other diagonal, vertex to vertex
        ((2.0, 2.0), (2.0, 2.0), True),  # a point inside
        ((4.0, 4.0), (4.0, 4.0), False),  # a point on a vertex
    ],
)
def test_square_vertex_cases(a, b, expected) -> None:
    z = make_zones([("S", [], [SQUARE])])
    assert bool(segments_intersect(z, np.array(a), np.array(b))) is expected
    assert relates_inside(Polygon(SQUARE), a, b) is expected  # the oracle agrees


def test_through_a_reflex_vertex_along_an_edge() -> None:
    z = make_zones([("L", [], [L_SHAPE])])
    # Along the edge y = 2 from outside, through the reflex vertex (2, 2) into the interior.
    assert segments_intersect(z, np.array([8.0, 2.0]), np.array([1.0, 2.0]))
    # Along the edge y = 2, stopping at the reflex vertex: on the boundary only.
    assert not segments_intersect(z, np.array([8.0, 2.0]), np.array([2.0, 2.0]))
    # Through the notch corner diagonally: (2, 2) only, the notch side.
    assert not segments_intersect(z, np.array([4.0, 4.0]), np.array([2.0, 2.0]))
    assert segments_intersect(z, np.array([4.0, 4.0]), np.array([1.0, 1.0]))


def relates_inside(poly: Polygon, a, b) -> bool:
    """Oracle: whether segment a-b meets the polygon's interior (shapely, DE-9IM)."""
    if tuple(a) == tuple(b):
        return bool(poly.contains(Point(a)))
    return bool(LineString([a, b]).relate_pattern(poly, "T********"))


def _star(n: int, r_out: int, r_in: int, cx: int, cy: int) -> list[tuple[int, int]]:
    out = []
    for k in range(2 * n):
        r = r_out if k % 2 == 0 else r_in
        ang = math.pi * k / n
        out.append((cx + round(r * math.cos(ang)), cy + round(r * math.sin(ang))))
    return out


@st.composite
def _polygon(draw: st.DrawFn) -> list[tuple[int, int]]:
    kind = draw(st.sampled_from(["convex", "star", "comb", "fixed"]))
    if kind == "convex":
        pts = draw(st.lists(st.tuples(st.integers(-20, 20), st.integers(-20, 20)),
                            min_size=3, max_size=12))
        hull = MultiPoint(pts).convex_hull
        assume(isinstance(hull, Polygon) and hull.area > 0)
        return [(int(x), int(y)) for x, y in hull.exterior.coords[:-1]]
    if kind == "star":
        n = draw(st.integers(3, 8))
        r_out = draw(st.integers(6, 20))
        poly = _star(n, r_out, draw(st.integers(1, r_out - 1)), 0, 0)
        assume(Polygon(poly).is_valid)
        return poly
    if kind == "comb":  # teeth of width w and height h on a base of height 2
        teeth, w, h = draw(st.integers(1, 4)), draw(st.integers(1, 3)), draw(st.integers(1, 6))
        pts = [(0, 0), (2 * w * (teeth - 1) + w, 0)]
        for i in reversed(range(teeth)):
            pts += [(2 * w * i + w, 2 + h), (2 * w * i, 2 + h)]
            pts += [(2 * w * i, 2), (2 * w * i - w, 2)] if i else []
        return pts
    return [tuple(map(int, v)) for v in draw(st.sampled_from([SQUARE, L_SHAPE, POLY_SMALL]))]


POLY_SMALL = [[0, 0], [4, 0], [4, 3], [2, 1], [0, 3]]  # concave V notch


_COEF = (-2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0, 3.0)
_SEG_SPEC = st.lists(
    st.tuples(st.integers(0, 4), st.integers(0, 99), st.integers(0, 99),
              st.integers(-25, 25), st.integers(-25, 25), st.integers(-25, 25),
              st.integers(-25, 25)),
    min_size=1, max_size=24,
)


def _segments(poly: list[tuple[int, int]], spec: list[tuple[int, ...]]) -> list[tuple]:
    """Segments through two vertices, along edges, through one vertex, from a corner and at
    random, from integer draws (so that "on a vertex" is exact in floating point).
    """
    v = np.array(poly, dtype=float)
    n = len(v)
    out = []
    for kind, i, j, p, q, x, y in spec:
        i %= n
        ca, cb = _COEF[p % len(_COEF)], _COEF[q % len(_COEF)]
        if kind <= 1:  # through vertices i and j, or along edge i
            d = v[(i + 1) % n if kind == 1 else j % n] - v[i]
            a, b = v[i] + ca * d, v[i] + cb * d
        elif kind == 2:  # through vertex i in a direction of small integers
            d = np.array([x % 11 - 5, y % 11 - 5], dtype=float)
            a, b = v[i] + ca * d, v[i] + cb * d
        else:  # from vertex i, or from (p, q), to (x, y)
            a = v[i] if kind == 3 else np.array([p, q], dtype=float)
            b = np.array([x, y], dtype=float)
        out.append((tuple(a.tolist()), tuple(b.tolist())))
    return out


@pytest.mark.slow
@settings(max_examples=120, deadline=None, derandomize=True)
@given(data=st.data())
def test_segments_exact_against_shapely(data: st.DataObject) -> None:
    poly = data.draw(_polygon())
    other = [(x + 100, y) for x, y in data.draw(_polygon())]  # a second, disjoint polygon
    segs = _segments(poly, data.draw(_SEG_SPEC)) + _segments(other, data.draw(_SEG_SPEC))
    z = make_zones([("A", [], [poly]), ("B", [], [other])])
    a = np.array([s[0] for s in segs])
    b = np.array([s[1] for s in segs])
    ours = segments_intersect(z, a, b)
    shapes = [Polygon(poly), Polygon(other)]
    theirs = [any(relates_inside(g, sa, sb) for g in shapes) for sa, sb in segs]
    assert ours.tolist() == theirs


@settings(max_examples=60, deadline=None, derandomize=True)
@given(data=st.data(), margin=st.floats(0.05, 3.0))
def test_margin_is_interior_or_within_margin(data: st.DataObject, margin: float) -> None:
    poly = data.draw(_polygon())
    segs = _segments(poly, data.draw(_SEG_SPEC))
    z = make_zones([("A", [], [poly])])
    a = np.array([s[0] for s in segs])
    b = np.array([s[1] for s in segs])
    ours = segments_intersect(z, a, b, margin)
    g = Polygon(poly)
    for k, (sa, sb) in enumerate(segs):
        geom = Point(sa) if sa == sb else LineString([sa, sb])
        d = geom.distance(g.exterior)
        if abs(d - margin) > 1e-9:
            assert ours[k] == (relates_inside(g, sa, sb) or d < margin), (sa, sb)
