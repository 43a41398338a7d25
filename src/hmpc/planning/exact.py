"""Exact shortest paths around no-fly zones: a tangent visibility graph (not in the thesis).

The shortest obstacle-free path between two points around unions of circles and simple
polygons is made of straight segments tangent to the obstacles and arcs of circle
boundaries; it turns only at tangent points and at convex polygon vertices.  The graph here
holds exactly those pieces:

- nodes: the start, the target, every polygon vertex that is convex, and the tangent points
  of every tangent segment (point-to-circle tangents, the up to four bitangents of every pair
  of circles, circle-to-vertex tangents);
- edges: every tangent segment and vertex-to-vertex segment that enters no zone (grazing a
  boundary is admissible, as in :mod:`hmpc.geometry`), and, on each circle, the arc between
  angularly consecutive nodes when the arc lies on the *free* boundary: an arc part inside
  another circle or polygon of the union is not usable.  Segments at a polygon vertex are
  kept only when they are tangent there (both polygon edges on one side), the usual
  visibility-graph reduction.

Dijkstra (:func:`scipy.sparse.csgraph.dijkstra`) runs once per target over the graph of the
zones (built once and cached) plus the target's tangents; the distance from any point is
then the minimum over its own tangents of tangent length + arc to the next node + that
node's distance (:class:`ExactField`).  This gives both the planner and a cheap exact lower
bound on any path length, which the rollout planner uses to skip hopeless heading options.

``margin`` inflates every zone by that distance: a circle's radius grows by ``margin`` and a
polygon becomes the polygon, a rectangle of width ``margin`` outside each edge and a circle
of radius ``margin`` at each convex vertex (their union is exactly the inflated polygon).

Points inside an (inflated) zone.  A target inside a zone, or closer to one than ``margin``,
is replaced by the nearest admissible point (:func:`nearest_admissible_point`) and the path
ends there; so is a start, and the path then begins with the straight escape from the start
to that point.  A target that cannot be reached (a free pocket enclosed by zones) gives
``(None, inf)`` at once.

Lengths and polylines.  The reported length is the true length, arcs counted as arcs.  The
returned polyline replaces each arc by the circumscribed polygon's corners (every chord is
tangent to the circle, so it never enters it) with at most :data:`ARC_BULGE_M` between chord
and arc, so the polyline is longer than the reported length by a relative 2e-5 at most.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from hmpc.geometry import Zones, point_segment_distance

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: Geometric tolerance, m: a segment may touch a zone this deep and still count as grazing.
TOL = 1e-6
#: Largest distance (m) between an arc and the chords that draw it in a returned polyline.
ARC_BULGE_M = 0.25
_TWO_PI = 2.0 * math.pi
_CHUNK = 1 << 21  # segment-edge pairs tested at once


def _cross(u: FloatArray, v: FloatArray) -> FloatArray:
    return np.asarray(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0])


def _pip(p: FloatArray, poly: FloatArray) -> BoolArray:
    """Even-odd point in polygon; p (N, 2) -> (N,)."""
    x, y = p[:, 0, None], p[:, 1, None]
    xa, ya = poly[:, 0], poly[:, 1]
    xb, yb = np.roll(xa, -1), np.roll(ya, -1)
    straddle = (ya > y) != (yb > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = xa + (y - ya) * (xb - xa) / (yb - ya)
    return np.asarray(np.count_nonzero(straddle & (x < xc), axis=1) % 2 == 1)


@dataclass(frozen=True, eq=False)
class Obstacles:
    """Zones inflated by a margin, reduced to circles and plain polygons.

    Attributes
    ----------
    circles : (C, 3) float array, m
        ``(cx, cy, r)`` with r > 0, the margin included.
    polygons : tuple of (V_k, 2) float arrays, m
        Polygons whose interior is blocked (the zones' own and, with a margin, the edge
        rectangles).
    vertices : (N, 2) float array, m
        Convex polygon vertices that are graph nodes (margin 0 only; with a margin they
        are circles).
    vprev, vnext : (N, 2) float arrays, m
        The neighbouring vertices of each, for the tangency test.
    """

    circles: FloatArray
    polygons: tuple[FloatArray, ...]
    vertices: FloatArray
    vprev: FloatArray
    vnext: FloatArray

    @property
    def edges(self) -> tuple[FloatArray, FloatArray]:
        """All polygon edges ``(start, end)``, each (E, 2), m."""
        if not self.polygons:
            return np.zeros((0, 2)), np.zeros((0, 2))
        a = np.concatenate(self.polygons)
        return a, np.concatenate([np.roll(p, -1, axis=0) for p in self.polygons])

    @classmethod
    def from_zones(cls, zones: Zones, margin: float = 0.0) -> Obstacles:
        """Inflate ``zones`` by ``margin`` (m) and reduce them to circles and polygons."""
        if not margin >= 0:
            raise ValueError(f"margin must be >= 0 m, got {margin}")
        circles = [zones.circles[:, :2]] if len(zones.circles) else []
        radii = [zones.circles[:, 2] + margin] if len(zones.circles) else []
        polys: list[FloatArray] = []
        verts, vprev, vnext = [], [], []
        for poly in zones.polygons:
            prev, nxt = np.roll(poly, 1, axis=0), np.roll(poly, -1, axis=0)
            convex = _cross(poly - prev, nxt - poly) > 0
            polys.append(poly)
            if margin > 0:
                circles.append(poly[convex])
                radii.append(np.full(int(convex.sum()), margin))
                e = nxt - poly
                n = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.hypot(*e.T)[:, None] * margin
                for a, b, d in zip(poly, nxt, n, strict=True):
                    polys.append(np.array([a, b, b + d, a + d]))
            else:
                verts.append(poly[convex])
                vprev.append(prev[convex])
                vnext.append(nxt[convex])

        def cat(parts: list[FloatArray], width: int) -> FloatArray:
            return np.concatenate(parts).reshape(-1, width) if parts else np.zeros((0, width))

        c = np.column_stack([cat(circles, 2), np.concatenate(radii) if radii else np.zeros(0)])
        return cls(c, tuple(polys), cat(verts, 2), cat(vprev, 2), cat(vnext, 2))

    # -- point and segment tests -----------------------------------------------------------
    def inside(self, p: ArrayLike) -> BoolArray:
        """Whether points (N, 2) lie inside a zone deeper than :data:`TOL`."""
        q = np.asarray(p, dtype=float).reshape(-1, 2)
        out = np.zeros(len(q), dtype=bool)
        c = self.circles
        if len(c):
            d2 = (q[:, None, 0] - c[:, 0]) ** 2 + (q[:, None, 1] - c[:, 1]) ** 2
            out |= np.any(d2 < (c[:, 2] - TOL) ** 2, axis=1)
        for poly in self.polygons:
            cand = ~out & _pip(q, poly)
            if cand.any():
                a, b = poly, np.roll(poly, -1, axis=0)
                dist = point_segment_distance(q[cand, None, :], a, b).min(axis=1)
                out[np.flatnonzero(cand)[dist > TOL]] = True
        return out

    def blocked(self, a: ArrayLike, b: ArrayLike) -> BoolArray:
        """Whether segments ``a``-``b`` (S, 2) enter a zone deeper than :data:`TOL`."""
        a = np.asarray(a, dtype=float).reshape(-1, 2)
        b = np.asarray(b, dtype=float).reshape(-1, 2)
        out = np.zeros(len(a), dtype=bool)
        c = self.circles
        if len(c) and len(a):
            dist = point_segment_distance(c[:, :2], a[:, None, :], b[:, None, :])
            out |= np.any(dist < c[:, 2] - TOL, axis=1)
        if self.polygons and len(a):
            ea, eb = self.edges
            step = max(1, _CHUNK // max(len(ea), 1))
            for s in range(0, len(a), step):
                idx = s + np.flatnonzero(~out[s : s + step])
                out[idx] = self._blocked_by_polygons(a[idx], b[idx], ea, eb)
        return out

    def _blocked_by_polygons(
        self, a: FloatArray, b: FloatArray, ea: FloatArray, eb: FloatArray
    ) -> BoolArray:
        """Proper edge crossings, an inside midpoint, or an inside piece between touched
        vertices (a segment can enter a polygon through a vertex without crossing an edge).
        """
        r = b - a
        length = np.maximum(np.hypot(r[:, 0], r[:, 1]), 1e-300)
        s = eb - ea
        slen = np.maximum(np.hypot(s[:, 0], s[:, 1]), 1e-300)
        # Signed distances: edge ends from the segment's line, segment ends from the edge's.
        dc = _cross(r[:, None, :], ea - a[:, None, :]) / length[:, None]
        dd = _cross(r[:, None, :], eb - a[:, None, :]) / length[:, None]
        da = _cross(s, a[:, None, :] - ea) / slen
        db = _cross(s, b[:, None, :] - ea) / slen
        proper = (dc * dd < 0) & (np.minimum(abs(dc), abs(dd)) > TOL)
        proper &= (da * db < 0) & (np.minimum(abs(da), abs(db)) > TOL)
        out: BoolArray = np.asarray(proper.any(axis=1), dtype=bool)
        mid = 0.5 * (a + b)
        for poly in self.polygons:
            out |= self._inside_polygon(mid, poly)
        # Segments passing through a vertex (inside their span): test each piece between.
        len2 = np.maximum(np.sum(r * r, axis=1), 1e-300)  # a zero-length segment: t = 0
        t = np.sum((ea - a[:, None, :]) * r[:, None, :], axis=2) / len2[:, None]
        touch = (abs(dc) <= TOL) & (t * length[:, None] > TOL) & ((1 - t) * length[:, None] > TOL)
        rows = np.flatnonzero(touch.any(axis=1) & ~out)
        if len(rows):
            ts = np.sort(np.where(touch[rows], t[rows], 1.0), axis=1)
            ts = np.concatenate([np.zeros((len(rows), 1)), ts], axis=1)
            tm = 0.5 * (ts[:, :-1] + ts[:, 1:])
            pts = a[rows, None, :] + tm[..., None] * r[rows, None, :]
            flat = pts.reshape(-1, 2)
            hit = np.zeros(len(flat), dtype=bool)
            for poly in self.polygons:
                hit |= self._inside_polygon(flat, poly)
            out[rows] = hit.reshape(len(rows), -1).any(axis=1)
        return out

    def first_entry(self, a: ArrayLike, b: ArrayLike) -> FloatArray:
        """Fraction in [0, 1] of each segment ``a``-``b`` (S, 2) at which it first meets a
        zone's boundary going inside (0 when ``a`` is inside; inf when it never enters).
        """
        a = np.asarray(a, dtype=float).reshape(-1, 2)
        b = np.asarray(b, dtype=float).reshape(-1, 2)
        d = b - a
        out = np.full(len(a), np.inf)
        c = self.circles
        if len(c):
            f = a[:, None, :] - c[:, :2]
            qa = np.maximum(np.sum(d * d, axis=1), 1e-300)[:, None]
            qb = 2 * np.sum(f * d[:, None, :], axis=2)
            qc = np.sum(f * f, axis=2) - c[:, 2] ** 2
            disc = qb**2 - 4 * qa * qc
            sq = np.sqrt(np.maximum(disc, 0.0))
            t1, t2 = (-qb - sq) / (2 * qa), (-qb + sq) / (2 * qa)
            hit = (disc > 0) & (t2 > 0) & (t1 < 1)
            out = np.minimum(out, np.where(hit, np.maximum(t1, 0.0), np.inf).min(axis=1))
        ea, eb = self.edges
        if len(ea):
            s = eb - ea
            den = _cross(d[:, None, :], s)
            with np.errstate(divide="ignore", invalid="ignore"):
                t = _cross(ea - a[:, None, :], s) / den
                u = _cross(ea - a[:, None, :], d[:, None, :]) / den
            hit = (den != 0) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
            out = np.minimum(out, np.where(hit, t, np.inf).min(axis=1))
            for poly in self.polygons:
                out[_pip(a, poly)] = 0.0
        return out

    @staticmethod
    def _inside_polygon(p: FloatArray, poly: FloatArray) -> BoolArray:
        inside = np.asarray(_pip(p, poly), dtype=bool)
        if inside.any():
            d = point_segment_distance(p[inside, None, :], poly, np.roll(poly, -1, axis=0))
            inside[np.flatnonzero(inside)[d.min(axis=1) <= TOL]] = False
        return inside

    def tangent_at_vertex(self, v: IntArray, w: FloatArray) -> BoolArray:
        """Whether the segment from vertex ``v`` (indices) toward ``w`` is tangent there."""
        d = w - self.vertices[v]
        s1 = _cross(d, self.vprev[v] - self.vertices[v])
        s2 = _cross(d, self.vnext[v] - self.vertices[v])
        return np.asarray(s1 * s2 >= 0)

    # -- free boundary of each circle ------------------------------------------------------
    def arc_breaks(self, k: int) -> tuple[FloatArray, BoolArray]:
        """Angles (rad, sorted in [0, 2 pi)) where circle ``k`` meets another zone's boundary,
        and whether each arc from one angle to the next (cyclically) is inside a zone.
        """
        cx, cy, r = self.circles[k]
        angles: list[FloatArray] = []
        o = np.delete(self.circles, k, axis=0)
        if len(o):
            dx, dy = o[:, 0] - cx, o[:, 1] - cy
            dist = np.hypot(dx, dy)
            ok = (dist < r + o[:, 2]) & (dist > abs(r - o[:, 2]))
            cosw = np.clip((r**2 + dist[ok] ** 2 - o[ok, 2] ** 2) / (2 * r * dist[ok]), -1, 1)
            base, w = np.arctan2(dy[ok], dx[ok]), np.arccos(cosw)
            angles += [base - w, base + w]
        ea, eb = self.edges
        if len(ea):
            d = eb - ea
            f = ea - (cx, cy)
            qa = np.sum(d * d, axis=1)
            qb = 2 * np.sum(f * d, axis=1)
            qc = np.sum(f * f, axis=1) - r**2
            disc = qb**2 - 4 * qa * qc
            ok = disc >= 0
            sq = np.sqrt(np.where(ok, disc, 0.0))
            for sign in (-1.0, 1.0):
                u = (-qb + sign * sq) / (2 * qa)
                sel = ok & (u >= 0) & (u <= 1)
                p = ea[sel] + u[sel, None] * d[sel] - (cx, cy)
                angles.append(np.arctan2(p[:, 1], p[:, 0]))
        br = np.unique(np.mod(np.concatenate(angles), _TWO_PI)) if angles else np.zeros(0)
        if len(br) == 0:
            pt = np.array([[cx + r, cy]])
            return np.zeros(1), self.inside(pt)
        mids = 0.5 * (br + np.append(br[1:], br[0] + _TWO_PI))
        pts = np.column_stack([cx + r * np.cos(mids), cy + r * np.sin(mids)])
        return br, self.inside(pts)


class _Arcs:
    """Free-arc extents on one circle: how far one can go ccw or cw from an angle."""

    def __init__(self, breaks: FloatArray, blocked: BoolArray) -> None:
        self.breaks = breaks
        m = len(breaks)
        self.none = not blocked.any()
        self.all = bool(blocked.all())
        if self.none or self.all:
            return
        b3 = np.concatenate([breaks - _TWO_PI, breaks, breaks + _TWO_PI, [breaks[0] + 3 * _TWO_PI]])
        blk3 = np.tile(blocked, 3)
        # Start of the first blocked arc at or after interval j; end of the last before j.
        nxt = np.full(3 * m, np.inf)
        cur = np.inf
        for j in range(3 * m - 1, -1, -1):
            if blk3[j]:
                cur = b3[j]
            nxt[j] = cur
        prv = np.full(3 * m, -np.inf)
        cur = -np.inf
        for j in range(3 * m):
            prv[j] = cur
            if blk3[j]:
                cur = b3[j + 1]
        self.blk = blocked
        self.nxt, self.prv = nxt[m : 2 * m], prv[m : 2 * m]

    def extents(self, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Free angle (rad) ccw and cw from each angle; -inf where the angle is blocked."""
        th = np.mod(theta, _TWO_PI)
        if self.none:
            inf = np.full(th.shape, np.inf)
            return inf, inf
        if self.all:
            ninf = np.full(th.shape, -np.inf)
            return ninf, ninf
        m = len(self.breaks)
        j = np.searchsorted(self.breaks, th, side="right") - 1
        th = np.where(j < 0, th + _TWO_PI, th)
        j = np.mod(j, m)
        ccw = np.where(self.blk[j], -np.inf, self.nxt[j] - th)
        cw = np.where(self.blk[j], -np.inf, th - self.prv[j])
        return ccw, cw


def _tangent_angles(p: FloatArray, c: FloatArray) -> tuple[FloatArray, BoolArray]:
    """Angles (P, C, 2), seen from each circle's centre, of the tangent points from points
    ``p`` (P, 2) to circles ``c`` (C, 3); valid (P, C) where the point is not inside.
    """
    dx = p[:, None, 0] - c[:, 0]
    dy = p[:, None, 1] - c[:, 1]
    dist = np.hypot(dx, dy)
    ok = dist >= c[:, 2] - TOL
    w = np.arccos(np.clip(c[:, 2] / np.maximum(dist, 1e-300), -1.0, 1.0))
    base = np.arctan2(dy, dx)
    return np.stack([base + w, base - w], axis=-1), ok


def _on_circle(c: FloatArray, ang: FloatArray) -> FloatArray:
    return np.stack([c[..., 0] + c[..., 2] * np.cos(ang), c[..., 1] + c[..., 2] * np.sin(ang)], -1)


def _bitangents(c: FloatArray) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """Every bitangent of every pair of circles (C, 3): circle indices and tangent-point
    angles (rad) on each.  Outer tangents share the normal n at both ends (d.n = r_i - r_j);
    inner ones have opposite normals (d.n = r_i + r_j), d the centre offset.
    """
    ci, cj = np.triu_indices(len(c), 1)
    d = c[cj, :2] - c[ci, :2]
    dist = np.hypot(d[:, 0], d[:, 1])
    base = np.arctan2(d[:, 1], d[:, 0])
    out_i, out_j, ang_i, ang_j = [], [], [], []
    for flip, cos_w in ((0.0, c[ci, 2] - c[cj, 2]), (math.pi, c[ci, 2] + c[cj, 2])):
        with np.errstate(divide="ignore", invalid="ignore"):
            cw = cos_w / dist
        ok = (dist > 0) & (abs(cw) < 1)
        w = np.arccos(np.clip(cw[ok], -1, 1))
        for sign in (1.0, -1.0):
            ai = base[ok] + sign * w
            out_i.append(ci[ok])
            out_j.append(cj[ok])
            ang_i.append(ai)
            ang_j.append(ai + flip)
    return (
        np.concatenate(out_i),
        np.concatenate(out_j),
        np.concatenate(ang_i),
        np.concatenate(ang_j),
    )


def _candidate_segments(
    obs: Obstacles,
) -> tuple[FloatArray, FloatArray, IntArray, IntArray, FloatArray, FloatArray]:
    """Bitangents, circle-vertex tangents and vertex-vertex segments tangent at both ends.

    Returns ends ``a``, ``b`` (S, 2), their kinds (circle index, or -1 - vertex index) and
    their angles on their circles (0 for vertices).
    """
    c, v = obs.circles, obs.vertices
    parts: list[tuple[FloatArray, FloatArray, IntArray, IntArray, FloatArray, FloatArray]] = []
    bi, bj, ai, aj = _bitangents(c)
    parts.append((_on_circle(c[bi], ai), _on_circle(c[bj], aj), bi, bj, ai, aj))
    if len(v) and len(c):
        ta, ok = _tangent_angles(v, c)
        vi, ck, side = np.nonzero(np.repeat(ok[..., None], 2, axis=2))
        ang = ta[vi, ck, side]
        q = _on_circle(c[ck], ang)
        keep = obs.tangent_at_vertex(vi, q)
        vi, ck, ang, q = vi[keep], ck[keep], ang[keep], q[keep]
        parts.append((v[vi], q, -1 - vi, ck, np.zeros(len(vi)), ang))
    if len(v) > 1:
        vi, vj = np.triu_indices(len(v), 1)
        keep = obs.tangent_at_vertex(vi, v[vj]) & obs.tangent_at_vertex(vj, v[vi])
        vi, vj = vi[keep], vj[keep]
        zero = np.zeros(len(vi))
        parts.append((v[vi], v[vj], -1 - vi, -1 - vj, zero, zero))
    a, b, ka, kb, aa, ab = (np.concatenate([p[k] for p in parts]) for k in range(6))
    return a.reshape(-1, 2), b.reshape(-1, 2), ka.astype(np.int64), kb.astype(np.int64), aa, ab


@dataclass(frozen=True, eq=False)
class ZoneGraph:
    """The part of the tangent visibility graph that depends on the zones only.

    Build it with :meth:`build` once per set of zones and margin; :class:`ExactField` adds
    a target.

    Attributes
    ----------
    obstacles : Obstacles
        The inflated zones.
    nodes : (N, 2) float array, m
        Convex polygon vertices first, then bitangent points.
    node_circle : (N,) int array
        Circle of each node (-1: a vertex or free point).
    node_angle : (N,) float array, rad
        Angle of each node seen from its circle's centre.
    edges : (M, 3) float array
        Segments ``(i, j, length m)``.
    arcs : tuple of _Arcs
        Free-boundary extents per circle.
    """

    obstacles: Obstacles
    nodes: FloatArray
    node_circle: IntArray
    node_angle: FloatArray
    edges: FloatArray
    arcs: tuple[_Arcs, ...]

    @classmethod
    def build(cls, zones: Zones, margin: float = 0.0) -> ZoneGraph:
        """The graph of ``zones`` inflated by ``margin`` (m)."""
        obs = Obstacles.from_zones(zones, margin)
        n_v = len(obs.vertices)
        # Candidate segments as end points and "kinds": circle index >= 0, vertex -1 - v.
        a, b, ka, kb, aa, ab = _candidate_segments(obs)
        ok = ~obs.inside(a) & ~obs.inside(b)
        ok[ok] = ~obs.blocked(a[ok], b[ok])
        a, b, ka, kb, aa, ab = a[ok], b[ok], ka[ok], kb[ok], aa[ok], ab[ok]
        # Nodes: the vertices, then one node per segment end on a circle.
        nodes, node_circle, node_angle = [obs.vertices], [np.full(n_v, -1)], [np.zeros(n_v)]
        ends = []
        n = n_v
        for p, k, ang in ((a, ka, aa), (b, kb, ab)):
            on_c = k >= 0
            ends.append(np.where(on_c, n + np.cumsum(on_c) - 1, -1 - k))
            n += int(on_c.sum())
            nodes.append(p[on_c])
            node_circle.append(k[on_c])
            node_angle.append(ang[on_c])
        edges = np.column_stack([ends[0], ends[1], np.hypot(*(b - a).T)]).reshape(-1, 3)
        arcs = tuple(_Arcs(*obs.arc_breaks(k)) for k in range(len(obs.circles)))
        return cls(
            obs,
            np.concatenate(nodes).reshape(-1, 2),
            np.concatenate(node_circle).astype(np.int64),
            np.mod(np.concatenate(node_angle), _TWO_PI),
            edges,
            arcs,
        )

    def tangents_from(self, p: FloatArray) -> tuple[FloatArray, IntArray, FloatArray, IntArray]:
        """Candidate first hops from points ``p`` (P, 2): end points (H, 2), their circle
        (-1: a vertex), angle, and the index of the point each hop starts from; only hops
        whose end is free and whose segment is clear.
        """
        obs = self.obstacles
        c, v = obs.circles, obs.vertices
        ends: list[FloatArray] = [np.zeros((0, 2))]
        kinds: list[IntArray] = [np.zeros(0, np.int64)]
        angs: list[FloatArray] = [np.zeros(0)]
        srcs: list[IntArray] = [np.zeros(0, np.int64)]
        if len(c):
            ta, ok = _tangent_angles(p, c)
            pi, ci, si = np.nonzero(np.repeat(ok[..., None], 2, axis=2))
            a = ta[pi, ci, si]
            ends.append(_on_circle(c[ci], a))
            kinds.append(ci)
            angs.append(a)
            srcs.append(pi)
        if len(v):
            pi, vi = np.divmod(np.arange(len(p) * len(v)), len(v))
            keep = obs.tangent_at_vertex(vi, p[pi])
            ends.append(v[vi[keep]])
            kinds.append(-1 - vi[keep])
            angs.append(np.zeros(int(keep.sum())))
            srcs.append(pi[keep])
        q, k = np.concatenate(ends), np.concatenate(kinds).astype(np.int64)
        a, s = np.concatenate(angs), np.concatenate(srcs).astype(np.int64)
        ok = ~obs.inside(q)
        ok[ok] = ~obs.blocked(p[s[ok]], q[ok])
        return q[ok], k[ok], np.mod(a[ok], _TWO_PI), s[ok]


def nearest_admissible_point(obs: Obstacles, p: ArrayLike) -> FloatArray | None:
    """The nearest point (m) to ``p`` that is not inside any zone; ``p`` itself when free.

    Candidates: radial projections on the circles, circle-circle, circle-edge and
    edge-edge intersections, closest points on polygon edges, polygon vertices.  None when
    every candidate is inside a zone.
    """
    q = np.asarray(p, dtype=float).reshape(2)
    if not obs.inside(q[None])[0]:
        return q
    cand = [np.zeros((0, 2))]
    c = obs.circles
    if len(c):
        d = q - c[:, :2]
        dist = np.hypot(d[:, 0], d[:, 1])
        u = np.where(dist[:, None] > 0, d / np.maximum(dist, 1e-300)[:, None], [1.0, 0.0])
        cand.append(c[:, :2] + u * c[:, 2:])
        for k in range(len(c)):
            br, _ = obs.arc_breaks(k)
            cand.append(_on_circle(np.broadcast_to(c[k], (len(br), 3)), br))
    ea, eb = obs.edges
    if len(ea):
        s = eb - ea
        t = np.clip(np.sum((q - ea) * s, axis=1) / np.sum(s * s, axis=1), 0, 1)
        cand += [ea + t[:, None] * s, ea]
        den = _cross(s[:, None, :], s[None, :, :])
        with np.errstate(divide="ignore", invalid="ignore"):
            tt = _cross(ea[None, :, :] - ea[:, None, :], s[None, :, :]) / den
            uu = _cross(ea[None, :, :] - ea[:, None, :], s[:, None, :]) / den
        hit = (den != 0) & (tt >= 0) & (tt <= 1) & (uu >= 0) & (uu <= 1)
        i, _ = np.nonzero(hit)
        cand.append(ea[i] + tt[hit][:, None] * s[i])
    pts = np.concatenate(cand)
    pts = pts[~obs.inside(pts)]
    if not len(pts):
        return None
    return np.asarray(pts[np.argmin(np.hypot(*(pts - q).T))])


class ExactField:
    """Exact shortest distance to one target from any point (Dijkstra from the target).

    Parameters
    ----------
    graph : ZoneGraph
        The zones' graph (:meth:`ZoneGraph.build`).
    target : (2,) float array, m
        The target; the path ends at :attr:`goal`, the nearest admissible point to it
        (the target itself unless it is inside a zone).  ``goal`` is None when no point
        is admissible.
    """

    def __init__(self, graph: ZoneGraph, target: ArrayLike) -> None:
        self.graph = graph
        self.target = np.asarray(target, dtype=float).reshape(2)
        self.goal = nearest_admissible_point(graph.obstacles, self.target)
        n0 = len(graph.nodes)
        self.t_idx = n0
        goal = self.goal if self.goal is not None else self.target
        q, k, ang, _ = graph.tangents_from(goal[None]) if self.goal is not None else (
            np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros(0), None)
        on_c = k >= 0
        idx = np.where(on_c, n0 + np.cumsum(on_c), -1 - k)
        self.nodes = np.vstack([graph.nodes, goal, q[on_c]])
        self.node_circle = np.concatenate([graph.node_circle, [-1], k[on_c]]).astype(np.int64)
        self.node_angle = np.concatenate([graph.node_angle, [0.0], ang[on_c]])
        seg = np.column_stack([np.full(len(q), n0), idx, np.hypot(*(q - goal).T)])
        e = np.concatenate([graph.edges, seg.reshape(-1, 3), self._arc_edges()])
        n = len(self.nodes)
        # Duplicate (i, j) pairs would be summed by the sparse matrix: keep the shortest.
        i = np.minimum(e[:, 0], e[:, 1]).astype(np.int64)
        j = np.maximum(e[:, 0], e[:, 1]).astype(np.int64)
        w = np.maximum(e[:, 2], 1e-9)
        order = np.lexsort((w, j, i))
        i, j, w = i[order], j[order], w[order]
        first = np.ones(len(i), dtype=bool)
        first[1:] = (i[1:] != i[:-1]) | (j[1:] != j[:-1])
        mat = coo_matrix((w[first], (i[first], j[first])), shape=(n, n)).tocsr()
        if self.goal is None:
            self.dist = np.full(n, np.inf)
            self.pred = np.full(n, -9999)
        else:
            dist, pred = dijkstra(mat, directed=False, indices=n0, return_predecessors=True)
            self.dist, self.pred = np.asarray(dist), np.asarray(pred)
        # Per circle: its node indices sorted by angle, for the first hops of queries.
        self._on_circle = [
            idx_c[np.argsort(self.node_angle[idx_c])]
            for idx_c in (np.flatnonzero(self.node_circle == c) for c in range(len(graph.arcs)))
        ]

    def _arc_edges(self) -> FloatArray:
        """Arcs between angularly consecutive nodes of each circle, where free."""
        out = [np.zeros((0, 3))]
        circles = self.graph.obstacles.circles
        for k, arcs in enumerate(self.graph.arcs):
            idx = np.flatnonzero(self.node_circle == k)
            if len(idx) < 2 or arcs.all:
                continue
            idx = idx[np.argsort(self.node_angle[idx])]
            a = self.node_angle[idx]
            delta = np.mod(np.roll(a, -1) - a, _TWO_PI)
            ccw, _ = arcs.extents(a)
            ok = ccw >= delta - TOL / circles[k, 2]
            out.append(np.column_stack([idx[ok], np.roll(idx, -1)[ok], circles[k, 2] * delta[ok]]))
        return np.concatenate(out)

    def _first_hops(self, p: FloatArray) -> tuple[FloatArray, FloatArray, IntArray, FloatArray]:
        """Per point (P, 2): shortest distance (m), end of the first segment (m), the graph
        node reached after it (via an arc of signed angle, rad, on its circle).
        """
        n_p = len(p)
        best = np.full(n_p, np.inf)
        hop = np.zeros((n_p, 2))
        node = np.full(n_p, -1, dtype=np.int64)
        arc = np.zeros(n_p)
        if self.goal is None or not n_p:
            return best, hop, node, arc
        obs = self.graph.obstacles
        direct = ~obs.blocked(p, np.broadcast_to(self.goal, p.shape))
        best[direct] = np.hypot(*(self.goal - p[direct]).T)
        hop[direct] = self.goal
        node[direct] = self.t_idx
        q, k, ang, src = self.graph.tangents_from(p)
        tail = np.where(k < 0, self.dist[np.maximum(-1 - k, 0)], np.inf)
        nxt = np.where(k < 0, -1 - k, -1)
        turn = np.zeros(len(k))
        for c in np.unique(k[k >= 0]):
            idx = self._on_circle[c]
            if not len(idx):
                continue
            sel = np.flatnonzero(k == c)
            na, th, r = self.node_angle[idx], ang[sel], obs.circles[c, 2]
            ccw_free, cw_free = self.graph.arcs[c].extents(th)
            j = np.searchsorted(na, th, side="left") % len(idx)
            jm = (j - 1) % len(idx)
            d_ccw = np.mod(na[j] - th, _TWO_PI)
            d_cw = np.mod(th - na[jm], _TWO_PI)
            via_ccw = np.where(ccw_free >= d_ccw - TOL / r, r * d_ccw + self.dist[idx[j]], np.inf)
            via_cw = np.where(cw_free >= d_cw - TOL / r, r * d_cw + self.dist[idx[jm]], np.inf)
            cw = via_cw < via_ccw
            tail[sel] = np.where(cw, via_cw, via_ccw)
            nxt[sel] = np.where(cw, idx[jm], idx[j])
            turn[sel] = np.where(cw, -d_cw, d_ccw)
        total = np.hypot(*(q - p[src]).T) + tail
        order = np.lexsort((total, src))
        first = np.ones(len(order), dtype=bool)
        first[1:] = src[order][1:] != src[order][:-1]
        o = order[first]
        o = o[total[o] < best[src[o]]]
        best[src[o]], hop[src[o]], node[src[o]], arc[src[o]] = total[o], q[o], nxt[o], turn[o]
        return best, hop, node, arc

    def distance(self, points: ArrayLike) -> FloatArray:
        """Exact shortest distance (m) from each point (P, 2) to the goal; inf if none.

        Points must be admissible (not inside a zone); see :meth:`path` otherwise.
        """
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        return self._first_hops(p)[0]

    def path(self, start: ArrayLike) -> tuple[FloatArray | None, float]:
        """Shortest path (K, 2) m from ``start`` and its true length (m); (None, inf) if none.

        A start inside a zone is first moved to the nearest admissible point (the path
        begins with that straight escape, counted in the length).
        """
        s = np.asarray(start, dtype=float).reshape(2)
        s_free = nearest_admissible_point(self.graph.obstacles, s)
        if s_free is None:
            return None, math.inf
        escape = float(np.hypot(*(s_free - s)))
        d, hop, node, arc = self._first_hops(s_free[None])
        if not math.isfinite(d[0]):
            return None, math.inf
        pts: list[FloatArray] = [s[None], s_free[None], hop[:1]]
        n = int(node[0])
        c = int(self.node_circle[n])
        if c >= 0 and arc[0] != 0:
            cx, cy, _ = self.graph.obstacles.circles[c]
            start_angle = math.atan2(hop[0, 1] - cy, hop[0, 0] - cx)
            pts.append(_arc_points(self.graph.obstacles.circles[c], start_angle, arc[0]))
        while n != self.t_idx:
            m = int(self.pred[n])
            pts.append(self._edge_points(n, m))
            n = m
        path = np.concatenate(pts)
        keep = np.ones(len(path), dtype=bool)
        keep[1:] = np.hypot(*np.diff(path, axis=0).T) > 1e-6
        keep[-1] = True
        path = path[keep]
        if len(path) == 1:
            path = np.vstack([path, path])
        return path, escape + float(d[0])

    def _edge_points(self, n: int, m: int) -> FloatArray:
        """Points after node ``n`` up to node ``m`` (an arc is drawn by its chords)."""
        c = int(self.node_circle[n])
        if c >= 0 and c == int(self.node_circle[m]):
            circle = self.graph.obstacles.circles[c]
            w = self.dist[n] - self.dist[m]
            ccw = float(np.mod(self.node_angle[m] - self.node_angle[n], _TWO_PI))
            r = circle[2]
            delta = ccw if abs(r * ccw - w) <= abs(r * (_TWO_PI - ccw) - w) else ccw - _TWO_PI
            return _arc_points(circle, float(self.node_angle[n]), delta)
        return self.nodes[m][None]


_GRAPHS: dict[tuple[int, float], tuple[Zones, ZoneGraph]] = {}


def zone_graph(zones: Zones, margin: float) -> ZoneGraph:
    """The cached :class:`ZoneGraph` of ``zones`` (the last few sets of zones are kept)."""
    key = (id(zones), float(margin))
    hit = _GRAPHS.get(key)
    if hit is not None and hit[0] is zones:
        return hit[1]
    graph = ZoneGraph.build(zones, margin)
    if len(_GRAPHS) >= 8:
        _GRAPHS.pop(next(iter(_GRAPHS)))
    _GRAPHS[key] = (zones, graph)
    return graph


def _arc_points(circle: FloatArray, start: float, delta: float) -> FloatArray:
    """Corners of the circumscribed polygon along an arc, then its end point (K, 2), m."""
    cx, cy, r = circle
    half = math.acos(r / (r + ARC_BULGE_M))
    n = max(1, math.ceil(abs(delta) / min(2 * half, math.radians(5.0))))
    h = delta / n
    a = start + (np.arange(n) + 0.5) * h
    rc = r / math.cos(h / 2)
    corners = np.column_stack([cx + rc * np.cos(a), cy + rc * np.sin(a)])
    end = np.array([[cx + r * math.cos(start + delta), cy + r * math.sin(start + delta)]])
    return np.vstack([corners, end])


def exact_shortest_path(
    start: ArrayLike, target: ArrayLike, zones: Zones, margin: float = 0.0
) -> tuple[FloatArray | None, float]:
    """Exact shortest path from ``start`` to ``target`` around ``zones`` (not in the thesis).

    Parameters
    ----------
    start, target : (2,) float array, m
        End points (moved to the nearest admissible point when inside a zone).
    zones : Zones
        No-fly zones.
    margin : float, m
        Inflation of every zone.

    Returns
    -------
    path : (K, 2) float array, m, or None
        Polyline from ``start``; arcs drawn by circumscribed chords (never inside a zone).
        None when the target cannot be reached.
    length : float, m
        True length (arcs as arcs); ``inf`` when unreachable.
    """
    return ExactField(ZoneGraph.build(zones, margin), target).path(start)
