"""One-step controllers of a mixed team's platform groups (issue 33; not in the thesis).

Each group (optical UAVs, jammer UAVs, the manned aircraft) keeps the thesis's one-step
form (section 4.5): every member evaluates every control option of its dynamics over one
update interval ``T`` at once, as (members, options) arrays, and takes the admissible option
of least cost

    C = C_d + C_v + C_role ,      C_d + C_v = k_d d^2 + k_v v_diff^2   (equation 6.5)

from its planner leg (:mod:`hmpc.planning.roles`), with ``C_role`` the kind's own term:

- **optical:** ``C_E = k_lambda lambda_max`` of the cued track's expected posterior after one
  bearing from the option's end point (:meth:`hmpc.sensors.optical.model.OpticalSensor.
  information`), as the ES UAVs' C_E;
- **jammer:** ``C_J + C_M``: ``C_J = -k_js J/S`` (dB, floored at -30 dB) along the
  aircraft's predicted line of sight, from the option's end point and the threat's estimate
  (:func:`hmpc.world.threat.jamming_to_signal`), and ``C_M = k_mask`` per ES UAV whose view of
  the threat the option would mask (:func:`hmpc.world.threat.masked`): the trade between
  protecting the aircraft and blinding our own ES sensors;
- **aircraft:** ``C_X = k_exposure lambda``, the threat's detection hazard rate at the option's
  end point given the jammers where they are (:func:`hmpc.world.threat.hazard_rate`).

Admissibility is the group's dynamics' own no-fly-zone guarantee: idealized, the option's
straight segment must not enter a zone (chapter 4; stopping is always admissible);
fixed-wing, Algorithm 5.1's look-ahead with the loiter terminal set
(:func:`hmpc.control.fixed_wing.admissible_options`, docs/safety.md).  The aircraft's zones add
the threat's lethal disc while it is not cleared (:func:`lethal_disc`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hmpc.control.costs import path_terms, posterior_lambda_max
from hmpc.control.fixed_wing import LookaheadParams, admissible_options
from hmpc.control.terminal import LoiterSet, loiter_accelerations
from hmpc.core.arrays import BoolArray, FloatArray, IntArray
from hmpc.core.geometry import Zones, distance_to_zones, make_zones, segments_intersect
from hmpc.core.linalg import inv
from hmpc.world.dynamics import (
    ControlOptions,
    FixedWingDynamics,
    IdealizedDynamics,
    UavState,
    velocity,
)
from hmpc.world.threat import (
    ThreatRadar,
    angle_between,
    db,
    detection_probability,
    hazard_rate,
    jamming_to_signal,
    levels,
)

__all__ = [
    "GroupMotion", "PathWeights", "aircraft_cost", "choose", "jammer_cost", "lethal_disc",
    "optical_cost", "path_cost_of",
]

#: The J/S floor of C_J, dB: a jammer out of every beam still prefers being nearer.
JS_FLOOR_DB = -30.0


@dataclass(frozen=True)
class PathWeights:
    """``k_d`` (1/m^2) and ``k_v`` (s^2/m^2) of C_d + C_v (equation 6.5)."""

    k_d: float
    k_v: float


@dataclass(frozen=True)
class GroupMotion:
    """A group's dynamics over one update interval, and its no-fly-zone check.

    Attributes
    ----------
    dynamics : IdealizedDynamics or FixedWingDynamics
    interval : float, s
        The group's update interval T.
    look : LookaheadParams or None
        Fixed-wing: Algorithm 5.1 with the loiter terminal set.
    margin : float, m
        The controller's zone margin.
    """

    dynamics: IdealizedDynamics | FixedWingDynamics
    interval: float
    look: LookaheadParams | None
    margin: float

    @staticmethod
    def idealized(speed: FloatArray, heading_increment: float, interval: float,
                  margin: float) -> GroupMotion:
        """Chapter 4's idealized UAV: headings every ``heading_increment`` (rad) and stop."""
        return GroupMotion(IdealizedDynamics(np.asarray(speed, float), heading_increment,
                                             allow_stop=True), interval, None, margin)

    @staticmethod
    def fixed_wing(speed: FloatArray, max_accel: float, interval: float, margin: float,
                   n_steps: int = 7) -> GroupMotion:
        """Chapter 5's fixed-wing UAV: section 5.1's 11 accelerations scaled to
        ``max_accel`` (m/s^2), Algorithm 5.1 over ``n_steps`` with the loiter terminal set.
        """
        scale = max_accel / 5.0
        acc = scale * np.array([-5.0, -5 / 2, -5 / 4, -5 / 8, -5 / 16, 0.0, 5 / 16, 5 / 8,
                                5 / 4, 5 / 2, 5.0])
        subset = np.array([0.0, max_accel, -max_accel])
        look = LookaheadParams(
            variant="dfs", n_steps=n_steps, subset=subset,
            terminal=LoiterSet(loiter_accelerations(subset), chord_time=interval / 3))
        return GroupMotion(FixedWingDynamics(np.asarray(speed, float), acc, interval), interval,
                           look, margin)

    @property
    def fixed(self) -> bool:
        """Whether the group flies fixed-wing dynamics."""
        return isinstance(self.dynamics, FixedWingDynamics)

    def options(self, state: UavState) -> ControlOptions:
        """Every member's control options (U, P)."""
        return self.dynamics.options(state)

    def end_states(self, state: UavState, opts: ControlOptions) -> tuple[FloatArray, FloatArray]:
        """Position and velocity (U, P, 2) of every option after ``interval``."""
        if isinstance(self.dynamics, FixedWingDynamics):
            return self.dynamics.option_states(state, self.interval)
        v = velocity(opts.heading, opts.speed)
        return state.pos[:, None, :] + v * self.interval, v

    def admissible(self, state: UavState, zones: Zones, q: FloatArray) -> BoolArray:
        """(U, P) whether each option keeps the dynamics' no-fly-zone guarantee."""
        if isinstance(self.dynamics, FixedWingDynamics):
            assert self.look is not None
            _, _, ok = admissible_options(state, self.dynamics, zones, self.margin, self.look)
            return ok
        if zones.empty:
            return np.ones(q.shape[:2], dtype=bool)
        a = np.broadcast_to(state.pos[:, None, :], q.shape)
        ok = ~segments_intersect(zones, a, q, self.margin)
        ok[:, -1] = True  # stop (allow_stop): the UAV stays where it is, outside
        return np.asarray(ok)

    def command_of(self, opts: ControlOptions, choice: IntArray) -> tuple[FloatArray, FloatArray,
                                                                         FloatArray | None]:
        """Heading, speed (U,) and acceleration (U,) or None of the chosen options."""
        rows = np.arange(len(choice))
        acc = None if opts.accel is None else np.asarray(opts.accel)[rows, choice]
        return (np.asarray(opts.heading)[rows, choice], np.asarray(opts.speed)[rows, choice],
                acc)

    def advance(self, state: UavState, dt: float) -> UavState:
        """The members' motion over ``dt`` s under the applied commands."""
        return self.dynamics.advance(state, dt)

    def apply(self, state: UavState, heading: FloatArray, speed: FloatArray,
              accel: FloatArray | None) -> UavState:
        """The chosen command takes effect."""
        if isinstance(self.dynamics, FixedWingDynamics):
            return UavState(state.pos, state.heading, state.speed, accel)
        return UavState(state.pos, heading, speed, None)


def path_cost_of(q: FloatArray, v: FloatArray, legs: FloatArray, speed: FloatArray,
                 w: PathWeights) -> FloatArray:
    """C_d + C_v (U, P) of option ends ``q``, velocities ``v`` (U, P, 2) against each
    member's leg (U, 2, 2); 0 for a member without a leg (NaN).
    """
    has = np.asarray(np.isfinite(legs).all(axis=(1, 2)))
    safe = np.where(has[:, None, None], legs, 0.0)
    c_d, c_v = path_terms(q, v, safe[:, None, :, :], speed[:, None], w.k_d, w.k_v)
    return np.asarray(np.where(has[:, None], c_d + c_v, 0.0))


def optical_cost(q: FloatArray, pointing_pos: FloatArray, p_pos: FloatArray,
                 information: FloatArray, cued: BoolArray, k_lambda: float) -> FloatArray:
    """C_E (U, P) = k_lambda lambda_max of the cued track's posterior after one bearing
    from each option end ``q`` (U, P, 2).

    Parameters
    ----------
    q : (U, P, 2) float array, m
        Option end points.
    pointing_pos : (U, 2) float array, m
        Each member's cued track's predicted position (anything where not cued).
    p_pos : (U, 2, 2) float array, m^2
        Its predicted position covariance.
    information : (U, P, 2, 2) float array, 1/m^2
        One bearing's Fisher information from each option end.
    cued : (U,) bool array
        Members with a cue; the others cost 0.
    k_lambda : float, 1/m^2
        The weight of lambda_max.
    """
    prior = np.stack([inv(p) if c else np.eye(2) for p, c in zip(p_pos, cued, strict=True)])
    lam_max = posterior_lambda_max(prior[:, None, :, :] + information)
    return np.asarray(np.where(cued[:, None], k_lambda * lam_max, 0.0))


def jammer_cost(radar: ThreatRadar, q: FloatArray, threat: FloatArray,
                aircraft: FloatArray | None, es_pos: FloatArray, others: FloatArray,
                mask_angle: float, k_js: float, k_mask: float,
                k_align: float = 0.0) -> tuple[FloatArray, FloatArray]:
    """C_J + C_A + C_M (U, P) of jammer option ends ``q`` (U, P, 2), and the J/S (dB) each
    gives.  ``C_A = k_align (theta / half_beamwidth)^2``, ``theta`` the angle at the threat
    between the option end and the aircraft: J/S steps at the main beam's edge, so C_J alone
    gives no pull toward the beam's centre; C_A does (hmpc's, not a physical cost).

    ``threat`` (2,): the threat's estimate; ``aircraft`` (2,): its predicted position (None:
    no aircraft, C_J = 0); ``es_pos`` (E, 2): the ES UAVs held where they are; ``others``
    (U, 2): the group's members where they are (each option is evaluated with the others
    held, the thesis's coordinate-wise approximation; their jamming adds).
    """
    n_u, n_p = q.shape[:2]
    if aircraft is None:
        c_j = np.zeros((n_u, n_p))
        js = np.full((n_u, n_p), -np.inf)
    else:
        # each member at its option, the other members where they are
        jam = np.broadcast_to(others[None, None, :, :], (n_u, n_p, n_u, 2)).copy()
        rows = np.arange(n_u)
        jam[rows, :, rows, :] = q
        js = db(jamming_to_signal(radar, threat, aircraft, jam))
        c_j = -k_js * np.maximum(js, JS_FLOOR_DB)
        if k_align > 0:
            theta = angle_between(threat, aircraft, q)
            c_j = c_j + k_align * (theta / radar.half_beamwidth) ** 2
    if len(es_pos) == 0:
        return c_j, js
    hits = np.zeros((n_u, n_p))
    for e in es_pos:
        hits += _masks_one(e, threat, q, mask_angle)
    return c_j + k_mask * hits, js


def _masks_one(receiver: FloatArray, threat: FloatArray, q: FloatArray,
               mask_angle: float) -> FloatArray:
    """(U, P) 1.0 where a jammer at ``q`` would mask the threat from ``receiver``."""
    return np.asarray(angle_between(receiver, threat, q) < mask_angle, dtype=float)


def aircraft_cost(radar: ThreatRadar, q: FloatArray, threat: FloatArray, jammers: FloatArray,
                  on: BoolArray, k_exposure: float) -> tuple[FloatArray, FloatArray]:
    """C_X (U, P) = k_exposure times the hazard rate at each option end ``q`` (U, P, 2),
    the threat at its estimate ``threat`` (2,), the jammers (J, 2) where they are; and the
    J/S (dB) each end would have.
    """
    jm = np.broadcast_to(jammers[None, None], q.shape[:2] + jammers.shape)
    snr, jnr = levels(radar, threat, q, jm, on)
    lam = hazard_rate(radar, detection_probability(radar, snr / (1.0 + jnr)))
    js = db(jnr / snr) if len(jammers) else np.full(q.shape[:2], -np.inf)
    return np.asarray(k_exposure * lam), js


def lethal_disc(centre: FloatArray, radius: float) -> Zones:
    """The threat's lethal disc as a zone the aircraft may not enter (m)."""
    return make_zones([("lethal-range", [(float(centre[0]), float(centre[1]), radius)], [])])


def merged(zones: Zones, extra: Zones) -> Zones:
    """``zones`` and ``extra`` as one set (circles and polygons)."""
    return Zones(
        circles=np.concatenate([zones.circles, extra.circles]),
        circle_zone=np.concatenate([zones.circle_zone, extra.circle_zone + zones.n_zones]),
        polygons=tuple(zones.polygons) + tuple(extra.polygons),
        polygon_zone=np.concatenate([zones.polygon_zone,
                                     extra.polygon_zone + zones.n_zones]).astype(np.int64),
        names=tuple(zones.names) + tuple(extra.names),
    )


def choose(cost: FloatArray, ok: BoolArray, q: FloatArray, zones: Zones) -> IntArray:
    """Each member's admissible option of least cost; a member with none takes the option
    ending farthest from every zone (never reached with the loiter terminal set once the
    start is admissible, nor by an idealized member, whose stop is admissible).
    """
    masked_cost = np.where(ok, cost, np.inf)
    choice = np.argmin(masked_cost, axis=1)
    none = ~ok.any(axis=1)
    if none.any():
        for i in np.flatnonzero(none):
            choice[i] = int(np.argmax(distance_to_zones(zones, q[i])))
    return np.asarray(choice, dtype=np.int64)
