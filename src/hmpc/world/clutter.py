"""Imperfect detection on the truth side: missed detections (P_d < 1) and false alarms.

Not in the thesis, which detects every beam crossing in range and associates it perfectly.

* **Missed detections.**  Each in-range detection opportunity (a radar beam crossing, a
  comms burst) of a UAV-emitter pair is kept with probability ``p_detection``
  (``sensor.p_detection``), independently, by one uniform draw per opportunity from the
  pair's own stream (:data:`hmpc.sim.truth.STREAM_DETECTION`).  The measurement noise is drawn
  whether or not the opportunity is kept, so the n-th crossing of a pair carries the same
  noise at any P_d (common random numbers across P_d).
* **False alarms.**  Per UAV, a homogeneous Poisson process of rate ``false_alarm_rate_hz``
  (``sensor.false_alarm_rate_hz``, Hz per UAV) over the run.  Each false alarm comes from a
  *false source* placed uniformly over the area of the UAV's detection disc at that instant
  (bearing uniform on [0, 2 pi), range ``R_d sqrt(u)``, ``u ~ U(0, 1)``: density
  ``2 r / R_d^2``), which the sensor then measures exactly as it measures an emitter (same
  noise model, same report).  So the spatial clutter density is
  ``false_alarm_rate_hz / (pi R_d^2)`` per second per m^2 of each UAV's disc.  Its emitter
  label is ``-1``.  Draws come from :data:`hmpc.sim.truth.STREAM_CLUTTER` (per UAV: the
  arrival process and source positions in one stream, the measurement noise in another).

With the defaults (``p_detection = 1``, ``false_alarm_rate_hz = 0``) nothing is drawn and a
run is bit-identical to one without this module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hmpc.core.arrays import FloatArray, IntArray

#: Emitter label of a false alarm in the detections table.
FALSE_ALARM = -1


@dataclass(frozen=True)
class FalseAlarms:
    """The false alarms of every UAV over a run, merged in time order.

    Attributes
    ----------
    t : (N,) float array, s
        Times, non-decreasing.
    uav : (N,) int array
        UAV index (scenario order) of each.
    bearing : (N,) float array, rad
        True bearing of the false source from the UAV.
    range : (N,) float array, m
        True range of the false source from the UAV (within the detection range).
    """

    t: FloatArray
    uav: IntArray
    bearing: FloatArray
    range: FloatArray

    def __len__(self) -> int:
        return len(self.t)

    def source(self, k: int, uav_pos: FloatArray) -> FloatArray:
        """Position (2,), m, of false alarm ``k``'s source seen from ``uav_pos`` (2,), m."""
        b, r = float(self.bearing[k]), float(self.range[k])
        return np.asarray(uav_pos, float) + r * np.array([math.cos(b), math.sin(b)])


def draw_false_alarms(rng: np.random.Generator, rate_hz: float, duration_s: float,
                      detection_range: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """One UAV's false alarms: a Poisson process of ``rate_hz`` (Hz) on [0, ``duration_s``).

    The count is Poisson(``rate_hz * duration_s``) and the times i.i.d. uniform, sorted (the
    homogeneous Poisson process); each source uniform over the disc of radius
    ``detection_range`` (m) about the UAV.

    Returns
    -------
    t : (N,) float array, s, sorted
    bearing : (N,) float array, rad, in [0, 2 pi)
    range : (N,) float array, m, in [0, detection_range)
    """
    if not (rate_hz >= 0 and math.isfinite(rate_hz)):
        raise ValueError(f"rate_hz must be finite and >= 0, got {rate_hz}")
    n = int(rng.poisson(rate_hz * duration_s)) if rate_hz > 0 else 0
    t = np.sort(rng.uniform(0.0, duration_s, n))
    bearing = rng.uniform(0.0, 2 * np.pi, n)
    rng_m = detection_range * np.sqrt(rng.uniform(0.0, 1.0, n))
    return t, bearing, rng_m


def merge(per_uav: list[tuple[FloatArray, FloatArray, FloatArray]]) -> FalseAlarms:
    """The false alarms of all UAVs (:func:`draw_false_alarms`, scenario order) in one
    time order (stable: equal times keep UAV order).
    """
    t = np.concatenate([p[0] for p in per_uav]) if per_uav else np.zeros(0)
    uav = np.concatenate([np.full(len(p[0]), i, dtype=np.int64)
                          for i, p in enumerate(per_uav)]) if per_uav else np.zeros(0, np.int64)
    b = np.concatenate([p[1] for p in per_uav]) if per_uav else np.zeros(0)
    r = np.concatenate([p[2] for p in per_uav]) if per_uav else np.zeros(0)
    order = np.argsort(t, kind="stable")
    return FalseAlarms(t=t[order], uav=uav[order], bearing=b[order], range=r[order])


def detected(rng: np.random.Generator, p_detection: float) -> bool:
    """Whether one detection opportunity is kept: one uniform draw < ``p_detection``."""
    return bool(rng.random() < p_detection)
