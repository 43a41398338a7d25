"""No-fly zones as obstacles of the exact planner: inflated, reduced to circles and polygons.

The tangent visibility graph (:mod:`hmpc.planning.visibility`) and the exact planner
(:mod:`hmpc.planning.exact`) see the zones through :class:`Obstacles`: the circles and
polygons of the zones inflated by ``margin`` (a circle's radius grows by ``margin``; a
polygon becomes the polygon, a rectangle of width ``margin`` outside each edge and a circle
of radius ``margin`` at each convex vertex, whose union is exactly the inflated polygon),
with the point, segment and boundary tests the graph needs.

Tolerance.  The tests here allow :data:`TOL` (1e-6 m) of contact: a segment may touch a zone
this deep and still count as grazing, so that the graph's tangent segments, computed in
floating point, stay admissible.  :func:`hmpc.core.geometry.segments_intersect` answers the same
question for the heuristic and rollout planners with tighter, relative tolerances (1e-12 on
the crossing parameters, 1e-9 m for "on a vertex"); the two disagree on segments passing
within about 1e-6 m of a vertex, so they are kept apart (one tolerance each).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.angles import TWO_PI, wrap_positive
from hmpc.core.arrays import BoolArray, FloatArray, IntArray
from hmpc.core.geometry import Zones
from hmpc.core.polygons import _edges, _point_in_polygon
from hmpc.core.segments import _cross, point_segment_distance

#: Geometric tolerance, m: a segment may touch a zone this deep and still count as grazing.
TOL = 1e-6
_CHUNK = 1 << 21  # segment-edge pairs tested at once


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
        return _edges(self.polygons)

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
            cand = ~out & _point_in_polygon(q, poly)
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
                out[_point_in_polygon(a, poly)] = 0.0
        return out

    @staticmethod
    def _inside_polygon(p: FloatArray, poly: FloatArray) -> BoolArray:
        inside = np.asarray(_point_in_polygon(p, poly), dtype=bool)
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
        br = np.unique(wrap_positive(np.concatenate(angles))) if angles else np.zeros(0)
        if len(br) == 0:
            pt = np.array([[cx + r, cy]])
            return np.zeros(1), self.inside(pt)
        mids = 0.5 * (br + np.append(br[1:], br[0] + TWO_PI))
        pts = np.column_stack([cx + r * np.cos(mids), cy + r * np.sin(mids)])
        return br, self.inside(pts)

