"""Cost terms of the one-step-ahead controller (thesis section 4.5, equations 6.3-6.7).

Pure functions over numpy arrays, vectorized over any leading shape (UAVs x options x ...).
"""

from __future__ import annotations

import numpy as np

from hmpc.core.arrays import FloatArray


def leg_distance(q: FloatArray, leg: FloatArray) -> FloatArray:
    """Distance d (m) of points from the line through a planner leg (equation 6.3).

    Parameters
    ----------
    q : (..., 2) float array, m
        Positions.
    leg : (..., 2, 2) float array, m
        ``[[x1, y1], [x2, y2]]``, broadcast against ``q``.
    """
    a = leg[..., 1, :] - leg[..., 0, :]
    b = q - leg[..., 0, :]
    norm = np.hypot(a[..., 0], a[..., 1])
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.asarray(np.where(norm > 0, np.abs(cross) / norm, 0.0))


def speed_deficit(v: FloatArray, leg: FloatArray, v_max: FloatArray | float) -> FloatArray:
    """v_diff (m/s): v_M minus the velocity component along the directed leg (equation 6.4)."""
    a = leg[..., 1, :] - leg[..., 0, :]
    norm = np.hypot(a[..., 0], a[..., 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        along = np.where(norm > 0, (v[..., 0] * a[..., 0] + v[..., 1] * a[..., 1]) / norm, 0.0)
    return np.asarray(v_max - along)


def path_cost(
    q: FloatArray,
    v: FloatArray,
    leg: FloatArray,
    v_max: FloatArray | float,
    k_d: float,
    k_v: float,
) -> FloatArray:
    """C_P = C_d + C_v = k_d d^2 + k_v v_diff^2 (equation 6.5) for positions q and velocities v.

    A zero-length leg (UAV at its target) costs nothing.
    """
    c_d, c_v = path_terms(q, v, leg, v_max, k_d, k_v)
    return np.asarray(c_d + c_v)


def path_terms(
    q: FloatArray,
    v: FloatArray,
    leg: FloatArray,
    v_max: FloatArray | float,
    k_d: float,
    k_v: float,
) -> tuple[FloatArray, FloatArray]:
    """:func:`path_cost`'s two terms apart: ``C_d = k_d d^2`` and ``C_v = k_v v_diff^2``,
    0 on a zero-length leg (their sum is ``path_cost``, bit for bit).
    """
    a = leg[..., 1, :] - leg[..., 0, :]
    valid = np.hypot(a[..., 0], a[..., 1]) > 0
    d = leg_distance(q, leg)
    vd = speed_deficit(v, leg, v_max)
    return (np.asarray(np.where(valid, k_d * d**2, 0.0)),
            np.asarray(np.where(valid, k_v * vd**2, 0.0)))


def min_eigenvalue_2x2(m: FloatArray) -> FloatArray:
    """Smallest eigenvalue of symmetric 2x2 matrices (..., 2, 2)."""
    return min_eigenvalue_sym(m[..., 0, 0], m[..., 1, 1], m[..., 0, 1])


def min_eigenvalue_sym(a: FloatArray, c: FloatArray, b: FloatArray) -> FloatArray:
    """Smallest eigenvalue of the symmetric 2x2 matrices ``[[a, b], [b, c]]`` (entries (...))."""
    return np.asarray(0.5 * (a + c - np.sqrt((a - c) ** 2 + 4 * b * b)))


def max_eigenvalue_2x2(m: FloatArray) -> FloatArray:
    """lambda_max of symmetric 2x2 matrices (..., 2, 2), the closed form of section 4.5."""
    a = m[..., 0, 0]
    c = m[..., 1, 1]
    b = m[..., 0, 1]
    return np.asarray(0.5 * (a + c + np.sqrt((a - c) ** 2 + 4 * b * b)))


def posterior_lambda_max(information: FloatArray) -> FloatArray:
    """lambda_max (m^2) of the expected posterior position covariance from its information.

    The posterior position covariance is ``inv(Y)`` with ``Y = inv(P_pos(k+1|k)) + sum R^-1``
    (a position-only measurement updates the position marginal exactly this way), so
    ``lambda_max(inv(Y)) = 1 / lambda_min(Y)``.
    """
    return np.asarray(1.0 / min_eigenvalue_2x2(information))


def ellipse_major_axis(lambda_max: FloatArray, p_e: float) -> FloatArray:
    """l_max = 2 sqrt(kappa lambda_max), kappa = -2 ln(1 - P_e) (m): section 4.5."""
    return np.asarray(2.0 * np.sqrt(-2.0 * np.log(1.0 - p_e) * lambda_max))
