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
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hmpc.control.costs import min_eigenvalue_sym, path_cost, posterior_lambda_max
from hmpc.core.angles import wrap_angle
from hmpc.core.arrays import FloatArray, IntArray
from hmpc.core.backend import compiled
from hmpc.core.components import (
    Command,
    Context,
    JointEmission,
    MeasurementModel,
    TickSchedule,
)
from hmpc.core.geometry import Zones, _edge_table, segments_intersect
from hmpc.core.linalg import inv
from hmpc.sensors.es.model import SensorModel, information_components
from hmpc.world.dynamics import ControlOptions, IdealizedDynamics, UavState

#: Cost added per radian of heading change by the "keep your current path" rule.
_KEEP_HEADING_WEIGHT = 1.0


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


@dataclass(frozen=True)
class OptionSet:
    """Where each option of each evaluated UAV leads, and what the caller already excluded.

    Attributes
    ----------
    q : (N, P, 2) float array, m
        Position at the evaluation time (the measurement the option buys is taken there).
    v : (N, P, 2) float array, m/s
        Velocity there (C_v).
    deviation : (N, P) float array
        How far each option departs from the current path (used by the idle rule only).
    admissible : (N, P) bool array
        False for options the caller excluded (no-fly zones).
    """

    q: FloatArray
    v: FloatArray
    deviation: FloatArray
    admissible: NDArray[np.bool_]


def evaluate_options(
    rows: IntArray,
    opts: OptionSet,
    sensor_pos: FloatArray,
    targets: TargetPrediction,
    assignment: IntArray,
    legs: FloatArray,
    cruise_speed: FloatArray,
    sensor: MeasurementModel,
    params: ControllerParams,
) -> FloatArray:
    """C = C_d + C_v + sum_{j in S} C_E (+ C_R) for the options of UAVs ``rows``.

    Parameters
    ----------
    rows : (N,) int array
        Indices of the UAVs whose options are evaluated.
    opts : OptionSet
        Their (N, P) options.
    sensor_pos : (U, 2) float array, m
        Where every UAV's expected measurement is taken when it is *not* the one being
        varied: current positions (chapter 4) or the reference states of Algorithm 5.2.
    targets : TargetPrediction
        J active tracks predicted to the evaluation time.
    assignment : (U,) int array
        Index into the J targets of each UAV's assigned target, -1 if unassigned.
    legs : (U, 2, 2) float array, m
        Current planner leg of each UAV (NaN for unassigned).
    cruise_speed : (U,) float array, m/s
        v_M of each UAV.
    sensor : MeasurementModel
        ES sensor model (R of the expected measurements, detection range).
    params : ControllerParams
        Weights, minimum range and its mode.

    Returns
    -------
    (N, P) float array, ``inf`` where excluded.
    """
    q, v = opts.q, opts.v
    n_p = q.shape[1]
    admissible = opts.admissible.copy()
    m = targets.pos
    cost = np.zeros((len(rows), n_p))
    own = sensor_pos[rows]
    in_range_now = _in_range(own, m, sensor.detection_range)  # (N, J)
    if len(m):
        rng_opt = np.linalg.norm(m[None, None, :, :] - q[:, :, None, :], axis=-1)  # (N,P,J)
        if params.range_cost_k > 0:
            # Section 5.4: C_R = K_R (R_min - R_t) / R_min inside R_min, R_t to the nearest.
            r_t = rng_opt.min(axis=-1)
            cost += range_cost(r_t, params.min_range, params.range_cost_k)
        else:
            admissible &= np.all(rng_opt >= params.min_range, axis=-1)
        cost += _estimation_cost(rows, q, rng_opt, sensor_pos, in_range_now, targets,
                                 assignment, sensor, params)
    has_leg = np.zeros(len(rows), dtype=bool)
    if params.guided:
        leg = legs[rows]
        has_leg = ~np.isnan(leg[:, 0, 0])
        if params.terminal_range > 0 and len(m):
            # Inside the terminal range of its assigned target the planner's path has done
            # its job: the UAV optimizes C_E (and C_R) alone.
            a = assignment[rows]
            d_t = np.where(
                a >= 0, np.linalg.norm(m[np.maximum(a, 0)] - own, axis=-1), np.inf
            )
            has_leg &= d_t > params.terminal_range
        leg0 = np.where(np.isnan(leg), 0.0, leg)
        cp = path_cost(q, v, leg0[:, None, :, :], cruise_speed[rows, None], params.k_d,
                       params.k_v)
        cost += np.where(has_leg[:, None], cp, 0.0)
    # Thesis rule: no assignment (or no leg) and nothing in range -> keep the current path.
    idle = ~has_leg & ~np.any(in_range_now, axis=1)
    if params.guided:
        idle &= assignment[rows] < 0
    if np.any(idle):
        cost = np.where(idle[:, None], _KEEP_HEADING_WEIGHT * opts.deviation, cost)
    return np.where(admissible, cost, np.inf)


def evaluate_sequential(
    opts: OptionSet,
    sensor_pos: FloatArray,
    targets: TargetPrediction,
    assignment: IntArray,
    legs: FloatArray,
    cruise_speed: FloatArray,
    sensor: MeasurementModel,
    params: ControllerParams,
    pick: Callable[[int, FloatArray], int],
) -> tuple[FloatArray, IntArray]:
    """Algorithm 5.2's loop over UAVs with the shared terms computed once per decision.

    The result is bit for bit that of calling :func:`evaluate_options` for ``rows = [i]``,
    ``i = 0 .. U-1``, with ``sensor_pos[i]`` replaced by UAV i's chosen option after its
    turn: every term that does not depend on the other UAVs' reference states (option
    ranges, C_R, C_P, the idle rule, the option information R^-1) is evaluated for all UAVs
    at once with the same element-wise arithmetic, and the other UAVs' information is kept
    as the (U, J, 2, 2) table the reference builds, one row recomputed per choice.

    Parameters
    ----------
    opts : OptionSet
        (U, P) options of every UAV.
    sensor_pos : (U, 2) float array, m
        Reference states at the start of the loop (not modified).
    targets, assignment, legs, cruise_speed, sensor, params
        As in :func:`evaluate_options`.
    pick : callable
        ``pick(i, cost_i) -> option index`` of UAV i given its (P,) cost row.

    Returns
    -------
    cost : (U, P) float array
    choice : (U,) int array
    """
    q, v = opts.q, opts.v
    n_u, n_p = q.shape[:2]
    rows = np.arange(n_u)
    ref = sensor_pos.copy()
    admissible = opts.admissible.copy()
    m = targets.pos
    base = np.zeros((n_u, n_p))
    in_range_now = _in_range(ref, m, sensor.detection_range)  # (U, J)
    if len(m):
        rng_opt = np.linalg.norm(m[None, None, :, :] - q[:, :, None, :], axis=-1)
        if params.range_cost_k > 0:
            base += range_cost(rng_opt.min(axis=-1), params.min_range, params.range_cost_k)
        else:
            admissible &= np.all(rng_opt >= params.min_range, axis=-1)
        prior_info = inv(targets.pos_cov)
        in_all = in_range_now.copy()
        info_all = sensor.information(m[None, :, :] - ref[:, None, :])
        info_all = np.where(in_all[..., None, None], info_all, 0.0)
        info_opt = sensor.information(m[None, None, :, :] - q[:, :, None, :])
        info_opt = np.where((rng_opt <= sensor.detection_range)[..., None, None], info_opt, 0.0)
        s_mask = _target_set(rows, in_range_now, assignment, params)
    has_leg = np.zeros(n_u, dtype=bool)
    cp_term: FloatArray | None = None
    if params.guided:
        has_leg = ~np.isnan(legs[:, 0, 0])
        if params.terminal_range > 0 and len(m):
            d_t = np.where(
                assignment >= 0, np.linalg.norm(m[np.maximum(assignment, 0)] - ref, axis=-1),
                np.inf)
            has_leg &= d_t > params.terminal_range
        leg0 = np.where(np.isnan(legs), 0.0, legs)
        cp = path_cost(q, v, leg0[:, None, :, :], cruise_speed[:, None], params.k_d, params.k_v)
        cp_term = np.where(has_leg[:, None], cp, 0.0)
    idle = ~has_leg & ~np.any(in_range_now, axis=1)
    if params.guided:
        idle &= assignment < 0
    cost = np.empty((n_u, n_p))
    choice = np.empty(n_u, dtype=np.int64)
    for i in range(n_u):
        c = base[i].copy()
        if len(m):
            others = prior_info + info_all.sum(axis=0) - info_all[i]  # (J, 2, 2)
            lam = posterior_lambda_max(others[None] + info_opt[i])  # (P, J)
            c += params.k_lambda * np.sum(np.where(s_mask[i][None, :], lam, 0.0), axis=-1)
        if cp_term is not None:
            c += cp_term[i]
        if idle[i]:
            c = _KEEP_HEADING_WEIGHT * opts.deviation[i]
        cost[i] = np.where(admissible[i], c, np.inf)
        choice[i] = pick(i, cost[i])
        if len(m):
            # The reference recomputes R^-1 at the chosen option: the same arithmetic on
            # the same numbers as the option's own (range-masked) row of info_opt.
            info_all[i] = info_opt[i, choice[i]]
    return cost, choice


def _target_set(rows: IntArray, in_range_own: NDArray[np.bool_], assignment: IntArray,
                params: ControllerParams) -> NDArray[np.bool_]:
    """The set S of C_E per evaluated UAV (N, J): the assigned target (if in range) for an
    assigned UAV of the hierarchical controller, else every target in range.
    """
    s_mask = in_range_own.copy()
    if params.guided:
        a = assignment[rows]
        assigned = a >= 0
        only = np.zeros_like(s_mask)
        only[np.nonzero(assigned)[0], a[assigned]] = True
        s_mask = np.where(assigned[:, None], s_mask & only, s_mask)
    return s_mask


def range_cost(r_t: FloatArray, r_min: float, k_r: float) -> FloatArray:
    """C_R = K_R (R_min - R_t) / R_min for R_t < R_min, else 0 (section 5.4)."""
    return np.asarray(k_r * np.clip((r_min - r_t) / r_min, 0.0, None))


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


def _in_range(pos: FloatArray, m: FloatArray, detection_range: float) -> NDArray[np.bool_]:
    if len(m) == 0:
        return np.zeros((len(pos), 0), dtype=bool)
    return np.asarray(np.linalg.norm(m[None, :, :] - pos[:, None, :], axis=-1) <= detection_range)


def _estimation_cost(
    rows: IntArray,
    q: FloatArray,
    rng_opt: FloatArray,
    sensor_pos: FloatArray,
    in_range_own: NDArray[np.bool_],
    targets: TargetPrediction,
    assignment: IntArray,
    sensor: MeasurementModel,
    params: ControllerParams,
) -> FloatArray:
    """sum_{j in S} k_lambda lambda_max(P_pij(k+1|k+1)), (N, P)."""
    m = targets.pos
    prior_info = inv(targets.pos_cov)  # (J, 2, 2)
    # Information from every UAV at its fixed position, if in range.
    in_all = _in_range(sensor_pos, m, sensor.detection_range)  # (U, J)
    info_all = sensor.information(m[None, :, :] - sensor_pos[:, None, :])  # (U,J,2,2)
    info_all = np.where(in_all[..., None, None], info_all, 0.0)
    others = prior_info[None] + info_all.sum(axis=0)[None] - info_all[rows]  # (N, J, 2, 2)
    info_opt = sensor.information(m[None, None, :, :] - q[:, :, None, :])  # (N,P,J,2,2)
    info_opt = np.where((rng_opt <= sensor.detection_range)[..., None, None], info_opt, 0.0)
    emission = sensor.emission_information if isinstance(sensor, JointEmission) else None
    if emission is not None:
        info_opt = info_opt + _emission_term(emission, rows, q, sensor_pos, m,
                                             sensor.detection_range)
    lam = posterior_lambda_max(others[:, None] + info_opt)  # (N, P, J)
    # The set S: assigned target only (hierarchical, assigned), else all targets in range.
    s_mask = in_range_own.copy()
    if params.guided:
        a = assignment[rows]
        assigned = a >= 0
        only = np.zeros_like(s_mask)
        only[np.nonzero(assigned)[0], a[assigned]] = True
        s_mask = np.where(assigned[:, None], s_mask & only, s_mask)
    return np.asarray(params.k_lambda * np.sum(np.where(s_mask[:, None, :], lam, 0.0), axis=-1))


def _emission_term(emission: Callable[[FloatArray, NDArray[np.bool_]], FloatArray],
                   rows: IntArray, q: FloatArray, sensor_pos: FloatArray, m: FloatArray,
                   detection_range: float) -> FloatArray:
    """(N, P, J, 2, 2) 1/m^2: the information one emission of each target gives jointly to
    every UAV in range, UAV ``rows[n]`` at option ``q[n, p]`` (2,), m, the others at
    ``sensor_pos`` (U, 2), m (the coordinate-wise approximation of the module docstring):
    a sensor whose measurement spans UAVs
    (:meth:`hmpc.sensors.tdoa.model.TdoaSensor.emission_information`,
    the time differences of arrival) exposes ``emission(delta, receiving)``.
    """
    n, n_p = q.shape[:2]
    pos = np.broadcast_to(sensor_pos, (n, n_p) + sensor_pos.shape).copy()  # (N, P, U, 2)
    pos[np.arange(n), :, rows] = q
    delta = m[None, None, :, None, :] - pos[:, :, None, :, :]  # (N, P, J, U, 2)
    receiving = np.hypot(delta[..., 0], delta[..., 1]) <= detection_range
    return emission(delta, receiving)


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
    if fused and params.kernels == "numba" and isinstance(sensor, SensorModel):
        compiled = _decide_compiled(state, opts, targets, assignment, legs, cruise_speed,
                                    zones, sensor, params)
        if compiled is not None:
            return compiled
    nearest: FloatArray | None = None
    if fused and isinstance(sensor, SensorModel):
        cost, zone_ok, nearest = _fused_costs(state, opts, targets, assignment, legs,
                                              cruise_speed, zones, sensor, params)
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
                     zones: Zones, sensor: SensorModel, params: ControllerParams
                     ) -> Decision | None:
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


def _may_reach_zones(zones: Zones, pos: FloatArray, reach: FloatArray,
                     margin: float) -> NDArray[np.bool_]:
    """(U,) False only where no point within ``reach`` (U,) m of ``pos`` (U, 2) can be in
    or on a zone inflated by ``margin`` (m): a conservative prefilter (1 m of slack, far
    above any rounding) for the exact :func:`~hmpc.core.geometry.segments_intersect`.
    """
    slack = reach + (margin + 1.0)
    near = np.zeros(len(pos), dtype=bool)
    px, py = pos[:, 0:1], pos[:, 1:2]
    c = zones.circles
    if len(c):
        dx, dy = px - c[:, 0], py - c[:, 1]
        lim = c[:, 2] + slack[:, None]
        near |= ~np.all(dx * dx + dy * dy > lim * lim, axis=1)  # NaN counts as near
    if zones.polygons:
        box = _edge_table(zones).box
        s = slack[:, None]
        far = (px < box[:, 0] - s) | (px > box[:, 2] + s)
        far |= (py < box[:, 1] - s) | (py > box[:, 3] + s)
        near |= ~np.all(far, axis=1)
    return near


def _fused_costs(
    state: UavState,
    opts: ControlOptions,
    targets: TargetPrediction,
    assignment: IntArray,
    legs: FloatArray,
    cruise_speed: FloatArray,
    zones: Zones,
    sensor: SensorModel,
    params: ControllerParams,
) -> tuple[FloatArray, NDArray[np.bool_], FloatArray | None]:
    """:func:`idealized_options` then :func:`evaluate_options` for every UAV, in one pass.

    Bit for bit the reference's cost table: the same element-wise arithmetic on the same
    numbers, with fewer, larger numpy calls.  The option positions and the current
    positions are one (U, P + 1) grid of evaluation points, so the ranges and the
    information R^-1 of the options and of the fixed UAVs come from one call each; the
    2x2 matrices are kept as their entries ``(xx, yy, xy)`` (all the reference reads of
    them); the zone test runs only for UAVs whose reach comes near a zone
    (:func:`_may_reach_zones`); the idle rule's deviation only when a UAV is idle.

    Returns
    -------
    cost : (U, P) float array, ``inf`` where excluded
    zone_ok : (U, P) bool array
        Zone admissibility (:attr:`OptionSet.admissible`).
    nearest : (U, P) float array, m, or None
        Range of each option's position to the nearest target (None without targets).
    """
    pos = state.pos
    h = np.asarray(opts.heading, dtype=float)
    sp = np.asarray(opts.speed, dtype=float)
    n_u, n_p = h.shape
    # Components first: (2, U, P) velocities, (2, U, 1) positions.
    v = np.empty((2, n_u, n_p))
    np.cos(h, out=v[0])
    np.sin(h, out=v[1])
    v *= sp
    p_t = pos.T[:, :, None]
    # Zone admissibility of the straight segments flown until the next tick at the latest.
    t_check = max(params.horizon, params.nfz_check_time)
    zone_ok = np.ones((n_u, n_p), dtype=bool)
    if not zones.empty:
        rows = np.flatnonzero(_may_reach_zones(zones, pos, np.max(sp, axis=1) * t_check,
                                                  params.nfz_margin))
        if len(rows):
            reach = np.empty((len(rows), n_p, 2))
            np.add(p_t[:, rows], v[:, rows] * t_check, out=reach.transpose(2, 0, 1))
            zone_ok[rows] = ~segments_intersect(zones, pos[rows, None, :], reach,
                                                params.nfz_margin)
    # Evaluation points: the options' positions at the horizon, then the current ones.
    g = np.empty((2, n_u, n_p + 1))
    np.add(p_t, v * params.horizon, out=g[:, :, :n_p])
    g[:, :, n_p] = pos.T
    admissible = zone_ok
    cost = np.zeros((n_u, n_p))
    m = targets.pos
    n_j = len(m)
    nearest: FloatArray | None = None
    if n_j:
        e = m.T[:, None, None, :] - g[..., None]  # (2, U, P + 1, J)
        ex, ey = e[0], e[1]
        e2 = e * e
        rng = np.sqrt(e2[0] + e2[1])  # = np.linalg.norm(..., axis=-1), bit for bit
        in_range = rng <= sensor.detection_range
        in_now = in_range[:, n_p]  # (U, J)
        rng_opt = rng[:, :n_p]
        nearest = _last_axis(np.minimum, rng_opt)  # exact in any order
        if params.range_cost_k > 0:
            cost += range_cost(nearest, params.min_range, params.range_cost_k)
        else:
            admissible = zone_ok & (nearest >= params.min_range)  # all(rng_opt >= R_min)
        # R^-1 entries (xx, yy, xy) on the grid, each (U, P + 1, J) contiguous.
        info = np.empty((3, n_u, n_p + 1, n_j))
        information_components(ex, ey, sensor.bearing_sigma, sensor.range_sigma_frac,
                               out=(info[0], info[1], info[2]))
        if not in_range.all():
            info = np.where(in_range, info, 0.0)
        prior = inv(targets.pos_cov).reshape(n_j, 4).T[[0, 3, 1]]  # (3, J)
        info_all = info[:, :, n_p]  # (3, U, J): every UAV at its current position
        # The reference's sum over UAVs (axis 0 of (U, J, 2, 2)) adds in order: accumulate.
        total = np.add.accumulate(info_all, axis=1)[:, -1]
        others = prior[:, None] + total[:, None] - info_all
        y = others[:, :, None] + info[:, :, :n_p]  # (3, U, P, J)
        lam = 1.0 / min_eigenvalue_sym(y[0], y[1], y[2])
        s_mask = in_now
        if params.guided:
            s_mask = in_now & ((assignment < 0)[:, None]
                               | (np.arange(n_j)[None, :] == assignment[:, None]))
        cost += params.k_lambda * _sum_last_axis(np.where(s_mask[:, None, :], lam, 0.0))
    has_leg = np.zeros(n_u, dtype=bool)
    if params.guided:
        has_leg = ~np.isnan(legs[:, 0, 0])
        if params.terminal_range > 0 and n_j:
            d_t = np.where(assignment >= 0,
                           rng[:, n_p][np.arange(n_u), np.maximum(assignment, 0)], np.inf)
            has_leg &= d_t > params.terminal_range
        if has_leg.any():
            cp = _path_cost_rows(g[:, :, :n_p], v, legs, cruise_speed, params.k_d, params.k_v)
            cost += cp if has_leg.all() else np.where(has_leg[:, None], cp, 0.0)
        else:
            cost += 0.0  # the reference adds the masked (all-zero) C_P
    idle = ~has_leg
    if n_j and idle.any():
        idle &= ~_last_axis(np.logical_or, in_now)
    if params.guided:
        idle &= assignment < 0
    if idle.any():
        dh = np.abs(wrap_angle(h - state.heading[:, None]))
        deviation = dh + np.where(sp > 0, 0.0, 2 * np.pi)
        cost = np.where(idle[:, None], _KEEP_HEADING_WEIGHT * deviation, cost)
    return np.where(admissible, cost, np.inf), zone_ok, nearest




def _last_axis(op: np.ufunc, x: NDArray[Any]) -> NDArray[Any]:
    """``op.reduce(x, axis=-1)`` as a chain over the last axis's slices (few, short rows:
    numpy's reduction over a short inner axis is slow); for order-free ``op`` only.
    """
    if x.shape[-1] > 8:
        return np.asarray(op.reduce(x, axis=-1))
    out = x[..., 0]
    for j in range(1, x.shape[-1]):
        out = op(out, x[..., j])
    return np.asarray(out)


def _sum_last_axis(x: FloatArray) -> FloatArray:
    """``np.sum(x, axis=-1)`` of a contiguous (..., J) array, bit for bit: numpy adds a row
    of fewer than 8 in order (tested), longer ones pairwise (then numpy itself is used).
    """
    if x.shape[-1] >= 8:
        return np.asarray(np.sum(x, axis=-1))
    return _last_axis(np.add, x)


def _path_cost_rows(q: FloatArray, v: FloatArray, legs: FloatArray, cruise_speed: FloatArray,
                    k_d: float, k_v: float) -> FloatArray:
    """:func:`~hmpc.control.costs.path_cost` of options (U, P) on one leg (U, 2, 2) per UAV
    (NaN legs as zeros), its arithmetic verbatim with the per-leg terms computed per UAV;
    ``q`` and ``v`` are components first, (2, U, P).
    """
    lg = legs.reshape(len(legs), 4)  # x1, y1, x2, y2
    nan = np.isnan(lg)
    leg0 = np.where(nan, 0.0, lg) if nan.any() else lg
    a = (leg0[:, 2:4] - leg0[:, 0:2]).T[:, :, None]  # (2, U, 1)
    ax, ay = a[0], a[1]
    norm = np.hypot(ax, ay)
    valid = norm > 0
    b = q - leg0[:, 0:2].T[:, :, None]
    ab = a * b[::-1]  # ax by, ay bx
    av = a * v  # ax vx, ay vy
    cross = ab[0] - ab[1]
    along = av[0] + av[1]  # vx ax + vy ay
    if valid.all():  # the masks below select everything
        d = np.abs(cross) / norm
        vd = cruise_speed[:, None] - along / norm
        return np.asarray(k_d * d**2 + k_v * vd**2)
    safe = np.where(valid, norm, 1.0)
    d = np.where(valid, np.abs(cross) / safe, 0.0)
    vd = cruise_speed[:, None] - np.where(valid, along / safe, 0.0)
    return np.asarray(np.where(valid, k_d * d**2 + k_v * vd**2, 0.0))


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
        if (self.params.kernels == "numba" and isinstance(self.sensor, SensorModel)
                and type(self.dynamics).options is IdealizedDynamics.options):
            # compiled, the options built in the kernel: decide()'s compiled numbers
            command = self._decide_idealized(state, context)
            if command is not None:
                return command
        d = decide(state, self.dynamics.options(state), context.targets, context.assignment,
                   context.legs, self.dynamics.cruise_speed, self.zones, self.sensor,
                   self.params)
        return Command(heading=d.heading, speed=d.speed, accel=None, choice=d.choice)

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
            p, sensor = self.params, self.sensor
            assert isinstance(sensor, SensorModel)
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
