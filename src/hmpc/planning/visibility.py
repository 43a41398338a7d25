"""The tangent visibility graph of the no-fly zones (the exact planner's graph, not in the thesis).

Nodes: every convex polygon vertex and the tangent points of every tangent segment that
enters no zone (:mod:`hmpc.planning.tangents`).  Edges: those segments, and, on each
circle, the arc between angularly consecutive nodes where it lies on the *free* boundary
(an arc part inside another circle or polygon of the union is not usable; :class:`FreeArcs`
says how far one can go along a circle from an angle).  :class:`ZoneGraph` holds the part
that depends on the zones only, built once per set of zones and margin and cached by
:func:`zone_graph`; :class:`hmpc.planning.exact.ExactField` adds a target and runs Dijkstra.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hmpc.core.angles import TWO_PI, wrap_positive
from hmpc.core.arrays import BoolArray, FloatArray, IntArray
from hmpc.core.geometry import Zones
from hmpc.planning.obstacles import Obstacles
from hmpc.planning.tangents import candidate_segments, on_circle, tangent_angles


class FreeArcs:
    """Free-arc extents on one circle: how far one can go ccw or cw from an angle."""

    def __init__(self, breaks: FloatArray, blocked: BoolArray) -> None:
        self.breaks = breaks
        m = len(breaks)
        self.none = not blocked.any()
        self.all = bool(blocked.all())
        if self.none or self.all:
            return
        b3 = np.concatenate([breaks - TWO_PI, breaks, breaks + TWO_PI, [breaks[0] + 3 * TWO_PI]])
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
        th = wrap_positive(theta)
        if self.none:
            inf = np.full(th.shape, np.inf)
            return inf, inf
        if self.all:
            ninf = np.full(th.shape, -np.inf)
            return ninf, ninf
        m = len(self.breaks)
        j = np.searchsorted(self.breaks, th, side="right") - 1
        th = np.where(j < 0, th + TWO_PI, th)
        j = np.mod(j, m)
        ccw = np.where(self.blk[j], -np.inf, self.nxt[j] - th)
        cw = np.where(self.blk[j], -np.inf, th - self.prv[j])
        return ccw, cw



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
    arcs : tuple of FreeArcs
        Free-boundary extents per circle.
    """

    obstacles: Obstacles
    nodes: FloatArray
    node_circle: IntArray
    node_angle: FloatArray
    edges: FloatArray
    arcs: tuple[FreeArcs, ...]

    @classmethod
    def build(cls, zones: Zones, margin: float = 0.0) -> ZoneGraph:
        """The graph of ``zones`` inflated by ``margin`` (m)."""
        obs = Obstacles.from_zones(zones, margin)
        n_v = len(obs.vertices)
        # Candidate segments as end points and "kinds": circle index >= 0, vertex -1 - v.
        a, b, ka, kb, aa, ab = candidate_segments(obs)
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
        arcs = tuple(FreeArcs(*obs.arc_breaks(k)) for k in range(len(obs.circles)))
        return cls(
            obs,
            np.concatenate(nodes).reshape(-1, 2),
            np.concatenate(node_circle).astype(np.int64),
            wrap_positive(np.concatenate(node_angle)),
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
            ta, ok = tangent_angles(p, c)
            pi, ci, si = np.nonzero(np.repeat(ok[..., None], 2, axis=2))
            a = ta[pi, ci, si]
            ends.append(on_circle(c[ci], a))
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
        return q[ok], k[ok], wrap_positive(a[ok]), s[ok]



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

