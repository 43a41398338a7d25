"""The section 4.3 Kalman filter: one constant-velocity filter, fed asynchronous Cartesian fixes.

Model (thesis section 4.3, piecewise-constant white-noise acceleration over each interval):

    x(k+1) = F(T) x(k) + Gamma(T) a(k),   a(k) ~ N(0, sigma_a^2 I),   T = t(k+1) - t(k)
    z(k)   = H x(k) + w(k),               w(k) ~ N(0, R(k))

with the state ``x = [x, x', y, y']`` (m, m/s; x east, y north) and ``z = [z_x, z_y]`` (m).
The interval ``T`` is the time between successive measurements of the track (any ``T >= 0``;
the detections are asynchronous).  These are pure functions (:func:`predict`,
:func:`update`); :class:`hmpc.tracking.store.TrackTable` holds one track per emitter, and
:mod:`hmpc.tracking.tracker` the trackers built on it.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.arrays import FloatArray
from hmpc.core.linalg import matmul, sandwich, solve

if TYPE_CHECKING:
    pass


H: FloatArray = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
"""Measurement matrix (2, 4): the filter observes position ``[x, y]`` (section 4.3)."""
H.setflags(write=False)

_POS = np.array([0, 2])
_POS_IX = np.ix_(_POS, _POS)
_I4 = np.eye(4)


def _check_dt(dt: float) -> float:
    dt = float(dt)
    if not (math.isfinite(dt) and dt >= 0):
        raise ValueError(f"dt must be finite and >= 0 s, got {dt}")
    return dt


def cv_transition(dt: float) -> FloatArray:
    """Constant-velocity transition matrix ``F(T)`` of section 4.3.

    Parameters
    ----------
    dt : float, s
        Prediction interval ``T >= 0``.

    Returns
    -------
    (4, 4) float array
        For the state ``[x, x', y, y']``.
    """
    dt = _check_dt(dt)
    f = np.eye(4)
    f[0, 1] = f[2, 3] = dt
    return f


def noise_gain(dt: float) -> FloatArray:
    """Noise gain ``Gamma(T)`` of section 4.3: (4, 2) float array (s^2 and s entries)."""
    dt = _check_dt(dt)
    g = np.zeros((4, 2))
    g[0, 0] = g[2, 1] = 0.5 * dt * dt
    g[1, 0] = g[3, 1] = dt
    return g


def process_noise(dt: float, sigma_a: float, white_s: float = 0.0) -> FloatArray:
    """Process noise covariance ``Q = Gamma Q_a Gamma^T``, ``Q_a = sigma_a^2 I`` (section 4.3:
    the acceleration held over the whole interval), or with ``white_s > 0`` (s;
    ``tracker.process_noise = "white"``, not in the thesis) the continuous white-noise
    acceleration of density ``q = sigma_a^2 white_s`` (m^2/s^3), per axis
    ``q [[T^3/3, T^2/2], [T^2/2, T]]``: what an acceleration of ``sigma_a`` held over
    intervals of ``white_s`` (the truth's ``truth_accel_interval_s``) diffuses over ``T``
    much longer than them, and what the PCRLB (:mod:`hmpc.bounds.pcrlb`) assumes.

    Parameters
    ----------
    dt : float, s
        Prediction interval ``T >= 0``.
    sigma_a : float, m/s^2
        Standard deviation of each acceleration component, held over the interval.
    white_s : float, s
        0: held over the interval (the thesis's); > 0: the white noise's correlation time.

    Returns
    -------
    (4, 4) float array, (m, m/s)^2
    """
    if not (np.isfinite(sigma_a) and sigma_a >= 0):
        raise ValueError(f"sigma_a must be finite and >= 0 m/s^2, got {sigma_a}")
    if white_s > 0.0:
        aa, ad, dd = _process_noise_terms(_check_dt(dt), sigma_a, white_s)
        q = np.zeros((4, 4))
        q[0, 0] = q[2, 2] = aa
        q[0, 1] = q[1, 0] = q[2, 3] = q[3, 2] = ad
        q[1, 1] = q[3, 3] = dd
        return q
    g = noise_gain(dt)
    return np.asarray((sigma_a * sigma_a) * matmul(g, g.T))


def predict(x: ArrayLike, P: ArrayLike, dt: float, sigma_a: float,
            white_s: float = 0.0) -> tuple[FloatArray, FloatArray]:
    """Kalman prediction over ``dt``: ``x <- F x``, ``P <- F P F^T + Q``.

    Parameters
    ----------
    x : (4,) float array
        State ``[x, x', y, y']``, m and m/s.
    P : (4, 4) float array
        State covariance, (m, m/s)^2.
    dt : float, s
        Interval ``>= 0`` (0 returns the inputs unchanged, up to symmetrisation).
    sigma_a : float, m/s^2
        Acceleration noise standard deviation.
    white_s : float, s
        0: ``sigma_a`` held over ``dt`` (section 4.3); > 0: continuous white noise of
        density ``sigma_a^2 white_s`` (:func:`process_noise`).

    Returns
    -------
    x : (4,) float array
    P : (4, 4) float array, symmetric
    """
    dt = _check_dt(dt)
    aa, ad, dd = _process_noise_terms(dt, sigma_a, white_s)
    # One 4 x 4 matrix: Python floats (the same IEEE operations as cv_sandwich's numpy
    # lines, so the same bits, in a fraction of the numpy calls' overhead).
    x0, x1, x2, x3 = np.asarray(x, dtype=float).tolist()
    p0, p1, p2, p3 = np.asarray(P, dtype=float).tolist()
    r0 = [a + dt * b for a, b in zip(p0, p1, strict=True)]  # F P: rows 0, 2 += dt rows 1, 3
    r2 = [a + dt * b for a, b in zip(p2, p3, strict=True)]
    fpf = [[r[0] + dt * r[1], r[1], r[2] + dt * r[3], r[3]] for r in (r0, p1, r2, p3)]
    q = ((aa, ad, 0.0, 0.0), (ad, dd, 0.0, 0.0), (0.0, 0.0, aa, ad), (0.0, 0.0, ad, dd))
    pp = [[fpf[i][j] + q[i][j] for j in range(4)] for i in range(4)]
    sym = [[0.5 * (pp[i][j] + pp[j][i]) for j in range(4)] for i in range(4)]
    return np.array([x0 + dt * x1, x1, x2 + dt * x3, x3]), np.array(sym)


def cv_sandwich(P: FloatArray, dt: ArrayLike) -> FloatArray:
    """``F P F^T`` of the constant-velocity transition ``F`` (:func:`cv_transition`) over
    ``dt`` (s; scalar or one per leading index of ``P``), for (..., 4, 4) ``P``, in closed
    form: ``F P`` adds ``dt`` times rows 1 and 3 to rows 0 and 2, ``(F P) F^T`` does the same
    with the columns.  Element-wise products and sums only (:mod:`hmpc.core.linalg`), so the
    result does not depend on the BLAS kernel; it is ``F @ P @ F.T`` to rounding.
    """
    t = np.asarray(dt, dtype=float)[..., None]
    fp = np.array(P, dtype=float)
    fp[..., 0, :] += t * fp[..., 1, :]
    fp[..., 2, :] += t * fp[..., 3, :]
    fp[..., :, 0] += t * fp[..., :, 1]
    fp[..., :, 2] += t * fp[..., :, 3]
    return fp


def _process_noise_terms(dt: float, sigma_a: float, white_s: float = 0.0
                         ) -> tuple[float, float, float]:
    """The three distinct entries ``(aa, ad, dd)`` of :func:`process_noise` per axis, bit for
    bit: every entry of ``Gamma Gamma^T`` is one product ``Gamma_ik Gamma_jk`` (the other
    term is an exact zero), times ``sigma_a^2``; with ``white_s > 0`` the continuous
    white-noise acceleration's ``q (T^3/3, T^2/2, T)``, ``q = sigma_a^2 white_s``.
    """
    if not (math.isfinite(sigma_a) and sigma_a >= 0):
        raise ValueError(f"sigma_a must be finite and >= 0 m/s^2, got {sigma_a}")
    s2 = sigma_a * sigma_a
    if white_s > 0.0:
        q = s2 * white_s
        return q * (dt * dt * dt / 3.0), q * (dt * dt / 2.0), q * dt
    a = 0.5 * dt * dt
    return s2 * (a * a), s2 * (a * dt), s2 * (dt * dt)


def update(
    x: ArrayLike, P: ArrayLike, z: ArrayLike, R: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Kalman measurement update with a Cartesian position fix (Figure 3.1, section 4.3).

    The covariance uses the Joseph form ``(I - W H) P (I - W H)^T + W R W^T``, which stays
    symmetric positive semi-definite under rounding even for badly conditioned ``R``
    (bearing-only-like fixes), and is symmetrised explicitly.

    Parameters
    ----------
    x : (4,) float array
        Predicted state ``[x, x', y, y']``, m and m/s.
    P : (4, 4) float array
        Predicted covariance, (m, m/s)^2.
    z : (2,) float array, m
        Measured position ``[z_x, z_y]``.
    R : (2, 2) float array, m^2
        Measurement noise covariance (symmetric positive definite).

    Returns
    -------
    x : (4,) float array
        Updated state.
    P : (4, 4) float array
        Updated covariance, symmetric.
    nu : (2,) float array, m
        Innovation ``z - H x``.
    S : (2, 2) float array, m^2
        Innovation covariance ``H P H^T + R``.
    """
    xv = np.asarray(x, dtype=float)
    pm = np.asarray(P, dtype=float)
    rm = np.asarray(R, dtype=float)
    zv = np.asarray(z, dtype=float)
    if rm.shape != (2, 2) or zv.shape != (2,):
        raise ValueError(f"z must have shape (2,) and R (2, 2), got {zv.shape} and {rm.shape}")
    nu = zv - xv[_POS]
    ph_t = pm[:, _POS]  # P H^T, (4, 2)
    s = ph_t[_POS] + rm
    s = 0.5 * (s + s.T)
    gain = solve(s, ph_t.T).T  # W = P H^T S^-1 (S symmetric)
    a = _I4.copy()  # I - W H: H picks x and y, so W H holds W's columns at 0 and 2
    a[:, 0] -= gain[:, 0]
    a[:, 2] -= gain[:, 1]
    pu = sandwich(a, pm) + sandwich(gain, rm)
    return xv + matmul(gain, nu), 0.5 * (pu + pu.T), nu, s


def nees(x_true: ArrayLike, x: ArrayLike, P: ArrayLike) -> FloatArray:
    """Normalised estimation error squared ``(x_true - x)^T P^-1 (x_true - x)``.

    Parameters
    ----------
    x_true : (..., n) float array
        True states.
    x : (..., n) float array
        Estimates.
    P : (..., n, n) float array
        Estimate covariances.

    Returns
    -------
    (...) float array
        Chi-square with n degrees of freedom for a consistent filter.
    """
    e = np.asarray(x_true, dtype=float) - np.asarray(x, dtype=float)
    sol = solve(np.asarray(P, dtype=float), e[..., None])[..., 0]
    return np.asarray(np.sum(e * sol, axis=-1))


def initial_state(z: ArrayLike, R: ArrayLike,
                  velocity_sigma: float) -> tuple[FloatArray, FloatArray]:
    """State (4,) and covariance (4, 4) of a track started from one fix (single-point
    initiation, :meth:`TrackTable.initiate`): ``x = [z_x, 0, z_y, 0]``, P's position block
    ``R`` (symmetrised), its velocity block ``velocity_sigma^2 I`` (m/s).
    """
    if not (np.isfinite(velocity_sigma) and velocity_sigma > 0):
        raise ValueError(f"velocity_sigma must be > 0 m/s, got {velocity_sigma}")
    zv = np.asarray(z, dtype=float)
    rm = np.asarray(R, dtype=float)
    if zv.shape != (2,) or rm.shape != (2, 2):
        raise ValueError("z must have shape (2,) and R shape (2, 2)")
    x = np.array([zv[0], 0.0, zv[1], 0.0])
    p = np.diag([0.0, velocity_sigma**2, 0.0, velocity_sigma**2])
    p[np.ix_(_POS, _POS)] = 0.5 * (rm + rm.T)
    return x, p
