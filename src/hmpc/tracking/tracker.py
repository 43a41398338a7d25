"""The one-filter-per-emitter trackers: :class:`TrackerBase` and the section 4.3
:class:`KalmanTracker`, fed Cartesian fixes (:func:`fuse_fix`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from hmpc.core.arrays import FloatArray
from hmpc.tracking.store import TrackTable

if TYPE_CHECKING:
    from hmpc.core.components import FixTracker, MeasurementModel
    from hmpc.core.measurement import Measurement


@dataclass
class TrackerBase(ABC):
    """What every one-filter-per-emitter tracker of hmpc shares, behind
    :class:`hmpc.core.components.Tracker`: a :class:`TrackTable` of the kinematic 4-state
    (its prediction, initiation and staleness) and the protocol's queries.  A subclass says
    how a detection is fused (:meth:`fuse`): :class:`KalmanTracker` as a Cartesian fix (and
    it alone has the fix update of :class:`hmpc.core.components.FixTracker`),
    :class:`hmpc.tracking.ekf.EkfTracker`'s subclasses with their sensors' raw measurements.

    Attributes
    ----------
    sigma_a : float, m/s^2
        Acceleration noise of the filter model (thesis: 1 m/s^2).
    init_velocity_sigma : float, m/s
        Prior velocity standard deviation per axis of a new track (:meth:`TrackTable.initiate`).
    timeout_s : float, s
        A track not updated for longer is not active.
    init_r_scale : float
        The initiating fix's R is multiplied by this (``tracker.init_range_sigmas``; 1: as
        given, the thesis's).
    white_s : float, s
        The process-noise model (``tracker.process_noise``): 0, ``sigma_a`` held over each
        prediction (the thesis's); > 0, white noise of density ``sigma_a^2 white_s``.
    """

    sigma_a: float
    init_velocity_sigma: float
    timeout_s: float
    init_r_scale: float = 1.0
    white_s: float = 0.0
    table: TrackTable = field(init=False)

    def __post_init__(self) -> None:
        self.table = TrackTable(self.sigma_a, white_s=self.white_s)

    def __contains__(self, emitter: object) -> bool:
        return emitter in self.table

    def initiate(self, emitter: int, t: float, z: FloatArray, R: FloatArray) -> None:
        """Start ``emitter``'s track at ``t`` (s) from one position fix ``z`` (2,), m, with
        ``R`` (2, 2), m^2, times ``init_r_scale`` (single-point initiation,
        :meth:`TrackTable.initiate`): how every tracker here starts a track.
        """
        if self.init_r_scale != 1.0:
            R = R * self.init_r_scale
        self.table.initiate(emitter, t, z, R, self.init_velocity_sigma)

    @abstractmethod
    def fuse(self, emitter: int, m: Measurement, uav_pos: FloatArray,
             sensor: MeasurementModel) -> None:
        """Start or update ``emitter``'s track with detection ``m`` made from ``uav_pos``
        (2,), m, by ``sensor``.
        """

    def predicted(self, emitter: int, t: float) -> tuple[FloatArray, FloatArray]:
        """State (4,) and covariance (4, 4) predicted to ``t`` (s)."""
        return self.table.predicted(emitter, t)

    def position(self, emitter: int, t: float) -> tuple[FloatArray, FloatArray]:
        """Position (2,), m, and its covariance (2, 2), m^2, predicted to ``t`` (s)."""
        return self.table.predicted_position(emitter, t)

    def estimate(self, emitter: int) -> tuple[float, FloatArray, FloatArray]:
        """Time (s), state (4,) and covariance (4, 4) of the latest posterior (the kinematic
        marginal of an augmented track).
        """
        tr = self.table[emitter]
        if len(tr.x) == 4:
            return tr.t, tr.x, tr.P
        return tr.t, tr.x[:4], tr.P[:4, :4]

    def active(self, t: float) -> list[int]:
        """Sorted ids of the tracks updated within ``timeout_s`` before ``t``."""
        return self.table.active(t, self.timeout_s)

    def ids(self) -> list[int]:
        """Sorted ids of every track."""
        return sorted(self.table.tracks)


@dataclass
class KalmanTracker(TrackerBase):
    """The centralized tracker of section 4.3 behind
    :class:`hmpc.core.components.FixTracker`: a :class:`TrackerBase` fed Cartesian fixes,
    updated with the linear Kalman filter (:meth:`TrackTable.update`).

    The attributes are :class:`TrackerBase`'s.
    """

    def update(self, emitter: int, t: float, z: FloatArray, R: FloatArray) -> None:
        """Kalman update at ``t`` (:meth:`TrackTable.update`)."""
        self.table.update(emitter, t, z, R)

    def fuse(self, emitter: int, m: Measurement, uav_pos: FloatArray,
             sensor: MeasurementModel) -> None:
        """Start or update ``emitter``'s track with the Cartesian fix of ``m``
        (:func:`fuse_fix`).
        """
        fuse_fix(self, emitter, m, uav_pos, sensor)


def fuse_fix(tracker: FixTracker, emitter: int, m: Measurement, uav_pos: FloatArray,
             sensor: MeasurementModel) -> None:
    """Section 4.3's fusion of one detection as a Cartesian fix ``m.z`` (m).

    A new track starts from ``m.z`` with ``m.R`` (R at the measured geometry).  An existing
    track is updated with R at the *predicted* geometry, not the measured one: with a
    coarse range a short measured range would shrink R and pull the estimate toward the
    UAV at ``uav_pos`` (2,), m.  A tracker with ``expected_r`` (``tracker.fix_covariance =
    "expected"``) takes the sensor's ``expected_covariance(delta, P_pos)`` instead where the
    sensor has one: R's expectation over the predicted position.
    """
    if emitter in tracker:
        pos_pred, p_pos = tracker.position(emitter, m.t)
        delta = pos_pred - uav_pos
        expected = getattr(sensor, "expected_covariance", None)
        if getattr(tracker, "expected_r", False) and expected is not None:
            r = expected(delta, p_pos)  # tracker.fix_covariance = "expected"
        else:
            r = sensor.covariance(delta)
        tracker.update(emitter, m.t, m.z, r)
    else:
        tracker.initiate(emitter, m.t, m.z, m.R)
