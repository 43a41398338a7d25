"""Angle wrapping, the one definition every module uses.

Two ranges are needed:

- :func:`wrap_angle`, to [-pi, pi): differences of angles (bearing residuals, heading
  errors, the turn from one direction to another), where the sign says the side;
- :func:`wrap_positive`, to [0, 2 pi): positions on a circle (angles of points seen from a
  circle's centre, sorted around it) and counter-clockwise arc lengths.

Both are plain :func:`numpy.remainder` arithmetic, elementwise over any shape.  With
floating point the upper ends are open only up to rounding: an input within an ulp below
a multiple of 2 pi (of an odd multiple of pi for :func:`wrap_angle`) can give exactly
2 pi (pi).

And the two conventions of a direction: the local heading (rad from +x, east,
counter-clockwise: every model and table) and the course (deg from north, clockwise:
aviation's, a geodetic run's ``course_deg`` columns), :func:`heading_to_course` and
:func:`course_to_heading`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.arrays import FloatArray

#: 2 pi, rad.
TWO_PI = 2.0 * np.pi


def wrap_angle(angle: ArrayLike) -> FloatArray:
    """Angles wrapped to [-pi, pi), rad.

    Parameters
    ----------
    angle : float or array, rad
        Any angles.

    Returns
    -------
    float array, rad (the shape of ``angle``; 0-d for a scalar)
        ``angle + 2 pi k`` in [-pi, pi), e.g. a bearing residual of 359 deg - 1 deg is
        -2 deg.
    """
    return np.asarray(np.remainder(np.asarray(angle, dtype=float) + np.pi, TWO_PI) - np.pi)


def wrap_positive(angle: ArrayLike) -> FloatArray:
    """Angles wrapped to [0, 2 pi), rad.

    Parameters
    ----------
    angle : float or array, rad
        Any angles.

    Returns
    -------
    float array, rad (the shape of ``angle``; 0-d for a scalar)
        ``angle + 2 pi k`` in [0, 2 pi).
    """
    return np.asarray(np.remainder(angle, TWO_PI))


def heading_to_course(heading: ArrayLike) -> FloatArray:
    """Courses, deg from north clockwise in [0, 360), of headings in the local plane.

    The local convention (x east, y north) measures a heading from +x (east)
    counter-clockwise, in rad; aviation, MAVLink and ground stations give the course from
    north, clockwise, in degrees: ``course = 90 - degrees(heading)`` (mod 360).  East is
    heading 0 and course 90; north is heading pi/2 and course 0.  North here is the
    plane's +y; :func:`hmpc.core.geodesy.course_at` refers it to true north at a point of
    a geodetic scenario.

    Parameters
    ----------
    heading : float or array, rad
        Headings from +x (east), counter-clockwise; any range.

    Returns
    -------
    float array, deg (the shape of ``heading``; 0-d for a scalar)
        Courses from north (+y), clockwise, in [0, 360).
    """
    course = np.remainder(90.0 - np.degrees(np.asarray(heading, dtype=float)), 360.0)
    return np.asarray(np.where(course >= 360.0, 0.0, course))  # -1e-15 rounds to 360


def course_to_heading(course: ArrayLike) -> FloatArray:
    """Headings in the local plane, rad from +x (east) counter-clockwise in [-pi, pi), of
    courses in deg from north clockwise: the inverse of :func:`heading_to_course`.

    Parameters
    ----------
    course : float or array, deg
        Courses from north (+y), clockwise; any range.

    Returns
    -------
    float array, rad (the shape of ``course``; 0-d for a scalar)
        ``radians(90 - course)`` wrapped to [-pi, pi) (:func:`wrap_angle`).
    """
    return wrap_angle(np.radians(90.0 - np.asarray(course, dtype=float)))
