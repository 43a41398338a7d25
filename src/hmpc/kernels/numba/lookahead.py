"""Algorithm 5.1's admissibility compiled: ``numerics.kernels = "numba"`` (issue 13).

The question of :func:`hmpc.control.fixed_wing.admissible_options` for the UAVs near a zone:
is the first-step arc of each option clear of every zone inflated by the margin, and does
some sequence of N_s - 1 look-ahead controls from where it ends stay clear (and, with the
safe terminal set, end on a clear loiter circle, :mod:`hmpc.control.terminal`)?  Here it
is answered root by root with the depth-first search of Algorithm 5.1 as the thesis writes
it (section 5.2: stop at the first clear sequence), as scalar loops compiled by numba
(``@njit(cache=True)``), instead of the numpy level-by-level expansion of
:func:`hmpc.control.lookahead.can_avoid`.  The arcs are the same: each update flown as
:data:`~hmpc.control.lookahead.ARC_SUBSTEPS` chords of the coordinated turn of eq. (5.1)
from the update's start, with the arithmetic of :func:`hmpc.world.dynamics.coordinated_turn`; a
node farther from every zone than it can fly in the remaining updates (plus its loiter
reach) proves its root, as in the numpy search.

Conservative by construction (the no-fly-zone guarantee, issue 9, docs/safety.md).  numba
calls the C library's ``sin``, ``cos`` and ``hypot``, which may differ from numpy's in the
last bit, so the compiled points differ from the reference's by rounding, about 1e-11 m
over N_s updates at these coordinates.  Every clearance test here therefore asks for
:data:`KERNEL_TOLERANCE_M` more than the reference's:

- chords clear a zone by ``M + tol``, where ``M`` is an upper bound of the margin every
  numpy batch uses (:func:`~hmpc.control.lookahead.arc_margin`: ``max(margin, sagitta)``
  of the slowest UAV near a zone at the hardest turn; the reference's batches, subsets of
  these states, never use more);
- a loiter circle clears by the reference's margin plus ``tol``
  (:func:`~hmpc.control.terminal.loiter_clear`);
- a "far" node is farther than the reference's reach plus ``tol``.

So a sequence proved here is clear in the reference's arithmetic too and the reference's
search (which keeps every clear node of an unproved root) finds it or proves the root
another way: the kernel **never admits an option that the reference rejects**.  It may
reject one the reference admits, only where an arc passes within ``tol`` of an inflated
zone (tests/test_lookahead_numba.py counts them: none on thesis-5.5 and random fields).

Polygons with a positive test margin ``M + tol`` (always the case here): a chord hits a
polygon when it comes within ``M + tol`` of an edge (segment-segment distance) or, being
farther than that from every edge, starts inside it (ray casting, exact at that distance).

This module imports numba: :func:`hmpc.control.fixed_wing.admissible_options` imports it
only when the option is on.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hmpc.control.lookahead import ARC_SUBSTEPS
from hmpc.control.terminal import LoiterSet, chord_sagitta
from hmpc.core.arrays import BoolArray, FloatArray, IntArray
from hmpc.core.geometry import Zones
from hmpc.kernels.numba.scalar import turn as _turn

#: Extra clearance (m) of every compiled test: far above the ~1e-11 m by which the compiled
#: arcs and the reference's differ, far below any margin (as
#: :data:`hmpc.control.lookahead.TABLE_TOLERANCE_M`).
KERNEL_TOLERANCE_M = 1e-6

_EPS = float(np.finfo(np.float64).eps)
_HALF_PI = 0.5 * math.pi
_ZoneData = tuple[FloatArray, FloatArray, IntArray, FloatArray]




@njit(cache=True, inline="always")
def _point_segment(px: float, py: float, ax: float, ay: float, abx: float, aby: float
                   ) -> float:  # pragma: no cover - compiled
    """Distance (m) from a point to the segment from ``a`` along ``ab``."""
    apx, apy = px - ax, py - ay
    denom = abx * abx + aby * aby
    s = (apx * abx + apy * aby) / denom if denom > 0 else 0.0
    s = min(max(s, 0.0), 1.0)
    ox = px - (ax + s * abx)
    oy = py - (ay + s * aby)
    return math.sqrt(ox * ox + oy * oy)


@njit(cache=True, inline="always")
def _segment_segment(ax: float, ay: float, bx: float, by: float, cx: float, cy: float,
                     dx: float, dy: float) -> float:  # pragma: no cover - compiled
    """Distance (m) between segments a-b and c-d, 0 where they cross
    (:func:`hmpc.core.segments._segment_segment_distance`).
    """
    rx, ry = bx - ax, by - ay
    sx, sy = dx - cx, dy - cy
    denom = rx * sy - ry * sx
    cax, cay = cx - ax, cy - ay
    if denom != 0.0:
        t = (cax * sy - cay * sx) / denom
        u = (cax * ry - cay * rx) / denom
        if 0.0 <= t <= 1.0 and 0.0 <= u <= 1.0:
            return 0.0
    return min(min(_point_segment(ax, ay, cx, cy, sx, sy), _point_segment(bx, by, cx, cy, sx, sy)),
               min(_point_segment(cx, cy, ax, ay, rx, ry), _point_segment(dx, dy, ax, ay, rx, ry)))


@njit(cache=True)
def _inside(px: float, py: float, edges: FloatArray, i0: int, i1: int
            ) -> bool:  # pragma: no cover - compiled
    """Even-odd ray casting of one polygon's edges ``i0 .. i1 - 1`` (rows ax, ay, dx, dy)."""
    odd = False
    for k in range(i0, i1):
        ya = edges[k, 1]
        yb = ya + edges[k, 3]
        if (ya > py) != (yb > py):
            xc = edges[k, 0] + (py - ya) * edges[k, 2] / edges[k, 3]
            if px < xc:
                odd = not odd
    return odd


@njit(cache=True)
def _chord_hits(ax: float, ay: float, bx: float, by: float, circles: FloatArray,
                edges: FloatArray, start: IntArray, box: FloatArray, m: float
                ) -> bool:  # pragma: no cover - compiled
    """Whether chord a-b comes within ``m`` (> 0) m of any zone or lies inside one."""
    dx, dy = bx - ax, by - ay
    dd = dx * dx + dy * dy
    inv = 1.0 / dd if dd > 0 else 0.0
    for j in range(circles.shape[0]):
        fx, fy = ax - circles[j, 0], ay - circles[j, 1]
        s = min(max(-(fx * dx + fy * dy) * inv, 0.0), 1.0)
        qx, qy = fx + s * dx, fy + s * dy
        rm = circles[j, 2] + m
        if qx * qx + qy * qy < rm * rm:
            return True
    lox, hix = min(ax, bx), max(ax, bx)
    loy, hiy = min(ay, by), max(ay, by)
    for p in range(box.shape[0]):
        if (hix < box[p, 0] - m or lox > box[p, 2] + m or hiy < box[p, 1] - m
                or loy > box[p, 3] + m):
            continue
        for k in range(start[p], start[p + 1]):
            ex, ey = edges[k, 0], edges[k, 1]
            if _segment_segment(ax, ay, bx, by, ex, ey, ex + edges[k, 2],
                                ey + edges[k, 3]) < m:
                return True
        if _inside(ax, ay, edges, start[p], start[p + 1]):
            return True
    return False


@njit(cache=True)
def _distance(px: float, py: float, circles: FloatArray, edges: FloatArray, start: IntArray
              ) -> float:  # pragma: no cover - compiled
    """Signed distance (m) to the nearest zone (:func:`hmpc.core.geometry.distance_to_zones`)."""
    best = math.inf
    for j in range(circles.shape[0]):
        best = min(best, math.hypot(px - circles[j, 0], py - circles[j, 1]) - circles[j, 2])
    for p in range(start.shape[0] - 1):
        d = math.inf
        for k in range(start[p], start[p + 1]):
            d = min(d, _point_segment(px, py, edges[k, 0], edges[k, 1], edges[k, 2],
                                      edges[k, 3]))
        if _inside(px, py, edges, start[p], start[p + 1]):
            d = -d
        best = min(best, d)
    return best


@njit(cache=True, inline="always")
def _sagitta(radius: float, speed: float, chord_time: float) -> float:  # pragma: no cover
    """:func:`hmpc.control.terminal.chord_sagitta`, m."""
    return radius * (1.0 - math.cos(min(0.5 * speed * chord_time / radius, _HALF_PI)))


@njit(cache=True)
def _loiter_ok(px: float, py: float, vx: float, vy: float, loiter: FloatArray,
               chord_time: float, margin: float, circles: FloatArray, edges: FloatArray,
               start: IntArray, tol: float) -> bool:  # pragma: no cover - compiled
    """:func:`hmpc.control.terminal.loiter_clear` of one state, every test ``tol`` stricter."""
    speed = math.hypot(vx, vy)
    for i in range(loiter.shape[0]):
        a = loiter[i]
        radius = speed * speed / abs(a)
        sign = 1.0 if a > 0 else -1.0
        nx = -vy / speed * sign if speed > 0 else 0.0
        ny = vx / speed * sign if speed > 0 else 0.0
        cx, cy = px + radius * nx, py + radius * ny
        sag = _sagitta(radius, speed, chord_time)
        m = max(margin, sag) + 2.0 * sag + tol
        ok = True
        for j in range(circles.shape[0]):
            d = math.hypot(cx - circles[j, 0], cy - circles[j, 1])
            r = circles[j, 2]
            if not (d > radius + r + m or d + r + m < radius):
                ok = False
                break
        p = 0
        while ok and p < start.shape[0] - 1:
            d_min = math.inf
            d_max = 0.0
            for k in range(start[p], start[p + 1]):
                d_min = min(d_min, _point_segment(cx, cy, edges[k, 0], edges[k, 1],
                                                  edges[k, 2], edges[k, 3]))
                d_max = max(d_max, math.hypot(cx - edges[k, 0], cy - edges[k, 1]))
            if _inside(cx, cy, edges, start[p], start[p + 1]):
                d_min = 0.0
            if not (d_min > radius + m or d_max + m < radius):
                ok = False
            p += 1
        if ok:
            return True
    return False


@njit(cache=True, inline="always")
def _reach(speed: float, loiter: FloatArray, chord_time: float, terminal: bool
           ) -> float:  # pragma: no cover - compiled
    """:func:`hmpc.control.terminal.loiter_reach` (0 without a terminal set), m."""
    if not terminal or loiter.shape[0] == 0:
        return 0.0
    a = math.inf
    for i in range(loiter.shape[0]):
        a = min(a, abs(loiter[i]))
    r = speed * speed / a
    return 2.0 * r + 3.0 * _sagitta(r, speed, chord_time)


@njit(cache=True)
def _arc_clear(px: float, py: float, vx: float, vy: float, a: float, dt: float,
               substeps: int, m: float, circles: FloatArray, edges: FloatArray,
               start: IntArray, box: FloatArray
               ) -> tuple[bool, float, float, float, float]:  # pragma: no cover - compiled
    """One update's arc as ``substeps`` chords (:func:`hmpc.control.lookahead.arc_clear`):
    whether every chord clears by ``m`` m, and the end state.
    """
    speed = math.hypot(vx, vy)
    omega = a / speed if speed > 0 else 0.0
    x0, y0 = px, py
    ex, ey, evx, evy = px, py, vx, vy
    for k in range(1, substeps + 1):
        ex, ey, evx, evy = _turn(px, py, vx, vy, omega, dt * k / substeps)
        if _chord_hits(x0, y0, ex, ey, circles, edges, start, box, m):
            return False, ex, ey, evx, evy
        x0, y0 = ex, ey
    return True, ex, ey, evx, evy


@njit(cache=True)
def _admissible(pos: FloatArray, vel: FloatArray, acc: FloatArray, subset: FloatArray,
                n_more: int, dt: float, substeps: int, margin: float, m_first: float,
                m_next: float, circles: FloatArray, edges: FloatArray, start: IntArray,
                box: FloatArray, terminal: bool, loiter: FloatArray, chord_time: float,
                tol: float) -> BoolArray:  # pragma: no cover - compiled
    """(N, P): the first arc of option ``acc[j]`` from state ``i`` clears by ``m_first``
    and some sequence of ``n_more`` subset controls clears by ``m_next`` (and ends on a
    clear loiter circle when ``terminal``), or reaches a node far from every zone.
    """
    n, n_p, n_k = pos.shape[0], acc.shape[0], subset.shape[0]
    ok = np.zeros((n, n_p), dtype=np.bool_)
    depth = max(n_more, 1) + 1
    sx = np.empty(depth)
    sy = np.empty(depth)
    svx = np.empty(depth)
    svy = np.empty(depth)
    child = np.zeros(depth, dtype=np.int64)
    for i in range(n):
        for j in range(n_p):
            clear, qx, qy, qvx, qvy = _arc_clear(pos[i, 0], pos[i, 1], vel[i, 0], vel[i, 1],
                                                 acc[j], dt, substeps, m_first + tol,
                                                 circles, edges, start, box)
            if not clear:
                continue
            sp = math.hypot(qvx, qvy)
            if n_more <= 0:
                ok[i, j] = (not terminal or _loiter_ok(qx, qy, qvx, qvy, loiter, chord_time,
                                                       margin, circles, edges, start, tol))
                continue
            reach = sp * dt * n_more + margin + _reach(sp, loiter, chord_time, terminal)
            if _distance(qx, qy, circles, edges, start) > reach + tol:
                ok[i, j] = True
                continue
            # Algorithm 5.1's depth-first search, the subset's controls in order
            sx[0], sy[0], svx[0], svy[0] = qx, qy, qvx, qvy
            child[0] = 0
            d = 0
            found = False
            while d >= 0 and not found:
                if child[d] == n_k:
                    d -= 1
                    continue
                a = subset[child[d]]
                child[d] += 1
                clear, px, py, pvx, pvy = _arc_clear(sx[d], sy[d], svx[d], svy[d], a, dt,
                                                     substeps, m_next + tol, circles, edges,
                                                     start, box)
                if not clear:
                    continue
                remaining = n_more - d - 1
                if remaining == 0:
                    found = (not terminal or _loiter_ok(px, py, pvx, pvy, loiter, chord_time,
                                                        margin, circles, edges, start, tol))
                    continue
                sp = math.hypot(pvx, pvy)
                reach = (sp * dt * remaining + margin
                         + _reach(sp, loiter, chord_time, terminal))
                if _distance(px, py, circles, edges, start) > reach + tol:
                    found = True
                    continue
                d += 1
                sx[d], sy[d], svx[d], svy[d] = px, py, pvx, pvy
                child[d] = 0
            ok[i, j] = found
    return ok


def _zone_data(zones: Zones) -> _ZoneData:
    """Circles (C, 3), polygon edges (E, 4: ax, ay, dx, dy), each polygon's first edge
    (P + 1,) and bounding boxes (P, 4), m; built once per :class:`Zones` and kept on it.
    """
    data = zones.__dict__.get("_lookahead_numba")
    if data is None:
        rows = [np.column_stack([p, np.roll(p, -1, axis=0) - p]) for p in zones.polygons]
        edges = np.ascontiguousarray(np.concatenate(rows) if rows else np.zeros((0, 4)))
        start = np.cumsum([0] + [len(p) for p in zones.polygons]).astype(np.int64)
        box = np.array([[*p.min(axis=0), *p.max(axis=0)] for p in zones.polygons],
                       dtype=float).reshape(-1, 4)
        data = (np.ascontiguousarray(zones.circles, dtype=float).reshape(-1, 3), edges,
                start, box)
        object.__setattr__(zones, "_lookahead_numba", data)  # a cache, not a field
    return data


def margin_bound(speed: FloatArray, accel: FloatArray, chord_time: float, margin: float
                 ) -> float:
    """An upper bound (m) of :func:`hmpc.control.lookahead.arc_margin` over every batch
    of these speeds (m/s) and accelerations (m/s^2): ``max(margin, sagitta)`` at the
    slowest speed's tightest radius and the fastest speed (a batch's subset never has a
    larger sagitta).
    """
    a_max = float(np.max(np.abs(accel))) if len(accel) else 0.0
    if a_max <= 0 or len(speed) == 0:
        return margin
    v_min, v_max = float(np.min(speed)), float(np.max(speed))
    if v_min <= 0:
        return margin
    return max(margin, float(chord_sagitta(v_min**2 / a_max, v_max, chord_time)))


def admissible_numba(
    zones: Zones, pos: FloatArray, vel: FloatArray, accelerations: FloatArray,
    subset: FloatArray, n_steps: int, dt: float, margin: float, terminal: LoiterSet | None,
    substeps: int = ARC_SUBSTEPS,
) -> BoolArray:
    """Algorithm 5.1 (depth-first search) for every first-step option, compiled; (N, P).

    Parameters
    ----------
    zones : Zones
        No-fly zones (not empty).
    pos, vel : (N, 2) float arrays
        UAV states now, m and m/s.
    accelerations : (P,) float array
        First-step options, m/s^2.
    subset : (K,) float array
        Look-ahead controls of updates 2..N_s, m/s^2.
    n_steps : int
        N_s, updates including the first.
    dt : float
        Update interval T, s.
    margin : float
        Zone inflation, m.
    terminal : LoiterSet or None
        The safe terminal set, or Algorithm 5.1 as written.
    substeps : int
        Chords per update.

    Returns
    -------
    (N, P) bool array
        A subset of what :func:`hmpc.control.fixed_wing.admissible_options` admits for the
        same states (equal unless an arc passes within :data:`KERNEL_TOLERANCE_M`).
    """
    circles, edges, start, box = _zone_data(zones)
    speed = np.hypot(vel[:, 0], vel[:, 1])
    chord = dt / substeps
    acc = np.ascontiguousarray(accelerations, dtype=float)
    sub = np.ascontiguousarray(subset, dtype=float)
    loiter = (np.zeros(0) if terminal is None
              else np.ascontiguousarray(terminal.accelerations, dtype=float))
    return np.asarray(_admissible(
        np.ascontiguousarray(pos, dtype=float), np.ascontiguousarray(vel, dtype=float),
        acc, sub, int(n_steps) - 1, float(dt), int(substeps), float(margin),
        margin_bound(speed, acc, chord, margin), margin_bound(speed, sub, chord, margin),
        circles, edges, start, box, terminal is not None, loiter,
        0.0 if terminal is None else float(terminal.chord_time), KERNEL_TOLERANCE_M))
