"""Out-of-sequence measurements: exact fusion of late detections by re-filtering.

A detection that reaches the fusion centre after a later one of the same emitter
(:mod:`hmpc.world.delays`) is an out-of-sequence measurement (OOSM).  :class:`RefilterTracker`
wraps any :class:`~hmpc.core.components.Tracker` (one filter per emitter, as the protocol says)
and keeps, per emitter, the detections it fused, in measurement-time order, with a copy of
that emitter's tracker every ``checkpoint_every`` detections.  An in-sequence detection is
fused as usual.  A late one is put in its place in the log; the tracker is rolled back to
the last checkpoint before it and every detection from there on is fused again, in time
order.

The result is exact, not an approximation: the wrapped tracker sees the same calls, in the
same order, as an in-sequence filter fed every detection as soon as it was made, so once
all detections up to a time have arrived its state equals that filter's, bit for bit.  It
holds for every tracker behind the protocol (Kalman, IMM, bearing, power and scan EKFs),
since it only replays ``fuse``; it is Bar-Shalom's "re-processing" solution, the reference
his one-step algorithms (A1, Al1) approximate with less memory.  Cost per late detection:
one copy of the emitter's tracker and the fusion of its detections after the late one (at
most the ones made during one latency, plus ``checkpoint_every``).

Order: detections are sorted by (time, emitter id, UAV id), which is the in-sequence loop's
own order within one time when ids follow the scenario's order (every built-in).
"""

from __future__ import annotations

import bisect
import copy
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from hmpc.core.arrays import FloatArray

if TYPE_CHECKING:
    from hmpc.core.components import MeasurementModel, Tracker
    from hmpc.core.measurement import Measurement



@dataclass(frozen=True)
class _Entry:
    key: tuple[float, int, int, int]  # (t, emitter, uav, arrival number)
    emitter: int
    m: Measurement
    uav_pos: FloatArray
    sensor: MeasurementModel


@dataclass
class _Lane:
    """One emitter's tracker, its log (sorted keys) and its checkpoints."""

    tracker: Tracker
    log: list[_Entry] = field(default_factory=list)
    keys: list[tuple[float, int, int, int]] = field(default_factory=list)
    # (index into the log, the tracker before that entry); the first is at index 0
    checkpoints: list[tuple[int, Tracker]] = field(default_factory=list)
    forgotten: tuple[float, int, int, int] | None = None


@dataclass
class RefilterTracker:
    """Any tracker, made to fuse out-of-sequence detections exactly (module docstring).

    The protocol's trackers are one filter per emitter, so each emitter gets its own copy
    of ``prototype`` with its own log: a detection is late only against the same emitter's
    later ones, and re-filtering touches that emitter alone.

    Attributes
    ----------
    prototype : Tracker
        The tracker to wrap, without tracks; copied per emitter and only ever fed in time
        order.
    checkpoint_every : int
        A copy of an emitter's tracker is kept before every this many of its detections.
    history_s : float, s
        Detections older than that emitter's newest one by more than this (and the
        checkpoints before them) are forgotten; a later detection older than what was
        forgotten cannot be placed and raises.  inf (the default): keep everything.
    n_refiltered : int
        Late detections handled so far (each rolled its emitter's tracker back).
    """

    prototype: Tracker
    checkpoint_every: int = 4
    history_s: float = np.inf
    n_refiltered: int = 0
    _lanes: dict[int, _Lane] = field(default_factory=dict, init=False, repr=False)
    _arrivals: int = field(default=0, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.checkpoint_every < 1:
            raise ValueError(f"checkpoint_every must be >= 1, got {self.checkpoint_every}")

    def log(self, emitter: int) -> list[_Entry]:
        """The detections of ``emitter`` kept for re-filtering, in time order (read-only)."""
        return list(self._lanes[emitter].log)

    # -- the fusion ---------------------------------------------------------------------
    def fuse(self, emitter: int, m: Measurement, uav_pos: FloatArray,
             sensor: MeasurementModel) -> None:
        """Fuse detection ``m`` of ``emitter`` made from ``uav_pos`` (2,), m, whenever it
        arrives: in place if it is that emitter's newest, else by re-filtering from before
        it.
        """
        key = (float(m.t), int(emitter), int(m.uav), self._arrivals)
        self._arrivals += 1
        lane = self._lanes.get(int(emitter))
        if lane is None:
            tracker = copy.deepcopy(self.prototype)
            lane = self._lanes[int(emitter)] = _Lane(tracker)
            lane.checkpoints.append((0, copy.deepcopy(tracker)))
        if lane.forgotten is not None and key < lane.forgotten:
            raise ValueError(
                f"detection at t = {m.t} s is older than the re-filter's history "
                f"(history_s = {self.history_s} s)")
        entry = _Entry(key, int(emitter), m, np.array(uav_pos, dtype=float), sensor)
        idx = bisect.bisect_right(lane.keys, key)
        lane.log.insert(idx, entry)
        lane.keys.insert(idx, key)
        if idx == len(lane.log) - 1:
            self._maybe_checkpoint(lane, idx)
            lane.tracker.fuse(entry.emitter, m, entry.uav_pos, sensor)
        else:
            self._refilter(lane, idx)
        self._forget(lane)

    def _maybe_checkpoint(self, lane: _Lane, idx: int) -> None:
        """Keep a copy of the lane's tracker as the state before entry ``idx`` when due."""
        if idx - lane.checkpoints[-1][0] >= self.checkpoint_every:
            lane.checkpoints.append((idx, copy.deepcopy(lane.tracker)))

    def _refilter(self, lane: _Lane, idx: int) -> None:
        """Roll back to the last checkpoint at or before entry ``idx`` and fuse the lane's
        entries from there on again, in order.
        """
        self.n_refiltered += 1
        cps = lane.checkpoints
        c = bisect.bisect_right([i for i, _ in cps], idx) - 1
        del cps[c + 1:]  # later checkpoints hold states without the late detection
        start, saved = cps[c]
        lane.tracker = copy.deepcopy(saved)
        for j in range(start, len(lane.log)):
            if j > start:
                self._maybe_checkpoint(lane, j)
            e = lane.log[j]
            lane.tracker.fuse(e.emitter, e.m, e.uav_pos, e.sensor)

    def _forget(self, lane: _Lane) -> None:
        """Drop the log before the newest checkpoint that is older than ``history_s``."""
        if not np.isfinite(self.history_s) or len(lane.checkpoints) < 2:
            return
        floor = lane.keys[-1][0] - self.history_s
        cps = lane.checkpoints
        k = 0
        while k + 1 < len(cps) and lane.keys[cps[k + 1][0]][0] < floor:
            k += 1
        if k == 0:
            return
        cut = cps[k][0]
        lane.forgotten = lane.keys[cut - 1]
        del lane.log[:cut], lane.keys[:cut]
        lane.checkpoints = [(i - cut, tr) for i, tr in cps[k:]]

    # -- the rest of the Tracker protocol, from the emitters' trackers -------------------
    def _tracker(self, emitter: int) -> Tracker:
        lane = self._lanes.get(emitter)
        if lane is None:
            raise ValueError(f"no track for emitter {emitter}")
        return lane.tracker

    def __contains__(self, emitter: object) -> bool:
        lane = self._lanes.get(emitter)  # type: ignore[call-overload]
        return lane is not None and emitter in lane.tracker

    def predicted(self, emitter: int, t: float) -> tuple[FloatArray, FloatArray]:
        """State (4,) and covariance (4, 4) predicted to ``t`` (s)."""
        return self._tracker(emitter).predicted(emitter, t)

    def position(self, emitter: int, t: float) -> tuple[FloatArray, FloatArray]:
        """Position (2,), m, and its covariance (2, 2), m^2, predicted to ``t`` (s)."""
        return self._tracker(emitter).position(emitter, t)

    def estimate(self, emitter: int) -> tuple[float, FloatArray, FloatArray]:
        """Time (s), state (4,) and covariance (4, 4) of the latest posterior."""
        return self._tracker(emitter).estimate(emitter)

    def active(self, t: float) -> list[int]:
        """Sorted ids of the tracks not stale at ``t`` (s)."""
        return sorted(k for k, lane in self._lanes.items() if k in lane.tracker.active(t))

    def ids(self) -> list[int]:
        """Sorted ids of every track."""
        return sorted(k for k in self._lanes if k in self)
