"""The local tangent plane of a geodetic scenario: latitude/longitude <-> local metres.

A scenario with an ``origin`` works in the east-north-up (ENU) frame tangent to the WGS84
ellipsoid at that origin: x east, y north, m.  Points are taken on the ellipsoid (height 0)
and the up component is dropped, so a point's local position is its ENU east and north.
The conversions are pymap3d's (``geodetic2enu``, ``enu2geodetic``); nothing here is
hand-written geodesy beyond the fixed-point inversion in :func:`to_geodetic` and the
dot products of unit vectors that turn directions (:func:`course_at`, :func:`heading_at`).

Directions: the plane's +y is north at the origin only.  A heading on the plane (rad from
+x, east, counter-clockwise) is a course from *true* north (deg, clockwise) at the point
where it is flown, :func:`course_at`: the azimuth of its ground track, turned from the
plane's mostly by the meridian convergence (about (lon - lon0) sin(lat): 0.33 deg 30 km
east of an origin at 51 deg N).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.angles import heading_to_course, wrap_angle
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


def _ground_to_plane(x: ArrayLike, y: ArrayLike, origin_lat_deg: float,
                     origin_lon_deg: float, origin_alt_m: float) -> tuple[FloatArray, FloatArray,
                                                                          FloatArray, FloatArray]:
    """The Jacobian (a00, a01, a10, a11) of the local (x, y) with respect to a ground
    point's motion east and north: a motion (de, dn), m, in the east-north axes at the point
    (its latitude and longitude, :func:`to_geodetic`) moves its local position by
    (a00 de + a01 dn, a10 de + a11 dn).

    :func:`to_local` is the projection of the point's ECEF position on the origin's east
    and north axes, and the ellipsoid's east and north at the point are its tangents, so
    the entries are the dot products of the unit vectors: a00 = e0.e, a01 = e0.n,
    a10 = n0.e, a11 = n0.n (exact; the height does not enter).
    """
    lat, lon = to_geodetic(x, y, origin_lat_deg, origin_lon_deg, origin_alt_m)
    phi, lam = np.radians(lat), np.radians(lon)
    phi0, lam0 = np.radians(origin_lat_deg), np.radians(origin_lon_deg)
    dlam = lam - lam0
    # e = (-sin lon, cos lon, 0), n = (-sin lat cos lon, -sin lat sin lon, cos lat)
    a00 = np.cos(dlam)
    a01 = -np.sin(phi) * np.sin(dlam)
    a10 = np.sin(phi0) * np.sin(dlam)
    a11 = np.sin(phi0) * np.sin(phi) * np.cos(dlam) + np.cos(phi0) * np.cos(phi)
    return a00, a01, a10, a11


def course_at(heading: ArrayLike, x: ArrayLike, y: ArrayLike, origin_lat_deg: float,
              origin_lon_deg: float, origin_alt_m: float = 0.0) -> FloatArray:
    """Courses from true north, deg clockwise in [0, 360), of local headings flown at
    local points.

    The course is the azimuth, at the point, of the ground track that a motion along the
    heading on the plane traces through :func:`to_geodetic` (so it agrees with the
    latitudes and longitudes of the samples); at the origin it is
    :func:`hmpc.core.angles.heading_to_course`.

    Parameters
    ----------
    heading : array_like, rad
        Headings from +x (east), counter-clockwise.
    x, y : array_like, m
        Local east and north of the points (broadcast with ``heading``).
    origin_lat_deg, origin_lon_deg, origin_alt_m : float
        The tangent point, deg, deg, m.

    Returns
    -------
    float array, deg
        Courses from true north at each point, clockwise, in [0, 360).
    """
    h = np.asarray(heading, float)
    a00, a01, a10, a11 = _ground_to_plane(x, y, origin_lat_deg, origin_lon_deg, origin_alt_m)
    dx, dy = np.cos(h), np.sin(h)
    # the inverse Jacobian without its determinant (> 0 within 90 deg of arc of the
    # origin): the direction only
    de, dn = a11 * dx - a01 * dy, a00 * dy - a10 * dx
    return heading_to_course(np.arctan2(dn, de))


def heading_at(course: ArrayLike, x: ArrayLike, y: ArrayLike, origin_lat_deg: float,
               origin_lon_deg: float, origin_alt_m: float = 0.0) -> FloatArray:
    """Local headings, rad from +x (east) counter-clockwise in [-pi, pi), of courses from
    true north flown at local points: the inverse of :func:`course_at` (to rounding).

    Parameters
    ----------
    course : array_like, deg
        Courses from true north at each point, clockwise.
    x, y : array_like, m
        Local east and north of the points (broadcast with ``course``).
    origin_lat_deg, origin_lon_deg, origin_alt_m : float
        The tangent point, deg, deg, m.

    Returns
    -------
    float array, rad
        Headings on the plane, in [-pi, pi).
    """
    c = np.radians(np.asarray(course, float))
    a00, a01, a10, a11 = _ground_to_plane(x, y, origin_lat_deg, origin_lon_deg, origin_alt_m)
    de, dn = np.sin(c), np.cos(c)  # the direction in the point's east-north axes
    return wrap_angle(np.arctan2(a10 * de + a11 * dn, a00 * de + a01 * dn))
