"""The threat radar against the manned aircraft, jamming, and the masking of ES receivers
(issue 33; thesis section 7.2 c names the platforms, not these models).

The threat is one of the scenario's scanning radars (``mixed.threat_emitter``).  Besides
being what the ES UAVs detect (section 4.1), it looks for the manned aircraft.  The models
are the textbook radar-equation forms, each written here with its assumption:

- **Signal.** The aircraft's single-look signal-to-noise ratio falls as ``R^-4``:
  ``SNR(R) = SNR_ref (R_ref / R)^4`` (monostatic radar equation, the aircraft's radar cross
  section and every radar constant folded into ``SNR_ref`` at ``R_ref``).
- **Jamming.** A noise jammer at range ``R_j`` from the radar adds, one way,
  ``JNR = JNR_ref (R_ref / R_j)^2 g(theta)``, with ``theta`` the angle at the radar between
  the aircraft and the jammer: ``g = 1`` when the jammer lies within half a beamwidth of the
  aircraft's line of sight (main beam), else the sidelobe level ``10^(sidelobe_db / 10)``.
  The jamming-to-signal ratio along the aircraft's line of sight is ``J/S = JNR / SNR``
  and the signal to interference and noise ratio ``SINR = SNR / (1 + JNR)``.
- **Detection.** One look per scan (the main beam passes the aircraft once every
  ``T_scan = 360 deg / scan rate``), Swerling I target, square-law detector:
  ``P_d = P_fa^(1 / (1 + SINR))``.
- **Exposure.** The looks are independent, so the hazard rate is
  ``lambda = -ln(1 - P_d) / T_scan`` (1/s) and the crew's accumulated exposure
  ``E(t) = integral lambda dt``; ``1 - exp(-E)`` is the probability that the threat has
  detected the aircraft at least once by ``t``.
- **The radar's measurement of the aircraft.** Jamming also raises the noise of what the
  radar measures: its angle error is the beam-splitting form
  ``sigma_theta = theta_B / (k_m sqrt(2 SINR))``, ``theta_B`` the beamwidth, ``k_m = 1.6``
  the monopulse slope (:func:`angle_noise`; recorded, not used by any decision).
- **Masking.** A jammer that radiates swamps an ES receiver in its band whenever it is
  within ``mask_deg`` of the threat's bearing as that receiver sees them: the receiver
  cannot separate the two, and the threat's detection is lost.

Pure functions over numpy arrays, vectorized over any leading shape (options x platforms),
SI units: m, rad, s; ratios linear unless a name ends in ``_db``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.arrays import BoolArray, FloatArray

__all__ = [
    "ThreatRadar", "angle_between", "angle_noise", "db", "detection_probability", "hazard_rate",
    "jamming_to_signal", "masked", "sinr",
]


@dataclass(frozen=True)
class ThreatRadar:
    """The threat radar's parameters against the aircraft and the jammer (SI, linear).

    Attributes
    ----------
    snr_ref : float
        The aircraft's single-look SNR at ``ref_range`` (linear).
    jnr_ref : float
        The jammer's JNR at the radar from ``ref_range``, in the main beam (linear).
    ref_range : float, m
    sidelobe : float
        Sidelobe gain relative to the main beam (linear, < 1).
    half_beamwidth : float, rad
        Half the main beam's width: a jammer closer than this to the aircraft's line of
        sight, as the radar sees them, jams through the main beam.
    p_fa : float
        Probability of false alarm per look (sets the detection threshold).
    scan_period : float, s
        Time between looks at the aircraft (one per scan).
    """

    snr_ref: float
    jnr_ref: float
    ref_range: float
    sidelobe: float
    half_beamwidth: float
    p_fa: float
    scan_period: float

    def __post_init__(self) -> None:
        for name in ("snr_ref", "jnr_ref", "ref_range", "half_beamwidth", "scan_period"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"ThreatRadar.{name} must be finite and > 0, got {v}")
        if not 0 < self.sidelobe < 1:
            raise ValueError(f"ThreatRadar.sidelobe must be in (0, 1), got {self.sidelobe}")
        if not 0 < self.p_fa < 1:
            raise ValueError(f"ThreatRadar.p_fa must be in (0, 1), got {self.p_fa}")

    def snr(self, r_target: ArrayLike) -> FloatArray:
        """The aircraft's SNR (linear) at range ``r_target`` (m): ``SNR_ref (R_ref/R)^4``."""
        r = np.maximum(np.asarray(r_target, dtype=float), 1.0)
        return np.asarray(self.snr_ref * (self.ref_range / r) ** 4)

    def jnr(self, r_jammer: ArrayLike, theta: ArrayLike, on: ArrayLike = True) -> FloatArray:
        """The jammer's JNR (linear) from range ``r_jammer`` (m) at ``theta`` (rad) off the
        aircraft's line of sight; 0 where the jammer is not ``on``.
        """
        r = np.maximum(np.asarray(r_jammer, dtype=float), 1.0)
        gain = np.where(np.abs(np.asarray(theta, dtype=float)) <= self.half_beamwidth,
                        1.0, self.sidelobe)
        return np.asarray(np.where(on, self.jnr_ref * (self.ref_range / r) ** 2 * gain, 0.0))


def db(x: ArrayLike) -> FloatArray:
    """``10 log10 x`` (dB); -inf for 0."""
    with np.errstate(divide="ignore"):
        return np.asarray(10.0 * np.log10(np.asarray(x, dtype=float)))


def angle_between(origin: ArrayLike, a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Angle (rad, in [0, pi]) at ``origin`` between the directions to ``a`` and ``b``
    (all (..., 2), m, broadcast); 0 where either point is at ``origin``.
    """
    o = np.asarray(origin, dtype=float)
    u = np.asarray(a, dtype=float) - o
    v = np.asarray(b, dtype=float) - o
    cross = u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    dot = u[..., 0] * v[..., 0] + u[..., 1] * v[..., 1]
    return np.asarray(np.abs(np.arctan2(cross, dot)))


def levels(radar: ThreatRadar, radar_pos: ArrayLike, aircraft: ArrayLike, jammers: ArrayLike,
           on: ArrayLike = True) -> tuple[FloatArray, FloatArray]:
    """The aircraft's SNR and the jammers' summed JNR (both linear) at the radar: what
    :func:`jamming_to_signal` and :func:`sinr` are made of, for a caller that needs both.

    Parameters
    ----------
    radar : ThreatRadar
        Its parameters.
    radar_pos : (..., 2) float array, m
        The radar (the truth, or a track's estimate for a prediction).
    aircraft : (..., 2) float array, m
        The aircraft.
    jammers : (..., J, 2) float array, m
        Every jammer; their powers add.
    on : (..., J) bool array
        Whether each jammer radiates.

    Returns
    -------
    snr, jnr : (...) float arrays
        ``SNR(R_t)`` and ``sum_j JNR_j``.
    """
    rp = np.asarray(radar_pos, dtype=float)
    ac = np.asarray(aircraft, dtype=float)
    jm = np.asarray(jammers, dtype=float)
    return radar.snr(_dist(ac, rp)), _jnr_sum(radar, rp, ac, jm, on)


def jamming_to_signal(radar: ThreatRadar, radar_pos: ArrayLike, aircraft: ArrayLike,
                      jammers: ArrayLike, on: ArrayLike = True) -> FloatArray:
    """J/S (linear) at the radar along the aircraft's line of sight (module docstring):
    ``sum_j JNR_j / SNR`` of :func:`levels` (its arguments).
    """
    snr, jnr = levels(radar, radar_pos, aircraft, jammers, on)
    return np.asarray(jnr / snr)


def sinr(radar: ThreatRadar, radar_pos: ArrayLike, aircraft: ArrayLike, jammers: ArrayLike,
         on: ArrayLike = True) -> FloatArray:
    """SINR (linear) of the aircraft at the radar: ``SNR / (1 + sum_j JNR_j)`` of
    :func:`levels` (its arguments).
    """
    snr, jnr = levels(radar, radar_pos, aircraft, jammers, on)
    return np.asarray(snr / (1.0 + jnr))


def detection_probability(radar: ThreatRadar, sinr_lin: ArrayLike) -> FloatArray:
    """Single-look P_d of a Swerling I target, square-law detector: ``P_fa^(1/(1+SINR))``."""
    s = np.asarray(sinr_lin, dtype=float)
    return np.asarray(radar.p_fa ** (1.0 / (1.0 + s)))


#: The monopulse slope k_m of :func:`angle_noise`.
MONOPULSE_SLOPE = 1.6


def angle_noise(radar: ThreatRadar, sinr_lin: ArrayLike) -> FloatArray:
    """The radar's 1-sigma angle error (rad) on the aircraft at ``sinr_lin`` (linear):
    ``theta_B / (k_m sqrt(2 SINR))``, ``theta_B = 2 half_beamwidth``.
    """
    s = np.maximum(np.asarray(sinr_lin, dtype=float), 1e-12)
    return np.asarray(2 * radar.half_beamwidth / (MONOPULSE_SLOPE * np.sqrt(2 * s)))


def hazard_rate(radar: ThreatRadar, p_d: ArrayLike) -> FloatArray:
    """Detection hazard (1/s) of one look per scan with probability ``p_d``:
    ``-ln(1 - P_d) / T_scan``.
    """
    p = np.minimum(np.asarray(p_d, dtype=float), 1.0 - 1e-16)
    return np.asarray(-np.log1p(-p) / radar.scan_period)


def masked(receivers: ArrayLike, threat: ArrayLike, jammers: ArrayLike, on: ArrayLike,
           mask_angle: float) -> BoolArray:
    """Whether each ES receiver (..., 2) loses the threat (2,) to a radiating jammer
    (J, 2) within ``mask_angle`` (rad) of the threat's bearing: (...) bool.
    """
    rx = np.asarray(receivers, dtype=float)
    jm = np.asarray(jammers, dtype=float).reshape(-1, 2)
    live = np.broadcast_to(np.asarray(on, dtype=bool), (len(jm),))
    if not live.any():
        return np.zeros(rx.shape[:-1], dtype=bool)
    ang = angle_between(rx[..., None, :], np.asarray(threat, dtype=float), jm[live])
    return np.asarray((ang < mask_angle).any(axis=-1))


def _dist(a: FloatArray, b: FloatArray) -> FloatArray:
    d = a - b
    return np.asarray(np.hypot(d[..., 0], d[..., 1]))


def _jnr_sum(radar: ThreatRadar, rp: FloatArray, ac: FloatArray, jm: FloatArray,
             on: ArrayLike) -> FloatArray:
    """``sum_j JNR_j`` (...) for jammers (..., J, 2)."""
    r_j = _dist(jm, rp[..., None, :])
    theta = angle_between(rp[..., None, :], ac[..., None, :], jm)
    return np.asarray(radar.jnr(r_j, theta, on).sum(axis=-1))
