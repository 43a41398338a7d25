"""A bearing-only extended Kalman filter per emitter, for sensors without range (not in
the thesis; issue 12).

The state and motion model are the thesis's (section 4.3: ``x = [x, x', y, y']``,
constant velocity with piecewise-constant white-noise acceleration ``sigma_a``); only the
measurement differs.  A detection from a UAV at ``s`` gives the bearing

    theta = h(x) + w = atan2(y - s_y, x - s_x) + w,   w ~ N(0, sigma_theta^2),

and the EKF update linearises ``h`` at the predicted state,

    H = [-dy / r^2, 0, dx / r^2, 0],   S = H P H^T + sigma_theta^2,   W = P H^T / S,
    x <- x + W wrap(theta - h(x)),     P <- (I - W H) P (I - W H)^T + W sigma_theta^2 W^T

(Joseph form, as :func:`hmpc.tracking.kalman.update`).  With ``iterations > 1`` the update is
the iterated EKF (Gauss-Newton on the posterior mode; Bell and Cathey 1993): ``h`` is
relinearised at the latest iterate ``x_i``, ``x_{i+1} = x_pred + W_i (wrap(theta -
h(x_i)) - H_i (x_pred - x_i))``, and the covariance uses the last linearisation.  It helps
early in a track, when the range is still uncertain by kilometres and one linearisation
at the prior range misplaces the update.

A track starts from the detection's own fix (``Measurement.z``, ``Measurement.R``): for
:class:`hmpc.sensors.es.model.BearingOnlySensor` the bearing combined with its range prior, for
the ES sensor the bearing-and-range fix (whose range is then used only there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from hmpc.core.angles import wrap_angle
from hmpc.core.arrays import FloatArray
from hmpc.tracking.ekf import EkfTracker
from hmpc.tracking.iekf import iekf_update, joint_model

if TYPE_CHECKING:
    from hmpc.core.components import MeasurementModel
    from hmpc.core.measurement import Measurement


def bearing_jacobian(x: FloatArray, sensor_pos: FloatArray) -> tuple[float, FloatArray]:
    """Bearing ``h(x)`` (rad) of the state's position from ``sensor_pos`` (2,), m, and its
    Jacobian ``H`` (4,), rad per (m, m/s); the range is floored at 1 m.
    """
    dx, dy = float(x[0] - sensor_pos[0]), float(x[2] - sensor_pos[1])
    r2 = max(dx * dx + dy * dy, 1.0)
    return math.atan2(dy, dx), np.array([-dy / r2, 0.0, dx / r2, 0.0])


def bearing_update(x: FloatArray, P: FloatArray, bearing: float, sensor_pos: FloatArray,
                   bearing_sigma: float, iterations: int = 1) -> tuple[FloatArray, FloatArray,
                                                                       float, float]:
    """(Iterated) EKF update of ``x`` (4,), ``P`` (4, 4) with one bearing (rad).

    Parameters
    ----------
    x : (4,) float array
        Predicted state [x, x', y, y'], m and m/s.
    P : (4, 4) float array
        Its covariance.
    bearing : float, rad
        Measured bearing from +x counter-clockwise.
    sensor_pos : (2,) float array, m
        Sensor position at the detection.
    bearing_sigma : float, rad
        Bearing error 1-sigma.
    iterations : int
        1: the EKF; more: the iterated EKF (module docstring).

    Returns
    -------
    x, P : the posterior (P symmetric)
    nu : float, rad
        Innovation ``wrap(theta - h(x_pred))``.
    S : float, rad^2
        Its variance ``H P H^T + sigma_theta^2`` at the predicted state.
    """
    var = bearing_sigma * bearing_sigma
    pos = np.asarray(sensor_pos, dtype=float)

    def model(xi: FloatArray) -> tuple[FloatArray, FloatArray]:
        h, hj = bearing_jacobian(xi, pos)
        return np.array([h]), hj[None, :]

    hx, h_jacobian = joint_model(model)
    xu, pu, nu, s = iekf_update(x, P, bearing, h_jacobian, hx, var, _bearing_residual,
                                iterations)
    return xu, pu, float(nu[0]), float(s[0, 0])


def _bearing_residual(z: FloatArray, h: FloatArray) -> FloatArray:
    """``wrap(z - h)`` (rad), to [-pi, pi)."""
    return wrap_angle(z - h)


@dataclass
class BearingEkfTracker(EkfTracker):
    """One bearing-only EKF per emitter, behind :class:`hmpc.core.components.Tracker`
    (``tracker.model = "bearing-ekf"``): the :class:`~hmpc.tracking.tracker.TrackerBase`'s
    track table, prediction and initiation, with bearing updates.

    Attributes
    ----------
    bearing_sigma : float, rad
        Bearing error 1-sigma the filter assumes (the sensor's); required (> 0).
    iterations : int
        1: EKF; more: iterated EKF (``tracker.ekf_iterations``).

    The other attributes are :class:`~hmpc.tracking.tracker.TrackerBase`'s.
    """

    fix_update_hint: ClassVar[str] = ("it updates with bearings: "
                                       "use fuse() or update_bearing()")
    bearing_sigma: float = math.nan
    iterations: int = 1

    def __post_init__(self) -> None:
        if not (math.isfinite(self.bearing_sigma) and self.bearing_sigma > 0):
            raise ValueError(f"bearing_sigma must be > 0 rad, got {self.bearing_sigma}")
        if self.iterations < 1:
            raise ValueError(f"iterations must be >= 1, got {self.iterations}")
        super().__post_init__()


    def update_bearing(self, emitter: int, t: float, bearing: float,
                       sensor_pos: FloatArray) -> tuple[float, float]:
        """Predict the track to ``t`` (s) and update it with ``bearing`` (rad) measured from
        ``sensor_pos`` (2,), m.  Returns the innovation (rad) and its variance (rad^2).
        """
        x, p = self.table.predicted(emitter, t)
        x, p, nu, s = bearing_update(x, p, bearing, np.asarray(sensor_pos, float),
                                     self.bearing_sigma, self.iterations)
        self.table.set_posterior(emitter, t, x, p)
        return nu, s

    def fuse(self, emitter: int, m: Measurement, uav_pos: FloatArray,
             sensor: MeasurementModel) -> None:
        """A new track starts from the fix ``m.z``, ``m.R``; an existing one is updated with
        the bearing ``m.bearing`` seen from ``uav_pos`` (the sensor's range is not used).
        """
        if emitter in self.table:
            self.update_bearing(emitter, m.t, m.bearing, uav_pos)
        else:
            self.initiate(emitter, m.t, m.z, m.R)
