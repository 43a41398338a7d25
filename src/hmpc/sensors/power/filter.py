"""An EKF on the augmented state ``[x, x', y, y', P_t]`` for the received-power sensor (not
in the thesis; issue 14, ``tracker.model = "power-ekf"``).

The kinematics are the thesis's constant-velocity model with white-noise acceleration
``sigma_a`` (section 4.3); ``P_t`` (dBm, :mod:`hmpc.sensors.power.model`) is a constant with the
prior
``N(tracker.power_prior_dbm, tracker.power_prior_sigma_db^2)``.  A detection from a UAV at
``s`` gives ``z = [theta, P]``,

    h(x) = [atan2(y - s_y, x - s_x),  P_t - 10 n log10(r / 1 m)],
    R = diag(sigma_theta^2, sigma_s^2),

and the update is the EKF's (Joseph form; the bearing innovation wrapped to (-pi, pi]),
with ``H`` of :func:`hmpc.sensors.power.model.measurement_jacobian`; ``iterations > 1`` makes it the
iterated EKF, relinearised at the latest iterate as :mod:`hmpc.sensors.bearing.filter` does.

A track starts from its first detection: the bearing with the area-uniform range prior
(:meth:`hmpc.sensors.es.model.BearingOnlySensor.covariance`, ``Measurement.z``, ``Measurement.R``),
``P_t`` at its prior, uncorrelated, and then that detection's power alone (the bearing is
already in the fix), which correlates ``P_t`` with the range.

The kinematic 4-state lives in the :class:`~hmpc.tracking.tracker.TrackerBase`'s table (its
prediction, staleness and protocol methods return the kinematic marginal unchanged); the
track is augmented with ``P_t`` (:meth:`hmpc.tracking.store.TrackTable.augment`).  As
``P_t`` has no process noise, the prediction of its cross-covariance is ``F c``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from hmpc.core.arrays import FloatArray
from hmpc.core.linalg import matmul
from hmpc.sensors.es.model import require_positive
from hmpc.sensors.power.model import measurement_jacobian
from hmpc.tracking.ekf import EkfTracker, reported
from hmpc.tracking.iekf import iekf_update, joint_model
from hmpc.tracking.kalman import cv_transition

if TYPE_CHECKING:
    from hmpc.core.components import MeasurementModel
    from hmpc.core.measurement import Measurement



def power_update(x: FloatArray, P: FloatArray, z: FloatArray, sensor_pos: FloatArray,
                 bearing_sigma: float, shadowing_db: float, path_loss_exponent: float,
                 iterations: int = 1, components: tuple[int, ...] = (0, 1),
                 ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(Iterated) EKF update of the augmented ``x`` (5,), ``P`` (5, 5) with one detection.

    Parameters
    ----------
    x : (5,) float array
        Predicted ``[x, x', y, y', P_t]``, m, m/s and dBm.
    P : (5, 5) float array
        Its covariance.
    z : (2,) float array
        ``[bearing (rad), power (dBm)]``.
    sensor_pos : (2,) float array, m
        Sensor position at the detection.
    bearing_sigma : float, rad
        Bearing error 1-sigma.
    shadowing_db : float, dB
        Shadowing 1-sigma.
    path_loss_exponent : float
        ``n``.
    iterations : int
        1: the EKF; more: the iterated EKF.
    components : tuple of int
        Which of ``z`` to use: ``(0, 1)`` both, ``(1,)`` the power alone (a track's start).

    Returns
    -------
    x, P : the posterior (P symmetric)
    nu : (k,) float array
        Innovation at the prediction (bearing wrapped).
    S : (k, k) float array
        Its covariance ``H P H^T + R``.
    """
    use = list(components)
    r = np.diag(np.array([bearing_sigma**2, shadowing_db**2])[use])
    zz = np.asarray(z, dtype=float)[use]

    def model(xi: FloatArray) -> tuple[FloatArray, FloatArray]:
        h, hj = measurement_jacobian(xi, sensor_pos, path_loss_exponent)
        return h[use], hj[use]

    def residual(zu: FloatArray, h: FloatArray) -> FloatArray:
        resid = zu - h
        if use[0] == 0:
            resid[0] = math.remainder(float(resid[0]), 2.0 * math.pi)  # wrapped to [-pi, pi]
        return resid

    hx, h_jacobian = joint_model(model)
    xu, pu, nu, s = iekf_update(x, P, zz, h_jacobian, hx, r, residual, iterations,
                                gain="inverse")  # (P H^T) S^-1, S^-1 in closed form
    return xu, pu, nu, s


@dataclass
class PowerEkfTracker(EkfTracker):
    """One augmented-state EKF per emitter (module docstring), behind
    :class:`hmpc.core.components.Tracker`.

    Attributes
    ----------
    bearing_sigma : float, rad
    shadowing_db : float, dB
    path_loss_exponent : float
        What the filter assumes: the sensor's.
    power_prior_dbm : float, dBm
    power_prior_sigma : float, dB
        Prior of ``P_t`` for a new track.
    iterations : int
        1: EKF; more: iterated EKF (``tracker.ekf_iterations``).

    The other attributes are :class:`~hmpc.tracking.tracker.TrackerBase`'s.
    """

    fix_update_hint: ClassVar[str] = ("it updates with bearing and power: "
                                       "use fuse() or update_power()")
    bearing_sigma: float = math.nan
    shadowing_db: float = math.nan
    path_loss_exponent: float = 2.0
    power_prior_dbm: float = 80.0
    power_prior_sigma: float = 12.0
    iterations: int = 1

    def __post_init__(self) -> None:
        require_positive(self, "bearing_sigma", "shadowing_db", "path_loss_exponent",
                         "power_prior_sigma")
        if self.iterations < 1:
            raise ValueError(f"iterations must be >= 1, got {self.iterations}")
        super().__post_init__()


    def predict_augmented(self, emitter: int, dt: float, mu: FloatArray, c: FloatArray,
                          v: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``P_t`` is constant: its mean and variance stay, the cross-covariance (4, 1)
        becomes ``F c`` over ``dt`` (s).
        """
        return mu, matmul(cv_transition(dt), c), v

    def transmit_power(self, emitter: int) -> tuple[float, float]:
        """The latest ``P_t`` estimate of ``emitter``'s track, dBm, and its variance, dB^2."""
        tr = self.table[emitter]
        return float(tr.x[4]), float(tr.P[4, 4])

    def initiate_power(self, emitter: int, m: Measurement, uav_pos: FloatArray) -> None:
        """Start a track from detection ``m``: the bearing's range-prior fix ``m.z``,
        ``m.R``, the ``P_t`` prior, then ``m.payload["power_dbm"]`` (dBm) alone.
        """
        self.initiate(emitter, m.t, m.z, m.R)
        self.table.augment(emitter, np.array([self.power_prior_dbm]),
                           np.array([[self.power_prior_sigma**2]]))
        self._update(emitter, m.t, np.array([m.bearing, m.payload["power_dbm"]]), uav_pos,
                     (1,))

    def update_power(self, emitter: int, t: float, bearing: float, power_dbm: float,
                     sensor_pos: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Predict the track to ``t`` (s) and update it with ``bearing`` (rad) and
        ``power_dbm`` (dBm) measured from ``sensor_pos`` (2,), m.  Returns the innovation
        (2,) and its covariance (2, 2).
        """
        return self._update(emitter, t, np.array([bearing, power_dbm]), sensor_pos, (0, 1))

    def _update(self, emitter: int, t: float, z: FloatArray, sensor_pos: FloatArray,
                use: tuple[int, ...]) -> tuple[FloatArray, FloatArray]:
        x, p = self.augmented(emitter, t)
        x, p, nu, s = power_update(x, p, z, np.asarray(sensor_pos, float), self.bearing_sigma,
                                   self.shadowing_db, self.path_loss_exponent,
                                   self.iterations, use)
        self.table.set_posterior(emitter, t, x, p)
        return nu, s

    def fuse(self, emitter: int, m: Measurement, uav_pos: FloatArray,
             sensor: MeasurementModel) -> None:
        """Start (:meth:`initiate_power`) or update (:meth:`update_power`) ``emitter``'s
        track with detection ``m`` made from ``uav_pos`` (2,), m.
        """
        power = reported(m, "power_dbm", "power-ekf", "received power")
        if emitter in self.table:
            self.update_power(emitter, m.t, m.bearing, power, uav_pos)
        else:
            self.initiate_power(emitter, m, uav_pos)
