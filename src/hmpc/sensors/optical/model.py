"""An optical (electro-optical / infrared) bearing sensor pointed at a track (issue 33).

Not in the thesis, which names the platform only (section 7.2 c).  The model:

- **Measurement.** The bearing ``theta = atan2(y - s_y, x - s_x) + w``,
  ``w ~ N(0, sigma^2)`` with ``sigma`` of milliradians (no range, no elevation: the plane
  is hmpc's).
- **Field of view and range.** The gimbal points along the bearing to the track's
  predicted position; the sensor sees the emitter only if its true position lies within
  ``half_fov`` of that pointing direction and within ``max_range`` (line of sight).
- **Information.** A bearing's Fisher information about the position is the bearing-only
  form ``g g^T / (sigma^2 r^2)``, ``g`` the unit vector across the line of sight; the
  controller takes it as zero outside the range (the cone always holds the track it is
  pointed at).
- **Cue.** The planner may assign it to a track only once that track's 95 % ellipse fits
  the field of view at the intended range ``r``: ``a_95 <= r tan(half_fov)``, ``a_95`` the
  ellipse's semi-major axis (:func:`cue_ready`).
- **Fusion.** A bearing updates the track with the EKF of
  :func:`hmpc.sensors.bearing.filter.bearing_update` (the bearing-only kind's update).

SI units: m, rad, s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.angles import wrap_angle
from hmpc.core.arrays import BoolArray, FloatArray
from hmpc.core.linalg import eigvalsh2

__all__ = ["OpticalSensor", "cue_ready", "ellipse_semi_major"]

#: chi-square(2) quantile of 95 %: the 95 % ellipse is x^T P^-1 x <= -2 ln(0.05).
CHI2_95 = -2.0 * math.log(0.05)


@dataclass(frozen=True)
class OpticalSensor:
    """Optical sensor parameters (SI).

    Attributes
    ----------
    bearing_sigma : float, rad
        1-sigma bearing error (milliradians).
    half_fov : float, rad
        Half the field of view.
    max_range : float, m
        Line-of-sight range.
    frame_interval : float, s
        Time between the bearings it reports while it sees the track.
    """

    bearing_sigma: float
    half_fov: float
    max_range: float
    frame_interval: float

    def __post_init__(self) -> None:
        for name in ("bearing_sigma", "half_fov", "max_range", "frame_interval"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"OpticalSensor.{name} must be finite and > 0, got {v}")
        if self.half_fov >= math.pi / 2:
            raise ValueError(f"OpticalSensor.half_fov must be < pi/2, got {self.half_fov}")

    def sees(self, sensor_pos: ArrayLike, pointing: ArrayLike, target: ArrayLike) -> BoolArray:
        """Whether ``target`` (..., 2), m, is inside the cone about ``pointing`` (rad) from
        ``sensor_pos`` (..., 2) and within range: (...) bool.
        """
        d = np.asarray(target, dtype=float) - np.asarray(sensor_pos, dtype=float)
        r = np.hypot(d[..., 0], d[..., 1])
        off = wrap_angle(np.arctan2(d[..., 1], d[..., 0]) - np.asarray(pointing, dtype=float))
        return np.asarray((r <= self.max_range) & (np.abs(off) <= self.half_fov))

    def information(self, delta: ArrayLike) -> FloatArray:
        """Fisher information (..., 2, 2), 1/m^2, of one bearing about the position at
        ``delta`` (target minus sensor, (..., 2), m): ``g g^T / (sigma^2 r^2)``, zero beyond
        ``max_range`` (range floored at 1 m).
        """
        d = np.asarray(delta, dtype=float)
        r2 = np.maximum(d[..., 0] ** 2 + d[..., 1] ** 2, 1.0)
        scale = np.where(r2 <= self.max_range**2, 1.0 / (self.bearing_sigma**2 * r2 * r2), 0.0)
        out = np.empty(d.shape[:-1] + (2, 2))
        out[..., 0, 0] = scale * d[..., 1] ** 2
        out[..., 1, 1] = scale * d[..., 0] ** 2
        out[..., 0, 1] = out[..., 1, 0] = -scale * d[..., 0] * d[..., 1]
        return out

    def measure(self, rng: np.random.Generator, sensor_pos: FloatArray,
                target: FloatArray) -> float:
        """One bearing (rad) of the true ``target`` (2,) from ``sensor_pos`` (2,), m."""
        d = np.asarray(target, dtype=float) - np.asarray(sensor_pos, dtype=float)
        return float(wrap_angle(math.atan2(d[1], d[0]) + self.bearing_sigma
                                * rng.standard_normal()))


def ellipse_semi_major(p_pos: ArrayLike, chi2: float = CHI2_95) -> FloatArray:
    """Semi-major axis (m) of the ellipse ``x^T P^-1 x <= chi2`` of (..., 2, 2) covariances
    (m^2): ``sqrt(chi2 lambda_max)`` (:func:`hmpc.core.linalg.eigvalsh2`); with the default,
    the 95 % ellipse.
    """
    return np.asarray(np.sqrt(chi2 * eigvalsh2(p_pos)[..., 1]))


def cue_ready(sensor: OpticalSensor, p_pos: ArrayLike, intended_range: float) -> BoolArray:
    """Whether each track's 95 % ellipse (covariance (..., 2, 2), m^2) fits the field of
    view at ``intended_range`` (m): ``a_95 <= r tan(half_fov)``.
    """
    return np.asarray(ellipse_semi_major(p_pos)
                      <= intended_range * math.tan(sensor.half_fov))
