"""A mixed team's platform groups in the event loop (issue 33; thesis section 7.2 c).

:class:`Platforms` runs beside the ES team of :mod:`hmpc.sim.simulation`: the loop asks it
for its next event (:meth:`Platforms.next_time`, the earliest group tick) and calls
:meth:`Platforms.step` there.  A step, in order:

1. every group's members move to ``t`` (their own dynamics, :mod:`hmpc.control.platforms`);
2. the crew's exposure is integrated from the previous step (trapezoid rule over the
   steps, on the truth: the aircraft, the jammers, the true threat;
   :mod:`hmpc.world.threat`);
3. the aircraft's phase (hold, ingress, egress) and the jammers' emission are decided
   from the threat's track (what the team knows);
4. the sensors of the groups that tick look: an optical UAV that is cued and sees the
   threat inside its cone reports a bearing, fused by the bearing EKF
   (:func:`hmpc.sensors.bearing.filter.bearing_update`); the aircraft's radar looks when
   its adaptive revisit asks (:mod:`hmpc.sensors.radar.model`), fused as a fix;
5. the groups that tick decide (one vectorized one-step decision per group) and their
   commands take effect; every member of a group that ticked is recorded.

The ES UAVs' detections of the threat are masked by a radiating jammer lined up with it
(:meth:`Platforms.masks`; the loop asks before it measures).  Randomness: the platforms'
own stream (:data:`STREAM_PLATFORMS`), so adding them does not change the ES team's draws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hmpc.config.platforms import Mixed, PlatformGroup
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
from hmpc.core.arrays import FloatArray
from hmpc.core.geometry import Zones, contains
from hmpc.planning.roles import (
    aircraft_goal,
    assign_cues,
    jammer_station,
    leg_to,
    optical_goal,
)
from hmpc.sensors.bearing.filter import bearing_update
from hmpc.sensors.optical.model import OpticalSensor, cue_ready, ellipse_semi_major
from hmpc.sensors.radar.model import ActiveRadar
from hmpc.sim.truth import STREAM_PLATFORMS  # noqa: F401  (re-exported)
from hmpc.world.dynamics import UavState
from hmpc.world.threat import (
    ThreatRadar,
    angle_noise,
    db,
    detection_probability,
    hazard_rate,
    jamming_to_signal,
    masked,
    sinr,
)

__all__ = ["KIND_CODES", "PHASES", "PlatformRecord", "Platforms", "threat_radar"]

#: ``platforms.parquet``'s ``kind`` codes.
KIND_CODES = {"optical": 0, "jammer": 1, "aircraft": 2}
#: The aircraft's phases, by code.
PHASES = ("hold", "ingress", "egress")
#: 3-sigma of a 2-dof Gaussian's semi-major axis: the lethal disc's inflation.
_THREE_SIGMA = 3.0
#: The aircraft's J/S margin over ``js_required_db`` for entering the lethal range, dB.
JS_MARGIN_DB = 3.0
#: Goal points keep this far outside every zone, m.
_KEEP_OUT = 1000.0
#: Within this many update steps of its goal a member holds (stop, or loiter).
_AT_GOAL_STEPS = 1.0


def threat_radar(mx: Mixed, scan_rate_deg_s: float) -> ThreatRadar:
    """The threat radar of ``mx.threat`` (dB to linear), one look per scan."""
    th = mx.threat
    return ThreatRadar(snr_ref=10 ** (th.snr_ref_db / 10), jnr_ref=10 ** (th.jnr_ref_db / 10),
                       ref_range=th.ref_range_m, sidelobe=10 ** (th.sidelobe_db / 10),
                       half_beamwidth=mx.half_beamwidth, p_fa=th.p_fa,
                       scan_period=360.0 / scan_rate_deg_s)


@dataclass(frozen=True)
class PlatformRecord:
    """A run's record of its platforms.

    Attributes
    ----------
    table : dict of str to array
        ``platforms.parquet``: one row per member and group tick (:meth:`Platforms.columns`).
    looks : dict of str to array
        ``looks.parquet``: every optical bearing and aircraft radar fix, ``t`` (s),
        ``platform``, ``kind``, ``bearing`` (rad), ``range`` (m; NaN for a bearing),
        ``sensor_x``, ``sensor_y`` (m).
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
    t_state: float = 0.0
    next_tick: float = 0.0
    legs: FloatArray = field(default_factory=lambda: np.zeros((0, 2, 2)))
    home: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    last_look: FloatArray = field(default_factory=lambda: np.zeros(0))
    #: optical: each member's cued track id (-1: none) and the cue-ready tracks' (x, P)
    cues: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    tracks: dict[int, tuple[FloatArray, FloatArray]] = field(default_factory=dict)
    cue_goals: dict[int, FloatArray] = field(default_factory=dict)
    #: the group's sensor model (optical or radar; None: a jammer)
    sensor: Any = None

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
        self.radar = threat_radar(mx, scn.emitters[self.threat_index].scan_rate_deg_s)
        self.weights = PathWeights(mx.costs.k_d, mx.costs.k_v)
        self.groups = [self._group(g) for g in mx.groups()]
        self.radar_on = mx.team == "mixed"
        self.exposure = 0.0
        self._last: tuple[float, float] | None = None  # (t, hazard) of the last step
        self.phase = "hold"
        self.jamming = False
        self.t_release: float | None = None
        self.rows: list[tuple[Any, ...]] = []
        # t, platform, kind, bearing, range, sensor x, sensor y
        self.looks: list[tuple[float, int, int, float, float, float, float]] = []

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
        state = UavState(pos, heading, speed.copy(), accel)
        sensor = (_optical(g) if g.kind == "optical" else _radar(g) if g.kind == "aircraft"
                  else None)
        return _Group(cfg=g, ids=[m.id for m in g.members], motion=motion, state=state,
                      sensor=sensor,
                      legs=np.full((n, 2, 2), np.nan), home=pos.copy(),
                      last_look=np.full(n, -np.inf), cues=np.full(n, -1, dtype=np.int64))

    # -- what the loop asks ---------------------------------------------------------------
    def next_time(self) -> float:
        """The next group tick, s."""
        return min((g.next_tick for g in self.groups), default=math.inf)

    def jammer_positions(self, t: float) -> FloatArray:
        """(J, 2) every jammer's position at ``t``, m."""
        pos = [g.at(t).pos for g in self.groups if g.kind == "jammer"]
        return np.concatenate(pos) if pos else np.zeros((0, 2))

    def aircraft_position(self, t: float) -> FloatArray | None:
        """The aircraft's position (2,) at ``t``, m, or None."""
        for g in self.groups:
            if g.kind == "aircraft":
                return np.asarray(g.at(t).pos[0])
        return None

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
        jam = self.jammer_positions(t)
        ac = self.aircraft_position(t)
        js_true = -math.inf
        lam = 0.0
        sigma = math.nan
        if ac is not None:
            on = np.full(len(jam), self.jamming)
            s = float(sinr(self.radar, threat_true, ac, jam, on))
            lam = float(hazard_rate(self.radar, detection_probability(self.radar, s)))
            sigma = math.degrees(float(angle_noise(self.radar, s)))
            if len(jam):
                js_true = float(db(jamming_to_signal(self.radar, threat_true, ac, jam, on)))
        if self._last is not None:
            t0, lam0 = self._last
            self.exposure += 0.5 * (lam0 + lam) * (t - t0)
        self._last = (t, lam)
        est = self._threat_estimate(tracker, t)
        self._phase(t, est, ac, jam)
        for g in self.groups:
            if g.next_tick > t:
                continue
            if g.kind == "optical":
                self._cue(g, tracker, t)
                self._look_optical(g, t, tracker, emitters_true, record_track)
            elif g.kind == "aircraft":
                self._look_radar(g, t, tracker, est, threat_true, record_track)
            est = self._threat_estimate(tracker, t)
            self._decide(g, t, est, es_pos)
            g.next_tick = t + g.motion.interval
            st = g.state
            for i, pid in enumerate(g.ids):
                self.rows.append((t, pid, KIND_CODES[g.kind], st.pos[i, 0], st.pos[i, 1],
                                  st.heading[i], st.speed[i], PHASES.index(self.phase),
                                  self.jamming, js_true, lam, self.exposure, sigma,
                                  bool(contains(self.zones, st.pos[i])),
                                  self._dist(est, st.pos[i])))

    @staticmethod
    def _dist(est: tuple[FloatArray, FloatArray] | None, p: FloatArray) -> float:
        if est is None:
            return math.nan
        return float(np.hypot(*(p - est[0])))

    def _threat_estimate(self, tracker: Any, t: float) -> tuple[FloatArray, FloatArray] | None:
        """The threat's track predicted to ``t``: position (2,), covariance (2, 2); None
        while it has no active track.
        """
        if self.threat_id not in tracker.active(t):
            return None
        x, p = tracker.position(self.threat_id, t)
        return np.asarray(x), np.asarray(p)

    def localized(self, est: tuple[FloatArray, FloatArray] | None) -> bool:
        """Whether the track's 95 % semi-major axis is within the strike accuracy."""
        return est is not None and float(ellipse_semi_major(est[1])) <= self.mx.strike_accuracy_m

    def _phase(self, t: float, est: tuple[FloatArray, FloatArray] | None,
               ac: FloatArray | None, jam: FloatArray) -> None:
        """The jammers radiate once the threat is localized; the aircraft ingresses once it
        is also jammed, egresses after release (within 500 m of the release range).
        """
        if self.localized(est):
            self.jamming = len(jam) > 0
        if ac is None or est is None:
            return
        d = float(np.hypot(*(ac - est[0])))
        if self.phase == "hold" and self.localized(est) and self.jamming:
            self.phase = "ingress"
        elif self.phase == "ingress" and d <= self.mx.release_range_m + 500.0:
            self.phase = "egress"
            self.t_release = t

    def _cue(self, g: _Group, tracker: Any, t: float) -> None:
        """Each optical member's track (:func:`hmpc.planning.roles.assign_cues`): among the
        active tracks whose 95 % ellipse fits the field of view at the intended range, the
        assignment of least total time to the cue points; ``g.cues`` (U,) track ids, -1
        for a member without one.
        """
        opt = g.sensor
        r = g.cfg.optical.intended_range_m
        ids = [k for k in tracker.active(t)]
        ready = []
        for k in ids:
            x, p = tracker.position(k, t)
            if bool(cue_ready(opt, p, r)):
                ready.append((k, np.asarray(x), np.asarray(p)))
        g.tracks = {k: (x, p) for k, x, p in ready}
        goals = np.array([[optical_goal(x, p, g.state.pos[i], r, True, self.zones, _KEEP_OUT)
                           for _, x, p in ready] for i in range(len(g.ids))]
                         ).reshape(len(g.ids), len(ready), 2)
        g.cues = assign_cues(g.state.pos, g.motion.dynamics.cruise_speed, goals,
                             [k for k, _, _ in ready])
        # each cued member's cue point, for its goal (_goals)
        column = {k: j for j, (k, _, _) in enumerate(ready)}
        g.cue_goals = {i: goals[i, column[int(k)]] for i, k in enumerate(g.cues) if k >= 0}

    def _look_optical(self, g: _Group, t: float, tracker: Any, emitters_true: FloatArray,
                      record_track: Any) -> None:
        """Each cued optical member that sees its track's emitter inside its cone reports
        a bearing, fused by the bearing EKF.
        """
        opt = g.sensor
        pos = g.state.pos
        for i, k in enumerate(g.cues):
            if k < 0 or t - g.last_look[i] < opt.frame_interval - 1e-9:
                continue
            x_k = g.tracks[int(k)][0]
            pointing = math.atan2(x_k[1] - pos[i, 1], x_k[0] - pos[i, 0])
            truth = emitters_true[self.emitter_index[int(k)]]
            if not bool(opt.sees(pos[i], pointing, truth)):
                continue
            b = opt.measure(self.rng, pos[i], truth)
            x, p = tracker.predicted(int(k), t)
            xu, pu, _, _ = bearing_update(x, p, b, pos[i], opt.bearing_sigma)
            tracker.table.set_posterior(int(k), t, xu, pu)
            g.last_look[i] = t
            self.looks.append((t, g.ids[i], 0, b, math.nan, pos[i, 0], pos[i, 1]))
            record_track(t, int(k), xu, pu)

    def _look_radar(self, g: _Group, t: float, tracker: Any,
                    est: tuple[FloatArray, FloatArray] | None, threat_true: FloatArray,
                    record_track: Any) -> None:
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
            self.looks.append((t, g.ids[i], 2, math.atan2(d[1], d[0]), float(np.hypot(*d)),
                               pos[i, 0], pos[i, 1]))
            _, xu, pu = tracker.estimate(k)
            record_track(t, k, xu, pu)

    def _decide(self, g: _Group, t: float, est: tuple[FloatArray, FloatArray] | None,
                es_pos: FloatArray) -> None:
        """One vectorized one-step decision of group ``g`` at ``t``; the command applies."""
        mx = self.mx
        state = g.state
        zones = self.zones
        goals = self._goals(g, t, est)
        if g.kind == "aircraft" and self.phase == "hold" and est is not None:
            radius = mx.lethal_range_m + _THREE_SIGMA * float(
                ellipse_semi_major(est[1], chi2=1.0)) + mx.hold_margin_m
            if float(np.hypot(*(state.pos[0] - est[0]))) > radius:
                zones = merged(zones, lethal_disc(est[0], radius))
        interval = g.motion.interval
        cruise = g.motion.dynamics.cruise_speed
        for i in range(len(g.ids)):
            near = float(np.hypot(*(goals[i] - state.pos[i]))) <= (
                _AT_GOAL_STEPS * cruise[i] * interval)
            g.legs[i] = np.nan if near else leg_to(state.pos[i], goals[i], zones, self.margin)
        opts = g.motion.options(state)
        q, v = g.motion.end_states(state, opts)
        ok = g.motion.admissible(state, zones, q)
        cost = path_cost_of(q, v, g.legs, cruise, self.weights)
        if est is not None:
            cost = cost + self._role_cost(g, t, q, est, es_pos)
        if not g.motion.fixed:  # an idealized member at its goal stops
            at_goal = ~np.isfinite(g.legs).all(axis=(1, 2))
            cost[at_goal, :-1] += 1.0
        if g.kind == "aircraft" and est is not None:
            ok = ok & self._aircraft_rule(q, est, t)
        choice = choose(cost, ok, q, zones)
        heading, speed, accel = g.motion.command_of(opts, choice)
        g.state = g.motion.apply(state, heading, speed, accel)

    def _aircraft_rule(self, q: FloatArray, est: tuple[FloatArray, FloatArray],
                       t: float) -> Any:
        """(U, P) the hard rule: an option ending within the lethal range (inflated by the
        track's 3-sigma semi-major axis) is admissible only if the threat is localized and
        the option's J/S, with the jammers where they are, clears ``js_required_db`` by
        :data:`JS_MARGIN_DB`.  While holding the lethal disc is also a zone.
        """
        mx = self.mx
        radius = mx.lethal_range_m + _THREE_SIGMA * float(ellipse_semi_major(est[1], chi2=1.0))
        inside = np.hypot(q[..., 0] - est[0][0], q[..., 1] - est[0][1]) <= radius
        if not self.localized(est) or not self.jamming:
            return ~inside
        jam = self.jammer_positions(t)
        _, js = aircraft_cost(self.radar, q, est[0], jam, np.ones(len(jam), bool), 0.0)
        return ~inside | (js >= mx.js_required_db + JS_MARGIN_DB)

    def _goals(self, g: _Group, t: float, est: tuple[FloatArray, FloatArray] | None
               ) -> FloatArray:
        """Each member's goal (U, 2), m (:mod:`hmpc.planning.roles`)."""
        pos = g.state.pos
        if est is None:
            return g.home
        keep = _KEEP_OUT
        if g.kind == "optical":
            r = g.cfg.optical.intended_range_m
            out = []
            for i, k in enumerate(g.cues):
                if k >= 0:  # cued: the track's cue point (found by _cue)
                    out.append(g.cue_goals[i])
                else:  # waiting: the threat's staging point
                    out.append(optical_goal(est[0], est[1], pos[i], r, False, self.zones,
                                            _KEEP_OUT))
            return np.stack(out)
        if g.kind == "jammer":
            ac = self.aircraft_position(t)
            if ac is None:
                return g.home
            return np.stack([jammer_station(est[0], ac, self.zones, keep, 2000.0)
                             for _ in g.ids])
        ac = pos[0]
        return aircraft_goal(self.phase, est[0], ac, g.home[0], self.mx.release_range_m)[None]

    def _role_cost(self, g: _Group, t: float, q: FloatArray,
                   est: tuple[FloatArray, FloatArray], es_pos: FloatArray) -> FloatArray:
        c = self.mx.costs
        if g.kind == "optical":
            opt = g.sensor
            cued = g.cues >= 0
            x = np.stack([g.tracks[int(k)][0] if k >= 0 else est[0] for k in g.cues])
            p = np.stack([g.tracks[int(k)][1] if k >= 0 else est[1] for k in g.cues])
            info = opt.information(x[:, None, :] - q)
            return optical_cost(q, x, p, info, cued, c.k_lambda)
        if g.kind == "jammer":
            ac = self.aircraft_position(t)
            if ac is not None:
                air = [a for a in self.groups if a.kind == "aircraft"][0]
                ac = ac + air.state.vel[0] * air.motion.interval
            c_j, _ = jammer_cost(self.radar, q, est[0], ac, es_pos if self.jamming else
                                 np.zeros((0, 2)), g.state.pos, math.radians(self.mx.mask_deg),
                                 c.k_js if self.jamming else 0.0, c.k_mask,
                                 c.k_align if self.jamming else 0.0)
            return c_j
        jam = self.jammer_positions(t)
        c_x, _ = aircraft_cost(self.radar, q, est[0], jam, np.full(len(jam), self.jamming),
                               c.k_exposure)
        return c_x

    # -- the record -----------------------------------------------------------------------
    def record(self) -> PlatformRecord:
        """What the run keeps of the platforms."""
        looks = np.array(self.looks, dtype=float).reshape(-1, 7)
        return PlatformRecord(
            table=self.columns(),
            looks={"t": looks[:, 0], "platform": looks[:, 1].astype(np.int64),
                   "kind": looks[:, 2].astype(np.int64), "bearing": looks[:, 3],
                   "range": looks[:, 4], "sensor_x": looks[:, 5], "sensor_y": looks[:, 6]},
            exposure=self.exposure, t_release=self.t_release)

    def columns(self) -> dict[str, np.ndarray]:
        """``platforms.parquet``'s columns (hmpc.io.columns)."""
        names = ("t", "platform", "kind", "x", "y", "heading", "speed", "phase", "jamming",
                 "js_db", "hazard", "exposure", "threat_sigma_deg", "in_zone", "threat_range")
        if not self.rows:
            cols = [np.zeros(0) for _ in names]
        else:
            cols = [np.array(c) for c in zip(*self.rows, strict=True)]
        out = dict(zip(names, cols, strict=True))
        for k in ("platform", "kind", "phase"):
            out[k] = out[k].astype(np.int64)
        for k in ("jamming", "in_zone"):
            out[k] = out[k].astype(bool)
        for k in ("t", "x", "y", "heading", "speed", "js_db", "hazard", "exposure",
                  "threat_sigma_deg", "threat_range"):
            out[k] = out[k].astype(float)
        return out


def threat_quality(scn: Scenario, sensor: Any, tracks: dict[str, np.ndarray],
                   detections: dict[str, np.ndarray], looks: dict[str, np.ndarray],
                   truth_at: Any, q: float, kernels: str) -> Any:
    """The threat's PCRLB and NEES with every sensor of the mixed team: the ES detections
    and the platforms' looks (optical bearings, radar fixes) in one information recursion
    (:func:`hmpc.bounds.pcrlb.pcrlb` with ``det_info``; each look's information at the true
    geometry: :meth:`OpticalSensor.information`, :meth:`ActiveRadar.information`).
    """
    from hmpc.bounds.pcrlb import pcrlb, track_quality_with
    from hmpc.core.linalg import inv

    mx = scn.mixed
    assert mx is not None
    groups = {m.id: g for g in mx.groups() for m in g.members}
    sel = detections["emitter"] == mx.threat_emitter
    n_es = int(sel.sum())
    t = np.concatenate([detections["t"][sel], looks.get("t", np.zeros(0))])
    ux = np.concatenate([detections["uav_x"][sel], looks.get("sensor_x", np.zeros(0))])
    uy = np.concatenate([detections["uav_y"][sel], looks.get("sensor_y", np.zeros(0))])
    who = np.concatenate([np.full(n_es, -1), looks.get("platform", np.zeros(0, np.int64))])
    order = np.argsort(t, kind="stable")
    merged = {"t": t[order], "uav_x": ux[order], "uav_y": uy[order],
              "emitter": np.full(len(t), mx.threat_emitter)}
    who = who[order]
    fisher = getattr(sensor, "fisher_information", None)

    def info_of(delta: FloatArray) -> FloatArray:
        out = np.empty((len(delta), 2, 2))
        es = who < 0
        if es.any():
            d = delta[es]
            out[es] = (fisher(d) if fisher is not None and scn.pcrlb == "exact"
                       else np.stack([inv(r) for r in sensor.covariance(d)]))
        for pid in np.unique(who[~es]):
            rows = who == pid
            g = groups[int(pid)]
            model = _optical(g) if g.kind == "optical" else _radar(g)
            out[rows] = model.information(delta[rows])
        return out

    def bound_at(det_t: FloatArray, delta: FloatArray, sample_t: FloatArray) -> FloatArray:
        if not len(det_t):
            return np.asarray(pcrlb(det_t, np.zeros((0, 2, 2)), sample_t, q,
                                    scn.tracker.init_velocity_sigma, kernels=kernels))
        info = info_of(delta)
        cov = np.zeros((len(det_t), 2, 2))
        cov[0] = inv(info[0])  # the first is an ES fix (a look needs a track)
        return np.asarray(pcrlb(det_t, cov, sample_t, q, scn.tracker.init_velocity_sigma,
                                det_info=info, kernels=kernels))

    return track_quality_with(tracks, merged, truth_at, mx.threat_emitter, bound_at)


def _optical(g: PlatformGroup) -> OpticalSensor:
    o = g.optical
    return OpticalSensor(bearing_sigma=o.bearing_sigma_mrad * 1e-3,
                         half_fov=math.radians(o.fov_deg) / 2, max_range=o.max_range_m,
                         frame_interval=o.frame_interval_s)


def _radar(g: PlatformGroup) -> ActiveRadar:
    r = g.radar
    return ActiveRadar(range_sigma=r.range_sigma_m, bearing_sigma=math.radians(r.bearing_sigma_deg),
                       max_range=r.max_range_m, min_revisit=r.min_revisit_s,
                       revisit_threshold=r.revisit_threshold_m)
