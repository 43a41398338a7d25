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

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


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


def signed_area(vertices: ArrayLike) -> float:
    """Shoelace signed area of a polygon, m^2 (positive when counter-clockwise)."""
    v = np.asarray(vertices, dtype=float)
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _edges(polygons: tuple[FloatArray, ...]) -> tuple[FloatArray, FloatArray]:
    if not polygons:
        return np.zeros((0, 2)), np.zeros((0, 2))
    a = np.concatenate(polygons)
    b = np.concatenate([np.roll(p, -1, axis=0) for p in polygons])
    return a, b


def _point_in_polygon(points: FloatArray, poly: FloatArray) -> BoolArray:
    """Even-odd ray casting; points (..., 2) -> bool (...). Boundary points may go either way."""
    x = points[..., 0, None]
    y = points[..., 1, None]
    xa, ya = poly[:, 0], poly[:, 1]
    xb, yb = np.roll(xa, -1), np.roll(ya, -1)
    straddle = (ya > y) != (yb > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xcross = xa + (y - ya) * (xb - xa) / (yb - ya)
    crossings = straddle & (x < xcross)
    return np.asarray(np.count_nonzero(crossings, axis=-1) % 2 == 1)


def point_segment_distance(p: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distance (m) from points ``p`` to segments ``a``-``b``; all (..., 2), broadcast."""
    ab = b - a
    ap = p - a
    denom = np.sum(ab * ab, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 0, np.sum(ap * ab, axis=-1) / denom, 0.0)
    s = np.clip(s, 0.0, 1.0)
    closest = a + s[..., None] * ab
    return np.asarray(np.linalg.norm(p - closest, axis=-1))


def _cross(u: FloatArray, v: FloatArray) -> FloatArray:
    return np.asarray(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0])


def segment_segment_distance(
    a: FloatArray, b: FloatArray, c: FloatArray, d: FloatArray
) -> FloatArray:
    """Distance (m) between segments ``a-b`` and ``c-d`` (all (..., 2)); 0 if they cross."""
    r = b - a
    s = d - c
    denom = _cross(r, s)
    ca = c - a
    with np.errstate(divide="ignore", invalid="ignore"):
        t = _cross(ca, s) / denom
        u = _cross(ca, r) / denom
    crossing = (denom != 0) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    dist = np.minimum(
        np.minimum(point_segment_distance(a, c, d), point_segment_distance(b, c, d)),
        np.minimum(point_segment_distance(c, a, b), point_segment_distance(d, a, b)),
    )
    return np.asarray(np.where(crossing, 0.0, dist))


def _segments_hit_circles(c: FloatArray, a: FloatArray, b: FloatArray, margin: float) -> BoolArray:
    """Whether segments a-b (..., 2) pass within ``r + margin`` of any circle centre.

    The hot path of every planner and controller: squared distances, per-component
    arithmetic, one circle at a time (few circles, many segments).
    """
    ax, ay = a[..., 0], a[..., 1]
    dx, dy = b[..., 0] - ax, b[..., 1] - ay
    dd = dx * dx + dy * dy
    inv = np.divide(1.0, dd, out=np.zeros_like(dd), where=dd > 0)
    hit = np.zeros(ax.shape, dtype=bool)
    for cx, cy, r in c:
        fx, fy = ax - cx, ay - cy
        s = np.clip(-(fx * dx + fy * dy) * inv, 0.0, 1.0)
        px, py = fx + s * dx, fy + s * dy
        hit |= px * px + py * py < (r + margin) ** 2
    return hit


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
    out = np.zeros(p.shape[:-1], dtype=bool)
    if len(zones.circles):
        c = zones.circles
        d2 = (p[..., None, 0] - c[:, 0]) ** 2 + (p[..., None, 1] - c[:, 1]) ** 2
        out |= np.any(d2 < (c[:, 2] + margin) ** 2, axis=-1)
    for poly in zones.polygons:
        inside = _point_in_polygon(p, poly)
        if margin > 0:
            a, b = _edges((poly,))
            near = np.min(point_segment_distance(p[..., None, :], a, b), axis=-1) < margin
            inside = inside | near
        out |= inside
    return out


def segments_intersect(
    zones: Zones, a: ArrayLike, b: ArrayLike, margin: float = 0.0
) -> BoolArray:
    """Whether each straight segment ``a``-``b`` enters the interior of any zone.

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
        ea, eb = zones.edges
        # Interior entry: a proper crossing of an edge, or an end point (or midpoint) inside.
        r = (b - a)[..., None, :]
        s = eb - ea
        denom = _cross(r, s)
        ca = ea - a[..., None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = _cross(ca, s) / denom
            u = _cross(ca, r) / denom
        eps = 1e-12
        proper = (denom != 0) & (t > eps) & (t < 1 - eps) & (u > eps) & (u < 1 - eps)
        out |= np.any(proper, axis=-1)
        mid = 0.5 * (a + b)
        for poly in zones.polygons:
            out |= _point_in_polygon(a, poly) | _point_in_polygon(b, poly)
            out |= _point_in_polygon(mid, poly)
        if margin > 0:
            dist = segment_segment_distance(a[..., None, :], b[..., None, :], ea, eb)
            out |= np.any(dist < margin, axis=-1)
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
    for poly in zones.polygons:
        a, b = _edges((poly,))
        d = np.min(point_segment_distance(p[..., None, :], a, b), axis=-1)
        d = np.where(_point_in_polygon(p, poly), -d, d)
        best = np.minimum(best, d)
    return best
