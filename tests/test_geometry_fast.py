"""The component-form and box-skipping geometry kernels against the vector form they replaced.

The references below are the former code of :mod:`hmpc.core.geometry` verbatim (``np.roll`` per
call, sums and norms over the last axis, every polygon tested for every point).  The new
kernels must agree with them bit for bit, sign of zero included, on random fields whose
coordinates sit on a grid so that points land exactly on vertices and edges, and on points
just outside the polygons' boxes (where :func:`hmpc.core.geometry._far_from_polygons` starts to
skip a polygon).
"""

from __future__ import annotations

import numpy as np
import pytest

from hmpc.control.terminal import circle_curve_clear
from hmpc.core.geometry import Zones, contains, distance_to_zones, make_zones, segments_intersect
from hmpc.core.polygons import _point_in_polygon
from hmpc.core.segments import point_segment_distance, segment_segment_distance


def _pip_ref(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    x = points[..., 0, None]
    y = points[..., 1, None]
    xa, ya = poly[:, 0], poly[:, 1]
    xb, yb = np.roll(xa, -1), np.roll(ya, -1)
    straddle = (ya > y) != (yb > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xcross = xa + (y - ya) * (xb - xa) / (yb - ya)
    return np.asarray(np.count_nonzero(straddle & (x < xcross), axis=-1) % 2 == 1)


def _psd_ref(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    ap = p - a
    denom = np.sum(ab * ab, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 0, np.sum(ap * ab, axis=-1) / denom, 0.0)
    s = np.clip(s, 0.0, 1.0)
    return np.asarray(np.linalg.norm(p - (a + s[..., None] * ab), axis=-1))


def _cross_ref(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.asarray(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0])


def _ssd_ref(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    r, s, ca = b - a, d - c, c - a
    denom = _cross_ref(r, s)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = _cross_ref(ca, s) / denom
        u = _cross_ref(ca, r) / denom
    crossing = (denom != 0) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    dist = np.minimum(np.minimum(_psd_ref(a, c, d), _psd_ref(b, c, d)),
                      np.minimum(_psd_ref(c, a, b), _psd_ref(d, a, b)))
    return np.asarray(np.where(crossing, 0.0, dist))


def _contains_ref(zones: Zones, p: np.ndarray, margin: float) -> np.ndarray:
    out = np.zeros(p.shape[:-1], dtype=bool)
    if len(zones.circles):
        c = zones.circles
        d2 = (p[..., None, 0] - c[:, 0]) ** 2 + (p[..., None, 1] - c[:, 1]) ** 2
        out |= np.any(d2 < (c[:, 2] + margin) ** 2, axis=-1)
    for poly in zones.polygons:
        inside = _pip_ref(p, poly)
        if margin > 0:
            dist = _psd_ref(p[..., None, :], poly, np.roll(poly, -1, axis=0))
            inside = inside | (np.min(dist, axis=-1) < margin)
        out |= inside
    return out


def _distance_ref(zones: Zones, p: np.ndarray) -> np.ndarray:
    best = np.full(p.shape[:-1], np.inf)
    if len(zones.circles):
        c = zones.circles
        d = np.hypot(p[..., None, 0] - c[:, 0], p[..., None, 1] - c[:, 1]) - c[:, 2]
        best = np.minimum(best, np.min(d, axis=-1))
    for poly in zones.polygons:
        d = np.min(_psd_ref(p[..., None, :], poly, np.roll(poly, -1, axis=0)), axis=-1)
        best = np.minimum(best, np.where(_pip_ref(p, poly), -d, d))
    return best


def _same(new: np.ndarray, ref: np.ndarray) -> None:
    new, ref = np.asarray(new), np.asarray(ref)
    assert new.shape == ref.shape and new.dtype == ref.dtype
    assert np.array_equal(new, ref, equal_nan=True)
    assert np.array_equal(np.signbit(new), np.signbit(ref))


def _field(rng: np.random.Generator, q: float) -> tuple[Zones, list[np.ndarray], np.ndarray]:
    """Random polygons on a grid of step ``q`` (m), a square, a circle, and test points:
    grid points, every vertex, edge midpoints, random points, and points one ulp to a
    hundred metres outside the polygons' boxes."""
    polys = [np.round(rng.uniform(-5, 5, (int(rng.integers(3, 8)), 2))) * q for _ in range(2)]
    polys.append(np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]) * q)
    zones = make_zones([("a", [(float(rng.integers(-5, 5)) * q, 0.0, q)], polys[:1]),
                        ("b", [], polys[1:])])
    verts = np.concatenate(zones.polygons)
    mids = np.concatenate([0.5 * (p + np.roll(p, -1, axis=0)) for p in zones.polygons])
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    out = []
    for gap in (0.0, 1e-300, 1e-12 * q, 1e-6 * q, 1e2):
        out += [[lo[0] - gap, rng.uniform(lo[1], hi[1])], [hi[0] + gap, rng.uniform(lo[1], hi[1])],
                [rng.uniform(lo[0], hi[0]), lo[1] - gap], [rng.uniform(lo[0], hi[0]), hi[1] + gap]]
    pts = np.concatenate([np.round(rng.uniform(-7, 7, (40, 2)) * 2) / 2 * q, verts, mids,
                          rng.uniform(-7, 7, (12, 2)) * q, np.array(out),
                          [[np.inf, 0.0], [0.0, -np.inf], [np.nan, 0.0]]])
    return zones, polys, pts


@pytest.mark.parametrize("q", [0.5, 1.0, 100.0, 1e4])
def test_fast_geometry_matches_vector_form(q: float) -> None:
    rng = np.random.default_rng(int(q * 10))
    for _ in range(15):
        zones, polys, pts = _field(rng, q)
        for margin in (0.0, 0.5 * q, 1e-12 * q, -1.0):
            _same(contains(zones, pts, margin), _contains_ref(zones, pts, margin))
            _same(contains(zones, pts[3], margin), _contains_ref(zones, pts[3], margin))
        grid = pts[: len(pts) // 3 * 3].reshape(-1, 3, 2)
        _same(contains(zones, grid), _contains_ref(zones, grid, 0.0))
        fin = pts[np.isfinite(pts).all(axis=1)]
        _same(distance_to_zones(zones, fin), _distance_ref(zones, fin))
        for poly in polys:
            _same(_point_in_polygon(pts, poly), _pip_ref(pts, poly))
        a = fin
        b = np.roll(a, 3, axis=0)
        b[::5] = a[::5]  # degenerate segments
        c, d = np.roll(a, 1, axis=0), np.roll(a, 7, axis=0)
        d[::4] = c[::4]
        _same(point_segment_distance(a[:, None], c, d), _psd_ref(a[:, None], c, d))
        _same(segment_segment_distance(a, b, c, d), _ssd_ref(a, b, c, d))
        _same(segment_segment_distance(a[:20, None], b[:20, None], c, d),
              _ssd_ref(a[:20, None], b[:20, None], c, d))


def test_margin_segments_and_circle_curves_match_vector_form() -> None:
    """``segments_intersect`` with a margin and ``circle_curve_clear`` on fields where the
    references are the pieces above (edges against segments, distances to a circle's centre)."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        zones, _, pts = _field(rng, 10.0)
        fin = pts[np.isfinite(pts).all(axis=1)]
        a, b = fin, np.roll(fin, 5, axis=0)
        ea = np.concatenate(zones.polygons)
        eb = np.concatenate([np.roll(p, -1, axis=0) for p in zones.polygons])
        margin = 3.0
        hit = segments_intersect(zones, a, b, margin)
        # Where the margin decides (no zone entered), the distance to some edge or circle does.
        near_edge = np.any(_ssd_ref(a[:, None], b[:, None], ea, eb) < margin, axis=1)
        plain = segments_intersect(zones, a, b, 0.0)
        circ = segments_intersect(make_zones([("c", [tuple(c) for c in zones.circles], [])]),
                                  a, b, margin)
        assert np.array_equal(hit, plain | near_edge | circ)
        radii = rng.uniform(1.0, 80.0, len(fin))
        ok = circle_curve_clear(zones, fin, radii, 2.0)
        ref = np.ones(len(fin), dtype=bool)
        for cx, cy, r in zones.circles:
            dc = np.hypot(fin[:, 0] - cx, fin[:, 1] - cy)
            ref &= (dc > radii + r + 2.0) | (dc + r + 2.0 < radii)
        for poly in zones.polygons:
            d_min = np.min(_psd_ref(fin[:, None, :], poly, np.roll(poly, -1, axis=0)), axis=-1)
            d_min = np.where(_pip_ref(fin, poly), 0.0, d_min)
            d_max = np.max(np.hypot(fin[:, None, 0] - poly[:, 0], fin[:, None, 1] - poly[:, 1]),
                           axis=-1)
            ref &= (d_min > radii + 2.0) | (d_max + 2.0 < radii)
        assert np.array_equal(ok, ref)


def test_circles_at_once_matches_one_at_a_time(monkeypatch: pytest.MonkeyPatch) -> None:
    """:func:`_segments_hit_circles`'s all-circles-at-once branch against its loop over
    circles, on segments through, tangent to, ending on and degenerate near circles."""
    from hmpc.core import segments

    rng = np.random.default_rng(3)
    for _ in range(30):
        n = int(rng.integers(1, 7))
        c = np.column_stack([np.round(rng.uniform(-5, 5, (n, 2))), rng.integers(1, 4, n) * 1.0])
        a = np.round(rng.uniform(-8, 8, (50, 3, 2)))
        b = np.round(rng.uniform(-8, 8, (50, 3, 2)))
        b[::7] = a[::7]
        for margin in (0.0, 0.5, -0.25):
            fast = segments._segments_hit_circles(c, a, b, margin)
            monkeypatch.setattr(segments, "_CIRCLES_AT_ONCE", 0)
            slow = segments._segments_hit_circles(c, a, b, margin)
            monkeypatch.undo()
            assert fast.shape == slow.shape == (50, 3)
            assert np.array_equal(fast, slow)
