"""The one-step-ahead controller of thesis section 4.5, and its myopic baseline (4.6.1).

At each tick every track is predicted to ``t + horizon`` (thesis: 2.5 s).  For every UAV i
and control option p the controller computes, in one vectorized step, the expected
posterior position covariance of each target j from a measurement taken at the option's
predicted position, the other UAVs being held fixed at their current states (the thesis's
coordinate-wise approximation to one-step-ahead dynamic programming), and the cost

    C_pi = C_d,pi + C_v,pi + sum_{j in S} C_E,pij ,   C_E = k_lambda * lambda_max .

S is the assigned target (if in range) for an assigned UAV, every target in range for an
unassigned one.  A sensor whose measurement spans UAVs (TDOA, :mod:`hmpc.sensors.tdoa.model`) adds
the
information of one emission received jointly by every UAV in range, the evaluated UAV at
its option and the others where they are (``emission_information``; idealized UAVs).
Options whose straight segment enters a no-fly zone, or that come closer than the minimum
range to an estimated target, are excluded.  An unassigned UAV with no
target in range keeps as near as possible to its current heading (the thesis's rule).

The myopic controller is the same with H = 0: no planner, no C_P, S = every target in range.

The cost of the options is in :mod:`hmpc.control.evaluation` (the reference, shared with
the fixed-wing controller) and :mod:`hmpc.control.fused` (the same numbers in one pass).
"""


from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hmpc.control.breakdown import Choice, one_step_sensor_positions, terms_of
from hmpc.control.evaluation import _KEEP_HEADING_WEIGHT, OptionSet, evaluate_options
from hmpc.control.fused import _fused_costs
from hmpc.core.angles import wrap_angle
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
from hmpc.core.geometry import Zones, segments_intersect
from hmpc.world.dynamics import ControlOptions, IdealizedDynamics, UavState, velocity


@dataclass(frozen=True)
class ControllerParams:
    """Parameters of the one-step-ahead controller (SI units).

    Attributes
    ----------
    horizon : float, s
        Prediction time (thesis: 2.5 s).
    k_lambda : float, 1/m^2
    k_d : float, 1/m^2
    k_v : float, s^2/m^2
    min_range : float, m
    nfz_margin : float, m
    guided : bool
        True: hierarchical (planner legs, assignment); False: myopic.
    range_cost_k : float
        K_R of the range cost C_R (section 5.4); 0: options closer than ``min_range`` are
        excluded instead (section 4.5).
    terminal_range : float, m
        Inside this range of its assigned target a UAV drops C_P (0: never, the thesis).
    nfz_check_time : float, s
        Idealized UAVs: an option's straight segment is checked against the zones over
        ``max(horizon, nfz_check_time)``, the longest it can be flown before the next tick
        (the controller's ``max_interval_s``), so a UAV never flies past what was checked.
    kernels : {"numpy", "numba"}
        ``numerics.kernels``: "numba" runs :func:`decide`'s fused ES path compiled
        (:mod:`hmpc.kernels.numba.one_step`; costs within rounding, admissibility
        conservative by 1e-6 m).
    """

    horizon: float
    k_lambda: float
    k_d: float
    k_v: float
    min_range: float
    nfz_margin: float
    guided: bool = True
    range_cost_k: float = 0.0
    terminal_range: float = 0.0
    nfz_check_time: float = 0.0
    kernels: str = "numpy"


@dataclass(frozen=True)
class TargetPrediction:
    """Active tracks predicted to the controller's horizon.

    Attributes
    ----------
    pos : (J, 2) float array, m
    pos_cov : (J, 2, 2) float array, m^2
    """

    pos: FloatArray
    pos_cov: FloatArray

@dataclass(frozen=True)
class Decision:
    """The controller's choice: one option per UAV, and its cost table for diagnostics."""

    heading: FloatArray
    speed: FloatArray
    choice: IntArray
    cost: FloatArray


def idealized_options(
    state: UavState, opts: ControlOptions, zones: Zones, params: ControllerParams
) -> OptionSet:
    """Chapter 4 options: straight for ``horizon`` s at each option's velocity."""
    v = opts.vel
    q = state.pos[:, None, :] + v * params.horizon
    reach = state.pos[:, None, :] + v * max(params.horizon, params.nfz_check_time)
    admissible = ~segments_intersect(zones, state.pos[:, None, :], reach, params.nfz_margin)
    dh = np.abs(wrap_angle(opts.heading - state.heading[:, None]))
    deviation = dh + np.where(opts.speed > 0, 0.0, 2 * np.pi)
    return OptionSet(q=q, v=v, deviation=deviation, admissible=admissible)


def option_costs(
    state: UavState,
    opts: ControlOptions,
    targets: TargetPrediction,
    assignment: IntArray,
    legs: FloatArray,
    cruise_speed: FloatArray,
    zones: Zones,
    sensor: MeasurementModel,
    params: ControllerParams,
) -> FloatArray:
    """Chapter 4 cost of every option of every UAV (all UAVs at once), ``inf`` where excluded.

    The other UAVs are held at their current positions (the thesis's approximation), so all
    UAVs are evaluated in one vectorized step.

    Parameters
    ----------
    state : UavState
        Current UAV states (U UAVs).
    opts : ControlOptions
        (U, P) options.
    targets : TargetPrediction
        J active tracks predicted to ``t + horizon``.
    assignment : (U,) int array
        Index into the J targets of each UAV's assigned target, -1 if unassigned.
    legs : (U, 2, 2) float array, m
        Current planner leg of each UAV (NaN for unassigned).
    cruise_speed : (U,) float array, m/s
        v_M of each UAV.
    zones : Zones
        No-fly zones (options whose segment enters one, inflated by the margin, are excluded).
    sensor : MeasurementModel
        ES sensor model (R of the expected measurements, detection range).
    params : ControllerParams
        Weights, horizon, minimum range.

    Returns
    -------
    (U, P) float array
    """
    rows = np.arange(len(state.pos))
    return evaluate_options(
        rows, idealized_options(state, opts, zones, params), state.pos, targets, assignment,
        legs, cruise_speed, sensor, params,
    )


def decide(
    state: UavState,
    opts: ControlOptions,
    targets: TargetPrediction,
    assignment: IntArray,
    legs: FloatArray,
    cruise_speed: FloatArray,
    zones: Zones,
    sensor: MeasurementModel,
    params: ControllerParams,
    *,
    fused: bool = True,
) -> Decision:
    """Pick the lowest-cost admissible option of every UAV (section 4.5).

    If every option of a UAV is excluded (e.g. a target drifts onto a stopped UAV), the
    zone-admissible option farthest from the nearest estimated target is taken, so the
    minimum-range rule degrades gracefully.  If no option is zone-admissible at all (every
    segment enters a zone inflated by the margin), the UAV stops where it is, whether or not
    stopping is among its options: it never moves into a zone.

    ``fused`` (default) evaluates :func:`idealized_options` and :func:`evaluate_options` in
    one pass (:func:`_fused_costs`), bit for bit; False runs the two reference functions.
    With ``params.kernels = "numba"`` the fused path runs compiled
    (:func:`hmpc.kernels.numba.one_step.decide_numba`).
    """
    es = closed_form(sensor) if fused else None
    if es is not None and params.kernels == "numba":
        compiled = _decide_compiled(state, opts, targets, assignment, legs, cruise_speed,
                                    zones, es, params)
        if compiled is not None:
            return compiled
    nearest: FloatArray | None = None
    if es is not None:
        cost, zone_ok, nearest = _fused_costs(state, opts, targets, assignment, legs,
                                              cruise_speed, zones, es, params)
    else:
        option_set = idealized_options(state, opts, zones, params)
        cost = evaluate_options(
            np.arange(len(state.pos)), option_set, state.pos, targets, assignment, legs,
            cruise_speed, sensor, params,
        )
        zone_ok = option_set.admissible
    idx = np.arange(len(cost))
    choice = np.argmin(cost, axis=1)
    stuck = ~np.isfinite(cost[idx, choice])
    if np.any(stuck):
        if not len(targets.pos):
            d = np.zeros(cost.shape)
        elif nearest is not None:
            d = nearest
        else:
            q = option_set.q
            d = np.linalg.norm(targets.pos[None, None] - q[:, :, None], axis=-1).min(axis=-1)
        fallback = np.argmax(np.where(zone_ok, d, -np.inf), axis=1)
        choice = np.where(stuck, fallback, choice)
    heading = opts.heading[idx, choice]
    speed = opts.speed[idx, choice]
    blocked = ~zone_ok[idx, choice]
    if np.any(blocked):
        # Nothing is zone-admissible: an emergency stop (choice -1), heading kept.
        heading = np.where(blocked, state.heading, heading)
        speed = np.where(blocked, 0.0, speed)
        choice = np.where(blocked, -1, choice)
    return Decision(heading=heading, speed=speed, choice=choice.astype(np.int64), cost=cost)


def _decide_compiled(state: UavState, opts: ControlOptions, targets: TargetPrediction,
                     assignment: IntArray, legs: FloatArray, cruise_speed: FloatArray,
                     zones: Zones, sensor: ClosedFormInformation,
                     params: ControllerParams) -> Decision | None:
    """:func:`decide` by :func:`hmpc.kernels.numba.one_step.decide_numba` (None: a singular
    prior covariance, left to the reference to report).
    """
    out = compiled("decide_numba")(state.pos, state.heading, opts.heading, opts.speed, targets.pos,
                       targets.pos_cov, assignment, legs, cruise_speed, zones,
                       sensor.detection_range, sensor.bearing_sigma, sensor.range_sigma_frac,
                       params.horizon, max(params.horizon, params.nfz_check_time),
                       params.nfz_margin, params.k_lambda, params.k_d, params.k_v,
                       params.min_range, params.range_cost_k, params.terminal_range,
                       params.guided, _KEEP_HEADING_WEIGHT)
    if out is None:
        return None
    cost, _, heading, speed, choice = out
    return Decision(heading=heading, speed=speed, choice=choice, cost=cost)


@dataclass(frozen=True)
class OneStepController:
    """The section 4.5 controller of the idealized UAV as a :class:`Controller` component.

    It runs at every measurement and at least every ``max_interval_s`` (thesis 4.5) and
    predicts the targets to ``t + horizon`` (thesis: 2.5 s).  ``params.guided`` False is the
    myopic baseline of section 4.6.1.

    Attributes
    ----------
    params : ControllerParams
    dynamics : IdealizedDynamics
        Its options (heading increments, stop) and the cruise speeds v_M.
    sensor : MeasurementModel
        The measurement model behind C_E.
    zones : Zones
    max_interval_s : float, s
        Longest time between ticks.
    """

    params: ControllerParams
    dynamics: IdealizedDynamics
    sensor: MeasurementModel
    zones: Zones
    max_interval_s: float

    @property
    def horizon_s(self) -> float:
        """Prediction time H, s."""
        return self.params.horizon

    @property
    def guided(self) -> bool:
        """Hierarchical (True) or myopic."""
        return self.params.guided

    @property
    def schedule(self) -> TickSchedule:
        """At every measurement and at least every ``max_interval_s``."""
        return TickSchedule(self.max_interval_s, on_detection=True, fixed_grid=False)

    def decide(self, state: UavState, context: Context) -> Command:
        """:func:`decide` on the context's targets, assignment and legs."""
        if (self.params.kernels == "numba" and closed_form(self.sensor) is not None
                and type(self.dynamics).options is IdealizedDynamics.options):
            # compiled, the options built in the kernel: decide()'s compiled numbers
            command = self._decide_idealized(state, context)
            if command is not None:
                return command
        d = decide(state, self.dynamics.options(state), context.targets, context.assignment,
                   context.legs, self.dynamics.cruise_speed, self.zones, self.sensor,
                   self.params)
        return Command(heading=d.heading, speed=d.speed, accel=None, choice=d.choice)

    def chosen(self, state: UavState, context: Context, command: Command) -> Choice:
        """What the cost terms of the command's options need (:mod:`hmpc.control.breakdown`)."""
        return Choice(pos=state.pos, vel=None, heading=command.heading, speed=command.speed,
                      accel=None, choice=command.choice, target_pos=context.targets.pos,
                      target_cov=context.targets.pos_cov, assignment=context.assignment,
                      legs=context.legs)

    def explain(self, choices: Sequence[Choice]
                ) -> tuple[dict[str, FloatArray], NDArray[np.bool_]]:
        """:func:`hmpc.control.breakdown.terms_of` with this controller's weights: each
        option's velocity (that of the commanded heading and speed, the option's own bits)
        held for the horizon, the other UAVs where they are.
        """
        def leads(c: dict[str, FloatArray]) -> tuple[FloatArray, FloatArray, FloatArray]:
            vel = velocity(c["heading"], c["speed"])
            return (c["pos"] + vel * self.params.horizon, vel,
                    one_step_sensor_positions(c["pos"]))

        return terms_of(choices, leads, self.dynamics.cruise_speed, self.sensor,
                        self.params)

    def _decide_idealized(self, state: UavState, context: Context) -> Command | None:
        """:func:`hmpc.kernels.numba.one_step.decide_idealized_numba`: the idealized
        options (:meth:`IdealizedDynamics.options`' table and sums) and the decision in one
        compiled call, the numbers of :func:`decide` with ``kernels = "numba"`` (None: a
        singular prior covariance, left to :func:`decide`).
        """
        kept = self.__dict__.get("_numba_decide")  # a cache, not a field
        if kept is None:
            decide_idealized_numba = compiled("decide_idealized_numba")
            decision_constants = compiled("decision_constants")
            p, sensor = self.params, closed_form(self.sensor)
            assert sensor is not None
            kept = self.__dict__["_numba_decide"] = (decide_idealized_numba, decision_constants(
                self.zones, sensor.detection_range, sensor.bearing_sigma,
                sensor.range_sigma_frac, p.horizon, max(p.horizon, p.nfz_check_time),
                p.nfz_margin, p.k_lambda, p.k_d, p.k_v, p.min_range, p.range_cost_k,
                p.terminal_range, p.guided, _KEEP_HEADING_WEIGHT))
        run, consts = kept
        dh, speed = self.dynamics._option_table(len(state.heading))
        targets = context.targets
        out = run(state.pos, state.heading, dh, speed, targets.pos, targets.pos_cov,
                  context.assignment, context.legs, self.dynamics.cruise_speed, self.zones,
                  consts)
        if out is None:
            return None
        heading, speed_out, choice = out
        return Command(heading=heading, speed=speed_out, accel=None, choice=choice)
