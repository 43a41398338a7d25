"""Vectorized zone tests against shapely (an independent implementation)."""

from __future__ import annotations

import numpy as np
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import unary_union

from hmpc.geometry import contains, distance_to_zones, make_zones, segments_intersect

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
