"""Scalar helpers shared by the numba kernels (``numerics.kernels = "numba"``).

Each is the arithmetic of its numpy counterpart on one value, compiled inline into the
kernels that call it.  This module imports numba: only the kernel modules import it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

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
