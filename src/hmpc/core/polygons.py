"""Simple polygons as arrays: signed area, edge arrays, even-odd point-in-polygon.

The primitives :mod:`hmpc.core.geometry`'s zone tests and the planners' obstacle
geometry (:mod:`hmpc.planning.obstacles`) share; vertices (V, 2), m, in order, the last
joined to the first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.arrays import BoolArray, FloatArray


def signed_area(vertices: ArrayLike) -> float:
    """Shoelace signed area of a polygon, m^2 (positive when counter-clockwise)."""
    v = np.asarray(vertices, dtype=float)
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _next(v: FloatArray) -> FloatArray:
    """``numpy.roll(v, -1, axis=0)`` (each vertex's successor) without its overhead."""
    return np.concatenate((v[1:], v[:1]))


def _edges(polygons: tuple[FloatArray, ...]) -> tuple[FloatArray, FloatArray]:
    if not polygons:
        return np.zeros((0, 2)), np.zeros((0, 2))
    a = np.concatenate(polygons)
    b = np.concatenate([_next(p) for p in polygons])
    return a, b


@dataclass(frozen=True, eq=False)
class _Polygon:
    """One polygon's edges as arrays, m: vertex ``k`` to vertex ``k + 1`` (cyclic).

    ``a``, ``b`` (V, 2) are the edges' end points, ``xa``, ``ya`` (V,) the components of
    ``a`` and ``dx``, ``dy`` (V,) those of ``b - a``.
    """

    a: FloatArray
    b: FloatArray
    xa: FloatArray
    ya: FloatArray
    dx: FloatArray
    dy: FloatArray

    @classmethod
    def of(cls, poly: FloatArray) -> _Polygon:
        """The edge arrays of vertices ``poly`` (V, 2)."""
        b = _next(poly)
        xa, ya = poly[:, 0], poly[:, 1]
        return cls(poly, b, xa, ya, b[:, 0] - xa, b[:, 1] - ya)


def _point_in_polygon(points: FloatArray, poly: FloatArray) -> BoolArray:
    """Even-odd ray casting; points (..., 2) -> bool (...). Boundary points may go either way."""
    return _crossings_odd(points, _Polygon.of(poly))


def _crossings_odd(points: FloatArray, e: _Polygon) -> BoolArray:
    """:func:`_point_in_polygon` on a polygon's precomputed edge arrays."""
    x = points[..., 0, None]
    y = points[..., 1, None]
    ya = e.ya
    straddle = (ya > y) != (e.b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xcross = e.xa + (y - ya) * e.dx / e.dy
    crossings = straddle & (x < xcross)
    return np.asarray(np.count_nonzero(crossings, axis=-1) % 2 == 1)
