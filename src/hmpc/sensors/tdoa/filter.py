"""An iterated EKF for the ES bearings and TDOAs of emissions received by several UAVs
(issue 14, ``tracker.model = "tdoa-ekf"``; :mod:`hmpc.sensors.tdoa.model` has the measurement
model).

The state and motion are the thesis's (section 4.3: ``[x, x', y, y']``, constant velocity,
white-noise acceleration ``sigma_a``).  The loop hands the tracker one detection at a time
(:meth:`hmpc.core.components.Tracker.fuse`), and the receivers of one emission (one emitter, one
time) arrive one after the other.  The filter keeps the track's state *before* the emission
(predicted to its time) and the receivers so far, and at each new receiver redoes one
batch update from that prior with all of them: ``z = [theta_i ..., d_2, ..., d_n]``, the
bearings and the range differences ``d_i = c (toa_i - toa_1)`` against the first receiver,

    h(x) = [atan2(p - u_i) ..., |p - u_i| - |p - u_1| ...],
    R = blockdiag(sigma_theta^2 I, (sigma_d^2 / 2) (I + 1 1^T) + R_2),

so the posterior after every receiver is the one given all receivers so far, with the
differences' correlation through ``toa_1`` exact (fusing them one by one as independent
would count ``toa_1`` ``n - 1`` times).  The update is the iterated EKF (Gauss-Newton on the
posterior mode, Bell and Cathey 1993; ``tracker.ekf_iterations``), relinearised at each
iterate, bearings' residuals wrapped; the covariance is the Joseph form at the last
linearisation.  A new track's position is uncertain by kilometres along the first line of
sight, over which the range differences' curvature is many ``sigma_d`` (9 m): one
linearisation at the prior is badly overconfident (three receivers 20 km out, 5 draws:
position NEES 340-1970), four iterations are not (NEES 0.1-6.8, errors 5-250 m).
``R_2`` (``second_order``, off by default) is the Gaussian second-order filter's term
(Bar-Shalom, Li and Kirubarajan 2001, section 10.3.3), ``(R_2)_ij = 0.5 tr(B_i P B_j P)``,
``B_i = (I - e_i e_i^T) / r_i - (I - e_1 e_1^T) / r_1`` the Hessian of ``d_i`` and ``P``
the prior's position covariance: with the plain EKF it restores consistency, but at a
kilometre-wide prior it inflates ``R`` a hundredfold and throws the TDOAs away (the same
5 draws: posterior sd 0.8-2.8 km instead of 0.1 km), so the iterated EKF goes without.

A track starts from its first detection's bearing fix with the area-uniform range prior
(:meth:`hmpc.sensors.es.model.BearingOnlySensor.covariance`, ``Measurement.z``, ``Measurement.R``:
TDOA alone gives no fix from one measurement); that bearing is then in the prior, and the
other receivers of the same emission add their bearings and the TDOAs.  A detection without
an arrival time (``hmpc serve`` input) adds its bearing only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from numpy.typing import NDArray

from hmpc.core.arrays import FloatArray
from hmpc.core.linalg import matmul
from hmpc.sensors.es.model import require_positive
from hmpc.sensors.tdoa.model import C, range_differences
from hmpc.tracking.ekf import EkfTracker
from hmpc.tracking.iekf import iekf_update, joint_model

if TYPE_CHECKING:
    from hmpc.core.components import MeasurementModel
    from hmpc.core.measurement import Measurement

_POS = [0, 2]


def emission_model(x: FloatArray, bearing_sensors: FloatArray, tdoa_sensors: FloatArray,
                   ) -> tuple[FloatArray, FloatArray]:
    """``h(x)`` (b + n - 1,) and ``H`` (b + n - 1, 4) of one emission: the bearings (rad)
    from ``bearing_sensors`` (b, 2), m, then the range differences (m) of ``tdoa_sensors``
    (n, 2), m, against ``tdoa_sensors[0]`` (none if ``n < 2``; module docstring); ranges
    floored at 1 m.
    """
    p = np.array([x[0], x[2]])
    s = np.asarray(bearing_sensors, float).reshape(-1, 2)
    dx, dy = p[0] - s[:, 0], p[1] - s[:, 1]
    r2 = np.maximum(dx * dx + dy * dy, 1.0)
    nb = len(s)
    ts = np.asarray(tdoa_sensors, float).reshape(-1, 2)
    if len(ts) >= 2:
        d, g = range_differences(p, ts)
    else:
        d, g = np.zeros(0), np.zeros((0, 2))
    h = np.concatenate([np.arctan2(dy, dx), d])
    hj = np.zeros((len(h), 4))
    hj[:nb, 0], hj[:nb, 2] = -dy / r2, dx / r2
    hj[nb:, 0], hj[nb:, 2] = g[:, 0], g[:, 1]
    return h, hj


def curvature(p: FloatArray, sensors: FloatArray, pos_cov: FloatArray) -> FloatArray:
    """``(R_2)_ij = 0.5 tr(B_i P B_j P)`` (n - 1, n - 1), m^2: the covariance of the range
    differences' second-order terms at ``p`` (2,), m, ``pos_cov`` (2, 2), m^2 (module
    docstring).
    """
    d = np.asarray(p, float)[None, :] - np.asarray(sensors, float)
    r = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1.0)
    e = d / r[:, None]
    hess = (np.eye(2)[None] - e[:, :, None] * e[:, None, :]) / r[:, None, None]
    b = hess[1:] - hess[0]
    bp = matmul(b, pos_cov)  # (n - 1, 2, 2)
    return np.asarray(0.5 * np.einsum("iab,jba->ij", bp, bp))


def emission_update(x: FloatArray, P: FloatArray, sensors: FloatArray, bearings: FloatArray,
                    bearing_rows: NDArray[np.intp], toa: FloatArray, bearing_sigma: float,
                    tdoa_sigma: float, iterations: int = 1, second_order: float = 0.0,
                    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(Iterated) EKF update of ``x`` (4,), ``P`` (4, 4) with one emission.

    Parameters
    ----------
    x : (4,) float array
        The prior [x, x', y, y'] at the emission's time, m and m/s.
    P : (4, 4) float array
        Its covariance.
    sensors : (n, 2) float array, m
        Positions of the receivers with an arrival time (``n = 1``: no TDOA) and of those
        whose bearing is fused.
    bearings : (n,) float array, rad
        Their measured bearings (only ``bearing_rows`` are used).
    bearing_rows : (b,) int array
        The receivers whose bearing is fused.
    toa : (n,) float array, s
        Arrival times; NaN rows take no part in the TDOAs.
    bearing_sigma : float, rad
        Bearing error 1-sigma.
    tdoa_sigma : float, s
        ``sigma_t`` of one time difference (``sigma_d = c sigma_t``).
    iterations : int
        1: EKF; more: iterated EKF.
    second_order : float
        Weight of ``R_2`` (0: the plain EKF).

    Returns
    -------
    x, P : the posterior (P symmetric)
    nu : (k,) innovation at the prior (bearings wrapped), S : (k, k) its covariance
    """
    sensors = np.asarray(sensors, float)
    toa = np.asarray(toa, float)
    timed = np.flatnonzero(np.isfinite(toa))
    bearing_rows = np.asarray(bearing_rows, dtype=np.intp)
    bs = sensors[bearing_rows]
    ts = sensors[timed] if len(timed) >= 2 else sensors[:0]
    nb, nd = len(bearing_rows), max(len(ts) - 1, 0)
    zb = np.asarray(bearings, float)[bearing_rows]
    zd = C * (toa[timed[1:]] - toa[timed[0]]) if nd else np.zeros(0)
    z = np.concatenate([zb, zd])
    r = np.zeros((nb + nd, nb + nd))
    r[np.arange(nb), np.arange(nb)] = bearing_sigma**2
    r[nb:, nb:] = 0.5 * (C * tdoa_sigma) ** 2 * (np.eye(nd) + 1.0)
    pos_cov = P[np.ix_(_POS, _POS)]

    def noise(xi: FloatArray) -> FloatArray:  # R, with R_2 at xi when asked for
        if nd and second_order:
            rr = r.copy()
            rr[nb:, nb:] += second_order * curvature(np.array([xi[0], xi[2]]), ts, pos_cov)
            return rr
        return r

    def residual(zz: FloatArray, h: FloatArray) -> FloatArray:  # bearings wrapped
        resid = zz - h
        resid[:nb] = np.remainder(resid[:nb] + math.pi, 2.0 * math.pi) - math.pi
        return resid

    hx, h_jacobian = joint_model(lambda xi: emission_model(xi, bs, ts))
    xu, pu, nu, s = iekf_update(x, P, z, h_jacobian, hx, noise, residual, iterations,
                                gain="cholesky")  # S symmetric positive definite
    return xu, pu, nu, s


@dataclass
class _Emission:
    """The receivers of one emission so far, and the track's prior before it."""

    t: float
    x: FloatArray
    P: FloatArray
    first_in_prior: bool
    sensors: list[FloatArray] = field(default_factory=list)
    bearings: list[float] = field(default_factory=list)
    toa: list[float] = field(default_factory=list)


@dataclass
class TdoaEkfTracker(EkfTracker):
    """One iterated EKF per emitter on bearings and TDOAs (module docstring), behind
    :class:`hmpc.core.components.Tracker`.

    Attributes
    ----------
    bearing_sigma : float, rad
    tdoa_sigma : float, s
        What the filter assumes: the sensor's.
    iterations : int
        1: EKF; more: iterated EKF (``tracker.ekf_iterations``).
    second_order : float
        Weight of the second-order term (0: the plain EKF).

    The other attributes are :class:`~hmpc.tracking.tracker.TrackerBase`'s.
    """

    fix_update_hint: ClassVar[str] = ("it updates with bearings and arrival times: "
                                       "use fuse()")
    bearing_sigma: float = math.nan
    tdoa_sigma: float = math.nan
    iterations: int = 1
    second_order: float = 0.0
    emissions: dict[int, _Emission] = field(default_factory=dict)

    def __post_init__(self) -> None:
        require_positive(self, "bearing_sigma", "tdoa_sigma")
        if self.iterations < 1:
            raise ValueError(f"iterations must be >= 1, got {self.iterations}")
        super().__post_init__()


    def fuse(self, emitter: int, m: Measurement, uav_pos: FloatArray,
             sensor: MeasurementModel) -> None:
        """Start ``emitter``'s track from ``m``'s bearing fix, or add detection ``m`` (made
        from ``uav_pos`` (2,), m) to its emission at ``m.t`` and redo that emission's update
        (module docstring).
        """
        pos = np.asarray(uav_pos, float).copy()
        em = self.emissions.get(emitter)
        if emitter not in self.table:
            self.initiate(emitter, m.t, m.z, m.R)
            x, p = self.table.predicted(emitter, m.t)
            em = _Emission(m.t, x, p, first_in_prior=True)
        elif em is None or em.t != m.t:
            x, p = self.table.predicted(emitter, m.t)
            em = _Emission(m.t, x, p, first_in_prior=False)
        em.sensors.append(pos)
        em.bearings.append(m.bearing)
        em.toa.append(m.payload["arrival_time_s"])
        self.emissions[emitter] = em
        n = len(em.sensors)
        rows = np.arange(1 if em.first_in_prior else 0, n)
        if not len(rows) and n == 1:
            return  # the first detection: the fix is the posterior
        x, p, _, _ = emission_update(em.x, em.P, np.array(em.sensors), np.array(em.bearings),
                                     rows, np.array(em.toa), self.bearing_sigma,
                                     self.tdoa_sigma, self.iterations, self.second_order)
        self.table.set_posterior(emitter, m.t, x, p)
