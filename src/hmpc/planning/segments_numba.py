"""Whether straight steps enter inflated circles, compiled: ``numerics.kernels = "numba"``.

The rollout step (:mod:`hmpc.planning.rollout_step`, thesis section 4.4.3) tests every
heading option's step, and the line from its end to the target, against the zones; for
zones made of circles that is :func:`hmpc.geometry.segments_intersect`'s circle test
(``geometry._segments_hit_circles``: the squared distance from each centre to the
segment's nearest point against ``(r + margin)**2``).  Here the same arithmetic, operation
for operation (additions, products, one division, a clip: no rounding choices), runs as
one compiled loop instead of a dozen small array operations, so every answer is the numpy
one's, bit for bit (``tests/test_kernels_numba.py``).

This module imports numba: import it only when the option is on
(:func:`hmpc.planning.rollout_step.RolloutContext.of`).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from hmpc.geometry import Zones

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def segments_hit_circles_numba(zones: Zones, a: FloatArray, b: FloatArray,
                               margin: float) -> BoolArray:
    """:func:`hmpc.geometry.segments_intersect` for zones made of circles only: whether
    each segment ``a``-``b`` (..., 2, m, broadcast) passes within ``r + margin`` (m) of a
    circle's centre.
    """
    a, b = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    shape = a.shape[:-1]
    c = zones.circles
    r2 = np.array([(r + margin) ** 2 for r in c[:, 2]])  # as geometry squares them
    hit = _hit(np.ascontiguousarray(a.reshape(-1, 2)), np.ascontiguousarray(b.reshape(-1, 2)),
               np.ascontiguousarray(c[:, 0]), np.ascontiguousarray(c[:, 1]), r2)
    return hit.reshape(shape)


@njit(cache=True, error_model="numpy")
def hit_one(ax: float, ay: float, bx: float, by: float, cx: FloatArray, cy: FloatArray,
            r2: FloatArray) -> bool:
    """Whether the segment ``(ax, ay)``-``(bx, by)`` (m) passes within ``sqrt(r2)`` (m) of a
    centre ``(cx, cy)``: ``geometry._segments_hit_circles``' arithmetic for one segment.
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
