"""The one (iterated) extended Kalman filter measurement update of hmpc (issue 28).

Every EKF tracker (:mod:`hmpc.sensors.bearing.filter`, :mod:`hmpc.sensors.power.filter`,
:mod:`hmpc.sensors.scan.filter`, :mod:`hmpc.sensors.tdoa.filter`) updates through
:func:`iekf_update`; what is particular to a sensor (``h``, its Jacobian, ``R``, the residual
with its angle wrapping, the priors) stays in that sensor's folder.  The call has the shape
of FilterPy's ``ExtendedKalmanFilter.update(z, HJacobian, Hx, R, residual=np.subtract)``,
as a pure function of arrays.

The update is the section 4.3 filter's (thesis Figure 3.1, Joseph form, as
:func:`hmpc.tracking.kalman.update`) with the measurement ``z = h(x) + w``, ``w ~ N(0, R)``
linearised about an iterate ``x_i`` (``x_0`` the prediction ``x^-`` with covariance
``P^-``):

    H_i = dh/dx (x_i),            S_i = H_i P^- H_i^T + R,       W_i = P^- H_i^T S_i^-1,
    x_{i+1} = x^- + W_i (r(z, h(x_i)) - H_i (x^- - x_i)),
    P = (I - W H) P^- (I - W H)^T + W R W^T    (W, H of the last iterate),

``r`` the residual (``z - h`` with angles wrapped).  One iteration is the EKF; more are the
iterated EKF, Gauss-Newton on the posterior mode (Bell and Cathey, "The iterated Kalman
filter update as a Gauss-Newton method", IEEE TAC 38(2), 1993): each step relinearises
``h`` at the latest iterate, and for a linear ``h`` every iterate is the Kalman update.

All products go through :mod:`hmpc.core.linalg` (fixed order, no BLAS), so the result is
the same bits on every CPU.  The options ``gain``, a callable ``R``, ``second_order`` and a
scalar ``R`` are the four forms the trackers had written on their own, each reproduced
operation for operation (``tests/test_iekf.py``; the regression digests are unchanged).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.arrays import FloatArray
from hmpc.core.linalg import inv, matmul, sandwich, solve, solve_spd

__all__ = ["Gain", "IekfResult", "iekf_update", "joint_model"]

Gain = Literal["solve", "cholesky", "inverse"]
"""How ``W = P H^T S^-1`` is formed: ``"solve"`` :func:`hmpc.core.linalg.solve` of ``S W^T
= H P`` (Cramer's rule for m <= 2, else Gaussian elimination), ``"cholesky"``
:func:`hmpc.core.linalg.solve_spd` (for a larger ``S``), ``"inverse"`` ``(P H^T)
S^-1`` with the closed-form inverse :func:`hmpc.core.linalg.inv` (m <= 2).  The same
gain to rounding; different bits."""

Model = Callable[[FloatArray], FloatArray]


class IekfResult(NamedTuple):
    """What :func:`iekf_update` returns."""

    x: FloatArray
    """(n,) posterior state, the last iterate (units of the state)."""
    P: FloatArray
    """(n, n) posterior covariance, Joseph form, symmetrised."""
    y: FloatArray
    """(m,) innovation ``r(z, h(x^-))`` at the prediction (units of ``z``; FilterPy's y)."""
    S: FloatArray
    """(m, m) its covariance ``H_0 P^- H_0^T + R`` at the prediction (units of ``z``^2)."""


def iekf_update(x: ArrayLike, P: ArrayLike, z: ArrayLike, h_jacobian: Model, hx: Model,
                R: ArrayLike | Model,
                residual: Callable[[FloatArray, FloatArray], FloatArray] = np.subtract,
                iterations: int = 1, *, gain: Gain = "solve",
                second_order: Model | None = None) -> IekfResult:
    """(Iterated) EKF measurement update of ``x``, ``P`` with ``z`` (module docstring).

    Parameters
    ----------
    x : (n,) float array
        Predicted state ``x^-`` (any units: m, m/s, dBm, rad ...).
    P : (n, n) float array
        Its covariance (units of ``x`` squared).
    z : (m,) float array or float
        The measurement (rad, m, dBm ...).
    h_jacobian : callable (n,) -> (m, n)
        ``H(x) = dh/dx``, units of ``z`` per unit of ``x``.
    hx : callable (n,) -> (m,)
        The measurement function ``h(x)`` (:func:`joint_model` makes both from one function
        that returns ``(h, H)``, evaluated once per iterate).
    R : (m, m) float array, float, or callable (n,) -> (m, m)
        Measurement noise covariance (units of ``z`` squared).  A float is a scalar
        measurement's variance: ``S`` is then ``H P H^T + R`` as a (1, 1) array and the
        Joseph noise term ``R (W W^T)``.  A callable is ``R`` at each iterate ``x_i``; the
        Joseph term uses the last one.
    residual : callable (z, h) -> (m,)
        ``z - h`` with whatever wrapping the measurement needs (angles to [-pi, pi)), as
        FilterPy's ``residual``.
    iterations : int
        Number of linearisations, >= 1: 1 is the EKF, more the iterated EKF.
    gain : {"solve", "cholesky", "inverse"}
        How ``W`` is formed (:data:`Gain`).
    second_order : callable (n,) -> (m, m), optional
        A state-dependent term added after ``R``: ``S_i = (H_i P H_i^T + R) + R_2(x_i)``
        (the Gaussian second-order filter's ``R_2``, Bar-Shalom, Li and Kirubarajan 2001,
        section 10.3.3); the Joseph noise term is ``R + R_2(x^-)``, at the prediction.

    Returns
    -------
    IekfResult
        ``(x, P, y, S)``: the posterior and the innovation at the prediction.
    """
    if iterations < 1:
        raise ValueError(f"iterations must be >= 1, got {iterations}")
    xv = np.asarray(x, dtype=float)
    pm = np.asarray(P, dtype=float)
    zv = np.asarray(z, dtype=float)
    n = len(xv)
    scalar = not callable(R) and np.ndim(R) == 0
    if scalar:
        zv = zv.reshape(1)
    r_at = R if callable(R) else _constant(np.asarray(R, dtype=float).reshape(1, 1) if scalar
                                           else np.asarray(R, dtype=float))
    xi = xv
    w = hj = rr = y0 = s0 = np.empty(0)
    for i in range(iterations):
        hj = np.asarray(h_jacobian(xi), dtype=float)
        y = residual(zv, np.asarray(hx(xi), dtype=float))
        rr = np.asarray(r_at(xi), dtype=float)
        ph = matmul(pm, hj.T)
        s = matmul(hj, ph) + rr
        if second_order is not None:
            s = s + second_order(xi)
        w = _gain(s, ph, gain)
        if i == 0:
            y0, s0 = y, s
        xi = xv + matmul(w, y - matmul(hj, xv - xi))
    a = np.eye(n) - matmul(w, hj)
    if scalar:
        noise = float(rr[0, 0]) * np.outer(w[:, 0], w[:, 0])
    else:
        noise = sandwich(w, rr if second_order is None else rr + second_order(xv))
    pu = sandwich(a, pm) + noise
    return IekfResult(xi, 0.5 * (pu + pu.T), y0, s0)


def _constant(r: FloatArray) -> Model:
    """``R`` that does not depend on the iterate."""
    return lambda xi: r


def _gain(s: FloatArray, ph: FloatArray, how: Gain) -> FloatArray:
    """``W = P H^T S^-1`` (n, m) from ``S`` (m, m) and ``P H^T`` (n, m) (:data:`Gain`)."""
    if how == "solve":
        return solve(s, ph.T).T
    if how == "cholesky":
        return solve_spd(s, ph.T).T
    if how == "inverse":
        return matmul(ph, inv(s))
    raise ValueError(f"gain must be 'solve', 'cholesky' or 'inverse', got {how!r}")


def joint_model(model: Callable[[FloatArray], tuple[FloatArray, FloatArray]],
                ) -> tuple[Model, Model]:
    """``(hx, h_jacobian)`` for :func:`iekf_update` from one ``model(x) -> (h(x), H(x))``:
    both read one evaluation per iterate (the latest ``x`` asked, by identity).
    """
    last: list[object] = [None, None]

    def both(xi: FloatArray) -> tuple[FloatArray, FloatArray]:
        if last[0] is not xi:
            last[0], last[1] = xi, model(xi)
        out = last[1]
        assert isinstance(out, tuple)
        return out

    return (lambda xi: both(xi)[0]), (lambda xi: both(xi)[1])
