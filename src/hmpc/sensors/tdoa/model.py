"""Time difference of arrival (TDOA) between UAVs receiving the same emission
(``sensor.model = "tdoa"``; issue 14, the thesis's section 7.2 names "time difference of
arrival" among the other sensors, not built in the thesis).

Which emissions two UAVs share.  A comms emitter (``emitters[].kind = "comms"``,
:mod:`hmpc.world.bursts`) radiates in all directions, so every UAV within detection range
receives the same burst instant (the loop's detections of one emitter at one time): those
UAVs form a TDOA.  A scanning radar's main beam (a few degrees wide) covers one UAV at a
time, so its pulses reach two UAVs at the same instant only if they are on one ray from the
radar; sidelobe reception is not modelled, and a radar detection gives the ES bearing alone.
Nothing in the model asks the emitter's kind: a TDOA forms wherever several UAVs detect one
emitter at one time, and with radars that never happens.

Measurement.  Each receiver ``i`` at ``u_i`` reports the ES bearing (``theta_i = atan2(p -
u_i) + v``, ``v ~ N(0, sigma_theta^2)``, as :class:`hmpc.sensors.es.model.BearingOnlySensor`) and
the emission's time of arrival on a common (GPS-disciplined) time base,

    toa_i = t_0 + |p - u_i| / c + w_i,   w_i ~ N(0, sigma_t^2 / 2), independent,

``t_0`` the unknown emission time.  ``sigma_t`` (``sensor.tdoa_sigma_s``) is the 1-sigma
error of one *difference* ``toa_a - toa_b``, so a pair's range difference

    d_ab = c (toa_a - toa_b) = |p - u_a| - |p - u_b| + c (w_a - w_b)

(a hyperbola with foci ``u_a``, ``u_b``) has the error ``sigma_d = c sigma_t`` (9.0 m at
the default 30 ns: GPS time transfer is good to 10-20 ns 1-sigma, and the arrival time of a
1 MHz burst at 20 dB SNR to about 1 / (2 pi B sqrt(2 SNR)) = 11 ns per receiver).  The toa
errors of different emissions, and of one burst's successive dwell instants, are taken as
independent (a shared clock bias would not be).

With ``n`` receivers of one emission, the ``n - 1`` differences against the first are
correlated through its ``w_1``: ``R_d = (sigma_d^2 / 2) (I + 1 1^T)``.  Equivalently, and
how the Fisher information is computed: the ``n`` arrival times with the unknown ``t_0`` as
a nuisance, whose Schur complement gives the position information of one emission

    J_tdoa = (2 / sigma_d^2) sum_i (e_i - ebar)(e_i - ebar)^T,
    e_i = (p - u_i) / |p - u_i|,  ebar = mean_i e_i,

(:func:`emission_information`); for a pair, ``J = g g^T / sigma_d^2`` with ``g = e_a - e_b``
the gradient of ``d_ab``: rank one, across the hyperbola, and ``|g| = 2 sin(alpha / 2)``
with ``alpha`` the angle the baseline subtends at the emitter.  Good TDOA geometry is a long
baseline seen broadside from the emitter; a pair in line with the emitter (``alpha = 0``)
learns nothing.  Each receiver's bearing adds ``u u^T / (r^2 sigma_theta^2)`` on top.

The PCRLB (:func:`tdoa_pcrlb`) runs :func:`hmpc.bounds.pcrlb.pcrlb` over the emissions: the first
detection's bearing with the area-uniform range prior starts it (the tracker's own start),
then each emission adds its receivers' bearings and ``J_tdoa``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from hmpc.bounds.pcrlb import TrackQuality, pcrlb, track_quality_with
from hmpc.core.angles import wrap_angle
from hmpc.core.arrays import FloatArray
from hmpc.core.measurement import Measurement
from hmpc.sensors.es.model import BearingOnlySensor, require_positive

if TYPE_CHECKING:
    from collections.abc import Callable


#: Speed of light in vacuum, m/s (the air's refractive index, 1.0003, is left out).
C = 299_792_458.0


def range_differences(p: FloatArray, sensors: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``d_i = |p - u_i| - |p - u_0|`` (n - 1,), m, for receivers ``sensors`` (n, 2), m, and
    emitter position ``p`` (2,), m, and the gradients ``e_i - e_0`` (n - 1, 2) in ``p``
    (ranges floored at 1 m).
    """
    d = np.asarray(p, float)[None, :] - np.asarray(sensors, float)
    r = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1.0)
    e = d / r[:, None]
    return r[1:] - r[0], e[1:] - e[0]


def emission_information(delta: FloatArray, receiving: NDArray[np.bool_],
                         sigma_d: float) -> FloatArray:
    """TDOA position information (..., 2, 2), 1/m^2, of one emission received by the UAVs
    where ``receiving`` (..., K) is true, at emitter-minus-UAV offsets ``delta`` (..., K, 2),
    m: ``(2 / sigma_d^2) sum_i (e_i - ebar)(e_i - ebar)^T`` over the receivers (module
    docstring; 0 with fewer than two).  ``sigma_d`` (m): one pair's range-difference sigma.
    """
    d = np.asarray(delta, dtype=float)
    w = np.asarray(receiving, dtype=float)
    r = np.maximum(np.hypot(d[..., 0], d[..., 1]), 1.0)
    e = d / r[..., None] * w[..., None]
    n = w.sum(axis=-1)
    s = e.sum(axis=-2)  # (..., 2)
    ee = np.einsum("...ki,...kj->...ij", e, e)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_term = s[..., :, None] * s[..., None, :] / np.maximum(n, 1.0)[..., None, None]
    out = (2.0 / sigma_d**2) * (ee - mean_term)
    return np.asarray(np.where((n >= 2)[..., None, None], out, 0.0))


@dataclass(frozen=True)
class TdoaSensor:
    """ES bearing plus the time of arrival of an emission (module docstring), behind
    :class:`hmpc.core.components.MeasurementModel`.

    Attributes
    ----------
    detection_range : float, m
    bearing_sigma : float, rad
    tdoa_sigma : float, s
        ``sigma_t``: 1-sigma error of one time difference between two receivers.
    """

    detection_range: float
    bearing_sigma: float
    tdoa_sigma: float

    def __post_init__(self) -> None:
        require_positive(self, "bearing_sigma", "tdoa_sigma")

    @property
    def bearings(self) -> BearingOnlySensor:
        """The bearing part alone: its range prior starts a track."""
        return BearingOnlySensor(self.detection_range, self.bearing_sigma)

    @property
    def range_difference_sigma(self) -> float:
        """``sigma_d = c sigma_t``, m: one pair's range-difference error."""
        return C * self.tdoa_sigma

    @property
    def toa_sigma(self) -> float:
        """``sigma_t / sqrt 2``, s: one receiver's arrival-time error."""
        return self.tdoa_sigma / math.sqrt(2.0)

    def covariance(self, delta: FloatArray) -> FloatArray:
        """(..., 2, 2) m^2: a track's starting covariance, one bearing with the range prior
        (:meth:`hmpc.sensors.es.model.BearingOnlySensor.covariance`).
        """
        return self.bearings.covariance(delta)

    def information(self, delta: FloatArray) -> FloatArray:
        """(..., 2, 2) 1/m^2: one bearing's information; the TDOA part depends on the other
        receivers (:meth:`emission_information`).
        """
        return self.bearings.information(delta)

    def emission_information(self, delta: FloatArray,
                             receiving: NDArray[np.bool_]) -> FloatArray:
        """(..., 2, 2) 1/m^2: the TDOA information of one emission received by the UAVs at
        offsets ``delta`` (..., K, 2), m, where ``receiving`` (..., K)
        (:func:`emission_information`); what C_E adds besides the bearings.
        """
        return emission_information(delta, receiving, self.range_difference_sigma)

    def measure(self, t: float, uav: int, emitter: int, uav_pos: FloatArray,
                emitter_pos: FloatArray, rng: np.random.Generator) -> Measurement:
        """One simulated detection of an emission at ``t`` (s): the bearing, then the time of
        arrival (two normal draws, in that order); ``z``, ``R`` are the bearing's
        range-prior fix, ``range`` is NaN.
        """
        d = np.asarray(emitter_pos, float) - np.asarray(uav_pos, float)
        bearing = float(wrap_angle(float(np.arctan2(d[1], d[0]))
                                   + self.bearing_sigma * rng.standard_normal()))
        toa = t + float(np.hypot(d[0], d[1])) / C + self.toa_sigma * float(
            rng.standard_normal())
        z, r_fix = self.bearings.fix(uav_pos, bearing)
        return Measurement(t=t, uav=uav, emitter=emitter, z=z, R=r_fix, bearing=bearing,
                           range=math.nan, payload={"arrival_time_s": toa})


def emission_groups(det_t: FloatArray) -> list[NDArray[np.intp]]:
    """Indices of the detections of each emission: runs of equal times in ``det_t`` (D,),
    s, non-decreasing.
    """
    if not len(det_t):
        return []
    cuts = np.flatnonzero(np.diff(det_t) != 0) + 1
    return list(np.split(np.arange(len(det_t)), cuts))


def tdoa_pcrlb(det_t: FloatArray, delta: FloatArray, sample_t: FloatArray, q: float,
               velocity_sigma: float, sensor: TdoaSensor) -> FloatArray:
    """The PCRLB (S, 4, 4) at ``sample_t`` (s) from one emitter's detections at ``det_t``
    (D,), s, non-decreasing, with true emitter-minus-UAV offsets ``delta`` (D, 2), m.

    :func:`hmpc.bounds.pcrlb.pcrlb` with one step per emission (the detections at one time): the
    first detection starts it with its range-prior covariance (:meth:`TdoaSensor.covariance`)
    and velocity ``N(0, velocity_sigma^2)`` per axis; the rest of the first emission, and
    every later one, add ``sum_i u_i u_i^T / (r_i^2 sigma_theta^2) + J_tdoa`` (module
    docstring).  ``q``: the emitter's acceleration spectral density, m^2/s^3.  NaN before
    the first detection.
    """
    det_t = np.asarray(det_t, dtype=float)
    if not len(det_t):
        return np.full((len(sample_t), 4, 4), np.nan)
    delta = np.asarray(delta, dtype=float)
    groups = emission_groups(det_t)
    times = [det_t[0]]
    info = [np.zeros((2, 2))]
    for k, g in enumerate(groups):
        j = sensor.emission_information(delta[g], np.ones(len(g), dtype=bool))
        bearing_rows = g[1:] if k == 0 else g
        if len(bearing_rows):
            j = j + sensor.information(delta[bearing_rows]).sum(axis=0)
        times.append(det_t[g[0]])
        info.append(j)
    cov = np.zeros((len(times), 2, 2))
    cov[0] = sensor.covariance(delta[0])
    return pcrlb(np.array(times), cov, np.asarray(sample_t, float), q, velocity_sigma,
                 det_info=np.array(info))


def track_quality(tracks: dict[str, FloatArray], detections: dict[str, FloatArray],
                  truth_at: Callable[[FloatArray], FloatArray], sensor: TdoaSensor,
                  emitter: int, q: float, velocity_sigma: float) -> TrackQuality:
    """:func:`hmpc.bounds.pcrlb.track_quality` with :func:`tdoa_pcrlb`'s bound at every row of
    ``emitter``'s track.
    """
    return track_quality_with(
        tracks, detections, truth_at, emitter,
        lambda det_t, delta, t: tdoa_pcrlb(det_t, delta, t, q, velocity_sigma, sensor))
