"""The lock-step walk's scalar step arithmetic, compiled (:mod:`hmpc.kernels.numba.walk`).

Each function is the numpy walk's (:mod:`hmpc.planning.walk`) arithmetic for one point,
operation for operation: :func:`_py_hypot`, CPython 3.11's ``math.hypot`` (the length a
vertex adds), the unit vector toward a target, and the ends of the straight and bypass
steps.

This module imports numba.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hmpc.core.arrays import FloatArray

_T27 = 134217729.0  # 2**27 + 1, Veltkamp's splitting constant
_DBL_MIN = 2.2250738585072014e-308


@njit(cache=True, error_model="numpy")
def _py_hypot(x: float, y: float) -> float:
    """``math.hypot(x, y)`` of CPython 3.11 (``Modules/mathmodule.c``: ``math_hypot`` and
    ``vector_norm``), operation for operation (m): the same double whenever the larger of
    ``|x|``, ``|y|`` is a normal number, infinite or NaN (a few ulp off below 2.2e-308).
    """
    x, y = abs(x), abs(y)
    if math.isinf(x) or math.isinf(y):
        return math.inf
    if x != x or y != y:
        return math.nan
    mx = x if x > y else y
    if mx == 0.0:
        return mx
    _, e = math.frexp(mx)
    if e < -1023:  # subnormal: scaled up first, as CPython does
        return _DBL_MIN * _vector_norm(x / _DBL_MIN, y / _DBL_MIN, mx / _DBL_MIN)
    return _vector_norm(x, y, mx)


@njit(cache=True, error_model="numpy")
def _vector_norm(x: float, y: float, mx: float) -> float:
    """CPython 3.11's ``vector_norm`` for two finite, non-negative values of largest
    ``mx`` > 0 (not subnormal).
    """
    _, e = math.frexp(mx)
    scale = math.ldexp(1.0, -e)
    csum, frac1, frac2, frac3 = 1.0, 0.0, 0.0, 0.0
    for v in (x, y):
        v *= scale
        t = v * _T27
        hi = t - (t - v)
        lo = v - hi
        sq = hi * hi
        old = csum
        csum += sq
        frac1 += (old - csum) + sq
        sq = 2.0 * hi * lo
        old = csum
        csum += sq
        frac2 += (old - csum) + sq
        frac3 += lo * lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2 + frac3))
    t = h * _T27
    hi = t - (t - h)
    lo = h - hi
    sq = -hi * hi
    old = csum
    csum += sq
    frac1 += (old - csum) + sq
    sq = -2.0 * hi * lo
    old = csum
    csum += sq
    frac2 += (old - csum) + sq
    sq = -lo * lo
    old = csum
    csum += sq
    frac3 += (old - csum) + sq
    r = csum - 1.0 + (frac1 + frac2 + frac3)
    return (h + r / (2.0 * h)) / scale


@njit(cache=True, error_model="numpy")
def _toward(px: float, py: float, tx: float, ty: float) -> tuple[float, float, float]:
    """``walk._unit_toward`` for one point: unit vector toward the target and distance, m."""
    dx, dy = tx - px, ty - py
    dist = np.hypot(dx, dy)
    q = dist if dist > 0 else 1.0
    return dx / q, dy / q, dist


@njit(cache=True, error_model="numpy")
def _n_straight(dist: float, step: float) -> int:
    """Number of straight steps to the target (``walk._straight_ends``' n)."""
    return max(1, int(math.ceil(dist / step)))


@njit(cache=True, error_model="numpy")
def _straight_end(px: float, py: float, ux: float, uy: float, dist: float, tx: float,
                  ty: float, k: int, n: int, step: float) -> tuple[float, float]:
    """End of straight step ``k`` (0-based) of ``n`` (``walk._straight_ends``), m."""
    if k == n - 1:
        return tx, ty
    along = min((k + 1) * step, dist)
    return px + along * ux, py + along * uy


@njit(cache=True, error_model="numpy")
def _heading_end(px: float, py: float, ux: float, uy: float, dist: float, mode: float,
                 k: int, step: float, cos_k: FloatArray, sin_k: FloatArray
                 ) -> tuple[float, float]:
    """End of bypass heading ``k`` (``walk._heading_ends``), m."""
    sin = mode * sin_k[k]
    length = min(step, dist) if k == 0 else step
    dx = (ux * cos_k[k] - uy * sin) * length
    dy = (ux * sin + uy * cos_k[k]) * length
    return px + dx, py + dy
