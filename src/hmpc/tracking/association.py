"""Data association and track management without emitter labels (``tracker.association =
"gnn"``; not in the thesis, which assumes perfect association).

Detections carry no emitter identity here.  :class:`GnnTracker` wraps any
:class:`~hmpc.core.components.Tracker` (the section 4.3 Kalman filter by default) and keys its
tracks by new integers (1, 2, ... in creation order, not emitter ids):

* **Gating and assignment (GNN).**  The detections one UAV makes at one instant (a batch;
  with scanning radars almost always one detection) are assigned to tracks by global
  nearest neighbour: the cost of detection j and track i is the squared Mahalanobis
  distance ``d2 = nu^T S^-1 nu``, ``nu = z_j - H x_i``, ``S = H P_i H^T + R_j`` (the
  track's position predicted to the detection time, and the fix's own R); pairs with
  ``d2`` above the chi-square gate ``-2 ln(1 - P_G)`` (2 dof, ``tracker.gate_probability``)
  are not allowed, and the assignment minimising the total cost, where leaving a detection
  unassigned costs the gate, is found by :func:`scipy.optimize.linear_sum_assignment`
  (:func:`gnn_assign`).  Confirmed tracks are served first; the detections left over are
  then assigned among the tentative tracks the same way (a tentative track's huge initial
  covariance would otherwise let it steal an established track's detections).
* **Initiation.**  A detection left unassigned starts a tentative track (single-point
  initiation, :meth:`hmpc.tracking.store.TrackTable.initiate`).
* **Confirmation (M-of-N).**  Time after a track's first detection is cut into slots of
  ``tracker.confirm_slot_s`` (one radar scan period: 5 s at 72 deg/s); a slot is a hit if
  at least one detection was assigned in it.  A tentative track is confirmed as soon as M
  of its first N slots are hits, and deleted once that can no longer happen
  (:func:`m_of_n`).
* **Merging.**  A confirmed track statistically indistinguishable from an older one (the
  chi-square test of :meth:`GnnTracker.merge`) is deleted: a duplicate of an emitter
  whose detections once failed their track's gate.
* **Deletion.**  A confirmed track with no detection for ``tracker.track_timeout_s`` is
  deleted (not merely inactive, as with perfect association): a later detection starts a new
  tentative track.

Only confirmed, live tracks are :meth:`GnnTracker.active`, so the planner and the controller
act on them only.  JPDA and MHT are not implemented.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np
from scipy.optimize import linear_sum_assignment

from hmpc.core.arrays import FloatArray, IntArray
from hmpc.core.linalg import solve

if TYPE_CHECKING:
    from hmpc.core.components import FixTracker, MeasurementModel, Tracker
    from hmpc.core.measurement import Measurement


_BIG = 1e12  # cost of a forbidden pair in the augmented assignment matrix

Status = Literal["tentative", "confirmed", "deleted"]


def chi2_gate(probability: float) -> float:
    """The 2-dof chi-square quantile ``-2 ln(1 - P_G)`` of gate probability ``P_G``."""
    if not (0.0 < probability < 1.0):
        raise ValueError(f"gate probability must be in (0, 1), got {probability}")
    return -2.0 * math.log1p(-probability)


def mahalanobis2(z: FloatArray, R: FloatArray, pos: FloatArray,
                 cov: FloatArray) -> FloatArray:
    """Squared Mahalanobis distances (D, T) of fixes and predicted track positions.

    Parameters
    ----------
    z : (D, 2) float array, m
        Fixes.
    R : (D, 2, 2) float array, m^2
        Their covariances.
    pos : (T, 2) float array, m
        Tracks' predicted positions.
    cov : (T, 2, 2) float array, m^2
        Their covariances.

    Returns
    -------
    (D, T) float array
        ``nu^T (cov + R)^-1 nu`` with ``nu = z - pos``.
    """
    nu = np.asarray(z, float)[:, None, :] - np.asarray(pos, float)[None, :, :]
    s = np.asarray(R, float)[:, None] + np.asarray(cov, float)[None, :]
    sol = solve(s, nu[..., None])[..., 0]
    return np.asarray(np.sum(nu * sol, axis=-1))


def gnn_assign(cost: FloatArray, gate: float) -> IntArray:
    """Global nearest neighbour: the gated assignment of least total cost.

    Each row (detection) goes to at most one column (track) and each column takes at most
    one row; a pair with ``cost > gate`` is not allowed; an unassigned row costs ``gate``.
    Solved as a square-augmented problem ``[cost | diag(gate)]`` with
    :func:`scipy.optimize.linear_sum_assignment`.

    Parameters
    ----------
    cost : (D, T) float array
        E.g. :func:`mahalanobis2`.
    gate : float
        Largest allowed cost, and the cost of leaving a row unassigned.

    Returns
    -------
    (D,) int array
        Column of each row, -1: unassigned.
    """
    c = np.asarray(cost, float)
    n_d, n_t = c.shape
    out = np.full(n_d, -1, dtype=np.int64)
    if n_d == 0 or n_t == 0:
        return out
    aug = np.full((n_d, n_t + n_d), _BIG)
    aug[:, :n_t] = np.where(c <= gate, c, _BIG)
    aug[np.arange(n_d), n_t + np.arange(n_d)] = gate
    rows, cols = linear_sum_assignment(aug)
    for r, col in zip(rows, cols, strict=True):
        if col < n_t and c[r, col] <= gate:
            out[r] = col
    return out


def m_of_n(hits: Sequence[int], slot: int, m: int, n: int) -> Status:
    """M-of-N status of a track at slot ``slot`` (0: the slot of its first detection).

    ``hits``: the distinct slots with at least one detection (the first is 0).  Confirmed
    once ``m`` hits fall within slots ``0 .. n-1``; deleted once that is impossible (the
    hits so far in the window plus the window's slots after ``slot`` fall short of ``m``);
    else tentative.
    """
    if not (1 <= m <= n):
        raise ValueError(f"need 1 <= M <= N, got M = {m}, N = {n}")
    in_window = sum(1 for h in set(hits) if 0 <= h < n and h <= slot)
    if in_window >= m:
        return "confirmed"
    remaining = max(0, n - 1 - slot)
    return "tentative" if in_window + remaining >= m else "deleted"


@dataclass
class TrackStatus:
    """Management record of one track of :class:`GnnTracker`.

    Attributes
    ----------
    t_first : float, s
        Its first detection.
    t_last : float, s
        Its latest detection.
    hits : set of int
        Slots (of ``confirm_slot_s`` from ``t_first``) with a detection.
    status : "tentative", "confirmed" or "deleted"
    t_confirmed : float, s, or None
    """

    t_first: float
    t_last: float
    hits: set[int]
    status: Status = "tentative"
    t_confirmed: float | None = None


@dataclass
class GnnTracker:
    """GNN association, M-of-N confirmation and timeout deletion around a tracker.

    Satisfies :class:`hmpc.core.components.Tracker` (keyed by track ids) and adds
    :meth:`fuse_batch`, which :class:`hmpc.sim.mission.Mission` calls instead of the associator
    and :meth:`fuse` for a batch of one UAV's simultaneous detections.

    Attributes
    ----------
    inner : Tracker
        The filter bank the tracks live in (keyed by track id).
    gate_probability : float
        P_G of the chi-square gate.
    confirm_m, confirm_n : int
        M-of-N confirmation.
    confirm_slot_s : float, s
        Length of a confirmation slot.
    timeout_s : float, s
        A confirmed track with no detection for longer is deleted.
    predicted_r : bool
        Gate with R at the track's predicted geometry (as the update does) instead of the
        fix's own R at the measured geometry (False); see the module notes.
    merge_probability : float
        Confirmed tracks closer than this chi-square quantile are merged (:meth:`merge`).
    """

    inner: Tracker
    gate_probability: float = 0.99
    confirm_m: int = 3
    confirm_n: int = 5
    confirm_slot_s: float = 5.0
    timeout_s: float = 60.0
    predicted_r: bool = True
    merge_probability: float = 0.9
    status: dict[int, TrackStatus] = field(default_factory=dict)
    next_id: int = 1

    def __post_init__(self) -> None:
        self.gate = chi2_gate(self.gate_probability)
        self.merge_gate = chi2_gate(self.merge_probability)
        m_of_n((), 0, self.confirm_m, self.confirm_n)  # validates M, N

    # -- management ----------------------------------------------------------------------
    def _slot(self, st: TrackStatus, t: float) -> int:
        return int(math.floor((t - st.t_first) / self.confirm_slot_s))

    def manage(self, t: float) -> None:
        """Bring every track's status up to time ``t`` (s): confirm, or delete."""
        for st in self.status.values():
            if st.status == "tentative":
                new = m_of_n(sorted(st.hits), self._slot(st, t), self.confirm_m,
                             self.confirm_n)
                if new == "confirmed":
                    st.status, st.t_confirmed = "confirmed", st.t_last
                elif new == "deleted":
                    st.status = "deleted"
            elif st.status == "confirmed" and t - st.t_last > self.timeout_s:
                st.status = "deleted"

    def merge(self, t: float) -> list[int]:
        """Delete confirmed tracks that duplicate an older confirmed track at ``t`` (s).

        Two tracks i, j duplicate each other when ``d^T (P_i + P_j)^-1 d`` of their
        predicted positions is below the chi-square quantile of ``merge_probability`` (the
        test of a common target, ignoring the tracks' cross-correlation); the younger one
        (larger id) is deleted.  Returns the deleted ids.
        """
        conf = [k for k in self.live() if self.is_confirmed(k)]
        if len(conf) < 2:
            return []
        preds = [self.inner.position(k, t) for k in conf]
        pos = np.array([p for p, _ in preds])
        cov = np.array([c for _, c in preds])
        d2 = mahalanobis2(pos, cov, pos, cov)
        gone: list[int] = []
        for b in range(len(conf)):
            for a in range(b):
                if conf[a] not in gone and d2[b, a] < self.merge_gate:
                    self.status[conf[b]].status = "deleted"
                    gone.append(conf[b])
                    break
        return gone

    def _hit(self, k: int, t: float) -> None:
        st = self.status[k]
        st.t_last = t
        st.hits.add(self._slot(st, t))
        if st.status == "tentative" and m_of_n(
                sorted(st.hits), self._slot(st, t), self.confirm_m,
                self.confirm_n) == "confirmed":
            st.status, st.t_confirmed = "confirmed", t

    def live(self) -> list[int]:
        """Sorted ids of the tracks not deleted (tentative and confirmed)."""
        return sorted(k for k, st in self.status.items() if st.status != "deleted")

    def is_confirmed(self, k: int) -> bool:
        """Whether track ``k`` is confirmed (and not deleted)."""
        return self.status[k].status == "confirmed"

    # -- association ---------------------------------------------------------------------
    def fuse_batch(self, batch: Sequence[Measurement], uav_pos: FloatArray,
                   sensor: MeasurementModel) -> list[int]:
        """Associate and fuse one UAV's detections made at one time from ``uav_pos`` (2,),
        m; the track id each updated or started, in batch order.
        """
        if not batch:
            return []
        t = batch[0].t
        self.manage(t)
        self.merge(t)
        z = np.array([m.z for m in batch])
        R = np.array([m.R for m in batch])
        out = np.full(len(batch), -1, dtype=np.int64)
        live = self.live()
        for group in ([k for k in live if self.is_confirmed(k)],
                      [k for k in live if not self.is_confirmed(k)]):
            left = np.nonzero(out < 0)[0]
            if not group or not len(left):
                continue
            preds = [self.inner.position(k, t) for k in group]
            pos = np.array([p for p, _ in preds])
            cov = np.array([c for _, c in preds])
            if self.predicted_r:
                # R at each track's predicted geometry, as the update uses it
                # (hmpc.tracking.tracker.fuse_fix): the same for every detection of the batch
                cov = cov + sensor.covariance(pos - np.asarray(uav_pos, float))
                rl = np.zeros((len(left), 2, 2))
            else:
                rl = R[left]
            col = gnn_assign(mahalanobis2(z[left], rl, pos, cov), self.gate)
            for j, c in zip(left, col, strict=True):
                if c >= 0:
                    out[j] = group[c]
        keys: list[int] = []
        for jj, m in enumerate(batch):
            k = int(out[jj])
            if k < 0:
                k = self.next_id
                self.next_id += 1
                self.status[k] = TrackStatus(t_first=m.t, t_last=m.t, hits={0})
                self.inner.fuse(k, m, uav_pos, sensor)
                self._hit(k, m.t)
            else:
                self.inner.fuse(k, m, uav_pos, sensor)
                self._hit(k, m.t)
            keys.append(k)
        return keys

    # -- the Tracker protocol ------------------------------------------------------------
    def __contains__(self, k: object) -> bool:
        st = self.status.get(k)  # type: ignore[call-overload]
        return st is not None and st.status != "deleted"

    def initiate(self, k: int, t: float, z: FloatArray, R: FloatArray) -> None:
        """Start track ``k`` (tentative) from one fix (``inner`` must be a
        :class:`~hmpc.core.components.FixTracker`).
        """
        inner = self._fix_inner()
        self.status[k] = TrackStatus(t_first=t, t_last=t, hits={0})
        self.next_id = max(self.next_id, k + 1)
        inner.initiate(k, t, z, R)

    def update(self, k: int, t: float, z: FloatArray, R: FloatArray) -> None:
        """Update track ``k`` with one fix (counts as a hit; ``inner`` must be a
        :class:`~hmpc.core.components.FixTracker`).
        """
        self._fix_inner().update(k, t, z, R)
        self._hit(k, t)

    def _fix_inner(self) -> FixTracker:
        """``inner`` as a :class:`~hmpc.core.components.FixTracker`, else TypeError: fixes
        pass through only to a tracker that takes them.
        """
        from hmpc.core.components import FixTracker

        if not isinstance(self.inner, FixTracker):
            raise TypeError(f"{type(self.inner).__name__} takes no Cartesian fixes: use fuse()")
        return self.inner

    def fuse(self, k: int, m: Measurement, uav_pos: FloatArray,
             sensor: MeasurementModel) -> None:
        """Fuse ``m`` into track ``k`` (started if new) without association."""
        if k not in self.status:
            self.status[k] = TrackStatus(t_first=m.t, t_last=m.t, hits=set())
            self.next_id = max(self.next_id, k + 1)
        self.inner.fuse(k, m, uav_pos, sensor)
        self._hit(k, m.t)

    def predicted(self, k: int, t: float) -> tuple[FloatArray, FloatArray]:
        """State (4,) and covariance (4, 4) of track ``k`` predicted to ``t`` (s)."""
        return self.inner.predicted(k, t)

    def position(self, k: int, t: float) -> tuple[FloatArray, FloatArray]:
        """Position (2,), m, and covariance (2, 2), m^2, of track ``k`` at ``t`` (s)."""
        return self.inner.position(k, t)

    def estimate(self, k: int) -> tuple[float, FloatArray, FloatArray]:
        """Latest posterior of track ``k``: time (s), state (4,), covariance (4, 4)."""
        return self.inner.estimate(k)

    def active(self, t: float) -> list[int]:
        """Sorted ids of the confirmed tracks at ``t`` (s) (what the planner and controller
        see); deletions and confirmations are brought up to ``t`` first.
        """
        self.manage(t)
        return sorted(k for k, st in self.status.items() if st.status == "confirmed")

    def ids(self) -> list[int]:
        """Sorted ids of the live (tentative and confirmed) tracks."""
        return self.live()
