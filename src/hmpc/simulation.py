"""The event loop: truth, asynchronous ES detections, tracker, planner and controller.

Events, in time order: an ES detection (an emitter's main beam sweeping over a UAV within
range, found analytically by :func:`hmpc.emitters.next_crossings` for the current
straight-line UAV motion), a recorder sample, a controller tick, the end.  Between events
nothing changes course, so the loop jumps from event to event and never steps finely.

Order of work at one time: detections (tracker updates), then the recorder sample, then,
at a controller tick, the planner (when due) and the controller, whose new velocities take
effect immediately and are recorded.

The controller ticks at every measurement (thesis 4.5) and at least every
``controller.max_interval_s``.  The planner runs at the first tick after the set of active
tracks changes (first detection of an emitter, a track going stale) and every ``T_P``.

Randomness follows design.md: the master seed is split with ``numpy.random.SeedSequence``
into independent streams per subsystem and per emitter or (UAV, emitter) pair, so changing
the controller changes neither the emitters' motion nor their beams' phases, and the n-th
measurement of a given UAV-emitter pair draws the same noise.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from hmpc.control.fixed_wing import decide_fixed_wing
from hmpc.control.one_step import ControllerParams, TargetPrediction, decide
from hmpc.dynamics import FixedWingDynamics, IdealizedDynamics, UavState
from hmpc.emitters import (
    EmitterTrajectories,
    in_windows,
    next_crossings,
    simulate_trajectories,
)
from hmpc.geometry import Zones, contains
from hmpc.planning.planner import Plan, build_planner
from hmpc.recorder import Recorder, Recording
from hmpc.safety import build_lookahead
from hmpc.scenario import Scenario, ScenarioError
from hmpc.sensing import SensorModel, measure, measurement_covariance
from hmpc.tracking import Associator, PerfectAssociator, TrackTable

FloatArray = NDArray[np.float64]

#: Subsystem keys of the random streams (part of the reproducibility contract).
STREAM_EMITTER_MOTION = 0
STREAM_BEAM_PHASE = 1
STREAM_MEASUREMENT = 2


def stream(seed: int, *key: int) -> np.random.Generator:
    """The independent random stream ``key`` of the master ``seed``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key))


@dataclass(frozen=True)
class RunResult:
    """What one run produced."""

    scenario: Scenario
    recording: Recording
    plans: list[Plan]
    wall_time_s: float
    trajectories: EmitterTrajectories
    sim_time_s: float
    interrupted: bool = False


ProgressFn = Callable[[float], None]


class _Run:
    """Mutable state of one run; :func:`simulate` is the public entry point."""

    def __init__(self, scn: Scenario) -> None:
        self.scn = scn
        self.zones: Zones = scn.zones()
        self.uav_ids = np.array([u.id for u in scn.uavs], dtype=np.int64)
        self.emitter_ids = np.array([e.id for e in scn.emitters], dtype=np.int64)
        n_e = len(scn.emitters)
        em = scn.emitters
        self.traj = simulate_trajectories(
            np.array([[e.x, e.y] for e in em]),
            np.array([[e.vx, e.vy] for e in em]),
            np.array([e.accel_sigma for e in em]),
            scn.duration_s + 10.0,
            scn.truth_accel_interval_s,
            [stream(scn.seed, STREAM_EMITTER_MOTION, k) for k in range(n_e)],
        )
        self.phase0 = np.array(
            [stream(scn.seed, STREAM_BEAM_PHASE, k).uniform(0, 2 * np.pi) for k in range(n_e)]
        )
        self.omega = np.deg2rad([e.scan_rate_deg_s for e in em])
        # On windows, (E, J) starts and ends, s: an open end is inf, padding is [inf, inf).
        n_win = max(len(e.windows) for e in em)
        self.win_start = np.full((n_e, n_win), np.inf)
        self.win_end = np.full((n_e, n_win), np.inf)
        for k, e in enumerate(em):
            for j, (start, end) in enumerate(e.windows):
                self.win_start[k, j] = start
                self.win_end[k, j] = np.inf if end is None else end
        self.meas_rng = [
            [stream(scn.seed, STREAM_MEASUREMENT, i, k) for k in range(n_e)]
            for i in range(len(scn.uavs))
        ]
        self.sensor = SensorModel(
            detection_range=scn.sensor.detection_range_m,
            bearing_sigma=np.deg2rad(scn.sensor.bearing_sigma_deg),
            range_sigma_frac=scn.sensor.range_sigma_frac,
        )
        self.cruise = np.array([u.speed for u in scn.uavs], dtype=float)
        dm = scn.dynamics
        self.fixed_wing = dm.model == "fixed-wing"
        self.dyn: IdealizedDynamics | FixedWingDynamics
        if self.fixed_wing:
            self.dyn = FixedWingDynamics(
                cruise_speed=self.cruise,
                accelerations=np.array(dm.accelerations, dtype=float),
                update_interval=dm.update_interval_s,
            )
            self.look = build_lookahead(dm)
        else:
            self.dyn = IdealizedDynamics(
                cruise_speed=self.cruise,
                heading_increment=np.deg2rad(dm.heading_increment_deg),
                allow_stop=dm.allow_stop,
            )
        self.state = UavState(
            pos=np.array([[u.x, u.y] for u in scn.uavs], dtype=float),
            heading=np.deg2rad([u.heading_deg for u in scn.uavs]),
            speed=self.cruise.copy(),
            accel=np.zeros(len(scn.uavs)),
        )
        c = scn.controller
        mode = c.min_range_mode if c.min_range_mode != "auto" else (
            "cost" if self.fixed_wing else "exclude")
        approx = c.approximation if c.approximation != "auto" else (
            "extrapolate" if self.fixed_wing else "hold")
        self.extrapolate = approx == "extrapolate"
        if self.extrapolate and not self.fixed_wing:
            raise ScenarioError(
                f"{scn.name}: controller.approximation: 'extrapolate' (Algorithm 5.2) needs "
                "dynamics.model = 'fixed-wing'"
            )
        self.params = ControllerParams(
            # The fixed-wing controller evaluates options where they lead after one update.
            horizon=dm.update_interval_s if self.fixed_wing else c.horizon_s,
            k_lambda=c.k_lambda, k_d=c.k_d, k_v=c.k_v,
            min_range=c.min_range_m, nfz_margin=c.nfz_margin_m,
            guided=c.name == "hierarchical",
            range_cost_k=c.k_r if mode == "cost" else 0.0,
            terminal_range=c.terminal_range_m,
            nfz_check_time=0.0 if self.fixed_wing else c.max_interval_s,
        )
        try:
            self.planner = build_planner(scn.planner)
        except ValueError as err:
            raise ScenarioError(f"{scn.name}: planner: {err}") from None
        self.tracks = TrackTable(scn.tracker.accel_sigma)
        self.associator: Associator = PerfectAssociator()
        self.rec = Recorder(self.uav_ids, self.emitter_ids)
        self.plans: list[Plan] = []
        self.plan: Plan | None = None
        self.plan_ids: list[int] = []  # emitter indices of the plan's targets
        self.next_plan_t = np.inf
        self.active_prev: tuple[int, ...] = ()
        self.t = 0.0
        self._crossings: tuple[FloatArray, FloatArray] | None = None

    # -- events ---------------------------------------------------------------------------
    def next_detection(self, t: float) -> tuple[float, FloatArray]:
        """Time of the next in-range detection and the (E, U) crossing times (inf: none).

        The crossings hold until the UAVs' motion changes (a controller tick clears them)
        or one of them is passed (detected, or found out of range or off); only then are
        they solved again.
        """
        if self._crossings is None or np.any(self._crossings[0] <= t):
            motion = self.dyn.motion(self.state, t)
            tc = next_crossings(t, self.phase0, self.omega, self.traj.state, motion,
                                n_uavs=len(self.uav_ids))
            e_pos, _ = self.traj.state(tc)
            u_pos, _ = motion(tc)
            dist = np.linalg.norm(e_pos - u_pos, axis=-1)
            on = in_windows(tc, self.win_start, self.win_end)
            valid = np.where(on & (dist <= self.sensor.detection_range), tc, np.inf)
            self._crossings = (tc, valid)
        valid = self._crossings[1]
        return float(valid.min()), valid

    def detect(self, t: float, tc: FloatArray) -> None:
        """Measure and track every (emitter, UAV) pair whose crossing is at ``t``."""
        for k_true, i in zip(*np.nonzero(tc == t), strict=True):
            e_pos = self.traj.positions_at(t)[k_true]
            m = measure(t, int(i), int(k_true), self.state.pos[i], e_pos, self.sensor,
                        self.meas_rng[i][k_true])
            self.rec.detection(t, int(i), int(k_true), m.bearing, m.range, m.z)
            k = self.associator.associate(m)
            if k is None:
                continue
            if k in self.tracks.tracks:
                # R at the predicted geometry, not the measured one: with a coarse range a
                # short measured range would shrink R and pull the estimate toward the UAV.
                x_pred, _ = self.tracks.predicted(int(k), t)
                r_pred = measurement_covariance(
                    x_pred[[0, 2]] - self.state.pos[i], self.sensor.bearing_sigma,
                    self.sensor.range_sigma_frac,
                )
                self.tracks.update(int(k), t, m.z, r_pred)
            else:
                self.tracks.initiate(int(k), t, m.z, m.R, self.scn.tracker.init_velocity_sigma)
            tr = self.tracks.tracks[int(k)]
            self.rec.track(t, int(k), tr.x, tr.P, update=True)

    def sample(self, t: float) -> None:
        """Recorder sample of UAVs, emitter truth and track predictions at ``t``."""
        s = self.state
        self.rec.sample(t, s.pos, s.vel, s.heading, self.assigned_ids(),
                        contains(self.zones, s.pos), self.traj.positions_at(t))

    def sample_tracks(self, t: float) -> None:
        """Record every track predicted to ``t``."""
        for k in sorted(self.tracks.tracks):
            x, p = self.tracks.predicted(k, t)
            self.rec.track(t, k, x, p, update=False)

    def assigned_ids(self) -> NDArray[np.int64]:
        """Emitter id assigned to each UAV, -1 if none."""
        if self.plan is None:
            return np.full(len(self.uav_ids), -1, dtype=np.int64)
        a = self.plan.assignment
        ids = np.array(self.plan_ids, dtype=np.int64)
        return np.where(a >= 0, self.emitter_ids[ids[np.maximum(a, 0)]] if len(ids) else -1, -1)

    # -- control --------------------------------------------------------------------------
    def tick(self, t: float) -> None:
        """Planner (when due) and controller at time ``t``."""
        active = tuple(sorted(self.tracks.active(t, self.scn.tracker.track_timeout_s)))
        if self.params.guided:
            if active != self.active_prev or t >= self.next_plan_t:
                self.replan(t, active)
            self.active_prev = active
        tau = t + self.params.horizon
        preds = [self.tracks.predicted(k, tau) for k in active]
        targets = TargetPrediction(
            pos=np.array([x[[0, 2]] for x, _ in preds]).reshape(-1, 2),
            pos_cov=np.array([p[np.ix_([0, 2], [0, 2])] for _, p in preds]).reshape(-1, 2, 2),
        )
        n_u = len(self.uav_ids)
        assignment = np.full(n_u, -1, dtype=np.int64)
        legs = np.full((n_u, 2, 2), np.nan)
        if self.plan is not None and self.params.guided:
            for i in range(n_u):
                a = self.plan.assignment[i]
                if a >= 0 and self.plan_ids[a] in active:
                    assignment[i] = active.index(self.plan_ids[a])
                    legs[i] = self.plan.legs[i]
        self._crossings = None  # the motion changes
        if isinstance(self.dyn, FixedWingDynamics):
            fw = decide_fixed_wing(self.state, self.dyn, targets, assignment, legs, self.zones,
                                   self.sensor, self.params, self.look, self.extrapolate)
            self.state = replace(self.state, accel=fw.accel)
        else:
            opts = self.dyn.options(self.state)
            d = decide(self.state, opts, targets, assignment, legs, self.cruise, self.zones,
                       self.sensor, self.params)
            self.state = replace(self.state, heading=d.heading, speed=d.speed)

    def replan(self, t: float, active: tuple[int, ...]) -> None:
        """Run the planner on the active tracks' current estimates."""
        self.next_plan_t = t + self.scn.planner.interval_s
        if not active:
            self.plan, self.plan_ids = None, []
            return
        est = np.array([self.tracks.predicted(k, t)[0][[0, 2]] for k in active])
        self.plan = self.planner(t, self.state.pos, est, self.zones)
        self.plan_ids = list(active)
        self.plans.append(self.plan)

    # -- loop -----------------------------------------------------------------------------
    def run(self, progress: ProgressFn | None = None) -> None:
        """Advance from 0 to the scenario's duration."""
        scn = self.scn
        end = scn.duration_s
        rec_dt = scn.record_interval_s
        # Chapter 4: a tick at every measurement and at least every max_interval_s.
        # Chapter 5: ticks at fixed multiples of T only.
        tick_dt = scn.dynamics.update_interval_s if self.fixed_wing else (
            scn.controller.max_interval_s)
        tick_on_detection = not self.fixed_wing
        # Never jump further than half the fastest scan period, so a crossing found invalid
        # (out of range, emitter off) is looked at again before the next one.
        max_step = 0.5 * float(np.min(2 * np.pi / self.omega))
        t = self.t = 0.0
        self.tick(t)
        self.sample(t)
        self.sample_tracks(t)
        k_rec = 1
        t_tick = t
        k_tick = 1
        while t < end:
            t_det, tc = self.next_detection(t)
            t_rec = min(k_rec * rec_dt, end)
            t_due = k_tick * tick_dt if self.fixed_wing else t_tick + tick_dt
            t_next = min(t_det, t_rec, t_due, t + max_step, end)
            self.state = self.dyn.advance(self.state, t_next - t)
            t = self.t = t_next
            ticked = False
            if t_det <= t:
                self.detect(t, tc)
                ticked = tick_on_detection
            if t >= t_rec:
                self.sample(t)
                self.sample_tracks(t)
                k_rec += 1
                if progress is not None:
                    progress(t)
            if ticked or t >= t_due:
                self.tick(t)
                self.sample(t)
                t_tick = t
                if t >= t_due:
                    k_tick += 1


def simulate(scn: Scenario, progress: ProgressFn | None = None) -> RunResult:
    """Run one scenario to its end.

    Parameters
    ----------
    scn : Scenario
        The validated scenario.
    progress : callable, optional
        Called with the simulated time (s) at every recorder sample.

    A KeyboardInterrupt ends the run early; the result then holds everything up to that
    time and ``interrupted`` is True.
    """
    t0 = _time.perf_counter()
    run = _Run(scn)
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
        plans=run.plans,
        wall_time_s=_time.perf_counter() - t0,
        trajectories=run.traj,
        sim_time_s=run.t,
        interrupted=interrupted,
    )
