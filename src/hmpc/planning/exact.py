"""Exact shortest paths around no-fly zones: a tangent visibility graph (not in the thesis).

The shortest obstacle-free path between two points around unions of circles and simple
polygons is made of straight segments tangent to the obstacles and arcs of circle
boundaries; it turns only at tangent points and at convex polygon vertices.  The graph here
holds exactly those pieces:

- nodes: the start, the target, every polygon vertex that is convex, and the tangent points
  of every tangent segment (point-to-circle tangents, the up to four bitangents of every pair
  of circles, circle-to-vertex tangents);
- edges: every tangent segment and vertex-to-vertex segment that enters no zone (grazing a
  boundary is admissible, as in :mod:`hmpc.core.geometry`), and, on each circle, the arc between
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

Modules: the inflated zones and their tests, :mod:`hmpc.planning.obstacles`; the tangent
segments, :mod:`hmpc.planning.tangents`; the zones' graph and its cache,
:mod:`hmpc.planning.visibility`; here the target's field (Dijkstra) and the paths.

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

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.angles import TWO_PI, wrap_positive
from hmpc.core.arrays import FloatArray, IntArray
from hmpc.core.geometry import Zones
from hmpc.core.segments import _cross
from hmpc.planning.obstacles import TOL, Obstacles
from hmpc.planning.tangents import on_circle
from hmpc.planning.visibility import ZoneGraph, zone_graph

__all__ = [
    "ARC_BULGE_M",
    "TOL",
    "ExactField",
    "Obstacles",
    "ZoneGraph",
    "exact_shortest_path",
    "nearest_admissible_point",
    "zone_graph",
]


#: Largest distance (m) between an arc and the chords that draw it in a returned polyline.
ARC_BULGE_M = 0.25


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
            cand.append(on_circle(np.broadcast_to(c[k], (len(br), 3)), br))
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
        # scipy on first use: a run whose planner never falls back to the exact one does not
        # pay its 0.2 s import (issue 29).
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import dijkstra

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
            delta = wrap_positive(np.roll(a, -1) - a)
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
            d_ccw = wrap_positive(na[j] - th)
            d_cw = wrap_positive(th - na[jm])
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
        return _joined(pts), escape + float(d[0])

    def paths(self, starts: ArrayLike) -> list[tuple[FloatArray | None, float]]:
        """:meth:`path` from each of ``starts`` (P, 2), m, bit for bit, with the first hops
        of all free starts found in one :meth:`_first_hops` call and the path from each
        graph node to the goal built once (issue 13: one call per UAV-target pair cost
        most of a large planner step).
        """
        s_all = np.asarray(starts, dtype=float).reshape(-1, 2)
        obs = self.graph.obstacles
        out: list[tuple[FloatArray | None, float]] = [(None, math.inf)] * len(s_all)
        if not len(s_all):
            return out
        free = ~np.asarray(obs.inside(s_all), dtype=bool)
        s_free: list[FloatArray | None] = [
            s_all[i] if free[i] else nearest_admissible_point(obs, s_all[i])
            for i in range(len(s_all))]
        ok = [i for i, q in enumerate(s_free) if q is not None]
        if not ok:
            return out
        pts_free = np.array([s_free[i] for i in ok]).reshape(-1, 2)
        d, hop, node, arc = self._first_hops(pts_free)
        tails: dict[int, list[FloatArray]] = {}
        for j, i in enumerate(ok):
            if not math.isfinite(d[j]):
                continue
            q = s_free[i]
            assert q is not None
            s = s_all[i]
            escape = float(np.hypot(*(q - s)))
            pts: list[FloatArray] = [s[None], q[None], hop[j : j + 1]]
            n = int(node[j])
            c = int(self.node_circle[n])
            if c >= 0 and arc[j] != 0:
                cx, cy, _ = obs.circles[c]
                start_angle = math.atan2(hop[j, 1] - cy, hop[j, 0] - cx)
                pts.append(_arc_points(obs.circles[c], start_angle, arc[j]))
            pts += self._tail(n, tails)
            out[i] = (_joined(pts), escape + float(d[j]))
        return out

    def _tail(self, n: int, cache: dict[int, list[FloatArray]]) -> list[FloatArray]:
        """The points :meth:`path` appends after graph node ``n`` up to the goal."""
        if n not in cache:
            pts: list[FloatArray] = []
            k = n
            while k != self.t_idx:
                m = int(self.pred[k])
                pts.append(self._edge_points(k, m))
                k = m
            cache[n] = pts
        return cache[n]

    def _edge_points(self, n: int, m: int) -> FloatArray:
        """Points after node ``n`` up to node ``m`` (an arc is drawn by its chords)."""
        c = int(self.node_circle[n])
        if c >= 0 and c == int(self.node_circle[m]):
            circle = self.graph.obstacles.circles[c]
            w = self.dist[n] - self.dist[m]
            ccw = float(wrap_positive(self.node_angle[m] - self.node_angle[n]))
            r = circle[2]
            delta = ccw if abs(r * ccw - w) <= abs(r * (TWO_PI - ccw) - w) else ccw - TWO_PI
            return _arc_points(circle, float(self.node_angle[n]), delta)
        return self.nodes[m][None]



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


def _joined(pts: list[FloatArray]) -> FloatArray:
    """The pieces of a path as one (N >= 2, 2) polyline, m, without repeated points (closer
    than 1e-6 m to the previous one; the goal always kept).
    """
    path = np.concatenate(pts)
    keep = np.ones(len(path), dtype=bool)
    keep[1:] = np.hypot(*np.diff(path, axis=0).T) > 1e-6
    keep[-1] = True
    path = path[keep]
    if len(path) == 1:
        path = np.vstack([path, path])
    return path
