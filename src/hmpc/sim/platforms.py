"""A mixed team's platform groups in the event loop (issue 33; thesis section 7.2 c).

:class:`Platforms` runs beside the ES team of :mod:`hmpc.sim.simulation`: the loop asks it
for its next event (:meth:`Platforms.next_time`, the earliest group tick) and calls
:meth:`Platforms.step` there.  A step, in order:

1. every group's members move to ``t`` (their own dynamics, :mod:`hmpc.control.platforms`);
2. the threat's track (what the team knows: its estimate predicted to ``t``, coasting when
   the track is stale) decides the jammers' emission and the aircraft's phase (hold,
   ingress, egress; an ingress whose clearance lapses goes back to hold);
3. the crew's exposure is integrated from the previous step (trapezoid rule over the
   steps, on the truth: the aircraft, the radiating jammers, the true threat, zero while
   the threat does not radiate; :mod:`hmpc.world.threat`);
4. the sensors of the groups that tick look: an optical UAV cued to a track and seeing its
   emitter inside its cone reports a bearing, fused by the bearing EKF
   (:func:`hmpc.sensors.bearing.filter.bearing_update`); the aircraft's radar looks when
   its adaptive revisit asks (:mod:`hmpc.sensors.radar.model`), fused as a fix;
5. the groups that tick decide (one vectorized one-step decision per group) and their
   commands take effect;
6. every member of every group is recorded (``platforms.parquet``), at every step.

The ES UAVs' detections of the threat are masked by a radiating jammer lined up with it
(:meth:`Platforms.masks`; the loop asks before it measures).  Randomness: the platforms'
own stream (:data:`hmpc.sim.truth.STREAM_PLATFORMS`), so adding them does not change the ES
team's draws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hmpc.config.platforms import KIND_CODES, PHASES, Mixed, PlatformGroup
from hmpc.config.scenario import Scenario
from hmpc.control.platforms import (
    GroupMotion,
    PathWeights,
    aircraft_cost,
    choose,
    jammer_cost,
    lethal_disc,
    merged,
    optical_cost,
    path_cost_of,
)
from hmpc.core.arrays import BoolArray, FloatArray
from hmpc.core.geometry import Zones, contains
from hmpc.planning.roles import (
    aircraft_goal,
    assign_cues,
    jammer_station,
    leg_to,
    optical_goal,
)
from hmpc.sensors.bearing.filter import bearing_update
from hmpc.sensors.optical.model import cue_ready, ellipse_semi_major
from hmpc.world.dynamics import UavState
from hmpc.world.threat import (
    angle_noise,
    db,
    detection_probability,
    hazard_rate,
    levels,
    masked,
)

__all__ = ["JS_MARGIN_DB", "PlatformRecord", "Platforms", "lethal_radius"]

#: 3-sigma of a 2-dof Gaussian's semi-major axis: the lethal disc's inflation.
_THREE_SIGMA = 3.0
#: The aircraft's J/S margin over ``js_required_db`` for flying deeper into the lethal
#: range, dB.
JS_MARGIN_DB = 3.0
#: Within this many update steps of its goal a member holds (an idealized one prefers to
#: stop where its role cost does not say otherwise).
_AT_GOAL_STEPS = 1.0
#: Goal points keep this far outside every zone, m.
_KEEP_OUT = 1000.0

Estimate = tuple[FloatArray, FloatArray]


def lethal_radius(mx: Mixed, est: Estimate) -> float:
    """The lethal range inflated by the track's 3-sigma semi-major axis, m."""
    return mx.lethal_range_m + _THREE_SIGMA * float(ellipse_semi_major(est[1], chi2=1.0))


@dataclass(frozen=True)
class PlatformRecord:
    """A run's record of its platforms.

    Attributes
    ----------
    table : dict of str to array
        ``platforms.parquet``: one row per member and step (:meth:`Platforms.columns`).
    looks : dict of str to array
        ``looks.parquet``: every optical bearing and aircraft radar fix, ``t`` (s),
        ``platform``, ``kind``, ``emitter`` (the track's, and true, emitter id),
        ``bearing`` (rad), ``range`` (m; NaN for a bearing), ``sensor_x``, ``sensor_y`` (m).
    exposure : float
        The crew's exposure at the end (dimensionless hazard integral).
    t_release : float or None, s
        When the aircraft reached its release point (None: never).
    """

    table: dict[str, np.ndarray]
    looks: dict[str, np.ndarray]
    exposure: float
    t_release: float | None


@dataclass
class _Group:
    """One group's runtime state."""

    cfg: PlatformGroup
    ids: list[int]
    motion: GroupMotion
    state: UavState
    home: FloatArray
    sensor: Any = None  # OpticalSensor, ActiveRadar, or None (a jammer)
    t_state: float = 0.0
    next_tick: float = 0.0
    legs: FloatArray = field(default_factory=lambda: np.zeros((0, 2, 2)))
    last_look: FloatArray = field(default_factory=lambda: np.zeros(0))
    #: optical: each member's cued track id (-1: none), its cue point, and the track's
    #: estimate when it was cued (position (2,), covariance (2, 2))
    cues: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    cue_goals: dict[int, FloatArray] = field(default_factory=dict)
    cue_tracks: dict[int, Estimate] = field(default_factory=dict)

    @property
    def kind(self) -> str:
        return self.cfg.kind

    def at(self, t: float) -> UavState:
        """The members' state at ``t`` (s), from the last one under its commands."""
        if t != self.t_state:
            self.state = self.motion.advance(self.state, t - self.t_state)
            self.t_state = t
        return self.state


class Platforms:
    """The platform groups of ``scn.mixed`` (module docstring)."""

    def __init__(self, scn: Scenario, zones: Zones, rng: np.random.Generator) -> None:
        mx = scn.mixed
        assert mx is not None
        self.mx = mx
        self.zones = zones
        self.rng = rng
        self.margin = scn.controller.nfz_margin_m
        ids = [e.id for e in scn.emitters]
        self.threat_index = ids.index(mx.threat_emitter)
        self.threat_id = mx.threat_emitter
        self.emitter_index = {k: i for i, k in enumerate(ids)}
        threat = scn.emitters[self.threat_index]
        self.threat_windows = [(w[0], math.inf if w[1] is None else w[1])
                               for w in threat.windows]
        self.radar = mx.threat_radar(threat.scan_rate_deg_s)
        self.weights = PathWeights(mx.costs.k_d, mx.costs.k_v)
        self.groups = [self._group(g) for g in mx.groups()]
        self.radar_on = mx.team == "mixed"
        self.exposure = 0.0
        self._last: tuple[float, float] | None = None  # (t, hazard) of the last step
        self.phase = "hold"
        self.jamming = False
        self.cleared = False
        self.t_release: float | None = None
        self.rows: list[tuple[Any, ...]] = []
        # t, platform, kind, emitter, bearing, range, sensor x, sensor y
        self.looks: list[tuple[float, ...]] = []

    def _group(self, g: PlatformGroup) -> _Group:
        n = len(g.members)
        speed = np.full(n, g.speed)
        if g.dynamics == "fixed-wing":
            motion = GroupMotion.fixed_wing(speed, g.max_accel, g.update_interval_s, self.margin)
            accel: FloatArray | None = np.zeros(n)
        else:
            motion = GroupMotion.idealized(speed, math.radians(g.heading_increment_deg),
                                           g.update_interval_s, self.margin)
            accel = None
        pos = np.array([[m.x, m.y] for m in g.members], dtype=float)
        heading = np.radians([m.heading_deg for m in g.members])
        sensor = (g.optical.model() if g.kind == "optical" else
                  g.radar.model() if g.kind == "aircraft" else None)
        return _Group(cfg=g, ids=[m.id for m in g.members], motion=motion,
                      state=UavState(pos, heading, speed.copy(), accel), home=pos.copy(),
                      sensor=sensor, legs=np.full((n, 2, 2), np.nan),
                      last_look=np.full(n, -np.inf), cues=np.full(n, -1, dtype=np.int64))

    # -- what the loop asks ---------------------------------------------------------------
    def next_time(self) -> float:
        """The next group tick, s."""
        return min((g.next_tick for g in self.groups), default=math.inf)

    def jammer_positions(self, t: float) -> FloatArray:
        """(J, 2) every jammer's position at ``t``, m."""
        pos = [g.at(t).pos for g in self.groups if g.kind == "jammer"]
        return np.concatenate(pos) if pos else np.zeros((0, 2))

    def aircraft(self) -> _Group | None:
        """The aircraft's group, or None."""
        return next((g for g in self.groups if g.kind == "aircraft"), None)

    def masks(self, t: float, emitter_index: int, receiver: FloatArray,
              emitter_pos: FloatArray) -> bool:
        """Whether a radiating jammer masks the threat (emitter index ``emitter_index`` at
        its true ``emitter_pos``) from the ES receiver at ``receiver`` (2,), m, at ``t``.
        """
        if emitter_index != self.threat_index or not self.jamming:
            return False
        jam = self.jammer_positions(t)
        if not len(jam):
            return False
        return bool(masked(receiver, emitter_pos, jam, True, math.radians(self.mx.mask_deg)))

    def threat_on(self, t: float) -> bool:
        """Whether the threat radiates at ``t`` (its ``windows``)."""
        return any(a <= t < b for a, b in self.threat_windows)

    # -- a step ---------------------------------------------------------------------------
    def step(self, t: float, tracker: Any, es_pos: FloatArray, emitters_true: FloatArray,
             record_track: Any) -> None:
        """Everything at ``t`` (module docstring): ``tracker`` the mission's, ``es_pos``
        (U, 2) the ES UAVs now, ``emitters_true`` (E, 2) the emitters' true positions (in
        the scenario's order), ``record_track(t, id, x, P)`` the recorder's track update.
        """
        threat_true = emitters_true[self.threat_index]
        for g in self.groups:
            g.at(t)
        est = self._estimate(tracker, self.threat_id, t)
        self._phase(t, est)
        js_true, lam, sigma = self._truth(t, threat_true)
        if self._last is not None:
            t0, lam0 = self._last
            self.exposure += 0.5 * (lam0 + lam) * (t - t0)
        self._last = (t, lam)
        ticking = [g for g in self.groups if g.next_tick <= t]
        if any(g.kind == "optical" for g in ticking):
            self._cue(tracker, t)
        for g in ticking:
            if g.kind == "optical":
                self._look_optical(g, t, tracker, emitters_true, record_track)
            elif g.kind == "aircraft":
                self._look_radar(g, t, tracker, est, threat_true, record_track)
        est = self._estimate(tracker, self.threat_id, t)
        for g in ticking:
            self._decide(g, t, est, es_pos)
            g.next_tick = t + g.motion.interval
        for g in self.groups:
            st = g.state
            code = KIND_CODES[g.kind]
            for i, pid in enumerate(g.ids):
                self.rows.append((t, pid, code, st.pos[i, 0], st.pos[i, 1], st.heading[i],
                                  st.speed[i], PHASES.index(self.phase), self.jamming, js_true,
                                  lam, self.exposure, sigma,
                                  bool(contains(self.zones, st.pos[i])),
                                  self._dist(est, st.pos[i])))

    def _truth(self, t: float, threat_true: FloatArray) -> tuple[float, float, float]:
        """J/S (dB), the hazard rate (1/s) and the threat's angle error on the aircraft
        (deg) at ``t``, on the truth; the hazard is 0 while the threat does not radiate.
        """
        air = self.aircraft()
        if air is None:
            return -math.inf, 0.0, math.nan
        ac = air.state.pos[0]
        jam = self.jammer_positions(t)
        snr, jnr = levels(self.radar, threat_true, ac, jam, np.full(len(jam), self.jamming))
        s = float(snr / (1.0 + jnr))
        lam = float(hazard_rate(self.radar, detection_probability(self.radar, s)))
        if not self.threat_on(t):
            lam = 0.0
        js = float(db(jnr / snr)) if len(jam) else -math.inf
        return js, lam, math.degrees(float(angle_noise(self.radar, s)))

    @staticmethod
    def _dist(est: Estimate | None, p: FloatArray) -> float:
        if est is None:
            return math.nan
        return float(np.hypot(*(p - est[0])))

    @staticmethod
    def _estimate(tracker: Any, k: int, t: float) -> Estimate | None:
        """Track ``k`` predicted to ``t``: position (2,), covariance (2, 2); a stale track
        coasts (its covariance grows); None before the track exists.
        """
        if k not in tracker:
            return None
        x, p = tracker.position(k, t)
        return np.asarray(x), np.asarray(p)

    def localized(self, est: Estimate | None) -> bool:
        """Whether the track's 95 % semi-major axis is within the strike accuracy."""
        return est is not None and float(ellipse_semi_major(est[1])) <= self.mx.strike_accuracy_m

    def _phase(self, t: float, est: Estimate | None) -> None:
        """The jammers radiate once the threat is localized (and go on radiating); the
        aircraft is cleared while the threat is localized and jammed: it ingresses once
        cleared, goes back to hold if the clearance lapses during the ingress, and egresses
        after release (within ``release_tolerance_m`` of the release range).
        """
        has_jammer = any(g.kind == "jammer" for g in self.groups)
        if self.localized(est) and has_jammer:
            self.jamming = True
        self.cleared = self.localized(est) and self.jamming
        air = self.aircraft()
        if air is None or est is None:
            return
        d = float(np.hypot(*(air.state.pos[0] - est[0])))
        if self.phase == "hold" and self.cleared:
            self.phase = "ingress"
        elif self.phase == "ingress" and not self.cleared:
            self.phase = "hold"
        elif self.phase == "ingress" and d <= self.mx.release_range_m + self.mx.release_tolerance_m:
            self.phase = "egress"
            self.t_release = t

    # -- sensing --------------------------------------------------------------------------
    def _cue(self, tracker: Any, t: float) -> None:
        """Every optical UAV's track, across the optical groups
        (:func:`hmpc.planning.roles.assign_cues`): a UAV keeps a track that stays cue-ready
        for it, the threat goes first, the rest by least total time to the cue points.
        """
        members = [(g, i) for g in self.groups if g.kind == "optical" for i in range(len(g.ids))]
        tracks = {k: self._estimate(tracker, k, t) for k in tracker.active(t)}
        ids = sorted(tracks)
        n_t = len(ids)
        times = np.full((len(members), n_t), np.inf)
        ready = np.zeros((len(members), n_t), dtype=bool)
        goals = np.zeros((len(members), n_t, 2))
        for m, (g, i) in enumerate(members):
            r = g.cfg.optical.intended_range_m
            for j, k in enumerate(ids):
                x, p = tracks[k]  # type: ignore[misc]
                if not bool(cue_ready(g.sensor, p, r)):
                    continue
                ready[m, j] = True
                goals[m, j] = optical_goal(x, p, g.state.pos[i], r, True, self.zones,
                                           _KEEP_OUT)
                times[m, j] = float(np.hypot(*(goals[m, j] - g.state.pos[i]))) / float(
                    g.motion.dynamics.cruise_speed[i])
        held = np.array([g.cues[i] for g, i in members], dtype=np.int64)
        got = assign_cues(times, ready, ids, held, priority=self.threat_id)
        for m, (g, i) in enumerate(members):
            g.cues[i] = got[m]
            if got[m] >= 0:
                g.cue_goals[i] = goals[m, ids.index(int(got[m]))]
                g.cue_tracks[i] = tracks[int(got[m])]  # type: ignore[assignment]

    def _look_optical(self, g: _Group, t: float, tracker: Any, emitters_true: FloatArray,
                      record_track: Any) -> None:
        """Each cued optical member whose frame is due and that sees its track's emitter
        inside its cone reports a bearing, fused by the bearing EKF.  Frames come at the
        group's ticks: every ``max(frame_interval_s, update_interval_s)``.
        """
        opt = g.sensor
        pos = g.state.pos
        for i, k in enumerate(g.cues):
            if k < 0 or t - g.last_look[i] < opt.frame_interval - 1e-9:
                continue
            x_k, _ = tracker.position(int(k), t)
            pointing = math.atan2(x_k[1] - pos[i, 1], x_k[0] - pos[i, 0])
            truth = emitters_true[self.emitter_index[int(k)]]
            if not bool(opt.sees(pos[i], pointing, truth)):
                continue
            b = opt.measure(self.rng, pos[i], truth)
            x, p = tracker.predicted(int(k), t)
            xu, pu, _, _ = bearing_update(x, p, b, pos[i], opt.bearing_sigma)
            tracker.table.set_posterior(int(k), t, xu, pu)
            g.last_look[i] = t
            self.looks.append((t, g.ids[i], KIND_CODES["optical"], int(k), b, math.nan,
                               pos[i, 0], pos[i, 1]))
            record_track(t, int(k), xu, pu)

    def _look_radar(self, g: _Group, t: float, tracker: Any, est: Estimate | None,
                    threat_true: FloatArray, record_track: Any) -> None:
        """The aircraft's radar looks at the threat when its adaptive revisit asks: the
        track's predicted 95 % semi-major axis above ``revisit_threshold_m``, at least
        ``min_revisit_s`` since its last look, the threat within range.
        """
        if est is None or not self.radar_on:
            return
        k = self.threat_id
        rad = g.sensor
        pos = g.state.pos
        for i in range(len(g.ids)):
            if t - g.last_look[i] < rad.min_revisit - 1e-9:
                continue
            if float(ellipse_semi_major(est[1])) <= rad.revisit_threshold:
                continue
            if float(np.hypot(*(threat_true - pos[i]))) > rad.max_range:
                continue
            z, _ = rad.measure(self.rng, pos[i], threat_true)
            r = rad.covariance(est[0] - pos[i])  # R at the predicted geometry
            tracker.update(k, t, z, r)
            g.last_look[i] = t
            d = z - pos[i]
            self.looks.append((t, g.ids[i], KIND_CODES["aircraft"], k,
                               math.atan2(d[1], d[0]), float(np.hypot(*d)), pos[i, 0],
                               pos[i, 1]))
            _, xu, pu = tracker.estimate(k)
            record_track(t, k, xu, pu)

    # -- decisions ------------------------------------------------------------------------
    def _decide(self, g: _Group, t: float, est: Estimate | None, es_pos: FloatArray) -> None:
        """One vectorized one-step decision of group ``g`` at ``t``; the command applies."""
        state = g.state
        zones = self.zones
        goals = self._goals(g, t, est)
        disc = None
        if g.kind == "aircraft" and est is not None and not self.cleared:
            radius = lethal_radius(self.mx, est) + self.mx.hold_margin_m
            if float(np.hypot(*(state.pos[0] - est[0]))) > radius:
                disc = merged(zones, lethal_disc(est[0], radius))
        interval = g.motion.interval
        cruise = g.motion.dynamics.cruise_speed
        for i in range(len(g.ids)):
            near = float(np.hypot(*(goals[i] - state.pos[i]))) <= (
                _AT_GOAL_STEPS * cruise[i] * interval)
            g.legs[i] = np.nan if near else leg_to(state.pos[i], goals[i],
                                                   zones if disc is None else disc, self.margin)
        opts = g.motion.options(state)
        q, v = g.motion.end_states(state, opts)
        ok = g.motion.admissible(state, zones if disc is None else disc, q)
        cost = path_cost_of(q, v, g.legs, cruise, self.weights)
        if est is not None:
            cost = cost + self._role_cost(g, t, q, est, es_pos)
        if not g.motion.fixed:  # an idealized member at its goal prefers to stop
            at_goal = ~np.isfinite(g.legs).all(axis=(1, 2))
            cost[at_goal, :-1] += 1.0
        if g.kind == "aircraft" and est is not None:
            rule = self._aircraft_rule(state, q, est, t)
            if not (ok & rule).any(axis=1).all():  # none: the farthest from the threat
                static = g.motion.admissible(state, zones, q) if disc is not None else ok
                pick = static if static.any() else np.ones_like(static)
                far = np.hypot(q[..., 0] - est[0][0], q[..., 1] - est[0][1])
                choice = np.argmax(np.where(pick, far, -np.inf), axis=1)
                self._apply(g, opts, choice)
                return
            ok = ok & rule
        self._apply(g, opts, choose(cost, ok, q, zones if disc is None else disc))

    @staticmethod
    def _apply(g: _Group, opts: Any, choice: NDArray[np.int64]) -> None:
        heading, speed, accel = g.motion.command_of(opts, np.asarray(choice, dtype=np.int64))
        g.state = g.motion.apply(g.state, heading, speed, accel)

    def _aircraft_rule(self, state: UavState, q: FloatArray, est: Estimate,
                       t: float) -> BoolArray:
        """(U, P) the hard rule: an option ending within the lethal range (inflated by the
        track's 3-sigma semi-major axis) and nearer the threat's estimate than the aircraft
        is now is admissible only while the aircraft is cleared (the threat localized and
        jammed) and the option's J/S, with the jammers where they are, clears
        ``js_required_db`` by :data:`JS_MARGIN_DB`.  Moving outward is always admissible.
        While the aircraft is not cleared and outside, the inflated disc is also a zone of
        its look-ahead (:meth:`_decide`).
        """
        radius = lethal_radius(self.mx, est)
        r_q = np.hypot(q[..., 0] - est[0][0], q[..., 1] - est[0][1])
        r_now = np.hypot(state.pos[:, 0] - est[0][0], state.pos[:, 1] - est[0][1])
        deeper = (r_q <= radius) & (r_q < r_now[:, None])
        if not self.cleared:
            return np.asarray(~deeper)
        jam = self.jammer_positions(t)
        _, js = aircraft_cost(self.radar, q, est[0], jam, np.ones(len(jam), bool), 0.0)
        return np.asarray(~deeper | (js >= self.mx.js_required_db + JS_MARGIN_DB))

    def _goals(self, g: _Group, t: float, est: Estimate | None) -> FloatArray:
        """Each member's goal (U, 2), m (:mod:`hmpc.planning.roles`); home before the
        threat has a track.
        """
        pos = g.state.pos
        if est is None:
            return g.home
        if g.kind == "optical":
            r = g.cfg.optical.intended_range_m
            return np.stack([g.cue_goals[i] if k >= 0 else  # cued: its track's cue point
                             optical_goal(est[0], est[1], pos[i], r, False, self.zones,
                                          _KEEP_OUT)  # waiting: the threat's staging point
                             for i, k in enumerate(g.cues)])
        if g.kind == "jammer":
            air = self.aircraft()
            if air is None:
                return g.home
            station = jammer_station(est[0], air.state.pos[0], self.zones, _KEEP_OUT,
                                     self.mx.jam_standoff_m)
            return np.broadcast_to(station, (len(g.ids), 2))
        return aircraft_goal(self.phase, est[0], pos[0], g.home[0],
                             self.mx.release_range_m)[None]

    def _role_cost(self, g: _Group, t: float, q: FloatArray, est: Estimate,
                   es_pos: FloatArray) -> FloatArray:
        """The kind's one-step term (U, P) (:mod:`hmpc.control.platforms`): C_E for an
        optical UAV (0 until cued), C_J + C_A + C_M for a jammer (0 until it radiates), C_X
        for the aircraft.
        """
        c = self.mx.costs
        if g.kind == "optical":
            cued = g.cues >= 0
            tracks = [g.cue_tracks[i] if k >= 0 else est for i, k in enumerate(g.cues)]
            xa = np.stack([x for x, _ in tracks])
            pa = np.stack([p for _, p in tracks])
            return optical_cost(q, xa, pa, g.sensor.information(xa[:, None, :] - q), cued,
                                c.k_lambda)
        if g.kind == "jammer":
            if not self.jamming:
                return np.zeros(q.shape[:2])
            air = self.aircraft()
            ac = None if air is None else air.state.pos[0] + air.state.vel[0] * air.motion.interval
            c_j, _ = jammer_cost(self.radar, q, est[0], ac, es_pos, g.state.pos,
                                 math.radians(self.mx.mask_deg), c.k_js, c.k_mask, c.k_align)
            return c_j
        jam = self.jammer_positions(t)
        c_x, _ = aircraft_cost(self.radar, q, est[0], jam, np.full(len(jam), self.jamming),
                               c.k_exposure)
        return c_x

    # -- the record -----------------------------------------------------------------------
    def record(self) -> PlatformRecord:
        """What the run keeps of the platforms."""
        looks = np.array(self.looks, dtype=float).reshape(-1, 8)
        return PlatformRecord(
            table=self.columns(),
            looks={"t": looks[:, 0], "platform": looks[:, 1].astype(np.int64),
                   "kind": looks[:, 2].astype(np.int64), "emitter": looks[:, 3].astype(np.int64),
                   "bearing": looks[:, 4], "range": looks[:, 5], "sensor_x": looks[:, 6],
                   "sensor_y": looks[:, 7]},
            exposure=self.exposure, t_release=self.t_release)

    def columns(self) -> dict[str, np.ndarray]:
        """``platforms.parquet``'s columns (hmpc.io.columns)."""
        names = ("t", "platform", "kind", "x", "y", "heading", "speed", "phase", "jamming",
                 "js_db", "hazard", "exposure", "threat_sigma_deg", "in_zone", "threat_range")
        cols = ([np.zeros(0) for _ in names] if not self.rows else
                [np.array(c) for c in zip(*self.rows, strict=True)])
        out = dict(zip(names, cols, strict=True))
        for k in ("platform", "kind", "phase"):
            out[k] = out[k].astype(np.int64)
        for k in ("jamming", "in_zone"):
            out[k] = out[k].astype(bool)
        for k in ("t", "x", "y", "heading", "speed", "js_db", "hazard", "exposure",
                  "threat_sigma_deg", "threat_range"):
            out[k] = out[k].astype(float)
        return out
