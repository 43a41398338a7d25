"""No-fly zones and the vectorized geometric tests every other module relies on.

A no-fly zone is a union of circles and simple polygons (thesis section 4.4.1 uses unions
of circles; section 4.4.4 notes that polygons serve equally well).  All zones of a scenario
are compiled once into flat arrays (:class:`Zones`) so that containment and
segment-crossing tests run over many points, segments, control options and UAVs at once.

Conventions: metres, 2-D local Cartesian plane, x east, y north.  "Inside" means strictly
inside: a point on a boundary is outside, so a path that grazes a zone is admissible.
A ``margin`` (m) inflates every zone by that distance (a safety buffer).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hmpc.core.arrays import BoolArray, FloatArray
from hmpc.core.polygons import _crossings_odd, _edges, _Polygon, signed_area
from hmpc.core.segments import (
    _point_segment_distance,
    _segment_segment_distance,
    _segments_hit_circles,
)


@dataclass(frozen=True)
class Zones:
    """All no-fly zones of a scenario compiled into arrays.

    Attributes
    ----------
    circles : (C, 3) float array, m
        Rows ``(cx, cy, radius)``.
    circle_zone : (C,) int array
        Index of the zone each circle belongs to.
    polygons : tuple of (V_k, 2) float arrays, m
        Vertices of each simple polygon, counter-clockwise, not repeated at the end.
    polygon_zone : (P,) int array
        Index of the zone each polygon belongs to.
    names : tuple of str
        Zone names, indexed by the zone indices above.
    """

    circles: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    circle_zone: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    polygons: tuple[FloatArray, ...] = ()
    polygon_zone: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    names: tuple[str, ...] = ()

    @property
    def empty(self) -> bool:
        """True when there is no zone at all."""
        return len(self.circles) == 0 and len(self.polygons) == 0

    @property
    def n_zones(self) -> int:
        """Number of named zones."""
        return len(self.names)

    @property
    def edges(self) -> tuple[FloatArray, FloatArray]:
        """All polygon edges as ``(start, end)``, each (E, 2), m."""
        return _edges(self.polygons)

    def subset(self, zone_index: int) -> Zones:
        """The single zone ``zone_index`` as its own :class:`Zones`."""
        cm = self.circle_zone == zone_index
        pm = [i for i, z in enumerate(self.polygon_zone) if z == zone_index]
        return Zones(
            circles=self.circles[cm],
            circle_zone=np.zeros(int(cm.sum()), dtype=np.int64),
            polygons=tuple(self.polygons[i] for i in pm),
            polygon_zone=np.zeros(len(pm), dtype=np.int64),
            names=(self.names[zone_index],),
        )


def make_zones(
    zones: Sequence[tuple[str, Sequence[tuple[float, float, float]], Sequence[ArrayLike]]],
) -> Zones:
    """Compile ``[(name, [(cx, cy, r), ...], [polygon_vertices, ...]), ...]`` into :class:`Zones`.

    Polygon vertices are re-oriented counter-clockwise; a closing vertex equal to the first
    is dropped.
    """
    circles: list[tuple[float, float, float]] = []
    czone: list[int] = []
    polys: list[FloatArray] = []
    pzone: list[int] = []
    names: list[str] = []
    for k, (name, circs, pgons) in enumerate(zones):
        names.append(name)
        for c in circs:
            circles.append((float(c[0]), float(c[1]), float(c[2])))
            czone.append(k)
        for pg in pgons:
            v = np.asarray(pg, dtype=float).reshape(-1, 2)
            if len(v) > 1 and np.allclose(v[0], v[-1]):
                v = v[:-1]
            if signed_area(v) < 0:
                v = v[::-1].copy()
            polys.append(v)
            pzone.append(k)
    return Zones(
        circles=np.asarray(circles, dtype=float).reshape(-1, 3),
        circle_zone=np.asarray(czone, dtype=np.int64),
        polygons=tuple(polys),
        polygon_zone=np.asarray(pzone, dtype=np.int64),
        names=tuple(names),
    )


@dataclass(frozen=True, eq=False)
class _PolygonTable:
    """The polygons of a :class:`Zones` as :class:`_Polygon` edge arrays, with their
    bounding boxes ``(xmin, ymin, xmax, ymax)`` (P, 4), m, and a padding ``pad`` (m)
    far above the rounding error of any test on them (see :func:`_far_from_polygons`).
    """

    polygons: tuple[_Polygon, ...]
    box: FloatArray
    pad: float


_T = TypeVar("_T")


def _kept(zones: Zones, key: str, build: Callable[[], _T]) -> _T:
    """``build()``, computed once per :class:`Zones` and kept on it under ``key`` (a cache
    on the frozen dataclass, not a field).
    """
    value = zones.__dict__.get(key)
    if value is None:
        value = build()
        object.__setattr__(zones, key, value)
    return value


def _polygon_table(zones: Zones) -> _PolygonTable:
    """The zones' polygons as edge arrays, built once per :class:`Zones` and kept on it."""

    def build() -> _PolygonTable:
        polys = tuple(_Polygon.of(p) for p in zones.polygons)
        box = np.array([[*p.min(axis=0), *p.max(axis=0)] for p in zones.polygons]
                       ).reshape(-1, 4)
        scale = float(np.max(np.abs(box))) if len(box) else 0.0
        return _PolygonTable(polys, box, _BOX_PAD * (1.0 + scale))

    return _kept(zones, "_polygon_table", build)


#: Relative padding of the polygon boxes for :func:`_far_from_polygons`: about 10^7 times
#: the rounding error of the ray-casting and distance arithmetic.
_BOX_PAD = 1e-9


def _far_from_polygons(table: _PolygonTable, p: FloatArray, margin: float) -> BoolArray:
    """(..., P): whether point ``p`` (..., 2) lies outside polygon ``k``'s box grown by
    ``max(margin, 0)`` plus the padding.

    Such a point is outside the polygon for
    :func:`~hmpc.core.polygons._point_in_polygon` exactly, not just
    mathematically: above or below the box no edge straddles its ray, right of it every
    edge crossing lies left of the point, left of it every one of the (even number of)
    straddling edges is crossed.  And its distance from every edge exceeds ``margin``.
    """
    g = max(margin, 0.0) + table.pad
    box = table.box
    x, y = p[..., 0, None], p[..., 1, None]
    far = (x < box[:, 0] - g) | (x > box[:, 2] + g)
    far |= (y < box[:, 1] - g) | (y > box[:, 3] + g)
    return np.asarray(far)



def _circle_columns(zones: Zones) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The zones' circle centres' x and y and their radii (C,), m, contiguous, read-only,
    built once per :class:`Zones` and kept on it.
    """

    def build() -> tuple[FloatArray, FloatArray, FloatArray]:
        cx, cy, r = (np.ascontiguousarray(zones.circles[:, k]) for k in range(3))
        for a in (cx, cy, r):
            a.flags.writeable = False
        return cx, cy, r

    return _kept(zones, "_circle_columns", build)


def contains(zones: Zones, points: ArrayLike, margin: float = 0.0) -> BoolArray:
    """Whether each point lies strictly inside any zone inflated by ``margin``.

    Parameters
    ----------
    zones : Zones
        The compiled no-fly zones.
    points : (..., 2) float array
        Points, m.
    margin : float, m
        Inflation of every zone (0: the zones themselves).

    Returns
    -------
    (...) bool array
    """
    p = np.asarray(points, dtype=float)
    if not zones.polygons and p.ndim == 2 and len(p) * len(zones.circles) <= _SCALAR_PAIRS:
        return _contains_few(zones, p, margin)
    if len(zones.circles):
        # (x - cx)^2 + (y - cy)^2 < (r + margin)^2, in place on contiguous columns (kept
        # on the zones): the same products and sums, fewer numpy calls per recorder sample
        cx, cy, r = _circle_columns(zones)
        d2 = p[..., 0, None] - cx
        d2 *= d2
        dy = p[..., 1, None] - cy
        dy *= dy
        d2 += dy
        r2 = r + margin
        r2 *= r2
        out = np.asarray((d2 < r2).any(axis=-1))
    else:
        out = np.zeros(p.shape[:-1], dtype=bool)
    if zones.polygons:
        table = _polygon_table(zones)
        todo = ~_far_from_polygons(table, p, margin)  # (..., P)
        for k in np.flatnonzero(todo.reshape(-1, len(table.polygons)).any(axis=0)):
            e = table.polygons[k]
            inside = _crossings_odd(p, e)
            if margin > 0:
                dist = _point_segment_distance(p[..., 0, None], p[..., 1, None],
                                               e.xa, e.ya, e.dx, e.dy)
                inside = inside | (np.min(dist, axis=-1) < margin)
            out |= inside
    return out


#: Up to this many point-circle pairs (circles only) :func:`contains` loops in plain floats.
_SCALAR_PAIRS = 64


def _contains_few(zones: Zones, p: FloatArray, margin: float) -> BoolArray:
    """:func:`contains` of a few points (N, 2) and circles in plain floats: the same IEEE
    operations in the same order, so the same answers, without numpy's per-call overhead
    (10 us of a 110 us ``hmpc serve`` tick, issue 30).
    """
    out = np.zeros(len(p), dtype=bool)
    circles = zones.circles.tolist()
    for i, (x, y) in enumerate(p.tolist()):
        for cx, cy, r in circles:
            dx, dy, rm = x - cx, y - cy, r + margin
            if dx * dx + dy * dy < rm * rm:
                out[i] = True
                break
    return out


def segments_intersect(
    zones: Zones, a: ArrayLike, b: ArrayLike, margin: float = 0.0
) -> BoolArray:
    """Whether each straight segment ``a``-``b`` enters the interior of any zone.

    Exact for polygons, vertex cases included: a segment that crosses no edge properly
    meets a polygon's boundary only at vertices lying on it, at its own end points or along
    edges it runs on, so the segment enters the interior exactly when a piece between
    consecutive touched vertices has its midpoint strictly inside (a piece on an edge is on
    the boundary, hence outside).  So a segment along a square's diagonal (entering and
    leaving through two vertices) is caught; one that grazes a vertex, runs along an edge
    or ends on the boundary is not.  Tolerances: :data:`_PARAM_EPS` on the crossing
    parameters and :data:`_TOUCH_M` (m) for "on a vertex" and "on the boundary".

    Parameters
    ----------
    zones : Zones
        The compiled no-fly zones.
    a, b : (..., 2) float arrays, m
        Segment end points (broadcast against each other).
    margin : float, m
        Inflation of every zone.

    Returns
    -------
    (...) bool array
        True where some point of the segment is strictly inside an (inflated) zone.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a, b = np.broadcast_arrays(a, b)
    out = np.zeros(a.shape[:-1], dtype=bool)
    if len(zones.circles):
        out |= _segments_hit_circles(zones.circles, a, b, margin)
    if zones.polygons:
        table = _edge_table(zones)
        flat = out.reshape(-1)
        af, bf = a.reshape(-1, 2), b.reshape(-1, 2)
        lo, hi = np.minimum(af, bf), np.maximum(af, bf)
        todo = np.flatnonzero(~flat & table.near(lo, hi, 0.0))
        if len(todo):
            flat[todo] = _segments_enter_polygons(table, af[todo], bf[todo])
        if margin > 0:
            todo = np.flatnonzero(~flat & table.near(lo, hi, margin))
            if len(todo):
                dist = _segment_segment_distance(
                    af[todo, 0, None], af[todo, 1, None], bf[todo, 0, None], bf[todo, 1, None],
                    table.ax, table.ay, table.bx, table.by)
                flat[todo] = np.any(dist < margin, axis=-1)
        out = flat.reshape(out.shape)
    return out


#: Relative tolerance on the segment and edge parameters of a proper crossing.
_PARAM_EPS = 1e-12
#: Distance (m) within which a vertex counts as on a segment, a point as on an edge.
_TOUCH_M = 1e-9


@dataclass(frozen=True, eq=False)
class _EdgeTable:
    """All polygon edges of a :class:`Zones` as flat component arrays (E,), m.

    ``start`` holds the index of each polygon's first edge (for ``np.*.reduceat``),
    ``box`` each polygon's bounding box ``(xmin, ymin, xmax, ymax)`` (P, 4), ``bx``, ``by``
    the edges' ends ``a + d``.
    """

    ax: FloatArray
    ay: FloatArray
    dx: FloatArray
    dy: FloatArray
    start: NDArray[np.intp]
    box: FloatArray
    bx: FloatArray = field(init=False)
    by: FloatArray = field(init=False)

    def __post_init__(self) -> None:
        # The edges' ends as the margin test has always taken them: start + direction.
        object.__setattr__(self, "bx", self.ax + self.dx)
        object.__setattr__(self, "by", self.ay + self.dy)

    def near(self, lo: FloatArray, hi: FloatArray, margin: float) -> BoolArray:
        """Whether each segment's bounding box, from corner ``lo`` to corner ``hi`` (S, 2),
        meets some polygon's box grown by ``margin`` (a segment that does not can neither
        enter nor come within ``margin`` of one).
        """
        lo = lo[:, None, :]
        hi = hi[:, None, :]
        box = self.box
        hit = (hi[..., 0] >= box[:, 0] - margin) & (lo[..., 0] <= box[:, 2] + margin)
        hit &= (hi[..., 1] >= box[:, 1] - margin) & (lo[..., 1] <= box[:, 3] + margin)
        return np.asarray(hit.any(axis=1))


def _edge_table(zones: Zones) -> _EdgeTable:
    """The zones' polygon edges, built once per :class:`Zones` and kept on it."""

    def build() -> _EdgeTable:
        ea, eb = _edges(zones.polygons)
        d = eb - ea
        start = np.cumsum([0] + [len(p) for p in zones.polygons[:-1]]).astype(np.intp)
        box = np.array([[*p.min(axis=0), *p.max(axis=0)] for p in zones.polygons])
        return _EdgeTable(ea[:, 0].copy(), ea[:, 1].copy(), d[:, 0].copy(), d[:, 1].copy(),
                          start, box)

    return _kept(zones, "_edge_table", build)


def _segments_enter_polygons(e: _EdgeTable, a: FloatArray, b: FloatArray) -> BoolArray:
    """Whether segments ``a``-``b`` (S, 2) enter the interior of any polygon (margin 0).

    A proper crossing of an edge enters; otherwise the segment is cut at the vertices on it
    and each piece's midpoint is tested with :func:`_strictly_inside_polygons`.
    """
    rx, ry = (b[:, 0] - a[:, 0])[:, None], (b[:, 1] - a[:, 1])[:, None]
    cx, cy = e.ax - a[:, 0, None], e.ay - a[:, 1, None]  # (S, E): a to each vertex
    denom = rx * e.dy - ry * e.dx
    tn = cx * e.dy - cy * e.dx
    un = cx * ry - cy * rx  # |un| / |r|: distance of the vertex from the segment's line
    eps = _PARAM_EPS
    with np.errstate(divide="ignore", invalid="ignore"):
        t = tn / denom
        u = un / denom
        proper = (t > eps) & (t < 1 - eps) & (u > eps) & (u < 1 - eps)
        rr = rx * rx + ry * ry
        tv = (cx * rx + cy * ry) / rr
    out: BoolArray = np.asarray(proper.any(axis=1))
    touch = (np.abs(un) <= _TOUCH_M * np.sqrt(rr)) & (tv > eps) & (tv < 1 - eps)
    touch &= ~out[:, None]
    cut = touch.any(axis=1)
    plain = np.flatnonzero(~out & ~cut)
    if len(plain):  # no vertex on the segment: one piece
        out[plain] = _strictly_inside_polygons(e, 0.5 * (a[plain] + b[plain]))
    rows = np.flatnonzero(cut)
    if len(rows):
        n_cut = int(touch[rows].sum(axis=1).max())
        ts = np.sort(np.where(touch[rows], tv[rows], 1.0), axis=1)[:, :n_cut]
        ts = np.concatenate([np.zeros((len(rows), 1)), ts, np.ones((len(rows), 1))], axis=1)
        tm = 0.5 * (ts[:, :-1] + ts[:, 1:])  # padding pieces sit at b: harmless
        r = b[rows] - a[rows]
        pts = a[rows, None, :] + tm[..., None] * r[:, None, :]
        hit = _strictly_inside_polygons(e, pts.reshape(-1, 2))
        out[rows] = hit.reshape(len(rows), -1).any(axis=1)
    return out


def _strictly_inside_polygons(e: _EdgeTable, p: FloatArray) -> BoolArray:
    """Whether points (N, 2) lie inside some polygon farther than :data:`_TOUCH_M` from its
    boundary (even-odd ray casting per polygon, then a distance check on the candidates).
    """
    x, y = p[:, 0, None], p[:, 1, None]
    ya, yb = e.ay, e.ay + e.dy
    straddle = (ya > y) != (yb > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xcross = e.ax + (y - ya) * (e.dx / e.dy)
    crossings = (straddle & (x < xcross)).astype(np.int8)
    pip = (np.add.reduceat(crossings, e.start, axis=1) & 1).astype(bool)  # (N, P)
    cand = np.flatnonzero(pip.any(axis=1))
    if not len(cand):
        return np.zeros(len(p), dtype=bool)
    qx, qy = x[cand] - e.ax, y[cand] - e.ay
    dd = e.dx * e.dx + e.dy * e.dy
    s = np.clip((qx * e.dx + qy * e.dy) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    ox, oy = qx - s * e.dx, qy - s * e.dy
    dist2 = np.minimum.reduceat(ox * ox + oy * oy, e.start, axis=1)
    out = np.zeros(len(p), dtype=bool)
    out[cand] = np.any(pip[cand] & (dist2 > _TOUCH_M**2), axis=1)
    return out


def distance_to_zones(zones: Zones, points: ArrayLike) -> FloatArray:
    """Signed distance (m) from each point to the nearest zone boundary: negative inside.

    For a union of circles the value inside is exact only where one circle dominates;
    it is used for reporting and plots, never for admissibility.
    """
    p = np.asarray(points, dtype=float)
    best = np.full(p.shape[:-1], np.inf)
    if len(zones.circles):
        c = zones.circles
        d = np.hypot(p[..., None, 0] - c[:, 0], p[..., None, 1] - c[:, 1]) - c[:, 2]
        best = np.minimum(best, np.min(d, axis=-1))
    for e in _polygon_table(zones).polygons:
        d = np.min(_point_segment_distance(p[..., 0, None], p[..., 1, None],
                                           e.xa, e.ya, e.dx, e.dy), axis=-1)
        d = np.where(_crossings_odd(p, e), -d, d)
        best = np.minimum(best, d)
    return best
