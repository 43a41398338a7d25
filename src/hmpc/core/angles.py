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
