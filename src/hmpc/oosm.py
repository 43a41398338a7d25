"""Out-of-sequence measurements: exact fusion of late detections by re-filtering.

A detection that reaches the fusion centre after a later one (:mod:`hmpc.delays`) is an
out-of-sequence measurement (OOSM).  :class:`RefilterTracker` wraps any
:class:`~hmpc.components.Tracker` and keeps the detections it fused, in measurement-time
order, with a copy of the wrapped tracker every ``checkpoint_every`` detections.  An
in-sequence detection is fused as usual.  A late one is put in its place in the log; the
tracker is rolled back to the last checkpoint before it and every detection from there on
is fused again, in time order.

The result is exact, not an approximation: the wrapped tracker sees the same calls, in the
same order, as an in-sequence filter fed every detection as soon as it was made, so once
all detections up to a time have arrived its state equals that filter's, bit for bit.  It
holds for every tracker behind the protocol (Kalman, IMM, bearing, power and scan EKFs),
since it only replays ``fuse``; it is Bar-Shalom's "re-processing" solution, the reference
his one-step algorithms (A1, Al1) approximate with less memory.  Cost per late detection:
one copy of the tracker and the fusion of the detections after it (at most the ones made
during one latency, plus ``checkpoint_every``).

Order: detections are sorted by (time, emitter id, UAV id), which is the in-sequence loop's
own order within one time when ids follow the scenario's order (every built-in).
"""

from __future__ import annotations

import bisect
import copy
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from hmpc.components import MeasurementModel, Tracker
    from hmpc.sensing import Measurement

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class _Entry:
    key: tuple[float, int, int, int]  # (t, emitter, uav, arrival number)
    emitter: int
    m: Measurement
    uav_pos: FloatArray
    sensor: MeasurementModel


@dataclass
class RefilterTracker:
    """Any tracker, made to fuse out-of-sequence detections exactly (module docstring).

    Attributes
    ----------
    inner : Tracker
        The wrapped tracker; only ever fed in time order.
    checkpoint_every : int
        A copy of ``inner`` is kept before every this many logged detections.
    history_s : float, s
        Detections older than the newest one by more than this (and the checkpoints
        before them) are forgotten; a later detection older than the oldest checkpoint
        cannot be placed and raises.  inf (the default): keep everything.
    n_refiltered : int
        Late detections handled so far (each rolled the tracker back).
    """

    inner: Tracker
    checkpoint_every: int = 16
    history_s: float = np.inf
    n_refiltered: int = 0
    _log: list[_Entry] = field(default_factory=list, init=False, repr=False)
    _keys: list[tuple[float, int, int, int]] = field(default_factory=list, init=False,
                                                     repr=False)
    # (index into the log, the inner tracker before that entry); the first is at index 0
    _checkpoints: list[tuple[int, Tracker]] = field(default_factory=list, init=False,
                                                    repr=False)
    _arrivals: int = field(default=0, init=False, repr=False)
    _forgotten: tuple[float, int, int, int] | None = field(default=None, init=False,
                                                           repr=False)

    def __post_init__(self) -> None:
        if self.checkpoint_every < 1:
            raise ValueError(f"checkpoint_every must be >= 1, got {self.checkpoint_every}")
        self._checkpoints.append((0, copy.deepcopy(self.inner)))

    # -- the fusion ---------------------------------------------------------------------
    def fuse(self, emitter: int, m: Measurement, uav_pos: FloatArray,
             sensor: MeasurementModel) -> None:
        """Fuse detection ``m`` of ``emitter`` made from ``uav_pos`` (2,), m, whenever it
        arrives: in place if it is the newest, else by re-filtering from before it.
        """
        key = (float(m.t), int(emitter), int(m.uav), self._arrivals)
        self._arrivals += 1
        entry = _Entry(key, int(emitter), m, np.array(uav_pos, dtype=float), sensor)
        idx = bisect.bisect_right(self._keys, key)
        if self._forgotten is not None and key < self._forgotten:
            raise ValueError(
                f"detection at t = {m.t} s is older than the re-filter's history "
                f"(history_s = {self.history_s} s)")
        self._log.insert(idx, entry)
        self._keys.insert(idx, key)
        if idx == len(self._log) - 1:
            self._maybe_checkpoint(idx)
            self.inner.fuse(entry.emitter, m, entry.uav_pos, sensor)
        else:
            self._refilter(idx)
        self._forget()

    def _maybe_checkpoint(self, idx: int) -> None:
        """Keep a copy of ``inner`` as the state before log entry ``idx`` when due."""
        if idx - self._checkpoints[-1][0] >= self.checkpoint_every:
            self._checkpoints.append((idx, copy.deepcopy(self.inner)))

    def _refilter(self, idx: int) -> None:
        """Roll back to the last checkpoint at or before entry ``idx`` and fuse the log's
        entries from there on again, in order.
        """
        self.n_refiltered += 1
        cps = self._checkpoints
        c = bisect.bisect_right([i for i, _ in cps], idx) - 1
        del cps[c + 1:]  # later checkpoints hold states without the late detection
        start, saved = cps[c]
        self.inner = copy.deepcopy(saved)
        for j in range(start, len(self._log)):
            if j > start:
                self._maybe_checkpoint(j)
            e = self._log[j]
            self.inner.fuse(e.emitter, e.m, e.uav_pos, e.sensor)

    def _forget(self) -> None:
        """Drop the log before the newest checkpoint that is older than ``history_s``."""
        if not np.isfinite(self.history_s) or len(self._checkpoints) < 2:
            return
        floor = self._keys[-1][0] - self.history_s
        cps = self._checkpoints
        k = 0
        while k + 1 < len(cps) and self._keys[cps[k + 1][0]][0] < floor:
            k += 1
        if k == 0:
            return
        cut = cps[k][0]
        self._forgotten = self._keys[cut - 1]
        del self._log[:cut], self._keys[:cut]
        self._checkpoints = [(i - cut, tr) for i, tr in cps[k:]]

    # -- the rest of the Tracker protocol, from the wrapped tracker ----------------------
    def __contains__(self, emitter: object) -> bool:
        return emitter in self.inner

    def initiate(self, emitter: int, t: float, z: FloatArray, R: FloatArray) -> None:
        """The wrapped tracker's initiation (in sequence only; :meth:`fuse` is the entry)."""
        self.inner.initiate(emitter, t, z, R)

    def update(self, emitter: int, t: float, z: FloatArray, R: FloatArray) -> None:
        """The wrapped tracker's update (in sequence only; :meth:`fuse` is the entry)."""
        self.inner.update(emitter, t, z, R)

    def predicted(self, emitter: int, t: float) -> tuple[FloatArray, FloatArray]:
        """State (4,) and covariance (4, 4) predicted to ``t`` (s)."""
        return self.inner.predicted(emitter, t)

    def position(self, emitter: int, t: float) -> tuple[FloatArray, FloatArray]:
        """Position (2,), m, and its covariance (2, 2), m^2, predicted to ``t`` (s)."""
        return self.inner.position(emitter, t)

    def estimate(self, emitter: int) -> tuple[float, FloatArray, FloatArray]:
        """Time (s), state (4,) and covariance (4, 4) of the latest posterior."""
        return self.inner.estimate(emitter)

    def active(self, t: float) -> list[int]:
        """Sorted ids of the tracks not stale at ``t`` (s)."""
        return self.inner.active(t)

    def ids(self) -> list[int]:
        """Sorted ids of every track."""
        return self.inner.ids()
