"""A received-power sensor: bearing plus the power level, with an unknown transmitted power
(``sensor.model = "received-power"``; not in the thesis, its section 7.2 future work).

Each detection reports the bearing ``theta = atan2(dy, dx) + w``, ``w ~ N(0,
sigma_theta^2)``, as the ES sensor does, and the received power in dBm by the
log-distance path-loss model with log-normal shadowing (Rappaport, *Wireless
Communications: Principles and Practice*, 2nd ed., 2002, sections 4.9.1-4.9.2):

    P = P_t - 10 n log10(r / r_ref) + s,   s ~ N(0, sigma_s^2)  (dB),

with ``r_ref = 1 m`` (:data:`REFERENCE_DISTANCE_M`), so ``P_t`` is the power the receiver
would see at 1 m (the emitter's EIRP less the first metre's loss, with the receiver's
gain; ``emitters[].power_dbm``), ``n`` the path-loss exponent (``sensor.path_loss_exponent``,
2 = free space) and ``sigma_s`` the shadowing (``sensor.shadowing_db``), drawn
independently per detection (real shadowing is correlated over distances of the order of
the terrain's features; here a UAV moves ~300 m between two scans of a radar).  A
detection happens when a scanning radar's main beam sweeps over the UAV (hmpc.sim.truth), so
every reading is of the beam's peak and ``P_t`` is the same each time.

``P_t`` is unknown to the tracker: one reading gives no range, since ``P_t`` and ``r``
enter only as ``P_t - 10 n log10 r``.  Ranges come from the power *differences* between
detections at different ranges, together with the bearings; the filter
(:mod:`hmpc.sensors.power.filter`) estimates ``P_t`` jointly with the emitter's state.

What C_E adds per detection (:meth:`ReceivedPowerSensor.information`) is the bearing's
information across the line of sight plus the power's information along it *as if P_t
were known*,

    J = u_t u_t^T / (r sigma_theta)^2 + u_r u_r^T (10 n / (ln 10 sigma_s r))^2 ,

the ES sensor's ``R^-1`` with a range error of ``sigma_s ln 10 / (10 n)`` of the range
(0.46 for 4 dB and n = 2).  It is exact once ``P_t`` is well estimated and an
overstatement before; the controller only ranks geometries with it.  The bound in the
summary does not use it: :func:`power_pcrlb` runs the recursion on the augmented state
``[x, x', y, y', P_t]`` with ``P_t``'s prior, so ``P_t`` enters as the nuisance parameter it
is, and reports the position block.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from hmpc.bounds.pcrlb import TrackQuality, predict_augmented, track_quality_with, update_covariance
from hmpc.core.angles import wrap_angle
from hmpc.core.arrays import FloatArray
from hmpc.core.measurement import Measurement
from hmpc.sensors.es.model import (
    BearingOnlySensor,
    information_matrix,
    require_positive,
)

if TYPE_CHECKING:
    from collections.abc import Callable


#: The reference distance r_ref of the path-loss model, m.
REFERENCE_DISTANCE_M = 1.0

_LN10 = math.log(10.0)


def power_slope(path_loss_exponent: float) -> float:
    """``10 n / ln 10``, dB per unit of ``ln r``: ``dP/dr = -slope / r``."""
    return 10.0 * path_loss_exponent / _LN10


def mean_power(delta: FloatArray, power_dbm: float | FloatArray,
               path_loss_exponent: float) -> FloatArray:
    """Received power without shadowing, dBm, at emitter - sensor offsets ``delta`` (..., 2),
    m: ``P_t - 10 n log10(r / r_ref)``, the range floored at ``r_ref``.
    """
    d = np.asarray(delta, dtype=float)
    r = np.maximum(np.hypot(d[..., 0], d[..., 1]), REFERENCE_DISTANCE_M)
    return np.asarray(power_dbm - 10.0 * path_loss_exponent
                      * np.log10(r / REFERENCE_DISTANCE_M))


def measurement_jacobian(x: FloatArray, sensor_pos: FloatArray,
                         path_loss_exponent: float) -> tuple[FloatArray, FloatArray]:
    """``h(x) = [bearing (rad), power (dBm)]`` of the augmented state ``x = [x, x', y, y',
    P_t]`` (m, m/s, dBm) seen from ``sensor_pos`` (2,), m, and its Jacobian ``H`` (2, 5).

    ``H = [[-dy / r^2, 0, dx / r^2, 0, 0], [-k dx / r^2, 0, -k dy / r^2, 0, 1]]``,
    ``k = 10 n / ln 10`` (:func:`power_slope`); the range is floored at 1 m.
    """
    dx, dy = float(x[0] - sensor_pos[0]), float(x[2] - sensor_pos[1])
    r2 = max(dx * dx + dy * dy, REFERENCE_DISTANCE_M**2)
    k = power_slope(path_loss_exponent)
    h = np.array([math.atan2(dy, dx),
                  float(x[4]) - 0.5 * k * math.log(r2 / REFERENCE_DISTANCE_M**2)])
    hj = np.array([[-dy / r2, 0.0, dx / r2, 0.0, 0.0],
                   [-k * dx / r2, 0.0, -k * dy / r2, 0.0, 1.0]])
    return h, hj


@dataclass(frozen=True)
class ReceivedPowerSensor:
    """Bearing and received power (module docstring), behind
    :class:`hmpc.core.components.MeasurementModel`.

    Attributes
    ----------
    detection_range : float, m
        As the ES sensor's: detections are the beam crossings within it (at 40 km an
        80 dBm emitter arrives at about -12 dBm, far above an ES receiver's sensitivity,
        so the power does not limit detection).
    bearing_sigma : float, rad
    path_loss_exponent : float
        ``n`` (> 0).
    shadowing_db : float, dB
        ``sigma_s`` (> 0).
    powers : tuple of (int, float)
        Truth: each emitter id's ``P_t``, dBm (what :meth:`measure` simulates with).
    """

    detection_range: float
    bearing_sigma: float
    path_loss_exponent: float = 2.0
    shadowing_db: float = 4.0
    powers: tuple[tuple[int, float], ...] = ()

    def __post_init__(self) -> None:
        require_positive(self, "bearing_sigma", "path_loss_exponent", "shadowing_db")

    @property
    def bearings(self) -> BearingOnlySensor:
        """The bearing part alone: its range prior starts a track."""
        return BearingOnlySensor(self.detection_range, self.bearing_sigma)

    @property
    def range_sigma_frac(self) -> float:
        """Range error, as a fraction of range, of one power reading with ``P_t`` known:
        ``sigma_s ln 10 / (10 n)``.
        """
        return self.shadowing_db / power_slope(self.path_loss_exponent)

    def power_of(self, emitter: int) -> float:
        """Emitter id ``emitter``'s true ``P_t``, dBm."""
        for k, p in self.powers:
            if k == emitter:
                return p
        raise KeyError(f"no transmitted power for emitter {emitter}")

    def covariance(self, delta: FloatArray) -> FloatArray:
        """(..., 2, 2) m^2: a track's starting position covariance, one bearing with the
        area-uniform range prior (:meth:`hmpc.sensors.es.model.BearingOnlySensor.covariance`; one
        power reading adds no range while ``P_t`` is unknown).
        """
        return self.bearings.covariance(delta)

    def information(self, delta: FloatArray) -> FloatArray:
        """(..., 2, 2) 1/m^2: bearing plus power information about position with ``P_t``
        known (module docstring), at emitter - sensor offsets ``delta`` (..., 2), m.
        """
        return information_matrix(delta, self.bearing_sigma, self.range_sigma_frac)

    def measure(self, t: float, uav: int, emitter: int, uav_pos: FloatArray,
                emitter_pos: FloatArray, rng: np.random.Generator) -> Measurement:
        """One simulated detection: bearing, then power (two normal draws, in that order);
        ``z``, ``R`` are the bearing's range-prior fix, ``range`` is NaN.
        """
        d = np.asarray(emitter_pos, float) - np.asarray(uav_pos, float)
        bearing = float(wrap_angle(float(np.arctan2(d[1], d[0]))
                                   + self.bearing_sigma * rng.standard_normal()))
        power = float(mean_power(d, self.power_of(emitter), self.path_loss_exponent)
                      + self.shadowing_db * rng.standard_normal())
        z, r_fix = self.bearings.fix(uav_pos, bearing)
        return Measurement(t=t, uav=uav, emitter=emitter, z=z, R=r_fix, bearing=bearing,
                           range=math.nan, payload={"power_dbm": power})


def power_pcrlb(det_t: FloatArray, delta: FloatArray, sample_t: FloatArray, q: float,
                velocity_sigma: float, sensor: ReceivedPowerSensor,
                power_sigma: float) -> FloatArray:
    """The PCRLB (S, 5, 5) of the augmented state ``[x, x', y, y', P_t]`` at ``sample_t``.

    The covariance-form recursion of :func:`hmpc.bounds.pcrlb.pcrlb` on the true geometry, with
    the tracker's own start: at the first detection the bearing's range-prior covariance
    at the true offset (:meth:`ReceivedPowerSensor.covariance`), velocity
    ``N(0, velocity_sigma^2)`` per axis and ``P_t ~ N(., power_sigma^2)``, then that
    detection's power; every later detection adds bearing and power,
    ``H^T diag(sigma_theta^2, sigma_s^2)^-1 H`` (:func:`measurement_jacobian` at the truth;
    ``H`` does not depend on ``P_t``).  ``P_t`` is constant (no process noise).

    Parameters
    ----------
    det_t : (D,) float array, s
        Detection times, non-decreasing.
    delta : (D, 2) float array, m
        True emitter minus UAV position at each.
    sample_t : (S,) float array, s
        Times at which the bound is wanted.
    q : float, m^2/s^3
        Spectral density of the emitter's acceleration.
    velocity_sigma : float, m/s
        Prior velocity 1-sigma per axis (``tracker.init_velocity_sigma``).
    sensor : ReceivedPowerSensor
        Its bearing sigma, path-loss exponent and shadowing.
    power_sigma : float, dB
        Prior 1-sigma of ``P_t`` (``tracker.power_prior_sigma_db``).

    Returns
    -------
    (S, 5, 5) float array; NaN before the first detection.
    """
    det_t = np.asarray(det_t, dtype=float)
    sample_t = np.asarray(sample_t, dtype=float)
    out = np.full((len(sample_t), 5, 5), np.nan)
    if len(det_t) == 0:
        return out
    r = np.diag([sensor.bearing_sigma**2, sensor.shadowing_db**2])
    n = sensor.path_loss_exponent
    p = np.diag([0.0, velocity_sigma**2, 0.0, velocity_sigma**2, power_sigma**2])
    p[np.ix_([0, 2], [0, 2])] = sensor.covariance(delta[0])
    zero = np.zeros(2)
    _, h0 = measurement_jacobian(np.array([delta[0, 0], 0.0, delta[0, 1], 0.0, 0.0]), zero, n)
    p = update_covariance(p, h0[1:], r[1:, 1:])
    post = np.empty((len(det_t), 5, 5))
    post[0] = p
    for j in range(1, len(det_t)):
        gap = det_t[j] - det_t[j - 1]
        if gap > 0:
            p = predict_augmented(p, gap, q)
        _, hj = measurement_jacobian(np.array([delta[j, 0], 0.0, delta[j, 1], 0.0, 0.0]),
                                     zero, n)
        p = update_covariance(p, hj, r)
        post[j] = p
    idx = np.searchsorted(det_t, sample_t, side="right") - 1
    for s in np.flatnonzero(idx >= 0):
        out[s] = predict_augmented(post[idx[s]], float(sample_t[s] - det_t[idx[s]]), q)
    return out


def track_quality(tracks: dict[str, FloatArray], detections: dict[str, FloatArray],
                  truth_at: Callable[[FloatArray], FloatArray], sensor: ReceivedPowerSensor,
                  emitter: int, q: float, velocity_sigma: float,
                  power_sigma: float) -> TrackQuality:
    """:func:`hmpc.bounds.pcrlb.track_quality` with :func:`power_pcrlb`'s bound: the position
    block of the augmented 5-state bound at every row of ``emitter``'s track.
    """
    return track_quality_with(
        tracks, detections, truth_at, emitter,
        lambda det_t, delta, t: power_pcrlb(det_t, delta, t, q, velocity_sigma, sensor,
                                            power_sigma))
