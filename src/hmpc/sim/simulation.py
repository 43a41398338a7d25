"""The event loop: truth, asynchronous ES detections, and the mission's decisions.

Events, in time order: an ES detection (a radar's main beam sweeping over a UAV within
range, found analytically by :func:`hmpc.world.emitters.next_crossings` for the current UAV
motion; or a comms emitter's burst instant with the UAV in range,
:func:`hmpc.world.bursts.next_detections`), a recorder sample, a controller tick, the end.
Between events nothing changes course, so the loop jumps from event to event and never
steps finely.

Order of work at one time: detections (tracker updates), then the recorder sample, then,
at a controller tick, the planner (when due) and the controller, whose command takes effect
immediately and is recorded.  With ``[delays]`` (:mod:`hmpc.world.delays`) two more events: a
detection's arrival at the fusion centre (it is fused then, :mod:`hmpc.tracking.oosm` placing a late
one; a detection itself is only recorded and sent), and a pending command taking effect
(first of all at its time); the controller then decides for the state predicted to the
time its command takes effect.  Without delays neither event exists.  When the controller
ticks is its own :class:`~hmpc.core.components.TickSchedule` (chapter 4: at every measurement
and at least every ``controller.max_interval_s``; chapter 5: every T).

The loop receives its parts (:func:`hmpc.sim.assembly.assemble`, :mod:`hmpc.sim.truth`); it builds
none and asks no part what kind it is.  Randomness: :mod:`hmpc.sim.truth`.
"""

from __future__ import annotations

import heapq
import time as _time
from collections.abc import Callable, Iterator
from typing import Any, cast

import numpy as np

from hmpc.config.scenario import Scenario
from hmpc.control import status
from hmpc.core.arrays import FloatArray
from hmpc.core.components import Command, ExplainedController, offers
from hmpc.core.geometry import contains
from hmpc.core.measurement import Measurement
from hmpc.io.recorder import Recorder
from hmpc.sensors.registry import kind
from hmpc.sim import online
from hmpc.sim.assembly import Components, assemble, user_parts
from hmpc.sim.mission import Mission
from hmpc.sim.platforms import Platforms
from hmpc.sim.result import RunResult
from hmpc.sim.truth import (
    STREAM_BEAM_PHASE,
    STREAM_EMITTER_MOTION,
    STREAM_MEASUREMENT,
    STREAM_PLATFORMS,
    Truth,
    build_truth,
    stream,
)
from hmpc.world.delays import predicted_state
from hmpc.world.dynamics import MotionFn, UavState

ProgressFn = Callable[[float], None]

__all__ = [
    "STREAM_BEAM_PHASE", "STREAM_EMITTER_MOTION", "STREAM_MEASUREMENT", "RunResult",
    "simulate", "stream",
]


class _Run:
    """Mutable state of one run; :func:`simulate` is the public entry point."""

    def __init__(self, scn: Scenario, parts: Components, truth: Truth,
                 log: list[dict[str, Any]] | None = None) -> None:
        self.scn = scn
        self.parts = parts
        self.truth = truth
        self.mission = Mission(parts)
        self.dyn = parts.dynamics
        self.sensor = parts.sensor
        self.t = 0.0
        # closed-form positions (numerics.uav_positions): the state at the last motion
        # change and its time (the anchor), its motion, and the positions last evaluated
        self.closed_form = parts.closed_form_positions
        self._motion: MotionFn | None = None
        self._pos_at: tuple[float, FloatArray] | None = None
        self._one_at: tuple[float, int, FloatArray] | None = None
        self._state_t = self._anchor_t = 0.0
        self._state = self._anchor = parts.initial_state
        zones = parts.zones
        # a tracker whose predictions can wait for the end (numerics.kernels): the
        # recorder's track samples are then predicted in one pass (Recorder.finish)
        deferred = self.mission.capabilities.deferred_samples
        self._posteriors = None if deferred is None else deferred.posteriors
        # the payload entries the sensor kind reports: recorded and logged
        self.fields = kind(scn.sensor.model).fields
        self.rec = Recorder(parts.uav_ids, truth.emitter_ids,
                            zone_test=lambda p: contains(zones, p),
                            emitter_truth=truth.positions_over,
                            track_predict=None if deferred is None else deferred.predict_many,
                            payload_columns=self.fields)
        self.log = log
        self._logged_t = -np.inf
        self._crossings: tuple[FloatArray, FloatArray] | None = None
        # incremental crossings: each pair's crossing after its pending one (NaN: unknown)
        self._follow: tuple[FloatArray, FloatArray] | None = None
        # delays (hmpc.world.delays): detections in transit, a heap of (arrival time, number,
        # detection, UAV position at detection); commands pending, (effect time, command)
        self.command_delay = 0.0 if scn.delays is None else scn.delays.command_s
        self._transit: list[tuple[float, int, Measurement, FloatArray]] = []
        self._pending: list[tuple[float, Command]] = []
        #: status codes of the command in effect (hmpc.control.status; None: all ok)
        self._status: np.ndarray | None = None
        self._sent = 0
        #: a command to take effect instead of the controller's at the tick under way
        #: (:meth:`tick_steps`; ``hmpc.env``)
        self.chosen: Command | None = None
        #: the controller, where it can explain its choices and the scenario records the
        #: commands (``commands.parquet``; :mod:`hmpc.control.breakdown`); any other
        #: controller's commands are recorded with NaN cost terms
        controller = self.mission.controller
        self._explain: ExplainedController | None = (
            cast(ExplainedController, controller)
            if scn.record_commands and offers(controller, ExplainedController) else None)
        if self._explain is not None:
            self.rec.explain = self._explain.explain
        #: a mixed team's platform groups (``scn.mixed``; hmpc.sim.platforms), or None
        self.platforms = (None if scn.mixed is None else
                          Platforms(scn, parts.zones, stream(scn.seed, STREAM_PLATFORMS)))

    # -- UAV state ------------------------------------------------------------------------
    @property
    def state(self) -> UavState:
        """The UAVs' state at the current time ``self.t``.

        Reference: the state the loop advanced to this time.  Closed-form positions
        (``Components.closed_form_positions``): evaluated from the anchor (the state at the
        last motion change) for the elapsed time, once per time, only when asked for.
        """
        if self._state_t != self.t:
            self._state = self.dyn.advance(self._anchor, self.t - self._anchor_t)
            self._state_t = self.t
        return self._state

    @state.setter
    def state(self, value: UavState) -> None:
        """A new state at ``self.t``: for closed-form positions, the new anchor."""
        self._state = self._anchor = value
        self._state_t = self._anchor_t = self.t
        self._motion = None
        self._pos_at = self._one_at = None

    def motion(self) -> MotionFn:
        """The UAVs' motion from the current state (reference) or from the anchor."""
        if not self.closed_form:
            return self.dyn.motion(self.state, self.t)
        if self._motion is None:
            self._motion = self.dyn.motion(self._anchor, self._anchor_t)
        return self._motion

    def uav_pos(self, i: int) -> FloatArray:
        """UAV index ``i``'s position (2,) at ``self.t``, m: from the state (reference), or
        from the anchor's motion without evaluating the whole state (closed-form), that
        UAV's alone where ``Components.uav_position`` is given.
        """
        if not self.closed_form or self._state_t == self.t:
            return self.state.pos[i]
        if self.parts.uav_position is not None:  # that UAV only (numerics.kernels)
            one = self._one_at
            if one is None or one[0] != self.t or one[1] != i:
                one = self._one_at = (self.t, i, self.parts.uav_position(self.motion(), i,
                                                                         self.t))
            return one[2]
        if self._pos_at is None or self._pos_at[0] != self.t:
            self._pos_at = (self.t, self.motion()(np.array(self.t))[0])
        return self._pos_at[1][i]

    # -- events ---------------------------------------------------------------------------
    def next_detection(self, t: float) -> tuple[float, FloatArray]:
        """Time of the next in-range detection and the (E, U) crossing times (inf: none).

        The crossings hold until the UAVs' motion changes (a controller tick clears them)
        or one of them is passed (detected, or found out of range or off); only then are
        they solved again: every pair (the reference), or with
        ``Components.incremental_crossings`` only the passed ones (:meth:`_incremental`).
        """
        if self._crossings is None:
            tc, valid = self.truth.crossings(t, self.motion(), self.sensor.detection_range)
            # incremental: this loop's own copies, changed in place (_incremental)
            self._crossings = ((tc.copy(), valid.copy()) if self.parts.incremental_crossings
                               else (tc, valid))
            self._follow = None
        elif (self._crossings[0] <= t).any():
            if self.parts.incremental_crossings:
                self._crossings = self._incremental(t)
            else:
                self._crossings = self.truth.crossings(t, self.motion(),
                                                       self.sensor.detection_range)
        valid = self._crossings[1]
        return float(valid.min()), valid

    def _incremental(self, t: float) -> tuple[FloatArray, FloatArray]:
        """The crossings after ``t``, solving again only the pairs whose crossing passed.

        A passed pair takes its following crossing if one is known and still ahead
        (``self._follow``, found with the same motion); the pairs left, and those with no
        crossing (inf), are solved from ``t`` with the current motion, in one solver call
        that also finds the following crossing of every other pair (search from its own
        pending crossing).  All (E, U), s; valid until the motion changes.
        """
        assert self._crossings is not None
        tc, valid = self._crossings
        passed = tc <= t
        if self._follow is not None:
            f_tc, f_valid = self._follow
            use = np.nonzero(passed & (f_tc > t))
            if len(use[0]):
                # in place, only the passed pairs (the arrays are this loop's own)
                tc[use] = f_tc[use]
                valid[use] = f_valid[use]
                f_tc[use] = np.nan
                passed[use] = False
        if not passed.any():
            return tc, valid
        redo = passed | np.isinf(tc)
        t_from = np.where(redo, t, tc)
        new_tc, new_valid = self.truth.crossings(t_from, self.motion(),
                                                 self.sensor.detection_range)
        self._follow = (np.where(redo, np.nan, new_tc), new_valid)
        return np.where(redo, new_tc, tc), np.where(redo, new_valid, valid)

    def detect(self, t: float, tc: FloatArray) -> bool:
        """Measure and fuse every (emitter, UAV) pair whose crossing is at ``t`` (each kept
        with probability P_d); whether any was detected.
        """
        if self.mission.associating:
            batches: dict[int, list[Measurement]] = {}
            for k, i in zip(*np.nonzero(tc == t), strict=True):
                m = self.truth.measure(t, int(i), int(k), self.uav_pos(int(i)), self.sensor)
                if self.truth.detected(int(i), int(k)):
                    batches.setdefault(int(i), []).append(m)
            for i, batch in sorted(batches.items()):
                self.fuse_batch(t, i, batch)
            return bool(batches)
        n = 0
        for k, i in zip(*np.nonzero(tc == t), strict=True):
            m = self.truth.measure(t, int(i), int(k), self.uav_pos(int(i)), self.sensor)
            if not self.truth.detected(int(i), int(k)):
                continue
            if self.platforms is not None and self.platforms.masks(
                    t, int(k), self.uav_pos(int(i)), self.truth.positions_at(t)[int(k)]):
                continue  # a radiating jammer lined up with the threat (hmpc.world.threat)
            pos = self.uav_pos(int(i))
            self.rec.detection(t, m.uav, m.emitter, m.bearing, m.range, m.z, pos, m.payload)
            if self.truth.delay_rng is not None:
                self.send(m, int(i), int(k))
                continue
            n += 1
            if self.log is not None:
                self._log_uavs(t)
                self.log.append(online.detection_message(m, self.fields))
            key = self.mission.detection(m, pos)
            if key is not None:
                _, x, p = self.mission.tracker.estimate(key)
                self.rec.track(t, key, x, p, update=True)
        return n > 0

    def send(self, m: Measurement, i: int, k: int) -> None:
        """Put UAV index ``i``'s detection ``m`` of emitter index ``k`` in transit to the
        fusion centre, with its latency (:meth:`hmpc.sim.truth.Truth.latency`).
        """
        t_arrive = m.t + self.truth.latency(i, k)
        heapq.heappush(self._transit, (t_arrive, self._sent, m, self.uav_pos(i).copy()))
        self._sent += 1

    def arrive(self, t: float) -> bool:
        """Fuse every detection in transit that has arrived by ``t`` (in arrival order;
        the tracker places a late one, :mod:`hmpc.tracking.oosm`); whether any arrived.
        """
        n = 0
        while self._transit and self._transit[0][0] <= t:
            _, _, m, pos = heapq.heappop(self._transit)
            n += 1
            if self.log is not None:
                self._log_uavs(t)
                self.log.append(online.detection_message(m, self.fields))
            key = self.mission.detection(m, pos)
            if key is not None:
                t_post, x, p = self.mission.tracker.estimate(key)
                self.rec.track(t_post, key, x, p, update=True)
        return n > 0

    def apply_due(self, t: float) -> None:
        """Apply the pending commands due by ``t`` (command latency)."""
        while self._pending and self._pending[0][0] <= t:
            _, command = self._pending.pop(0)
            self._crossings = None  # the motion changes
            self.state = self.dyn.apply(self.state, command)
            self._status = _status_of(command)

    def fuse_batch(self, t: float, i: int, batch: list[Measurement]) -> None:
        """Record, log and fuse UAV index ``i``'s detections at ``t`` as one batch."""
        pos = self.uav_pos(i)
        for m in batch:
            self.rec.detection(t, m.uav, m.emitter, m.bearing, m.range, m.z, pos, m.payload)
            if self.log is not None:
                self._log_uavs(t)
                self.log.append(online.detection_message(m, self.fields))
        keys = self.mission.detections(batch, pos)
        tracker = self.mission.tracker
        confirmation = self.mission.capabilities.confirmation
        confirmed = None if confirmation is None else confirmation.is_confirmed
        for key in dict.fromkeys(k for k in keys if k is not None):
            _, x, p = tracker.estimate(key)
            self.rec.track(t, key, x, p, update=True,
                           confirmed=None if confirmed is None else bool(confirmed(key)))

    def false_alarm(self, k: int) -> None:
        """False alarm number ``k`` (its time is now): measured, recorded, fused."""
        assert self.truth.false_alarms is not None
        i = int(self.truth.false_alarms.uav[k])
        m = self.truth.measure_false_alarm(k, self.uav_pos(i), self.sensor)
        self.fuse_batch(self.t, i, [m])

    def sample(self, t: float) -> None:
        """Recorder sample of UAVs, emitter truth and track predictions at ``t``."""
        s = self.state
        self.rec.sample(t, s.pos, s.vel, s.heading, self.mission.assigned_ids(), None, None,
                        self._status)

    def sample_tracks(self, t: float) -> None:
        """Record every track predicted to ``t`` (now, or at the end where the tracker
        lends its posteriors and a batch prediction of the same arithmetic).
        """
        if self._posteriors is not None:
            self.rec.track_samples(t, self._posteriors())
            return
        tracker = self.mission.tracker
        confirmation = self.mission.capabilities.confirmation
        confirmed = None if confirmation is None else confirmation.is_confirmed
        for k in tracker.ids():
            x, p = tracker.predicted(k, t)
            self.rec.track(t, k, x, p, update=False,
                           confirmed=None if confirmed is None else bool(confirmed(k)))

    def platform_step(self, t: float) -> None:
        """The mixed team's platform groups at ``t`` (:meth:`Platforms.step`)."""
        assert self.platforms is not None

        def record(tt: float, key: int, x: FloatArray, p: FloatArray) -> None:
            self.rec.track(tt, key, x, p, update=True)

        self.platforms.step(t, self.mission.tracker, self.state.pos,
                            self.truth.positions_at(t), record)

    def tick(self, t: float) -> None:
        """Planner (when due) and controller at time ``t``."""
        for _ in self.tick_steps(t):
            pass

    def tick_steps(self, t: float) -> Iterator[Command]:
        """:meth:`tick` as a generator: it yields the controller's command once, before it
        takes effect, and takes effect with :attr:`chosen` instead where that is set
        (``hmpc.env``: the agents' actions; None, the default: the controller's).
        """
        if self.log is not None:
            self._log_uavs(t)
            self.log.append({"type": "tick", "t": t})
        delayed = self.command_delay > 0
        if delayed:
            # decided for the state the command will meet; applied by apply_due
            t_eff = t + self.command_delay
            ahead = predicted_state(self.dyn, self.state, t, self._pending, t_eff)
            decided = ahead
            command, context = self.mission.tick(t_eff, ahead)
        else:
            decided = self.state
            command, context = self.mission.tick(t, self.state)
        self.chosen = None
        yield command
        if self.chosen is not None:
            command = self.chosen
        if self.scn.record_commands:  # a controller that cannot explain: NaN terms
            self.rec.command(t, command, None if self._explain is None
                             else self._explain.chosen(decided, context, command))
        if delayed:
            self._pending.append((t_eff, command))
        else:
            self._crossings = None  # the motion changes
            self.state = self.dyn.apply(self.state, command)
            self._status = _status_of(command)
        if self.log is not None:
            zones, pos = self.parts.zones, self.state.pos
            codes = status.combine(status.command_status(command),
                                   inside=contains(zones, pos)).tolist()
            why = online.reasons(codes, zones, pos, command, self.scn.controller.nfz_margin_m)
            self.log.append(online.command_message(
                t, self.parts.uav_ids, command, self.mission.assigned_ids(), codes, why))

    def _log_uavs(self, t: float) -> None:
        if t != self._logged_t and self.log is not None:
            self.log.extend(online.uav_messages(t, self.parts.uav_ids, self.state))
            self._logged_t = t

    # -- loop -----------------------------------------------------------------------------
    def run(self, progress: ProgressFn | None = None) -> None:
        """Advance from 0 to the scenario's duration."""
        for _ in self.steps(progress):
            pass

    def steps(self, progress: ProgressFn | None = None) -> Iterator[Command]:
        """:meth:`run` as a generator: it yields each tick's command before it takes effect
        (:meth:`tick_steps`), so a caller can set :attr:`chosen` in between (``hmpc.env``).
        """
        end = self.scn.duration_s
        rec_dt = self.scn.record_interval_s
        sched = self.mission.controller.schedule
        max_step = self.truth.max_step_s
        t = self.t = 0.0
        yield from self.tick_steps(t)
        self.sample(t)
        self.sample_tracks(t)
        k_rec = 1
        t_tick = t
        k_tick = 1
        k_fa = 0
        t_fa = self.truth.next_false_alarm(k_fa)
        while t < end:
            t_det, tc = self.next_detection(t)
            t_rec = min(k_rec * rec_dt, end)
            t_due = k_tick * sched.interval_s if sched.fixed_grid else t_tick + sched.interval_s
            t_arr = self._transit[0][0] if self._transit else np.inf
            t_cmd = self._pending[0][0] if self._pending else np.inf
            t_plat = np.inf if self.platforms is None else self.platforms.next_time()
            t_next = min(t_det, t_rec, t_due, t + max_step, end, t_fa, t_arr, t_cmd, t_plat)
            if self.closed_form:
                t = self.t = t_next  # the state is evaluated from the anchor when asked for
            else:
                advanced = self.dyn.advance(self.state, t_next - t)
                t = self.t = t_next
                self.state = advanced
            if t_cmd <= t:
                self.apply_due(t)
            ticked = False
            if t_det <= t:
                ticked = self.detect(t, tc) and sched.on_detection
            if t_arr <= t:
                ticked = (self.arrive(t) and sched.on_detection) or ticked
            while t_fa <= t:
                self.false_alarm(k_fa)
                ticked = sched.on_detection
                k_fa += 1
                t_fa = self.truth.next_false_alarm(k_fa)
            if t_plat <= t:
                self.platform_step(t)
            if t >= t_rec:
                self.sample(t)
                self.sample_tracks(t)
                k_rec += 1
                if progress is not None:
                    progress(t)
            if ticked or t >= t_due:
                yield from self.tick_steps(t)
                self.sample(t)
                t_tick = t
                if t >= t_due:
                    k_tick += 1


def _status_of(command: Command) -> np.ndarray | None:
    """:func:`hmpc.control.status.command_status` of ``command``, None where all ``ok``
    (most ticks: the recorder then stores nothing).
    """
    if command.safe is None and not np.any(command.choice < 0):
        return None
    codes = status.command_status(command)
    return codes if codes.any() else None


def simulate(
    scn: Scenario,
    progress: ProgressFn | None = None,
    *,
    parts: Components | None = None,
    messages: bool = False,
    warnings: list[str] | None = None,
) -> RunResult:
    """Run one scenario to its end.

    Parameters
    ----------
    scn : Scenario
        The validated scenario.
    progress : callable, optional
        Called with the simulated time (s) at every recorder sample.
    parts : Components, optional
        The loop's parts; default :func:`hmpc.sim.assembly.assemble` of ``scn``.  Replace one
        to plug in a controller, tracker or sensor of one's own; they are copied, not
        changed.
    messages : bool
        Also keep the controller's inputs and outputs as ``hmpc serve`` JSON-lines objects
        (``RunResult.messages``): UAV states and detections in, a command per tick out.
    warnings : list of str, optional
        The scenario's warnings, if already known; else ``RunResult.summary()`` finds them
        (:func:`hmpc.control.safety.narrow_passages`), outside the run's timing.

    Notes
    -----
    A KeyboardInterrupt ends the run early; the result then holds everything up to that
    time and ``interrupted`` is True.
    """
    t0 = _time.perf_counter()
    truth = build_truth(scn)
    run = _Run(scn, assemble(scn) if parts is None else parts, truth,
               [] if messages else None)
    user = {} if parts is None else user_parts(parts, scn)
    interrupted = False
    try:
        run.run(progress)
    except KeyboardInterrupt:
        # Keep what was simulated: the caller writes it out, marked as interrupted.
        interrupted = True
        run.sample(run.t)
        run.sample_tracks(run.t)
    return RunResult(
        scenario=scn,
        recording=run.rec.finish(),
        plans=run.mission.plans,
        wall_time_s=_time.perf_counter() - t0,
        trajectories=truth.trajectories,
        sim_time_s=run.t,
        interrupted=interrupted,
        warnings=None if warnings is None else list(warnings),
        messages=run.log,
        user_parts=user,
        platforms=None if run.platforms is None else run.platforms.record(),
    )
