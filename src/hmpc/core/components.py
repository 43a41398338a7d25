"""The parts of the hierarchical loop, each behind a small Protocol.

The event loop (:mod:`hmpc.sim.simulation`) and the online controller (:mod:`hmpc.sim.online`)
receive these parts, built by :func:`hmpc.sim.assembly.assemble` from a Scenario; neither
constructs a part nor asks which kind it has.  A user's own controller, tracker or sensor
plugs in by satisfying the Protocol (``dataclasses.replace(parts, controller=mine)``).

Ids: outside array internals, UAVs and emitters are named by their scenario ids.  Arrays
over UAVs are in the scenario's UAV order; arrays over targets are in the order of
:attr:`Context.track_ids`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, cast, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from hmpc.core.arrays import FloatArray, IntArray

if TYPE_CHECKING:
    from hmpc.control.breakdown import Choice
    from hmpc.control.one_step import TargetPrediction
    from hmpc.core.geometry import Zones
    from hmpc.core.measurement import Measurement
    from hmpc.planning.planner import Plan
    from hmpc.world.dynamics import ControlOptions, MotionFn, UavState


__all__ = [
    "Associator", "BatchFusion", "BatchPositions", "ClosedFormInformation", "Command",
    "Confirmation", "Context", "Controller", "DeferredSamples", "Detection", "Dynamics",
    "FixTracker", "JointEmission", "MeasurementModel", "PerfectAssociator", "Planner",
    "TickSchedule", "Tracker", "TrackerCapabilities", "closed_form", "offers",
]


@dataclass(frozen=True)
class Command:
    """What a controller decides for every UAV at one tick.

    Attributes
    ----------
    heading : (U,) float array, rad
        Commanded heading (fixed-wing: the current heading; the turn is ``accel``).
    speed : (U,) float array, m/s
        Commanded speed (0: stopped).
    accel : (U,) float array, m/s^2, or None
        Commanded transverse acceleration (fixed-wing); None for the idealized UAV.
    choice : (U,) int array
        Index of the chosen control option; -1: an emergency stop (no admissible option).
    safe : (U,) bool array, or None
        Whether the chosen option passed the controller's no-fly-zone check (fixed-wing:
        Algorithm 5.1's look-ahead); False: none did and the option is a fallback
        (:mod:`hmpc.control.status`, ``no_safe_continuation``).  None: the controller
        does not say (the idealized controller's fallback is ``choice = -1``).
    """

    heading: FloatArray
    speed: FloatArray
    accel: FloatArray | None
    choice: IntArray
    safe: NDArray[np.bool_] | None = None


@dataclass(frozen=True)
class TickSchedule:
    """When a controller runs.

    Attributes
    ----------
    interval_s : float, s
        Chapter 4: the longest time between ticks; chapter 5: the update interval T.
    on_detection : bool
        Also tick at every measurement (thesis section 4.5).
    fixed_grid : bool
        True: ticks at k * interval_s only (chapter 5); False: at most interval_s after
        the previous tick.
    """

    interval_s: float
    on_detection: bool
    fixed_grid: bool


@dataclass(frozen=True)
class Context:
    """What a controller knows at a tick besides the UAV states.

    Attributes
    ----------
    t : float, s
    track_ids : tuple of int
        Emitter ids of the active tracks (sorted); the J rows of ``targets``.
    targets : TargetPrediction
        The active tracks predicted to ``t + controller.horizon_s``.
    assignment : (U,) int array
        Row of ``targets`` assigned to each UAV by the planner, -1 if none.
    legs : (U, 2, 2) float array, m
        Each UAV's current planner leg (NaN where unassigned).
    """

    t: float
    track_ids: tuple[int, ...]
    targets: TargetPrediction
    assignment: IntArray
    legs: FloatArray


@runtime_checkable
class MeasurementModel(Protocol):
    """A sensor: simulated detections, their covariance R and their Fisher information."""

    @property
    def detection_range(self) -> float:
        """Largest detection range, m."""
        ...

    def measure(self, t: float, uav: int, emitter: int, uav_pos: FloatArray,
                emitter_pos: FloatArray, rng: np.random.Generator) -> Measurement:
        """A simulated detection of ``emitter`` (id) at ``emitter_pos`` from ``uav`` (id)."""
        ...

    def covariance(self, delta: FloatArray) -> FloatArray:
        """R (..., 2, 2), m^2, at the geometry emitter - sensor (..., 2), m."""
        ...

    def information(self, delta: FloatArray) -> FloatArray:
        """R^-1 (..., 2, 2), 1/m^2 (what C_E adds per expected measurement)."""
        ...


@runtime_checkable
class Tracker(Protocol):
    """One filter per emitter, keyed by emitter id: what the mission asks of a tracker
    (every detection through :meth:`fuse`, then the queries).
    """

    def __contains__(self, emitter: object) -> bool:
        """Whether ``emitter`` has a track."""
        ...

    def fuse(self, emitter: int, m: Measurement, uav_pos: FloatArray,
             sensor: MeasurementModel) -> None:
        """Start or update ``emitter``'s track with detection ``m`` made from ``uav_pos``
        (2,), m, by ``sensor``: what the mission calls for every associated detection.

        A Cartesian-fix tracker uses ``m.z`` (:func:`hmpc.tracking.tracker.fuse_fix`); a bearing
        filter uses ``m.bearing`` (:class:`hmpc.sensors.bearing.filter.BearingEkfTracker`).

        **Where to evaluate R.** The ES fix's covariance grows with the range (its range
        sigma is a fraction of the range, its cross-range sigma is range times the bearing
        sigma), and the range is the unknown.  Evaluate R at the *predicted* geometry
        (``sensor.covariance(x_pred - uav_pos)``, once a track exists), as ``fuse_fix``
        does, not at the measured range ``m.range``: a fix whose range came out short
        carries an R too small by the square of that error and pulls the track towards
        itself.  Measured on thesis-4.6.1's ``detections.parquet`` (issue 32): a Stone Soup
        1.9.1 EKF with R at the measured range ended 4,713 m off; with R at the
        predicted range, 187 m; hmpc's filter, 256 m.  A plug-in tracker
        (:class:`hmpc.interop.stonesoup.StoneSoupTracker`) follows the same rule.
        """
        ...

    def predicted(self, emitter: int, t: float) -> tuple[FloatArray, FloatArray]:
        """State [x, x', y, y'] (4,) and covariance (4, 4) predicted to ``t``; no change."""
        ...

    def position(self, emitter: int, t: float) -> tuple[FloatArray, FloatArray]:
        """Position (2,), m, and its covariance (2, 2), m^2, predicted to ``t``."""
        ...

    def estimate(self, emitter: int) -> tuple[float, FloatArray, FloatArray]:
        """The latest posterior: its time (s), state (4,) and covariance (4, 4)."""
        ...

    def active(self, t: float) -> list[int]:
        """Sorted ids of the tracks not stale at ``t``."""
        ...

    def ids(self) -> list[int]:
        """Sorted ids of every track."""
        ...


@runtime_checkable
class FixTracker(Tracker, Protocol):
    """A :class:`Tracker` that also takes Cartesian position fixes directly (the section 4.3
    Kalman filter, the IMM): :func:`hmpc.tracking.tracker.fuse_fix` and
    :class:`hmpc.tracking.association.GnnTracker`'s ``initiate``/``update`` need one.
    """

    def initiate(self, emitter: int, t: float, z: FloatArray, R: FloatArray) -> None:
        """Start the track of ``emitter`` from one position fix z (2,), m, R (2, 2), m^2."""
        ...

    def update(self, emitter: int, t: float, z: FloatArray, R: FloatArray) -> None:
        """Predict the track to ``t`` (s) and update it with the fix."""
        ...


class Planner(Protocol):
    """The upper level (section 4.4): shortest paths and the assignment of UAV pairs."""

    def __call__(self, t: float, uavs: FloatArray, targets: FloatArray, zones: Zones,
                 /) -> Plan:
        """A plan for UAVs at ``uavs`` (U, 2) and target estimates ``targets`` (J, 2), m."""
        ...


class Dynamics(Protocol):
    """A UAV model: its control options, how it moves, and how a command is applied."""

    @property
    def name(self) -> str:
        """Model name ("idealized", "fixed-wing", ...)."""
        ...

    @property
    def cruise_speed(self) -> FloatArray:
        """(U,) pre-set speed of each UAV, m/s."""
        ...

    def options(self, state: UavState) -> ControlOptions:
        """All control options of every UAV."""
        ...

    def advance(self, state: UavState, dt: float) -> UavState:
        """The state ``dt`` seconds later under the applied control."""
        ...

    def motion(self, state: UavState, t0: float) -> MotionFn:
        """Position and velocity at times ``t`` (shape (..., U)) from ``t0``, until the next
        command.
        """
        ...

    def apply(self, state: UavState, command: Command) -> UavState:
        """The state with ``command`` applied (it takes effect at once)."""
        ...


@runtime_checkable
class Controller(Protocol):
    """The lower level: one command per UAV at each tick, ``decide(state, context)``.

    Attributes
    ----------
    horizon_s : float, s
        The tracks are predicted to ``t + horizon_s`` for :attr:`Context.targets`.
    schedule : TickSchedule
        When it runs.
    guided : bool
        Whether it follows a planner (hierarchical) or not (myopic).
    """

    @property
    def horizon_s(self) -> float:
        """Prediction time of the targets, s."""
        ...

    @property
    def schedule(self) -> TickSchedule:
        """When it runs."""
        ...

    @property
    def guided(self) -> bool:
        """Whether it follows a planner."""
        ...

    def decide(self, state: UavState, context: Context) -> Command:
        """The command of every UAV."""
        ...


@runtime_checkable
class ExplainedController(Protocol):
    """A controller that can say why it chose (``commands.parquet``, issue 32).

    ``chosen(state, context, command)`` keeps, at a tick, what the cost terms of the
    options taken need (a :class:`hmpc.control.breakdown.Choice`); ``explain(choices)``
    evaluates the terms C_E, C_d, C_v, C_R of many ticks at once ((T, U) float arrays,
    NaN where no option was chosen) and where the idle rule applied ((T, U) bool).
    """

    def chosen(self, state: UavState, context: Context, command: Command) -> Choice:
        """What the cost terms of ``command``'s options need."""
        ...

    def explain(self, choices: Sequence[Choice]
                ) -> tuple[dict[str, FloatArray], NDArray[np.bool_]]:
        """The cost terms and idle flags of every tick's choice, (T, U)."""
        ...


class Detection(Protocol):
    """What an associator needs from a detection: at least its (true) emitter label."""

    @property
    def emitter(self) -> int:
        """Id of the emitter that caused the detection (truth, known in simulation)."""
        ...


class Associator(Protocol):
    """Data association: which emitter's track a detection belongs to (None: no track)."""

    def associate(self, detection: Detection) -> int | None:
        """Emitter id of the track that ``detection`` updates, or None to discard it."""
        ...


@dataclass(frozen=True)
class PerfectAssociator:
    """Perfect data association, as assumed in thesis section 4.3: the true emitter label."""

    def associate(self, detection: Detection) -> int | None:
        """Return ``detection.emitter``."""
        return int(detection.emitter)


# -- optional capabilities ---------------------------------------------------------------
# A part may offer more than its Protocol.  Each extra is a small Protocol of its own,
# resolved once where the part is put to use (:class:`TrackerCapabilities`, the
# controller's sensor), never probed in the loop.

@runtime_checkable
class BatchFusion(Protocol):
    """A tracker that associates unlabelled detections itself: one UAV's detections at one
    time are assigned jointly (:class:`hmpc.tracking.association.GnnTracker`).
    """

    def fuse_batch(self, batch: Sequence[Measurement], uav_pos: FloatArray,
                   sensor: MeasurementModel) -> list[int | None]:
        """Each detection's track id (None: discarded)."""
        ...


@runtime_checkable
class Confirmation(Protocol):
    """A tracker whose tracks are tentative until confirmed (M-of-N)."""

    def is_confirmed(self, k: int) -> bool:
        """Whether track ``k`` is confirmed."""
        ...


@runtime_checkable
class BatchPositions(Protocol):
    """A tracker that predicts several tracks' positions in one call (compiled)."""

    def positions(self, ids: Sequence[int], t: float) -> tuple[FloatArray, FloatArray]:
        """Positions (J, 2), m, and covariances (J, 2, 2), m^2, of ``ids`` at ``t``."""
        ...


@runtime_checkable
class DeferredSamples(Protocol):
    """A tracker whose recorded track samples can be predicted in one pass at the end."""

    def posteriors(self) -> list[tuple[int, float, FloatArray, FloatArray]]:
        """Every posterior so far: (track id, time s, state (4,), covariance (4, 4))."""
        ...

    def predict_many(self, dt: FloatArray, x: FloatArray, P: FloatArray
                     ) -> tuple[FloatArray, FloatArray]:
        """States x (N, 4) and covariances P (N, 4, 4) predicted over ``dt`` (N,), s."""
        ...


@runtime_checkable
class JointEmission(Protocol):
    """A sensor whose measurement spans UAVs: one emission received by several at once
    (:class:`hmpc.sensors.tdoa.model.TdoaSensor`, the time differences of arrival).
    """

    def emission_information(self, delta: FloatArray, receiving: NDArray[np.bool_]
                             ) -> FloatArray:
        """Fisher information (..., 2, 2), 1/m^2, of one emission at offsets ``delta``
        (..., U, 2), m, received by the UAVs where ``receiving`` (..., U).
        """
        ...


@dataclass(frozen=True)
class TrackerCapabilities:
    """What a tracker offers beyond :class:`Tracker`, resolved once (:meth:`of`); each
    field is the tracker itself, typed as that capability, or None.
    """

    batch_fusion: BatchFusion | None
    confirmation: Confirmation | None
    batch_positions: BatchPositions | None
    deferred_samples: DeferredSamples | None

    @classmethod
    def of(cls, tracker: Tracker) -> TrackerCapabilities:
        """The capabilities ``tracker`` declares by its methods."""
        return cls(
            batch_fusion=tracker if isinstance(tracker, BatchFusion) else None,
            confirmation=tracker if isinstance(tracker, Confirmation) else None,
            batch_positions=tracker if isinstance(tracker, BatchPositions) else None,
            deferred_samples=tracker if isinstance(tracker, DeferredSamples) else None,
        )


@runtime_checkable
class ClosedFormInformation(Protocol):
    """A sensor whose R and Fisher information are section 4.3's closed form in
    ``bearing_sigma`` (rad) and ``range_sigma_frac``: the controller may then evaluate C_E
    in one fused pass (:meth:`information_entries`) or in its compiled kernels (the ES
    sensor, :class:`hmpc.sensors.es.model.SensorModel`).  ``closed_form`` is False where a
    subclass changed the information (the fused and compiled paths are then not its own).
    """

    @property
    def detection_range(self) -> float:
        """Largest detection range, m."""
        ...

    @property
    def bearing_sigma(self) -> float:
        """1-sigma bearing error, rad."""
        ...

    @property
    def range_sigma_frac(self) -> float:
        """1-sigma range error as a fraction of the range."""
        ...

    @property
    def closed_form(self) -> bool:
        """Whether :meth:`information` is the closed form of these parameters."""
        ...

    def information(self, delta: FloatArray) -> FloatArray:
        """R^-1 (..., 2, 2), 1/m^2, at the geometry emitter - sensor (..., 2), m."""
        ...

    def information_entries(self, dx: FloatArray, dy: FloatArray,
                            out: tuple[FloatArray, FloatArray, FloatArray] | None = None
                            ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The entries ``(xx, yy, xy)`` of :meth:`information` (1/m^2) at offsets
        ``(dx, dy)`` (m), the same arithmetic, optionally into ``out``.
        """
        ...


_OFFERS: dict[tuple[type, type], bool] = {}


def offers(part: object, capability: type) -> bool:
    """Whether ``part`` offers the runtime-checkable Protocol ``capability``, checked once
    per class of part: a Protocol check looks up every member (microseconds), and the
    controller asks at every tick.  The members are the class's (methods, properties,
    dataclass fields), so one instance answers for its class.
    """
    key = (type(part), capability)
    known = _OFFERS.get(key)
    if known is None:
        known = _OFFERS[key] = isinstance(part, capability)
    return known


def closed_form(sensor: MeasurementModel) -> ClosedFormInformation | None:
    """``sensor`` as a :class:`ClosedFormInformation` where it is one, else None."""
    if offers(sensor, ClosedFormInformation):
        es = cast(ClosedFormInformation, sensor)
        if es.closed_form:
            return es
    return None
