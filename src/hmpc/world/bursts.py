"""Bursty, omnidirectional communications emitters: burst schedules and detection times.

Model (not in the thesis; its section 7.2 names communications emitters as future work):
a comms emitter radiates in all directions, but only in bursts.

- Burst starts form a Poisson process of rate ``1 / burst_interval_s`` from t = 0: the
  gaps between consecutive starts are independent exponentials of mean
  ``burst_interval_s``, s.
- Each burst lasts an independent exponential time of mean ``burst_length_s``, s.  The
  exponential is the memoryless choice (the chance that a transmission ends in the next
  second does not depend on how long it has lasted): the classic on-off model of talk spurts
  and packet trains, with a single parameter, and the one a receiver with no knowledge of
  the traffic would assume.  Bursts may overlap (rarely, when ``burst_length_s`` is much
  shorter than ``burst_interval_s``); each keeps its own detection instants.
- During a burst every UAV within detection range gets a bearing (an ES detection) at the
  burst start and then every ``dwell_s`` while the burst lasts: at ``start + j dwell_s``
  for ``j = 0, 1, ...`` with ``j dwell_s < length`` (``dwell_s`` None: at the start only).
  ``dwell_s`` is the receiver's integration time for one bearing.
- An instant outside the emitter's on windows is dropped (the emitter is off).

A schedule is drawn once, at world construction, from the emitter's own random stream (in
chunks of (gap, length) pairs, so that a longer run extends a shorter run's schedule rather
than changing it), and the detection instants are precomputed: their number is small
(about ``duration (1 + burst_length_s / dwell_s) / burst_interval_s`` per emitter).

The detection time of a (comms emitter, UAV) pair after a time t is the first instant of
the schedule after t at which the UAV, flying the current motion, is within range
(:func:`next_detections`): the range is evaluated exactly at the instants, vectorized over
emitters, UAVs and a block of instants at a time; no time stepping.

Units: seconds, metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hmpc.core.arrays import FloatArray
from hmpc.world.crossings import StateFn
from hmpc.world.emitters import in_windows

#: (gap, length) pairs drawn at a time: a fixed chunk keeps the schedule's prefix
#: independent of the horizon.
DRAW_CHUNK = 256


@dataclass(frozen=True)
class BurstSchedule:
    """The bursts of one comms emitter over a horizon.

    Attributes
    ----------
    starts : (N,) float array, s
        Burst start times, increasing, all in ``(0, horizon]``.
    lengths : (N,) float array, s
        Burst durations (> 0).
    """

    starts: FloatArray
    lengths: FloatArray

    @property
    def ends(self) -> FloatArray:
        """(N,) burst end times, s (a burst covers ``[start, end)``)."""
        return self.starts + self.lengths


def draw_bursts(rng: np.random.Generator, interval_s: float, length_s: float,
                horizon_s: float) -> BurstSchedule:
    """Poisson burst starts (mean gap ``interval_s``, s) and exponential lengths (mean
    ``length_s``, s) over ``(0, horizon_s]``, from ``rng``.

    Draws ``DRAW_CHUNK`` standard exponential (gap, length) pairs at a time until the
    starts pass the horizon, so the bursts before any time do not depend on the horizon.
    """
    if not (interval_s > 0 and length_s > 0 and np.isfinite(interval_s)
            and np.isfinite(length_s)):
        raise ValueError("interval_s and length_s must be finite and > 0 s")
    starts: list[FloatArray] = []
    lengths: list[FloatArray] = []
    t = 0.0
    while t <= horizon_s:
        pairs = rng.standard_exponential((DRAW_CHUNK, 2))
        s = t + np.cumsum(pairs[:, 0] * interval_s)
        starts.append(s)
        lengths.append(pairs[:, 1] * length_s)
        t = float(s[-1])
    s_all = np.concatenate(starts)
    keep = s_all <= horizon_s
    return BurstSchedule(starts=s_all[keep], lengths=np.concatenate(lengths)[keep])


def detection_instants(schedule: BurstSchedule, dwell_s: float | None,
                       win_start: ArrayLike, win_end: ArrayLike) -> FloatArray:
    """Sorted times (s) at which a UAV in range gets a bearing of the emitter.

    ``start + j dwell_s`` for ``j dwell_s < length`` per burst (only the start when
    ``dwell_s`` is None), kept where the emitter is on (windows ``[win_start, win_end)``,
    s, as :func:`hmpc.world.emitters.in_windows`).
    """
    s, ln = schedule.starts, schedule.lengths
    if dwell_s is None:
        t = s.copy()
    else:
        n = np.maximum(np.ceil(ln / dwell_s), 1).astype(np.intp)
        j = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
        t = np.repeat(s, n) + j * dwell_s
    t = np.unique(t)  # sorted; overlapping bursts rarely share an instant
    return t[in_windows(t, win_start, win_end)]


def in_burst(t: ArrayLike, schedule: BurstSchedule) -> NDArray[np.bool_]:
    """Whether the emitter is transmitting (inside a burst) at times ``t`` (s)."""
    tt = np.asarray(t, dtype=float)[..., None]
    return np.asarray(np.any((tt >= schedule.starts) & (tt < schedule.ends), axis=-1))


def pad_instants(per_emitter: list[FloatArray | None]) -> FloatArray:
    """(E, N) array of each emitter's instants (s), padded with inf (a radar: all inf)."""
    n = max([0] + [len(a) for a in per_emitter if a is not None])
    out = np.full((len(per_emitter), max(n, 1)), np.inf)
    for k, a in enumerate(per_emitter):
        if a is not None:
            out[k, :len(a)] = a
    return out


def next_detections(t_from: FloatArray, instants: FloatArray, rows: NDArray[np.bool_],
                    emitter_state: StateFn, uav_state: StateFn,
                    detection_range: float, block: int = 16) -> FloatArray:
    """First detection instant after ``t_from`` of each (comms emitter, UAV) pair in range.

    Parameters
    ----------
    t_from : (E, U) float array, s
        Per-pair search start; only instants strictly after it count.
    instants : (E, N) float array, s
        Each emitter's sorted detection instants, padded with inf (:func:`pad_instants`).
    rows : (E,) bool array
        The comms emitters; other rows come out inf.
    emitter_state : callable
        ``t`` (E, ...) -> ``(pos, vel)`` (E, ..., 2), m, m/s
        (:meth:`hmpc.world.emitters.EmitterTrajectories.state`).
    uav_state : callable
        ``t`` (..., U) -> ``(pos, vel)`` (..., U, 2), m, m/s: the UAVs' current motion.
    detection_range : float, m
        A UAV detects a burst when its distance to the emitter is at most this.
    block : int
        Instants examined per pair per pass (doubled each pass).

    Returns
    -------
    (E, U) float array, s
        The first instant ``> t_from`` with the UAV within range under ``uav_state``; inf
        where there is none.
    """
    n_e, n_u = t_from.shape
    n = instants.shape[1]
    out = np.full((n_e, n_u), np.inf)
    idx = np.full((n_e, n_u), n, dtype=np.intp)
    for k in np.flatnonzero(rows):
        idx[k] = np.searchsorted(instants[k], t_from[k], side="right")
    todo = idx < n
    rows_e = np.arange(n_e)[:, None, None]
    while todo.any():
        j = idx[..., None] + np.arange(block)  # (E, U, C)
        tt = instants[rows_e, np.minimum(j, n - 1)]
        tt[j >= n] = np.inf
        live = np.isfinite(tt) & todo[..., None]
        te = np.where(live, tt, 0.0)  # finite stand-ins where unused
        pe, _ = emitter_state(te)  # (E, U, C, 2)
        pu, _ = uav_state(te.transpose(0, 2, 1))  # (E, C, U, 2)
        d = pe - pu.transpose(0, 2, 1, 3)
        d *= d
        hit = live & (np.sqrt(d[..., 0] + d[..., 1]) <= detection_range)
        found = hit.any(axis=-1)
        first = np.argmax(hit, axis=-1)
        out = np.where(found, np.take_along_axis(tt, first[..., None], axis=-1)[..., 0], out)
        idx += block
        todo &= ~found & (idx < n)
        block *= 2
    return out
