"""Distances between points and segments, and segments against circles, on plain arrays.

The vectorized primitives under :mod:`hmpc.core.geometry`'s zone tests (metres, 2-D,
broadcast over any leading axes); the compiled twins are in
:mod:`hmpc.kernels.numba.segments`.
"""

from __future__ import annotations

import numpy as np

from hmpc.core.arrays import BoolArray, FloatArray


def point_segment_distance(p: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distance (m) from points ``p`` to segments ``a``-``b``; all (..., 2), broadcast."""
    return _point_segment_distance(p[..., 0], p[..., 1], a[..., 0], a[..., 1],
                                   b[..., 0] - a[..., 0], b[..., 1] - a[..., 1])


def _point_segment_distance(px: FloatArray, py: FloatArray, ax: FloatArray, ay: FloatArray,
                            abx: FloatArray, aby: FloatArray) -> FloatArray:
    """:func:`point_segment_distance` on components: point ``(px, py)``, segment start
    ``(ax, ay)`` and direction ``(abx, aby)`` (end minus start), all broadcast, m.

    The arithmetic of the vector form term for term (a sum over a last axis of length 2
    is its two terms added in order, a norm the square root of that sum).
    """
    apx, apy = px - ax, py - ay
    denom = abx * abx + aby * aby
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 0, (apx * abx + apy * aby) / denom, 0.0)
    s = np.clip(s, 0.0, 1.0)
    ox = px - (ax + s * abx)
    oy = py - (ay + s * aby)
    return np.asarray(np.sqrt(ox * ox + oy * oy))


def _cross(u: FloatArray, v: FloatArray) -> FloatArray:
    return np.asarray(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0])


def segment_segment_distance(
    a: FloatArray, b: FloatArray, c: FloatArray, d: FloatArray
) -> FloatArray:
    """Distance (m) between segments ``a-b`` and ``c-d`` (all (..., 2)); 0 if they cross."""
    return _segment_segment_distance(a[..., 0], a[..., 1], b[..., 0], b[..., 1],
                                     c[..., 0], c[..., 1], d[..., 0], d[..., 1])


def _segment_segment_distance(ax: FloatArray, ay: FloatArray, bx: FloatArray, by: FloatArray,
                              cx: FloatArray, cy: FloatArray, dx: FloatArray, dy: FloatArray
                              ) -> FloatArray:
    """:func:`segment_segment_distance` on the end points' components (broadcast), m."""
    rx, ry = bx - ax, by - ay
    sx, sy = dx - cx, dy - cy
    denom = rx * sy - ry * sx
    cax, cay = cx - ax, cy - ay
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (cax * sy - cay * sx) / denom
        u = (cax * ry - cay * rx) / denom
    crossing = (denom != 0) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    dist = np.minimum(
        np.minimum(_point_segment_distance(ax, ay, cx, cy, sx, sy),
                   _point_segment_distance(bx, by, cx, cy, sx, sy)),
        np.minimum(_point_segment_distance(cx, cy, ax, ay, rx, ry),
                   _point_segment_distance(dx, dy, ax, ay, rx, ry)),
    )
    return np.asarray(np.where(crossing, 0.0, dist))


#: Largest number of segment-circle pairs that :func:`_segments_hit_circles` tests in one
#: array operation (above it, one circle at a time).
_CIRCLES_AT_ONCE = 4096


def _segments_hit_circles(c: FloatArray, a: FloatArray, b: FloatArray, margin: float) -> BoolArray:
    """Whether segments a-b (..., 2) pass within ``r + margin`` of any circle centre.

    The hot path of every planner and controller: squared distances, per-component
    arithmetic, one circle at a time (few circles, many segments); up to
    :data:`_CIRCLES_AT_ONCE` segment-circle pairs, all circles at once with the same
    arithmetic (fewer, larger array operations).
    """
    ax, ay = a[..., 0], a[..., 1]
    dx, dy = b[..., 0] - ax, b[..., 1] - ay
    dd = dx * dx + dy * dy
    inv = np.divide(1.0, dd, out=np.zeros_like(dd), where=dd > 0)
    if ax.size * len(c) <= _CIRCLES_AT_ONCE:
        r2 = np.array([(r + margin) ** 2 for r in c[:, 2]])  # the scalar arithmetic below
        dx, dy, inv = dx[..., None], dy[..., None], inv[..., None]
        fx, fy = ax[..., None] - c[:, 0], ay[..., None] - c[:, 1]
        s = np.clip(-(fx * dx + fy * dy) * inv, 0.0, 1.0)
        px, py = fx + s * dx, fy + s * dy
        return np.asarray((px * px + py * py < r2).any(axis=-1))
    hit = np.zeros(ax.shape, dtype=bool)
    for cx, cy, r in c:
        fx, fy = ax - cx, ay - cy
        s = np.clip(-(fx * dx + fy * dy) * inv, 0.0, 1.0)
        px, py = fx + s * dx, fy + s * dy
        hit |= px * px + py * py < (r + margin) ** 2
    return hit
