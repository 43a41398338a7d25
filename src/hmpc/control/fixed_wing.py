"""The fixed-wing one-step-ahead controller (thesis chapter 5).

Every ``T`` = 3 s each UAV picks one of its transverse accelerations (section 5.1).  A
first-step control is admissible only if Algorithm 5.1 finds a zone-free continuation
(:mod:`hmpc.control.lookahead`).  Costs are those of section 4.5 evaluated at the state the
control reaches after ``T``, plus the range cost C_R of section 5.4 (by default).

Algorithm 5.2 (the improved approximation to one-step-ahead dynamic programming): the other
UAVs are not held at their current states but extrapolated over ``T`` with zero turn rate,
and as the loop over UAVs proceeds each UAV's chosen state replaces its reference.  With
``extrapolate=False`` the chapter 4 approximation (others held at their current states,
all UAVs evaluated at once) is used instead.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from hmpc.control.breakdown import (
    Choice,
    one_step_sensor_positions,
    sequential_sensor_positions,
    terms_of,
)
from hmpc.control.evaluation import OptionSet, evaluate_options, evaluate_sequential
from hmpc.control.lookahead import Variant, arc_clear, can_avoid
from hmpc.control.one_step import ControllerParams, TargetPrediction
from hmpc.control.terminal import LoiterSet, loiter_reach
from hmpc.core.arrays import FloatArray, IntArray
from hmpc.core.backend import compiled
from hmpc.core.components import (
    ClosedFormInformation,
    Command,
    Context,
    MeasurementModel,
    TickSchedule,
    closed_form,
)
from hmpc.core.geometry import Zones, distance_to_zones
from hmpc.world.dynamics import FixedWingDynamics, UavState, coordinated_turn


@dataclass(frozen=True)
class LookaheadParams:
    """Algorithm 5.1 settings.

    Attributes
    ----------
    variant : {"dfs", "hard-turns", "none"}
    n_steps : int
        N_s, updates looked ahead including the first (thesis: 7).
    subset : (K,) float array, m/s^2
        Controls tried at steps 2..N_s (thesis: 0, +5, -5).
    terminal : LoiterSet or None
        The safe terminal set (:mod:`hmpc.control.terminal`): every continuation must end
        on a clear loiter circle, which makes the look-ahead recursively feasible.  None:
        Algorithm 5.1 as written.
    table : bool
        ``numerics.lookahead_table``: the cheap proofs of the search from a rotated
        manoeuvre table (:func:`hmpc.control.lookahead.can_avoid`).
    kernels : {"numpy", "numba"}
        ``numerics.kernels``: "numba" answers the depth-first search's question (variant
        "dfs") compiled and conservatively (:mod:`hmpc.kernels.numba.lookahead`), in place
        of the numpy search and of the table proofs.
    """

    variant: Variant
    n_steps: int
    subset: FloatArray
    terminal: LoiterSet | None = None
    table: bool = False
    kernels: str = "numpy"


@dataclass(frozen=True)
class FixedWingDecision:
    """Chosen acceleration per UAV (m/s^2), option index, and the cost table (U, P)."""

    accel: FloatArray
    choice: IntArray
    cost: FloatArray
    admissible: NDArray[np.bool_]


def admissible_options(
    state: UavState, dyn: FixedWingDynamics, zones: Zones, margin: float, look: LookaheadParams,
    shared: bool = True,
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Option end states (U, P, 2) after T and which pass Algorithm 5.1, all UAVs at once.

    UAVs farther from every zone than they can fly in N_s updates skip the search: every
    option of theirs is admissible.  ``shared``: :func:`can_avoid`'s prefix-tree proofs
    (the same answer, bit for bit) or its reference level-by-level loop.  With
    ``look.kernels = "numba"`` (and ``shared``, variant "dfs") the near UAVs' options are
    decided by :func:`hmpc.kernels.numba.lookahead.admissible_numba`, which admits a subset
    of what this function admits otherwise (equal but within 1e-6 m of an inflated zone).
    """
    n_u, n_p = len(state.pos), len(dyn.accelerations)
    t = dyn.update_interval
    q, v = dyn.option_states(state, t)
    ok = np.ones((n_u, n_p), dtype=bool)
    if zones.empty:
        return q, v, ok
    reach = state.speed * t * look.n_steps + margin
    if look.terminal is not None:
        reach = reach + loiter_reach(state.speed, look.terminal)
    near = np.flatnonzero(distance_to_zones(zones, state.pos) <= reach)
    if len(near) == 0:
        return q, v, ok
    if look.kernels == "numba" and shared and look.variant == "dfs":
        ok[near] = compiled("admissible_numba")(zones, state.pos[near], state.vel[near],
                                    dyn.accelerations, look.subset, look.n_steps, t, margin,
                                    look.terminal)
        return q, v, ok
    pos0 = np.broadcast_to(state.pos[near, None, :], (len(near), n_p, 2))
    vel0 = np.broadcast_to(state.vel[near, None, :], (len(near), n_p, 2))
    acc = np.broadcast_to(dyn.accelerations[None, :], (len(near), n_p))
    first, _, _ = arc_clear(zones, pos0, vel0, acc, t, margin)
    sub = first.copy()
    idx = np.flatnonzero(first.ravel())
    sub.ravel()[idx] = can_avoid(
        zones, q[near].reshape(-1, 2)[idx], v[near].reshape(-1, 2)[idx], look.subset,
        look.n_steps - 1, t, margin, look.variant, look.terminal, shared=shared,
        table=look.table and shared,
    )
    ok[near] = sub
    return q, v, ok


def decide_fixed_wing(
    state: UavState,
    dyn: FixedWingDynamics,
    targets: TargetPrediction,
    assignment: IntArray,
    legs: FloatArray,
    zones: Zones,
    sensor: MeasurementModel,
    params: ControllerParams,
    look: LookaheadParams,
    extrapolate: bool = True,
    shared: bool = True,
) -> FixedWingDecision:
    """Algorithm 5.2 (or the chapter 4 approximation) with Algorithm 5.1's admissibility.

    An option excluded by the minimum range only (``min_range_mode = "exclude"``) is never
    preferred to a zone-admissible one: a UAV whose admissible options all violate the
    minimum range takes the admissible option ending farthest from the nearest target.
    Only a UAV none of whose options passes the look-ahead (impossible with the terminal
    set once the start is admissible; possible with Algorithm 5.1 as written) takes the
    option ending farthest from every zone.

    Parameters
    ----------
    state : UavState
        Current states (with the applied accelerations).
    dyn : FixedWingDynamics
        Speeds, acceleration options and T.
    targets : TargetPrediction
        Active tracks predicted to t + T.
    assignment : (U,) int array
        Index of each UAV's assigned target among ``targets``, -1 if none.
    legs : (U, 2, 2) float array, m
        Planner legs (NaN for unassigned).
    zones : Zones
        No-fly zones.
    sensor : MeasurementModel
        ES sensor model.
    params : ControllerParams
        Cost weights, minimum range, margin.
    look : LookaheadParams
        Algorithm 5.1 settings.
    extrapolate : bool
        Algorithm 5.2 (True) or others held at their current states (False).
    shared : bool
        Algorithm 5.2 through :func:`evaluate_sequential` (the shared terms computed once
        per decision; the same bits) and the look-ahead's prefix-tree proofs, or the
        reference loop of one :func:`evaluate_options` per UAV and the reference look-ahead.
    """
    q, v, ok, none = _admissible_with_slack(state, dyn, zones, params.nfz_margin, look, shared)
    deviation = np.broadcast_to(np.abs(dyn.accelerations)[None, :], ok.shape)
    n_u = len(state.pos)
    cost = np.empty(ok.shape)
    choice = np.empty(n_u, dtype=np.int64)
    es = _compiled_costs(sensor) if extrapolate and shared and look.kernels == "numba" else None
    if es is not None:
        opts = OptionSet(q=q, v=v, deviation=deviation, admissible=ok)
        cost, choice = _sequential_compiled(state, dyn, opts, none, targets, assignment, legs,
                                            zones, es, params)
    elif extrapolate and shared:
        sensor_pos, _ = coordinated_turn(state.pos, state.vel, 0.0, dyn.update_interval)
        opts = OptionSet(q=q, v=v, deviation=deviation, admissible=ok)
        cost, choice = evaluate_sequential(
            opts, sensor_pos, targets, assignment, legs, dyn.cruise_speed, sensor, params,
            lambda i, c: _pick(c, ok[i], q[i], zones, targets))
    elif extrapolate:
        _sequential_reference(state, dyn, OptionSet(q=q, v=v, deviation=deviation, admissible=ok),
                              targets, assignment, legs, zones, sensor, params, cost, choice)
    else:
        rows = np.arange(n_u)
        opts = OptionSet(q=q, v=v, deviation=deviation, admissible=ok)
        cost = evaluate_options(rows, opts, state.pos, targets, assignment, legs,
                                dyn.cruise_speed, sensor, params)
        choice[:] = [_pick(cost[i], ok[i], q[i], zones, targets) for i in range(n_u)]
    return FixedWingDecision(
        accel=dyn.accelerations[choice], choice=choice, cost=cost, admissible=ok
    )


def _admissible_with_slack(state: UavState, dyn: FixedWingDynamics, zones: Zones,
                           margin: float, look: LookaheadParams, shared: bool
                           ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_], IntArray]:
    """:func:`admissible_options` with the margin halved for the UAVs none of whose options
    passes at the full margin (with a terminal set); also returns those UAVs' indices.
    """
    q, v, ok = admissible_options(state, dyn, zones, margin, look, shared)
    none = np.flatnonzero(~ok.any(axis=1))
    if len(none) and look.terminal is not None and margin > 0:
        # Numerical slack: the shifted plan of the last tick was admitted with the full
        # margin from a state that rounding has moved by ~1e-12 m; half the margin admits it.
        sub = UavState(pos=state.pos[none], heading=state.heading[none],
                       speed=state.speed[none], accel=state.turn_accel[none])
        sub_dyn = replace(dyn, cruise_speed=dyn.cruise_speed[none])
        ok = ok.copy()
        ok[none] = admissible_options(sub, sub_dyn, zones, 0.5 * margin, look, shared)[2]
    return q, v, ok, none


def _sequential_compiled(state: UavState, dyn: FixedWingDynamics, opts: OptionSet,
                         none: IntArray, targets: TargetPrediction, assignment: IntArray,
                         legs: FloatArray, zones: Zones,
                         sensor: ClosedFormInformation,
                         params: ControllerParams) -> tuple[FloatArray, IntArray]:
    """:func:`decide_fixed_wing`'s Algorithm 5.2 by
    :func:`hmpc.kernels.numba.sequential.evaluate_sequential_numba`: (U, P) costs, choices.
    """
    evaluate_sequential_numba = compiled("evaluate_sequential_numba")
    sensor_pos, _ = coordinated_turn(state.pos, state.vel, 0.0, dyn.update_interval)
    q, ok = opts.q, opts.admissible
    fallback = np.zeros(len(state.pos), dtype=np.int64)
    if len(none) and not zones.empty:  # _pick's last rule, for UAVs it can reach
        for k in np.flatnonzero(~ok.any(axis=1)):
            fallback[k] = int(np.argmax(distance_to_zones(zones, q[k])))
    cost, choice = evaluate_sequential_numba(opts, sensor_pos, targets, assignment, legs,
                                             dyn.cruise_speed, sensor, params, fallback)
    return cost, choice


def _sequential_reference(state: UavState, dyn: FixedWingDynamics, opts: OptionSet,
                          targets: TargetPrediction, assignment: IntArray, legs: FloatArray,
                          zones: Zones, sensor: MeasurementModel, params: ControllerParams,
                          cost: FloatArray, choice: IntArray) -> None:
    """:func:`decide_fixed_wing`'s reference Algorithm 5.2: one :func:`evaluate_options`
    per UAV, each UAV's reference state then its chosen option; fills ``cost``, ``choice``.
    """
    q, v, deviation, ok = opts.q, opts.v, opts.deviation, opts.admissible
    sensor_pos, _ = coordinated_turn(state.pos, state.vel, 0.0, dyn.update_interval)
    for i in range(len(state.pos)):
        rows = np.array([i])
        row = OptionSet(q=q[rows], v=v[rows], deviation=deviation[rows], admissible=ok[rows])
        cost[i] = evaluate_options(rows, row, sensor_pos, targets, assignment, legs,
                                   dyn.cruise_speed, sensor, params)[0]
        choice[i] = _pick(cost[i], ok[i], q[i], zones, targets)
        sensor_pos[i] = q[i, choice[i]]


def _compiled_costs(sensor: MeasurementModel) -> ClosedFormInformation | None:
    """The sensor where its information is section 4.3's closed form, which the compiled
    Algorithm 5.2 (:mod:`hmpc.kernels.numba.sequential`) computes (else None).
    """
    return closed_form(sensor)


def _pick(
    cost: FloatArray, ok: NDArray[np.bool_], q: FloatArray, zones: Zones,
    targets: TargetPrediction,
) -> int:
    """Lowest finite cost; else the admissible option farthest from the nearest target;
    else (no admissible option) the option ending farthest from every zone.
    """
    j = int(np.argmin(cost))
    if np.isfinite(cost[j]):
        return j
    if np.any(ok):
        if len(targets.pos):
            d = np.linalg.norm(q[:, None, :] - targets.pos[None], axis=-1).min(axis=-1)
        else:
            d = np.zeros(len(q))
        return int(np.argmax(np.where(ok, d, -np.inf)))
    return int(np.argmax(distance_to_zones(zones, q))) if not zones.empty else j


@dataclass(frozen=True)
class FixedWingController:
    """The chapter 5 controller as a :class:`Controller` component.

    Every T (section 5.2: 3 s), on a fixed grid of k T, each UAV takes one transverse
    acceleration that passes Algorithm 5.1's look-ahead; Algorithm 5.2 when ``extrapolate``.
    The look-ahead settings belong to it (:class:`LookaheadParams`).

    Attributes
    ----------
    params : ControllerParams
        ``horizon`` is T: options are evaluated where they lead after one update.
    lookahead : LookaheadParams
    dynamics : FixedWingDynamics
    sensor : MeasurementModel
    zones : Zones
    extrapolate : bool
        Algorithm 5.2 (True) or the chapter 4 approximation.
    """

    params: ControllerParams
    lookahead: LookaheadParams
    dynamics: FixedWingDynamics
    sensor: MeasurementModel
    zones: Zones
    extrapolate: bool = True

    @property
    def horizon_s(self) -> float:
        """Prediction time, s (the update interval T)."""
        return self.params.horizon

    @property
    def guided(self) -> bool:
        """Hierarchical (True) or myopic."""
        return self.params.guided

    @property
    def schedule(self) -> TickSchedule:
        """At k T only."""
        return TickSchedule(self.dynamics.update_interval, on_detection=False, fixed_grid=True)

    def decide(self, state: UavState, context: Context) -> Command:
        """:func:`decide_fixed_wing`: the acceleration of every UAV, heading and speed held."""
        fw = decide_fixed_wing(state, self.dynamics, context.targets, context.assignment,
                               context.legs, self.zones, self.sensor, self.params,
                               self.lookahead, self.extrapolate)
        safe = fw.admissible[np.arange(len(fw.choice)), fw.choice]
        return Command(heading=state.heading, speed=state.speed, accel=fw.accel,
                       choice=fw.choice, safe=safe)

    def chosen(self, state: UavState, context: Context, command: Command) -> Choice:
        """What the cost terms of the command's options need (:mod:`hmpc.control.breakdown`)."""
        return Choice(pos=state.pos, vel=state.vel, heading=command.heading,
                      speed=command.speed, accel=command.accel, choice=command.choice,
                      target_pos=context.targets.pos, target_cov=context.targets.pos_cov,
                      assignment=context.assignment, legs=context.legs)

    def explain(self, choices: Sequence[Choice]
                ) -> tuple[dict[str, FloatArray], NDArray[np.bool_]]:
        """:func:`hmpc.control.breakdown.terms_of` with this controller's weights: where
        each chosen acceleration leads after T (equation 5.1, the option's own bits), the
        other UAVs as Algorithm 5.2 held them (the chapter 4 approximation: where they are).
        """
        t_upd = self.dynamics.update_interval

        def leads(c: dict[str, FloatArray]) -> tuple[FloatArray, FloatArray, FloatArray]:
            q, v = coordinated_turn(c["pos"], c["vel"], c["accel"], t_upd)
            if self.extrapolate:
                reference, _ = coordinated_turn(c["pos"], c["vel"], 0.0, t_upd)
                return q, v, sequential_sensor_positions(reference, q)
            return q, v, one_step_sensor_positions(c["pos"])

        return terms_of(choices, leads, self.dynamics.cruise_speed, self.sensor,
                        self.params)
