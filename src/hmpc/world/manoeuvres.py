"""Emitters that manoeuvre: planned turns and velocity changes on top of the truth's noise.

Not in the thesis (its emitters move at constant velocity plus a small white-noise
acceleration; issue 12).  A manoeuvre changes the emitter's *nominal* velocity ``v_n(t)``:

- ``turn``: ``v_n`` rotates at ``rate_deg_s`` (positive: counter-clockwise) for
  ``duration_s`` from ``start_s``, at constant speed;
- ``velocity``: ``v_n`` goes linearly to ``(vx, vy)`` over ``duration_s`` from ``start_s``
  (``(0, 0)``: stop; then another ``velocity`` manoeuvre: go).  Stop-and-go is two of
  them; relocation ("shoot and scoot") is an off window plus a move and a stop.

The truth keeps its piecewise-constant acceleration grid
(:func:`hmpc.world.emitters.simulate_trajectories`): over grid interval ``k`` the nominal
acceleration is ``(v_n(t_k+1) - v_n(t_k)) / dt``, so the nominal velocity is exact at grid
times (a turn's path is its chord polygon between them), and the white noise is added on top.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.arrays import FloatArray


class ManoeuvreSpec(Protocol):
    """What :func:`nominal_velocity` reads of a manoeuvre (the scenario's ``Manoeuvre``)."""

    kind: str
    start_s: float
    duration_s: float
    rate_deg_s: float
    vx: float
    vy: float


def _rotate(v: FloatArray, angle: FloatArray) -> FloatArray:
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * v[0] - s * v[1], s * v[0] + c * v[1]], axis=-1)


def nominal_velocity(v0: ArrayLike, manoeuvres: Sequence[ManoeuvreSpec],
                     times: ArrayLike) -> FloatArray:
    """(N, 2) nominal velocity (m/s) at ``times`` (s) from ``v0`` (m/s) and the manoeuvres
    (sorted by start, not overlapping).
    """
    t = np.asarray(times, dtype=float)
    out = np.broadcast_to(np.asarray(v0, dtype=float), t.shape + (2,)).copy()
    v_s = np.asarray(v0, dtype=float)
    for m in manoeuvres:
        tau = np.clip(t - m.start_s, 0.0, m.duration_s)
        active = t >= m.start_s
        if m.kind == "turn":
            w = math.radians(m.rate_deg_s)
            out[active] = _rotate(v_s, w * tau[active])
            v_s = _rotate(v_s, np.array(w * m.duration_s))
        else:
            target = np.array([m.vx, m.vy], dtype=float)
            frac = (tau / m.duration_s)[active, None]
            out[active] = v_s + frac * (target - v_s)
            v_s = target
    return out


def nominal_accelerations(v0: ArrayLike, manoeuvres: Sequence[ManoeuvreSpec], t0: float,
                          dt: float, n_k: int) -> FloatArray:
    """(n_k, 2) accelerations (m/s^2) held over the intervals ``[t0 + k dt, t0 + (k+1) dt)``
    that take the nominal velocity exactly from grid time to grid time.
    """
    v = nominal_velocity(v0, manoeuvres, t0 + dt * np.arange(n_k + 1))
    return np.asarray(np.diff(v, axis=0) / dt)


def white_noise_equivalents(v0: ArrayLike, manoeuvres: Sequence[ManoeuvreSpec]
                            ) -> list[tuple[float, float, float]]:
    """Each manoeuvre as white acceleration noise: ``(start_s, end_s, q)`` with ``q`` (m^2/s^3)
    the spectral density whose velocity spread over the manoeuvre's duration ``d`` matches
    its velocity change ``dv``: ``E|dv|^2 = 2 q d`` (two axes), so ``q = |dv|^2 / (2 d)``.

    For the manoeuvre-aware bound (:func:`hmpc.bounds.pcrlb.pcrlb`'s ``q_windows``): a tracker that
    knows *when* each manoeuvre happens but not *what* it is.
    """
    out = []
    for m in manoeuvres:
        v = nominal_velocity(v0, manoeuvres, np.array([m.start_s, m.start_s + m.duration_s]))
        dv2 = float(np.sum((v[1] - v[0]) ** 2))
        out.append((float(m.start_s), float(m.start_s + m.duration_s), dv2 / (2.0 * m.duration_s)))
    return out
