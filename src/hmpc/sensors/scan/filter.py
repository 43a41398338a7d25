"""An EKF on the augmented state ``[x, x', y, y', phi]`` (known scan rate) or ``[x, x', y,
y', phi, omega]`` (estimated scan rate) for the scan-based sensor (issue 14,
``tracker.model = "scan-ekf"``; :mod:`hmpc.sensors.scan.model` has the measurement model).

The kinematics are the thesis's constant-velocity model with white-noise acceleration
``sigma_a`` (section 4.3); ``phi`` is the beam angle at the track's time (rad), predicted as
``phi + omega dt`` without process noise, and ``omega`` (rad/s) is either each emitter's
true rate (``tracker.scan_rate_known = true``: the "known scan rate" case, the rate taken
from the scenario's truth, as from an ELINT library) or a constant state with the prior
``N(tracker.scan_rate_prior_deg_s, tracker.scan_rate_prior_sigma_deg_s^2)``.  A detection
from a UAV at ``s`` gives ``z = [theta, 0]``, ``h`` and ``R`` of :mod:`hmpc.sensors.scan.model`,
and the
update is the EKF's (Joseph form; both innovations wrapped to (-pi, pi]) with ``R`` enlarged
by the variance of the measurement's second-order term, ``0.5 tr(B P B P)`` (``B`` the
Hessian of the angle in the emitter's position, ``P`` the position covariance; the Gaussian
second-order filter's term, Bar-Shalom, Li and Kirubarajan, *Estimation with Applications
to Tracking and Navigation*, 2001, section 10.3.3): a new track's position is known to
~9 km along the first line of sight, over which the angles the next UAVs subtend are far
from linear, and without it the filter is overconfident (static Monte Carlo: mean NEES 2.6,
and with the crossing times alone a few tracks diverge; with it 1.8-2.1);
``iterations > 1`` makes it the iterated EKF, relinearised at the latest iterate as
:mod:`hmpc.sensors.bearing.filter` does.  With ``fuse_bearings`` false, detections after the first
fuse the crossing time only.

A track starts from its first detection: the bearing with the area-uniform range prior
(:meth:`hmpc.sensors.es.model.BearingOnlySensor.covariance`, ``Measurement.z``, ``Measurement.R``),
``phi`` at the beam angle the measured bearing implies (``bearing + pi``) with the 1-sigma
``tracker.scan_phase_prior_sigma_deg``, uncorrelated, and then that detection's crossing
time alone (the bearing is already in the fix), which ties ``phi`` to the position.

The kinematic 4-state lives in the :class:`~hmpc.tracking.tracker.TrackerBase`'s table (its
prediction, staleness and protocol methods return the kinematic marginal unchanged); the
track is augmented with the nuisance states (:meth:`hmpc.tracking.store.TrackTable.augment`),
predicted by :meth:`ScanEkfTracker.predict_augmented`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from hmpc.core.arrays import FloatArray
from hmpc.core.linalg import matmul, sandwich
from hmpc.sensors.es.model import require_positive
from hmpc.sensors.scan.model import measurement_jacobian
from hmpc.tracking.ekf import EkfTracker, reported
from hmpc.tracking.iekf import iekf_update, joint_model
from hmpc.tracking.kalman import cv_transition

if TYPE_CHECKING:
    from hmpc.core.components import MeasurementModel
    from hmpc.core.measurement import Measurement


def scan_update(x: FloatArray, P: FloatArray, sensor_pos: FloatArray, bearing: float,
                dt_rep: float, bearing_sigma: float, timing_sigma: float,
                omega: float = math.nan, iterations: int = 1,
                components: tuple[int, ...] = (0, 1), second_order: float = 1.0,
                ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(Iterated) EKF update of the augmented ``x`` (n,), ``P`` (n, n) with one detection.

    Parameters
    ----------
    x : (5,) or (6,) float array
        Predicted ``[x, x', y, y', phi (, omega)]``, m, m/s, rad (rad/s).
    P : (n, n) float array
        Its covariance.
    sensor_pos : (2,) float array, m
        Sensor position at the detection.
    bearing : float, rad
        Measured bearing.
    dt_rep : float, s
        Reported crossing time minus the detection time the state is predicted to.
    bearing_sigma : float, rad
        Bearing error 1-sigma.
    timing_sigma : float, s
        Crossing-time error 1-sigma.
    omega : float, rad/s
        The known scan rate (5-state); ignored with a 6-state (its ``x[5]`` is used).
    iterations : int
        1: the EKF; more: the iterated EKF.
    components : tuple of int
        ``(0, 1)`` bearing and crossing time, ``(1,)`` the crossing time alone.
    second_order : float
        Weight of the second-order term added to ``R`` (module docstring; 0: the plain
        EKF).

    Returns
    -------
    x, P : the posterior (P symmetric; ``phi`` wrapped to [-pi, pi])
    nu : (k,) float array
        Innovation at the prediction (wrapped).
    S : (k, k) float array
        Its covariance ``H P H^T + R``.
    """
    use = list(components)
    rate = float(x[5]) if len(x) == 6 else omega
    r = np.diag(np.array([bearing_sigma**2, (abs(rate) * timing_sigma) ** 2])[use])
    zz = np.array([bearing, 0.0])[use]
    sign = np.array([1.0, -1.0])[use]

    def model(xi: FloatArray) -> tuple[FloatArray, FloatArray]:
        h, hj = measurement_jacobian(xi, sensor_pos, dt_rep, omega)
        return h[use], hj[use]

    def curvature(xi: FloatArray) -> FloatArray:  # R_2 at xi, with the prior's P
        return np.asarray(second_order * np.outer(sign, sign) * _curvature(xi, sensor_pos, P))

    hx, h_jacobian = joint_model(model)
    xi, pu, nu, s = iekf_update(x, P, zz, h_jacobian, hx, r, _wrapped_residual, iterations,
                                second_order=curvature)
    xi = xi.copy()
    xi[4] = math.remainder(float(xi[4]), 2.0 * math.pi)
    return xi, pu, nu, s


def _wrapped_residual(z: FloatArray, h: FloatArray) -> FloatArray:
    """``z - h`` with every component wrapped to [-pi, pi] (both are angles, rad)."""
    return np.array([math.remainder(float(v), 2.0 * math.pi) for v in z - h])


def _curvature(x: FloatArray, sensor_pos: FloatArray, P: FloatArray) -> float:
    """``0.5 tr(B P B P)``, rad^2: the variance of the bearing's second-order term, ``B``
    the Hessian of ``atan2(dy, dx)`` in the emitter's position and ``P`` its covariance
    (the position block of the augmented ``P``).
    """
    dx, dy = float(x[0] - sensor_pos[0]), float(x[2] - sensor_pos[1])
    r4 = max(dx * dx + dy * dy, 1.0) ** 2
    b = np.array([[2 * dx * dy, dy * dy - dx * dx], [dy * dy - dx * dx, -2 * dx * dy]]) / r4
    bp = matmul(b, P[np.ix_([0, 2], [0, 2])])
    return 0.5 * float(np.trace(matmul(bp, bp)))


@dataclass
class ScanEkfTracker(EkfTracker):
    """One augmented-state EKF per emitter (module docstring), behind
    :class:`hmpc.core.components.Tracker`.

    Attributes
    ----------
    bearing_sigma : float, rad
    timing_sigma : float, s
        What the filter assumes: the sensor's.
    scan_rates : tuple of (int, float)
        Known case: each emitter id's scan rate, rad/s.  Empty: the rate is estimated.
    rate_prior : float, rad/s
    rate_prior_sigma : float, rad/s
        Estimated case: prior of a new track's rate.
    phase_prior_sigma : float, rad
        Prior 1-sigma of a new track's phase about ``bearing + pi``.
    fuse_bearings : bool
        Detections after a track's first also fuse the bearing.
    iterations : int
        1: EKF; more: iterated EKF (``tracker.ekf_iterations``).

    The other attributes are :class:`~hmpc.tracking.tracker.TrackerBase`'s.
    """

    fix_update_hint: ClassVar[str] = ("it updates with bearing and crossing time: "
                                       "use fuse() or update_scan()")
    bearing_sigma: float = math.nan
    timing_sigma: float = math.nan
    scan_rates: tuple[tuple[int, float], ...] = ()
    rate_prior: float = math.radians(72.0)
    rate_prior_sigma: float = math.radians(1.0)
    phase_prior_sigma: float = math.pi
    fuse_bearings: bool = True
    iterations: int = 1

    def __post_init__(self) -> None:
        require_positive(self, "bearing_sigma", "timing_sigma", "rate_prior", "rate_prior_sigma",
                         "phase_prior_sigma")
        if self.iterations < 1:
            raise ValueError(f"iterations must be >= 1, got {self.iterations}")
        super().__post_init__()

    @property
    def rate_known(self) -> bool:
        """Whether the scan rates are known (5-state) or estimated (6-state)."""
        return bool(self.scan_rates)

    def rate_of(self, emitter: int) -> float:
        """The known scan rate of ``emitter``, rad/s (NaN when estimated)."""
        if not self.rate_known:
            return math.nan
        for k, w in self.scan_rates:
            if k == emitter:
                return w
        raise KeyError(f"no scan rate for emitter {emitter}")


    def predict_augmented(self, emitter: int, dt: float, mu: FloatArray, c: FloatArray,
                          v: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``phi <- phi + omega dt`` without process noise over ``dt`` (s): the nuisance
        mean (k,), its cross-covariance with the 4-state (4, k) and covariance (k, k).
        """
        k = len(mu)
        a = np.eye(k)
        if k == 2:
            a[0, 1] = dt
            mu = matmul(a, mu)
        else:
            mu = mu + self.rate_of(emitter) * dt
        return mu, matmul(matmul(cv_transition(dt), c), a.T), sandwich(a, v)

    def scan_phase(self, emitter: int) -> tuple[float, float]:
        """The latest beam-angle estimate of ``emitter``'s track at its time, rad, and its
        variance, rad^2.
        """
        tr = self.table[emitter]
        return float(tr.x[4]), float(tr.P[4, 4])

    def scan_rate(self, emitter: int) -> tuple[float, float]:
        """The scan rate of ``emitter``'s track, rad/s, and its variance (0 when known)."""
        tr = self.table[emitter]
        if len(tr.x) == 5:
            return self.rate_of(emitter), 0.0
        return float(tr.x[5]), float(tr.P[5, 5])

    def initiate_scan(self, emitter: int, m: Measurement, uav_pos: FloatArray) -> None:
        """Start a track from detection ``m``: the bearing's range-prior fix ``m.z``,
        ``m.R``, the phase prior at ``m.bearing + pi`` (and the rate prior), then the
        crossing time alone.
        """
        self.initiate(emitter, m.t, m.z, m.R)
        phase = math.remainder(m.bearing + math.pi, 2.0 * math.pi)
        if self.rate_known:
            mu, v = np.array([phase]), np.array([[self.phase_prior_sigma**2]])
        else:
            mu = np.array([phase, self.rate_prior])
            v = np.diag([self.phase_prior_sigma**2, self.rate_prior_sigma**2])
        self.table.augment(emitter, mu, v)
        self._update(emitter, m, uav_pos, (1,))

    def update_scan(self, emitter: int, m: Measurement,
                    sensor_pos: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Predict the track to ``m.t`` (s) and update it with ``m.bearing`` (unless not
        ``fuse_bearings``) and ``m.payload["crossing_time"]`` seen from ``sensor_pos`` (2,), m.
        Returns the innovation and its covariance.
        """
        return self._update(emitter, m, sensor_pos, (0, 1) if self.fuse_bearings else (1,))

    def _update(self, emitter: int, m: Measurement, sensor_pos: FloatArray,
                use: tuple[int, ...]) -> tuple[FloatArray, FloatArray]:
        x, p = self.augmented(emitter, m.t)
        x, p, nu, s = scan_update(x, p, np.asarray(sensor_pos, float), m.bearing,
                                  m.payload["crossing_time"] - m.t, self.bearing_sigma,
                                  self.timing_sigma, self.rate_of(emitter), self.iterations,
                                  use)
        self.table.set_posterior(emitter, m.t, x, p)
        return nu, s

    def fuse(self, emitter: int, m: Measurement, uav_pos: FloatArray,
             sensor: MeasurementModel) -> None:
        """Start (:meth:`initiate_scan`) or update (:meth:`update_scan`) ``emitter``'s
        track with detection ``m`` made from ``uav_pos`` (2,), m.
        """
        reported(m, "crossing_time", "scan-ekf", "beam crossing time")
        if emitter in self.table:
            self.update_scan(emitter, m, uav_pos)
        else:
            self.initiate_scan(emitter, m, uav_pos)
