"""Scalar helpers shared by the numba kernels (``numerics.kernels = "numba"``).

Each is the arithmetic of its numpy counterpart on one value, compiled inline into the
kernels that call it; the lock-step walk's step helpers (:func:`_py_hypot`, CPython 3.11's
``math.hypot``; the unit vector toward a target; the straight and bypass steps' ends) are
compiled calls of :mod:`hmpc.kernels.numba.walk`.  This module imports numba: only the
kernel modules import it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hmpc.core.arrays import FloatArray

_EPS = float(np.finfo(np.float64).eps)


def kernel_array(a: object, dtype: type = np.float64) -> np.ndarray:
    """``a`` as a C-contiguous, writable array of ``dtype``, for passing to a kernel.

    numba types a read-only array apart from a writable one, so a read-only argument (a
    frozen plan's or motion's array) would compile, and cache, a second specialization of
    the whole kernel.  Copies only where ``a`` is read-only; the values are unchanged.
    """
    out: np.ndarray = np.ascontiguousarray(a, dtype=dtype)
    return out if out.flags.writeable else out.copy()


@njit(cache=True, inline="always")
def sinc(x: float) -> float:  # pragma: no cover - compiled
    """``numpy.sinc`` of a scalar (:func:`hmpc.world.dynamics._sinc`): ``sin(pi x) / (pi x)``."""
    y = math.pi * x
    if y == 0.0:
        y = _EPS
    return math.sin(y) / y


@njit(cache=True, inline="always")
def information(dx: float, dy: float, bearing_sigma: float, range_sigma_frac: float
                ) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """R^-1 entries (xx, yy, xy), 1/m^2, of :func:`hmpc.sensors.es.model.information_components`
    at the geometry ``(dx, dy)`` m (1 m range floor, bearing 0 at coincident points), the
    same operations.
    """
    r = max(math.hypot(dx, dy), 1.0)
    c = dx / r
    s = dy / r
    if dx == 0.0 and dy == 0.0:
        c = 1.0
    inv_r = 1.0 / (range_sigma_frac * r) ** 2
    inv_t = 1.0 / (r * bearing_sigma) ** 2
    return (inv_r * c * c + inv_t * s * s, inv_r * s * s + inv_t * c * c,
            (inv_r - inv_t) * c * s)


@njit(cache=True, inline="always")
def turn(px: float, py: float, vx: float, vy: float, omega: float, t: float
         ) -> tuple[float, float, float, float]:  # pragma: no cover - compiled
    """Eq. (5.1), the coordinated turn, for ``t`` s at turn rate ``omega`` (rad/s) from
    position ``(px, py)`` (m) and velocity ``(vx, vy)`` (m/s): the new position (m) and
    velocity (m/s), the arithmetic of :func:`hmpc.world.dynamics._turn` on one UAV.
    """
    wt = omega * t
    s = sinc(wt / math.pi)
    half = sinc(wt / (2.0 * math.pi))
    c = 0.5 * wt * half * half
    cw, sw = math.cos(wt), math.sin(wt)
    return (px + t * (s * vx - c * vy), py + t * (c * vx + s * vy),
            cw * vx - sw * vy, sw * vx + cw * vy)


# -- the lock-step walk's steps (hmpc.kernels.numba.walk) ------------------------------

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
