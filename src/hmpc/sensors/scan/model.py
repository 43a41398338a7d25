"""Scan-based localization: the times a mechanically scanned beam crosses the UAVs
(``sensor.model = "scan-based"``; the thesis's chapter 2 review of its reference [12] and
section 7.2's "scan-based localization [23]", not built in the thesis).

A scanning radar's main beam points at ``phi(t) = phi_0 + omega t`` (rad, from +x
counter-clockwise; :mod:`hmpc.world.emitters`), and a UAV detects it when the beam sweeps over
it, so at a detection by a UAV at ``s`` at time ``t_c`` the beam points at the UAV:

    beta(e, s) := atan2(s_y - e_y, s_x - e_x) = phi_0 + omega t_c   (mod 2 pi),

``beta`` the angle of the UAV seen from the emitter at ``e``.  The simulated crossing
times are exact (hmpc.sim.truth solves them analytically); the sensor reports
``t_rep = t_c + w``, ``w ~ N(0, sigma_t^2)`` (``sensor.scan_timing_sigma_s``, the error of
locating the centre of the beam's dwell on a common time base), so the implied beam angle
``phi_0 + omega t_rep`` has the error ``omega w``, ``sigma_psi = |omega| sigma_t`` (0.72 deg
at 10 ms and 72 deg/s).  The detection also reports the ES bearing (``theta =
atan2(e - s) + v``, ``v ~ N(0, sigma_theta^2)``, as
:class:`hmpc.sensors.es.model.BearingOnlySensor`):
a real ES receiver gives both, and the bearing starts a track.

``phi_0`` (and, with ``tracker.scan_rate_known = false``, ``omega``) is unknown: a nuisance
parameter the filter (:mod:`hmpc.sensors.scan.filter`) estimates jointly with the emitter's state.
The crossing times of two UAVs differ by the angle they subtend at the emitter over
``omega``, so each pair puts the emitter on a circle through the two UAVs (the inscribed
angle theorem); several pairs, or one UAV's crossings as it moves, fix it.

What C_E adds per detection (:meth:`ScanSensor.information`) is the information about
position *as if phi_0 were known*: the bearing's and the beam angle's, both across the line
of sight,

    J = u u^T / r^2 (1 / sigma_theta^2 + 1 / sigma_psi^2),   u = (-sin theta, cos theta),

with ``sigma_psi`` at a nominal scan rate (:attr:`ScanSensor.scan_rate`; the controller
does not know which emitter has which rate).  With ``phi_0`` unknown the beam angle's
information along ``phi_0`` is spent on estimating it, so this overstates what one
detection adds; the controller only ranks geometries with it.  The bound in the summary
does not use it: :func:`scan_pcrlb` runs the recursion on the augmented state
``[x, x', y, y', phi]`` (or ``[.., phi, omega]``) with the tracker's start prior and reports
the position block.

The state's phase is the beam angle at the track's time, ``phi(t) = phi_0 + omega t``, so
its prediction is ``phi + omega dt``; the measurement of one detection at time ``t`` (the
loop's crossing time) from ``s`` is ``z = [theta, 0]`` with

    h(x) = [atan2(e_y - s_y, e_x - s_x),  wrap(phi + omega (t_rep - t) - beta(e, s))],
    R = diag(sigma_theta^2, (omega sigma_t)^2),

the second component the beam's offset from the UAV at the reported time (in the
estimated-rate case ``omega`` is the state's; ``t_rep - t`` is the timing error, a few ms,
so predicting the kinematics to ``t`` rather than ``t_rep`` changes nothing measurable).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from hmpc.bounds.pcrlb import (
    TrackQuality,
    predict_augmented,
    track_quality_with,
    transition,
    update_covariance,
)
from hmpc.core.angles import wrap_angle
from hmpc.core.arrays import FloatArray
from hmpc.core.measurement import Measurement
from hmpc.sensors.es.model import BearingOnlySensor, require_positive

if TYPE_CHECKING:
    from collections.abc import Callable



def measurement_jacobian(x: FloatArray, sensor_pos: FloatArray, dt_rep: float = 0.0,
                         omega: float = 0.0) -> tuple[FloatArray, FloatArray]:
    """``h(x)`` (2,) of the augmented state ``x = [x, x', y, y', phi]`` or ``[.., phi,
    omega]`` (m, m/s, rad, rad/s) seen from ``sensor_pos`` (2,), m, and its Jacobian ``H``
    (2, n).

    ``h = [theta, wrap(phi + omega dt_rep - beta)]`` (module docstring), ``dt_rep`` (s) the
    reported minus the true crossing time; ``omega`` (rad/s) is the state's ``x[5]`` in a
    6-state, else the known rate given.
    ``H = [[-dy/r^2, 0, dx/r^2, 0, 0 (, 0)], [dy/r^2, 0, -dx/r^2, 0, 1 (, dt_rep)]]``,
    ``(dx, dy)`` emitter minus sensor; the range is floored at 1 m.
    """
    n = len(x)
    dx, dy = float(x[0] - sensor_pos[0]), float(x[2] - sensor_pos[1])
    r2 = max(dx * dx + dy * dy, 1.0)
    theta = math.atan2(dy, dx)
    beta = math.atan2(-dy, -dx)
    off = float(x[4]) - beta + (float(x[5]) if n == 6 else omega) * dt_rep
    h = np.array([theta, math.remainder(off, 2.0 * math.pi)])
    hj = np.zeros((2, n))
    hj[0, 0], hj[0, 2] = -dy / r2, dx / r2
    hj[1, 0], hj[1, 2], hj[1, 4] = dy / r2, -dx / r2, 1.0
    if n == 6:
        hj[1, 5] = dt_rep
    return h, hj


def augmented_transition(dt: float, n: int) -> FloatArray:
    """``F`` (n, n) of the augmented state over ``dt`` (s): constant velocity, ``phi +=
    omega dt`` (``n = 6``; with ``n = 5`` the known rate's drift is in the mean only).
    """
    f = np.eye(n)
    f[:4, :4] = transition(dt)
    if n == 6:
        f[4, 5] = dt
    return f


@dataclass(frozen=True)
class ScanSensor:
    """ES bearing plus the beam's crossing time (module docstring), behind
    :class:`hmpc.core.components.MeasurementModel`.

    Attributes
    ----------
    detection_range : float, m
    bearing_sigma : float, rad
    timing_sigma : float, s
        ``sigma_t`` of a reported crossing time.
    scan_rate : float, rad/s
        Nominal ``|omega|`` for :meth:`information` (the known rates' mean, or the
        estimated rate's prior mean).
    """

    detection_range: float
    bearing_sigma: float
    timing_sigma: float
    scan_rate: float

    def __post_init__(self) -> None:
        require_positive(self, "bearing_sigma", "timing_sigma", "scan_rate")

    @property
    def bearings(self) -> BearingOnlySensor:
        """The bearing part alone: its range prior starts a track."""
        return BearingOnlySensor(self.detection_range, self.bearing_sigma)

    @property
    def angle_sigma(self) -> float:
        """``sigma_psi = scan_rate sigma_t``, rad: the beam angle's error at the nominal
        rate.
        """
        return self.scan_rate * self.timing_sigma

    def covariance(self, delta: FloatArray) -> FloatArray:
        """(..., 2, 2) m^2: a track's starting position covariance, one bearing with the
        area-uniform range prior (:meth:`hmpc.sensors.es.model.BearingOnlySensor.covariance`; the
        first crossing time goes into the phase).
        """
        return self.bearings.covariance(delta)

    def information(self, delta: FloatArray) -> FloatArray:
        """(..., 2, 2) 1/m^2: bearing plus beam angle across the line of sight, ``phi_0``
        known (module docstring), at emitter - sensor offsets ``delta`` (..., 2), m.
        """
        w = 1.0 + (self.bearing_sigma / self.angle_sigma) ** 2
        return w * self.bearings.information(delta)

    def measure(self, t: float, uav: int, emitter: int, uav_pos: FloatArray,
                emitter_pos: FloatArray, rng: np.random.Generator) -> Measurement:
        """One simulated detection at the exact crossing time ``t`` (s): bearing, then the
        reported crossing time (two normal draws, in that order); ``z``, ``R`` are the
        bearing's range-prior fix, ``range`` is NaN.
        """
        d = np.asarray(emitter_pos, float) - np.asarray(uav_pos, float)
        bearing = float(wrap_angle(float(np.arctan2(d[1], d[0]))
                                   + self.bearing_sigma * rng.standard_normal()))
        t_rep = t + self.timing_sigma * float(rng.standard_normal())
        z, r_fix = self.bearings.fix(uav_pos, bearing)
        return Measurement(t=t, uav=uav, emitter=emitter, z=z, R=r_fix, bearing=bearing,
                           range=math.nan, payload={"crossing_time": t_rep})


@dataclass(frozen=True)
class ScanPrior:
    """The tracker's start prior of the nuisance parameters and what it fuses.

    Attributes
    ----------
    phase_sigma : float, rad
        Prior 1-sigma of the phase at a track's first detection (about the beam angle the
        measured bearing implies).
    rate_sigma : float or None, rad/s
        Prior 1-sigma of the scan rate; None: the rate is known (5-state).
    fuse_bearings : bool
        Later detections also fuse the bearing (False: crossing times only after the
        first detection).
    """

    phase_sigma: float
    rate_sigma: float | None = None
    fuse_bearings: bool = True

    @property
    def n(self) -> int:
        """Augmented state size: 5 (known rate) or 6."""
        return 5 if self.rate_sigma is None else 6


def scan_pcrlb(det_t: FloatArray, delta: FloatArray, sample_t: FloatArray, q: float,
               velocity_sigma: float, sensor: ScanSensor, omega: float,
               prior: ScanPrior) -> FloatArray:
    """The PCRLB (S, n, n) of the augmented state ``[x, x', y, y', phi (, omega)]`` at
    ``sample_t``, ``phi`` the beam angle at the time.

    The covariance-form recursion of :func:`hmpc.bounds.pcrlb.pcrlb` on the true geometry, with
    the tracker's own start: at the first detection the bearing's range-prior covariance
    at the true offset (:meth:`ScanSensor.covariance`), velocity ``N(0,
    velocity_sigma^2)`` per axis, ``phi ~ N(., prior.phase_sigma^2)`` (and ``omega ~ N(.,
    prior.rate_sigma^2)``), then that detection's crossing time; every later detection
    adds the crossing time and (``prior.fuse_bearings``) the bearing, ``H^T R^-1 H``
    (:func:`measurement_jacobian` at the truth, zero timing error), ``R = diag(
    sigma_theta^2, (omega sigma_t)^2)``.  The phase and rate have no process noise.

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
    sensor : ScanSensor
        Its bearing and timing sigmas.
    omega : float, rad/s
        The emitter's true scan rate.
    prior : ScanPrior
        The tracker's phase (and rate) prior and whether it fuses later bearings.

    Returns
    -------
    (S, n, n) float array; NaN before the first detection.
    """
    n = prior.n
    det_t = np.asarray(det_t, dtype=float)
    sample_t = np.asarray(sample_t, dtype=float)
    out = np.full((len(sample_t), n, n), np.nan)
    if len(det_t) == 0:
        return out
    r_var = np.array([sensor.bearing_sigma**2, (abs(omega) * sensor.timing_sigma) ** 2])
    use = [0, 1] if prior.fuse_bearings else [1]
    diag = [0.0, velocity_sigma**2, 0.0, velocity_sigma**2, prior.phase_sigma**2]
    if n == 6:
        assert prior.rate_sigma is not None
        diag.append(prior.rate_sigma**2)
    p = np.diag(diag)
    p[np.ix_([0, 2], [0, 2])] = sensor.covariance(delta[0])
    zero = np.zeros(2)

    def jac(j: int) -> FloatArray:
        x = np.zeros(n)
        x[0], x[2] = delta[j]
        return measurement_jacobian(x, zero)[1]

    p = update_covariance(p, jac(0)[1:], np.diag(r_var[1:]))
    post = np.empty((len(det_t), n, n))
    post[0] = p
    for j in range(1, len(det_t)):
        gap = det_t[j] - det_t[j - 1]
        if gap > 0:
            p = predict_augmented(p, gap, q, augmented_transition(gap, n))
        p = update_covariance(p, jac(j)[use], np.diag(r_var[use]))
        post[j] = p
    idx = np.searchsorted(det_t, sample_t, side="right") - 1
    for s in np.flatnonzero(idx >= 0):
        dt = float(sample_t[s] - det_t[idx[s]])
        out[s] = predict_augmented(post[idx[s]], dt, q, augmented_transition(dt, n))
    return out


def track_quality(tracks: dict[str, FloatArray], detections: dict[str, FloatArray],
                  truth_at: Callable[[FloatArray], FloatArray], sensor: ScanSensor,
                  emitter: int, q: float, velocity_sigma: float, omega: float,
                  prior: ScanPrior) -> TrackQuality:
    """:func:`hmpc.bounds.pcrlb.track_quality` with :func:`scan_pcrlb`'s bound: the position block
    of the augmented bound at every row of ``emitter``'s track (``omega``, rad/s: its true
    scan rate).
    """
    return track_quality_with(
        tracks, detections, truth_at, emitter,
        lambda det_t, delta, t: scan_pcrlb(det_t, delta, t, q, velocity_sigma, sensor, omega,
                                           prior))
