"""The PCRLB's recursion compiled: ``numerics.kernels = "numba"``.

:func:`hmpc.bounds.pcrlb.pcrlb` runs a Kalman filter's covariance over one emitter's detections on
the true geometry: ``P <- F P F^T + Q`` over each gap, then the update by the detection's
``R`` (``P - P H^T (H P H^T + R)^-1 H P``) or, for a bearing-only sensor, by its information
``J`` (``P - P H^T J (I + H P H^T J)^-1 H P``, the Woodbury form).  The reference does this
with a few numpy calls on 4 x 4 arrays per detection, about 20 µs each; this module does
the same recursion in scalar loops (:func:`posteriors_numba`).  The process noise ``qs``
(with any manoeuvre windows) and the prediction to the sample times stay numpy, in
:func:`~hmpc.bounds.pcrlb.pcrlb`.

What differs from the reference: the products with F skip its exact zeros and ones, the
matrix products are summed in a fixed order without FMA (BLAS may use other orders and
FMA), and the 2 x 2 inverse of the Woodbury form is the adjugate over the determinant
instead of LAPACK's solve.  Each step's result then differs by a few ulp of the entries it
sums; the recursion is a Kalman filter's covariance, which contracts (the posterior
forgets its past at the rate the measurements inform it), so the errors do not grow along
a run: ``tests/test_bound_numba.py`` measures up to 1.4e-13 relative on random geometries
and asserts 1e-9 (relative to ``sqrt(P_ii P_jj)`` of each entry).

This module imports numba: :func:`hmpc.bounds.pcrlb.pcrlb` imports it only when asked for
``kernels="numba"`` (the run summary, with ``numerics.kernels = "numba"``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hmpc.core.arrays import FloatArray
from hmpc.kernels.numba.scalar import kernel_array

_NO_INFO = np.zeros((0, 2, 2))


@njit(cache=True)
def _posteriors(gaps: FloatArray, qs: FloatArray, det_cov: FloatArray,
                det_info: FloatArray, use_info: bool, vel_var: float
                ) -> FloatArray:  # pragma: no cover - compiled
    n = gaps.shape[0] + 1
    post = np.empty((n, 4, 4))
    p = np.zeros((4, 4))
    p[1, 1] = p[3, 3] = vel_var
    p[0, 0], p[0, 2] = det_cov[0, 0, 0], det_cov[0, 0, 1]
    p[2, 0], p[2, 2] = det_cov[0, 1, 0], det_cov[0, 1, 1]
    _store(post, 0, p)
    fp = np.empty((4, 4))
    k = np.empty((4, 2))
    for d in range(1, n):
        dt = gaps[d - 1]
        if dt > 0:
            for j in range(4):  # F P: rows 0 and 2 gain dt times rows 1 and 3
                fp[0, j] = p[0, j] + dt * p[1, j]
                fp[1, j] = p[1, j]
                fp[2, j] = p[2, j] + dt * p[3, j]
                fp[3, j] = p[3, j]
            for i in range(4):  # (F P) F^T + Q
                p[i, 0] = (fp[i, 0] + dt * fp[i, 1]) + qs[d - 1, i, 0]
                p[i, 1] = fp[i, 1] + qs[d - 1, i, 1]
                p[i, 2] = (fp[i, 2] + dt * fp[i, 3]) + qs[d - 1, i, 2]
                p[i, 3] = fp[i, 3] + qs[d - 1, i, 3]
        # K = P H^T M, M the 2 x 2 of the update: S^-1, or J (I + H P H^T J)^-1
        a00, a01, a10, a11 = p[0, 0], p[0, 2], p[2, 0], p[2, 2]  # H P H^T
        if use_info:
            j00, j01 = det_info[d, 0, 0], det_info[d, 0, 1]
            j10, j11 = det_info[d, 1, 0], det_info[d, 1, 1]
            b00 = 1.0 + (a00 * j00 + a01 * j10)
            b01 = a00 * j01 + a01 * j11
            b10 = a10 * j00 + a11 * j10
            b11 = 1.0 + (a10 * j01 + a11 * j11)
            det = b00 * b11 - b01 * b10
            i00, i01, i10, i11 = b11 / det, -b01 / det, -b10 / det, b00 / det
            m00 = j00 * i00 + j01 * i10
            m01 = j00 * i01 + j01 * i11
            m10 = j10 * i00 + j11 * i10
            m11 = j10 * i01 + j11 * i11
        else:
            s00 = a00 + det_cov[d, 0, 0]
            s01 = a01 + det_cov[d, 0, 1]
            s10 = a10 + det_cov[d, 1, 0]
            s11 = a11 + det_cov[d, 1, 1]
            det = s00 * s11 - s01 * s10
            m00, m01, m10, m11 = s11 / det, -s01 / det, -s10 / det, s00 / det
        for i in range(4):
            h0, h1 = p[i, 0], p[i, 2]
            k[i, 0] = h0 * m00 + h1 * m10
            k[i, 1] = h0 * m01 + h1 * m11
        for i in range(4):  # P - K (P H^T)^T
            for j in range(4):
                fp[i, j] = p[i, j] - (k[i, 0] * p[j, 0] + k[i, 1] * p[j, 2])
        for i in range(4):
            for j in range(4):
                p[i, j] = 0.5 * (fp[i, j] + fp[j, i])
        _store(post, d, p)
    return post


@njit(cache=True, inline="always")
def _store(post: FloatArray, d: int, p: FloatArray) -> None:  # pragma: no cover - compiled
    """``post[d] = p`` element by element (an array-to-slice assignment costs numba seconds
    of compiling, issue 29).
    """
    for i in range(4):
        for j in range(4):
            post[d, i, j] = p[i, j]


def posteriors_numba(gaps: FloatArray, qs: FloatArray, det_cov: FloatArray,
                     det_info: FloatArray | None, vel_var: float) -> FloatArray:
    """(D, 4, 4) covariance after each of D detections (:func:`hmpc.bounds.pcrlb.pcrlb`'s
    recursion): ``gaps`` (D - 1,) s between them, ``qs`` (D - 1, 4, 4) the process noise
    over each gap, (m, m/s)^2, ``det_cov`` (D, 2, 2) R, m^2, ``det_info`` (D, 2, 2) J,
    1/m^2, or None, ``vel_var`` the prior velocity variance per axis, (m/s)^2.
    """
    info = _NO_INFO if det_info is None else kernel_array(det_info)
    return _posteriors(kernel_array(gaps), kernel_array(qs), kernel_array(det_cov), info,
                       det_info is not None, float(vel_var))
