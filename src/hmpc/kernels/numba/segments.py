"""Whether straight steps enter inflated zones, compiled: ``numerics.kernels = "numba"``.

Two kernels beside the numpy reference :func:`hmpc.core.geometry.segments_intersect`:

* :func:`segments_hit_circles_numba`, for zones made of circles: the rollout step
  (:mod:`hmpc.planning.rollout_step`, thesis section 4.4.3) tests every heading option's
  step, and the line from its end to the target; geometry's circle test
  (``hmpc.core.segments._segments_hit_circles``: the squared distance from each centre to
  the segment's nearest point against ``(r + margin)**2``).
* :func:`segments_intersect_numba`, for any zones (circles and polygons): the steps of the
  lock-step walk of Algorithm 4.1 (:mod:`hmpc.planning.walk`, section 4.4.2) and of the
  rollout on fields with polygons.  It runs geometry's whole test: the circle test, the
  bounding-box pre-test (``_EdgeTable.near``), the exact polygon-entry test
  (``_segments_enter_polygons``: a proper edge crossing, else the pieces between the
  vertices on the segment and their midpoints' strict-inside test
  ``_strictly_inside_polygons``) and, with a margin, the segment-edge distances
  (``_segment_segment_distance``).

Both make the same arithmetic, operation for operation (additions, products, divisions, one
square root, clips: no rounding choices; NaN propagates as in numpy's ``minimum``), as one
compiled loop instead of dozens of small array operations, so every answer is the numpy
one's, bit for bit (``tests/test_kernels_numba.py``, ``tests/test_segments_numba.py``).
This includes a detail of the reference that depends on the whole call: the cut segments
are padded to the largest number of vertices on any one of them, and a padding piece tests
the point ``a + 1.0 (b - a)``.

This module imports numba: import it only when the option is on
(:func:`hmpc.planning.rollout_step.segment_kernel`, :func:`hmpc.planning.walk.walk`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from hmpc.core.arrays import BoolArray, FloatArray, IntArray
from hmpc.core.geometry import _PARAM_EPS, _TOUCH_M, Zones, _edge_table, _kept
from hmpc.planning.clock import count_numba_compilation

count_numba_compilation()  # the planner budget's clock skips compilation


_EPS = _PARAM_EPS
_ONE_EPS = 1 - _PARAM_EPS  # as geometry computes it
_TOUCH = _TOUCH_M
_TOUCH2 = _TOUCH_M**2


def _flat(a: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray, tuple[int, ...]]:
    """``a``, ``b`` (..., 2) broadcast, as contiguous (S, 2) arrays, and their shape (...)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape != b.shape:
        a, b = np.broadcast_arrays(a, b)
    return (np.ascontiguousarray(a.reshape(-1, 2)), np.ascontiguousarray(b.reshape(-1, 2)),
            a.shape[:-1])


def _circle_args(zones: Zones, margin: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The circles' centres' x and y and ``(r + margin)**2`` (C,), kept on ``zones`` per
    margin (a few margins per run).
    """
    kept: dict[float, tuple[FloatArray, FloatArray, FloatArray]] = _kept(
        zones, "_numba_circle_args", dict)
    args = kept.get(margin)
    if args is None:
        c = zones.circles
        r2 = np.array([(r + margin) ** 2 for r in c[:, 2]])  # as geometry squares them
        args = kept[margin] = (np.ascontiguousarray(c[:, 0]), np.ascontiguousarray(c[:, 1]),
                               r2)
    return args


def _edge_args(zones: Zones) -> tuple[NDArray[Any], ...]:
    """The zones' polygon edge table (``geometry._edge_table``) as :func:`_polygons`'s
    arguments, kept on ``zones``.
    """

    def build() -> tuple[NDArray[Any], ...]:
        e = _edge_table(zones)
        return (e.ax, e.ay, e.dx, e.dy, e.bx, e.by, np.asarray(e.start, dtype=np.int64),
                np.ascontiguousarray(e.box, dtype=float))

    return _kept(zones, "_numba_edge_args", build)


def segments_hit_circles_numba(zones: Zones, a: FloatArray, b: FloatArray,
                               margin: float) -> BoolArray:
    """:func:`hmpc.core.geometry.segments_intersect` for zones made of circles only: whether
    each segment ``a``-``b`` (..., 2, m, broadcast) passes within ``r + margin`` (m) of a
    circle's centre.
    """
    af, bf, shape = _flat(a, b)
    hit = _hit(af, bf, *_circle_args(zones, margin))
    return hit.reshape(shape)


def segments_intersect_numba(zones: Zones, a: FloatArray, b: FloatArray,
                             margin: float = 0.0) -> BoolArray:
    """:func:`hmpc.core.geometry.segments_intersect`, compiled, for any zones: whether each
    segment ``a``-``b`` (..., 2, m, broadcast) enters the interior of a zone inflated by
    ``margin`` (m); the same booleans.
    """
    af, bf, shape = _flat(a, b)
    out = _hit(af, bf, *_circle_args(zones, margin))
    if zones.polygons:
        _polygons(af, bf, float(margin), out, *_edge_args(zones))
    return out.reshape(shape)


@njit(cache=True, error_model="numpy")
def hit_one(ax: float, ay: float, bx: float, by: float, cx: FloatArray, cy: FloatArray,
            r2: FloatArray) -> bool:
    """Whether the segment ``(ax, ay)``-``(bx, by)`` (m) passes within ``sqrt(r2)`` (m) of a
    centre ``(cx, cy)``: ``hmpc.core.segments._segments_hit_circles``' arithmetic for one segment.
    """
    dx, dy = bx - ax, by - ay
    dd = dx * dx + dy * dy
    inv = 1.0 / dd if dd > 0 else 0.0
    for c in range(cx.shape[0]):
        fx, fy = ax - cx[c], ay - cy[c]
        s = -(fx * dx + fy * dy) * inv
        if s < 0.0:  # np.clip(s, 0, 1): NaN stays NaN
            s = 0.0
        elif s > 1.0:
            s = 1.0
        px, py = fx + s * dx, fy + s * dy
        if px * px + py * py < r2[c]:
            return True
    return False


@njit(cache=True, error_model="numpy")
def _hit(a: FloatArray, b: FloatArray, cx: FloatArray, cy: FloatArray,
         r2: FloatArray) -> BoolArray:
    """:func:`hit_one` for each segment ``a[i]``-``b[i]``."""
    n = a.shape[0]
    out = np.zeros(n, np.bool_)
    for i in range(n):
        out[i] = hit_one(a[i, 0], a[i, 1], b[i, 0], b[i, 1], cx, cy, r2)
    return out


@njit(cache=True, inline="always")
def _clip01(s: float) -> float:
    """``np.clip(s, 0, 1)`` (NaN stays NaN)."""
    if s < 0.0:
        return 0.0
    if s > 1.0:
        return 1.0
    return s


@njit(cache=True, inline="always")
def _minimum(x: float, y: float) -> float:
    """``np.minimum(x, y)``: NaN when either is NaN."""
    if x < y or x != x:
        return x
    return y


@njit(cache=True, inline="always")
def _maximum(x: float, y: float) -> float:
    """``np.maximum(x, y)``: NaN when either is NaN."""
    if x > y or x != x:
        return x
    return y


@njit(cache=True, inline="always")
def _near(ax: float, ay: float, bx: float, by: float, box: FloatArray, margin: float
          ) -> bool:
    """``geometry._EdgeTable.near`` for segment ``(ax, ay)``-``(bx, by)``'s box."""
    lox, loy = _minimum(ax, bx), _minimum(ay, by)
    hix, hiy = _maximum(ax, bx), _maximum(ay, by)
    for k in range(box.shape[0]):
        if (hix >= box[k, 0] - margin and lox <= box[k, 2] + margin
                and hiy >= box[k, 1] - margin and loy <= box[k, 3] + margin):
            return True
    return False


@njit(cache=True, error_model="numpy")
def _strictly_inside(x: float, y: float, eax: FloatArray, eay: FloatArray, edx: FloatArray,
                     edy: FloatArray, start: IntArray) -> bool:
    """``geometry._strictly_inside_polygons`` for one point ``(x, y)``, m."""
    n_poly = start.shape[0]
    n_edge = eax.shape[0]
    for k in range(n_poly):
        lo = start[k]
        hi = start[k + 1] if k + 1 < n_poly else n_edge
        odd = False
        for j in range(lo, hi):
            ya = eay[j]
            yb = ya + edy[j]
            if (ya > y) != (yb > y):
                if x < eax[j] + (y - ya) * (edx[j] / edy[j]):
                    odd = not odd
        if not odd:
            continue
        dist2 = np.inf
        first = True
        for j in range(lo, hi):
            qx, qy = x - eax[j], y - eay[j]
            dx, dy = edx[j], edy[j]
            dd = dx * dx + dy * dy
            s = _clip01((qx * dx + qy * dy) / (dd if dd > 0 else 1.0))
            ox, oy = qx - s * dx, qy - s * dy
            d2 = ox * ox + oy * oy
            dist2 = d2 if first else _minimum(dist2, d2)
            first = False
        if dist2 > _TOUCH2:
            return True
    return False


@njit(cache=True, inline="always")
def _point_segment_distance(px: float, py: float, ax: float, ay: float, abx: float,
                            aby: float) -> float:
    """``hmpc.core.segments._point_segment_distance`` for one point and segment, m."""
    apx, apy = px - ax, py - ay
    denom = abx * abx + aby * aby
    s = _clip01((apx * abx + apy * aby) / denom if denom > 0 else 0.0)
    ox = px - (ax + s * abx)
    oy = py - (ay + s * aby)
    return np.sqrt(ox * ox + oy * oy)


@njit(cache=True, error_model="numpy")
def _segment_segment_distance(ax: float, ay: float, bx: float, by: float, cx: float,
                              cy: float, dx: float, dy: float) -> float:
    """``hmpc.core.segments._segment_segment_distance`` for one pair of segments, m."""
    rx, ry = bx - ax, by - ay
    sx, sy = dx - cx, dy - cy
    denom = rx * sy - ry * sx
    cax, cay = cx - ax, cy - ay
    t = (cax * sy - cay * sx) / denom
    u = (cax * ry - cay * rx) / denom
    if denom != 0 and t >= 0 and t <= 1 and u >= 0 and u <= 1:
        return 0.0
    return _minimum(
        _minimum(_point_segment_distance(ax, ay, cx, cy, sx, sy),
                 _point_segment_distance(bx, by, cx, cy, sx, sy)),
        _minimum(_point_segment_distance(cx, cy, ax, ay, rx, ry),
                 _point_segment_distance(dx, dy, ax, ay, rx, ry)))


@njit(cache=True, error_model="numpy")
def _polygons(a: FloatArray, b: FloatArray, margin: float, out: BoolArray,
              eax: FloatArray, eay: FloatArray, edx: FloatArray, edy: FloatArray,
              ebx: FloatArray, eby: FloatArray, start: IntArray, box: FloatArray) -> None:
    """The polygon part of ``geometry.segments_intersect``, in place on ``out`` (True:
    entered already, a circle; left as is).

    Pass 1: the segments whose box meets a polygon's, not already hit, with no proper
    crossing are "plain" (no vertex on them) or "cut" (``n_touch`` vertices on them); the
    reference pads the cut ones to the largest count.  Pass 2: the midpoints' strict-inside
    tests, then the margin test on the segments still clear.
    """
    n = a.shape[0]
    n_edge = eax.shape[0]
    state = np.zeros(n, np.int8)  # 0 not tested, 1 plain, 2 cut
    n_touch = np.zeros(n, np.int64)
    n_cut = 0
    for i in range(n):
        if out[i]:
            continue
        ax, ay, bx, by = a[i, 0], a[i, 1], b[i, 0], b[i, 1]
        if not _near(ax, ay, bx, by, box, 0.0):
            continue
        proper, k = _crossing_or_touches(ax, ay, bx, by, eax, eay, edx, edy)
        if proper:
            out[i] = True
        elif k:
            state[i] = 2
            n_touch[i] = k
            n_cut = max(n_cut, k)
        else:
            state[i] = 1
    ts = np.empty(n_edge + 2)
    for i in range(n):
        if state[i] == 0:
            continue
        ax, ay, bx, by = a[i, 0], a[i, 1], b[i, 0], b[i, 1]
        if state[i] == 1:
            out[i] = _strictly_inside(0.5 * (ax + bx), 0.5 * (ay + by), eax, eay, edx, edy,
                                      start)
            continue
        out[i] = _cut_pieces_hit(ax, ay, bx, by, eax, eay, edx, edy, start, ts, n_cut)
    if margin > 0:
        for i in range(n):
            if out[i]:
                continue
            ax, ay, bx, by = a[i, 0], a[i, 1], b[i, 0], b[i, 1]
            if not _near(ax, ay, bx, by, box, margin):
                continue
            for j in range(n_edge):
                if _segment_segment_distance(ax, ay, bx, by, eax[j], eay[j], ebx[j],
                                             eby[j]) < margin:
                    out[i] = True
                    break


@njit(cache=True, error_model="numpy")
def _crossing_or_touches(ax: float, ay: float, bx: float, by: float, eax: FloatArray,
                         eay: FloatArray, edx: FloatArray, edy: FloatArray
                         ) -> tuple[bool, int]:
    """:func:`_polygons`' pass 1 for segment a-b: whether it properly crosses an edge (the
    scan stops there), else how many vertices lie on it.
    """
    rx, ry = bx - ax, by - ay
    rr = rx * rx + ry * ry
    tol = _TOUCH * np.sqrt(rr)
    k = 0
    for j in range(eax.shape[0]):
        cx, cy = eax[j] - ax, eay[j] - ay
        denom = rx * edy[j] - ry * edx[j]
        tn = cx * edy[j] - cy * edx[j]
        un = cx * ry - cy * rx
        t = tn / denom
        u = un / denom
        if t > _EPS and t < _ONE_EPS and u > _EPS and u < _ONE_EPS:
            return True, k
        tv = (cx * rx + cy * ry) / rr
        if abs(un) <= tol and tv > _EPS and tv < _ONE_EPS:
            k += 1
    return False, k


@njit(cache=True, error_model="numpy")
def _cut_pieces_hit(ax: float, ay: float, bx: float, by: float, eax: FloatArray,
                    eay: FloatArray, edx: FloatArray, edy: FloatArray, start: IntArray,
                    ts: FloatArray, n_cut: int) -> bool:
    """:func:`_polygons`' pass 2 for a cut segment a-b: whether the midpoint of a piece
    between the vertices on it (padded to ``n_cut`` pieces as the reference pads them) is
    strictly inside a polygon; ``ts`` (E + 2,) is scratch.
    """
    rx, ry = bx - ax, by - ay
    rr = rx * rx + ry * ry
    tol = _TOUCH * np.sqrt(rr)
    k = 0
    for j in range(eax.shape[0]):
        cx, cy = eax[j] - ax, eay[j] - ay
        un = cx * ry - cy * rx
        tv = (cx * rx + cy * ry) / rr
        if abs(un) <= tol and tv > _EPS and tv < _ONE_EPS:
            k += 1
            ts[k] = tv
    ts[0] = 0.0
    ts[1:k + 1] = np.sort(ts[1:k + 1])
    ts[k + 1] = 1.0
    for q in range(k + 1):
        tm = 0.5 * (ts[q] + ts[q + 1])
        if _strictly_inside(ax + tm * rx, ay + tm * ry, eax, eay, edx, edy, start):
            return True
    if k < n_cut:  # a padding piece: t = 0.5 * (1 + 1)
        return bool(_strictly_inside(ax + 1.0 * rx, ay + 1.0 * ry, eax, eay, edx, edy, start))
    return False
