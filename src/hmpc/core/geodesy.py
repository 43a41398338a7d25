"""The local tangent plane of a geodetic scenario: latitude/longitude <-> local metres.

A scenario with an ``origin`` works in the east-north-up (ENU) frame tangent to the WGS84
ellipsoid at that origin: x east, y north, m.  Points are taken on the ellipsoid (height 0)
and the up component is dropped, so a point's local position is its ENU east and north.
The conversions are pymap3d's (``geodetic2enu``, ``enu2geodetic``); nothing here is
hand-written geodesy beyond the fixed-point inversion in :func:`to_geodetic`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.arrays import FloatArray


def to_local(lat_deg: ArrayLike, lon_deg: ArrayLike, origin_lat_deg: float,
             origin_lon_deg: float, origin_alt_m: float = 0.0) -> tuple[FloatArray, FloatArray]:
    """Local (x east, y north), m, of points at height 0 given in degrees.

    Parameters
    ----------
    lat_deg, lon_deg : array_like, deg
        Geodetic latitude and longitude (WGS84) of the points.
    origin_lat_deg, origin_lon_deg : float, deg
        The tangent point.
    origin_alt_m : float, m
        The tangent point's height above the ellipsoid.
    """
    import pymap3d

    e, n, _ = pymap3d.geodetic2enu(np.asarray(lat_deg, float), np.asarray(lon_deg, float), 0.0,
                                   origin_lat_deg, origin_lon_deg, origin_alt_m)
    return np.asarray(e, float), np.asarray(n, float)


def to_geodetic(x: ArrayLike, y: ArrayLike, origin_lat_deg: float, origin_lon_deg: float,
                origin_alt_m: float = 0.0, tol_m: float = 1e-9,
                max_iter: int = 10) -> tuple[FloatArray, FloatArray]:
    """Latitude and longitude, deg, of the points at height 0 whose local (x, y) are given.

    The inverse of :func:`to_local`: the ENU up component of a point on the ellipsoid is not
    known from (x, y) alone (it is about -d^2 / 2R at distance d), so it is found by fixed
    point: start on the tangent plane (up 0) and lower the point by its height until that is
    below ``tol_m`` (2 to 3 iterations for tens of km).

    Parameters
    ----------
    x, y : array_like, m
        Local east and north.
    origin_lat_deg, origin_lon_deg, origin_alt_m : float
        The tangent point, deg, deg, m.
    tol_m : float, m
        Largest height above the ellipsoid accepted for the result.
    max_iter : int
        Most fixed-point iterations.
    """
    import pymap3d

    e = np.asarray(x, float)
    n = np.asarray(y, float)
    u = np.zeros(np.broadcast(e, n).shape)
    for _ in range(max_iter):
        lat, lon, h = pymap3d.enu2geodetic(e, n, u, origin_lat_deg, origin_lon_deg,
                                           origin_alt_m)
        h = np.asarray(h, float)
        if np.all(np.abs(h) < tol_m):
            break
        u = u - h
    return np.asarray(lat, float), np.asarray(lon, float)
