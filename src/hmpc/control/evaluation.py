"""The reference cost of control options (thesis sections 4.5 and 5.4, Algorithm 5.2).

C = C_d + C_v + sum_{j in S} C_E (+ C_R) of each option of each evaluated UAV, the other
UAVs held at given sensor positions (:func:`evaluate_options`), and Algorithm 5.2's loop
over the UAVs with the shared terms computed once (:func:`evaluate_sequential`).  The
idealized controller (:mod:`hmpc.control.one_step`) and the fixed-wing controller
(:mod:`hmpc.control.fixed_wing`) both evaluate their options here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import numpy as np
from numpy.typing import NDArray

from hmpc.control.costs import path_cost, posterior_lambda_max
from hmpc.core.arrays import FloatArray, IntArray
from hmpc.core.components import JointEmission, MeasurementModel, offers
from hmpc.core.linalg import inv

if TYPE_CHECKING:
    from hmpc.control.one_step import ControllerParams, TargetPrediction

#: Cost added per radian of heading change by the "keep your current path" rule.
_KEEP_HEADING_WEIGHT = 1.0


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
    as the (U, J, 2, 2) table the reference builds, one row recomputed per choice.  A
    sensor whose measurement spans UAVs (TDOA's joint emission) adds its term per UAV, with
    the other UAVs where the loop holds them, as the reference does.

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
        prior_info, info_all, info_opt, s_mask = _sequential_information(
            rows, q, ref, in_range_now, targets, assignment, sensor, params, base, admissible)
    has_leg, cp_term = _sequential_path_term(q, v, ref, m, assignment, legs, cruise_speed,
                                             params)
    idle = ~has_leg & ~np.any(in_range_now, axis=1)
    if params.guided:
        idle &= assignment < 0
    cost = np.empty((n_u, n_p))
    choice = np.empty(n_u, dtype=np.int64)
    emission = (cast(JointEmission, sensor).emission_information
                if len(m) and offers(sensor, JointEmission) else None)
    for i in range(n_u):
        c = base[i].copy()
        if len(m):
            others = prior_info + info_all.sum(axis=0) - info_all[i]  # (J, 2, 2)
            opt = info_opt[i]
            if emission is not None:
                # one emission received jointly: UAV i at each option, the others at their
                # reference states or chosen options (the reference's _estimation_cost)
                opt = opt + _emission_term(emission, rows[i:i + 1], q[i:i + 1], ref, m,
                                           sensor.detection_range)[0]
            lam = posterior_lambda_max(others[None] + opt)  # (P, J)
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
            ref[i] = q[i, choice[i]]  # where the next UAVs' emission term sees it
    return cost, choice


def _sequential_information(
    rows: IntArray, q: FloatArray, ref: FloatArray, in_range_now: NDArray[np.bool_],
    targets: TargetPrediction, assignment: IntArray, sensor: MeasurementModel,
    params: ControllerParams, base: FloatArray, admissible: NDArray[np.bool_],
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
    """:func:`evaluate_sequential`'s terms of the J > 0 targets that do not change with the
    other UAVs' choices: C_R added to ``base`` (U, P), or the minimum-range rule applied
    to ``admissible`` (U, P), in place; returns the prior information (J, 2, 2), every
    UAV's information at ``ref`` (U, J, 2, 2), each option's (U, P, J, 2, 2), the set S.
    """
    m = targets.pos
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
    s_mask = target_set(in_range_now, assignment[rows], params.guided)
    return prior_info, info_all, info_opt, s_mask


def _sequential_path_term(
    q: FloatArray, v: FloatArray, ref: FloatArray, m: FloatArray, assignment: IntArray,
    legs: FloatArray, cruise_speed: FloatArray, params: ControllerParams,
) -> tuple[NDArray[np.bool_], FloatArray | None]:
    """:func:`evaluate_sequential`'s C_P: which UAVs follow a leg (U,) and their masked
    path cost (U, P) (None for the myopic controller).
    """
    has_leg = np.zeros(len(q), dtype=bool)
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
    return has_leg, cp_term


def target_set(in_range_own: NDArray[np.bool_], assigned: IntArray,
               guided: bool) -> NDArray[np.bool_]:
    """The set S of C_E per evaluated UAV (..., J): the assigned target (if in range) for an
    assigned UAV of the hierarchical controller (``guided``), else every target in range.
    ``in_range_own`` (..., J): the targets in range of each UAV; ``assigned`` (...): the
    row of each UAV's target, -1 if none.
    """
    if not guided:
        return in_range_own.copy()
    only = np.arange(in_range_own.shape[-1]) == assigned[..., None]
    return np.where((assigned >= 0)[..., None], in_range_own & only, in_range_own)


def range_cost(r_t: FloatArray, r_min: float, k_r: float) -> FloatArray:
    """C_R = K_R (R_min - R_t) / R_min for R_t < R_min, else 0 (section 5.4)."""
    return np.asarray(k_r * np.clip((r_min - r_t) / r_min, 0.0, None))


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
    emission = (cast(JointEmission, sensor).emission_information
                if offers(sensor, JointEmission) else None)
    if emission is not None:
        info_opt = info_opt + _emission_term(emission, rows, q, sensor_pos, m,
                                             sensor.detection_range)
    lam = posterior_lambda_max(others[:, None] + info_opt)  # (N, P, J)
    s_mask = target_set(in_range_own, assignment[rows], params.guided)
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
