"""The cost terms of each UAV's chosen option: why it turned (``commands.parquet``, issue 32).

A controller picks per UAV the option of least C = C_d + C_v + sum_{j in S} C_E (+ C_R)
(:mod:`hmpc.control.evaluation`, thesis sections 4.5 and 5.4).  :func:`chosen_terms`
evaluates those four terms again, apart, for the one option each UAV took, with the same
arithmetic and the same sensor positions the controller held the other UAVs at when it
chose (:func:`one_step_sensor_positions`: where they are; :func:`sequential_sensor_positions`:
Algorithm 5.2's order, the UAVs before it at their chosen options).  Their sum is the
controller's own cost of that option, to rounding (a test), except where the thesis's idle
rule applied (no leg and nothing in range: the cost is the heading change, the terms 0).

This is diagnostics, after the decision: nothing here changes a command.  A tick keeps
what the terms need (:class:`Choice`, a few small arrays); :func:`terms_of` evaluates every
tick's in one vectorized pass at the end of the run (ticks grouped by their number of
tracks), one option per UAV: (T, U, U, J) information matrices, not the (U, P, J) of a
decision.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, cast

import numpy as np
from numpy.typing import NDArray

from hmpc.control.costs import path_terms, posterior_lambda_max
from hmpc.control.evaluation import range_cost, target_set
from hmpc.core.arrays import FloatArray, IntArray
from hmpc.core.components import JointEmission, MeasurementModel, offers
from hmpc.core.linalg import inv

if TYPE_CHECKING:
    from hmpc.control.one_step import ControllerParams

#: The terms, in the order of the ``commands`` table.
TERMS = ("C_E", "C_d", "C_v", "C_R")


def one_step_sensor_positions(pos: FloatArray) -> FloatArray:
    """(..., U, U, 2), m: for every UAV's evaluation, every UAV where it is, from positions
    (..., U, 2) (chapter 4's coordinate-wise approximation; also the fixed-wing chapter 4
    variant).
    """
    return np.broadcast_to(pos[..., None, :, :], pos.shape[:-1] + pos.shape[-2:])


def sequential_sensor_positions(reference: FloatArray, chosen: FloatArray) -> FloatArray:
    """(..., U, U, 2), m: Algorithm 5.2's sensor positions when UAV n is evaluated: UAVs
    before n at their chosen options ``chosen`` (..., U, 2), the others at their reference
    states ``reference`` (..., U, 2) (the straight extrapolation over T).
    """
    n = reference.shape[-2]
    before = np.tril(np.ones((n, n), dtype=bool), k=-1)[..., None]  # [n, u]: u < n
    return np.where(before, chosen[..., None, :, :], reference[..., None, :, :])


@dataclass(frozen=True)
class Choice:
    """One tick's command and what the controller saw: the input of a controller's
    ``explain`` (references to the tick's arrays, nothing computed).

    Attributes
    ----------
    pos : (U, 2) float array, m
        The UAVs' positions the controller decided for.
    vel : (U, 2) float array, m/s, or None
        Their velocities (fixed-wing: where an acceleration leads depends on it).
    heading, speed : (U,) float arrays, rad and m/s
        The command's heading and speed.
    accel : (U,) float array, m/s^2, or None
        The command's transverse acceleration (fixed-wing).
    choice : (U,) int array
        The command's option index (-1: an emergency stop; its terms are NaN).
    target_pos : (J, 2) float array, m
    target_cov : (J, 2, 2) float array, m^2
        The active tracks predicted to the evaluation time.
    assignment : (U,) int array
        Row of the targets assigned to each UAV, -1 if none.
    legs : (U, 2, 2) float array, m
        Each UAV's planner leg (NaN: none).
    """

    pos: FloatArray
    vel: FloatArray | None
    heading: FloatArray
    speed: FloatArray
    accel: FloatArray | None
    choice: IntArray
    target_pos: FloatArray
    target_cov: FloatArray
    assignment: IntArray
    legs: FloatArray


#: ``(stacked choices) -> (q, v, sensor_pos)``: where each chosen option leads (B, U, 2),
#: m, its velocity there (B, U, 2), m/s, and the sensor positions (B, U, U, 2), m, of
#: :func:`chosen_terms`; a controller's own rule.
Leads = Callable[[dict[str, FloatArray]], tuple[FloatArray, FloatArray, FloatArray]]


def terms_of(choices: Sequence[Choice], leads: Leads, cruise_speed: FloatArray,
             sensor: MeasurementModel, params: ControllerParams
             ) -> tuple[dict[str, FloatArray], NDArray[np.bool_]]:
    """:func:`chosen_terms` of every tick's :class:`Choice`, (T, U) each, in one vectorized
    call per number of tracks J; ``leads`` maps the stacked choices to where the options
    lead.
    """
    n_t = len(choices)
    n_u = len(cruise_speed)
    terms = {name: np.zeros((n_t, n_u)) for name in TERMS}
    idle = np.zeros((n_t, n_u), dtype=bool)
    by_j: dict[int, list[int]] = {}
    for k, c in enumerate(choices):
        by_j.setdefault(len(c.target_pos), []).append(k)
    names = [f.name for f in fields(Choice)]
    for ks in by_j.values():
        group = [choices[k] for k in ks]
        stacked = {name: np.stack([getattr(c, name) for c in group]) for name in names
                   if getattr(group[0], name) is not None}
        q, v, sensor_pos = leads(stacked)
        q = np.where((stacked["choice"] < 0)[..., None], np.nan, q)
        got, idle_g = chosen_terms(q, v, sensor_pos, stacked["target_pos"],
                                   stacked["target_cov"], stacked["assignment"],
                                   stacked["legs"], cruise_speed, sensor, params)
        for name in TERMS:
            terms[name][ks] = got[name]
        idle[ks] = idle_g
    return terms, idle


def chosen_terms(
    q: FloatArray,
    v: FloatArray,
    sensor_pos: FloatArray,
    target_pos: FloatArray,
    target_cov: FloatArray,
    assignment: IntArray,
    legs: FloatArray,
    cruise_speed: FloatArray,
    sensor: MeasurementModel,
    params: ControllerParams,
) -> tuple[dict[str, FloatArray], NDArray[np.bool_]]:
    """C_E, C_d, C_v and C_R of each UAV's chosen option, and where the idle rule applied,
    over B ticks at once: the arrays of :class:`Choice` with a leading (B,) axis.

    The arithmetic is :func:`hmpc.control.evaluation.evaluate_options`'s, term by term.
    ``cruise_speed`` (U,), m/s; ``sensor`` and ``params`` as there.

    Returns
    -------
    terms : dict of (B, U) float arrays
        ``C_E`` (k_lambda lambda_max summed over the set S), ``C_d`` (k_d d^2),
        ``C_v`` (k_v v_diff^2), ``C_R`` (section 5.4's range cost; 0 when it is off);
        dimensionless, as the controller's cost.
    idle : (B, U) bool array
        The thesis's rule held (no leg, nothing in range): the controller's cost was the
        heading change and every term is 0.
    """
    n_b, n_u = q.shape[:2]
    rows = np.arange(n_u)
    m = target_pos  # (B, J, 2)
    own = sensor_pos[:, rows, rows]  # (B, U, 2): each UAV's own position in its evaluation
    in_range_now = _distance(m[:, None], own[:, :, None]) <= sensor.detection_range
    q_safe = np.where(np.isnan(q), 0.0, q)
    c_e = np.zeros((n_b, n_u))
    c_r = np.zeros((n_b, n_u))
    if m.shape[1]:
        rng_opt = _distance(m[:, None], q_safe[:, :, None])  # (B, U, J)
        if params.range_cost_k > 0:
            c_r = range_cost(rng_opt.min(axis=-1), params.min_range, params.range_cost_k)
        c_e = _estimation_cost(q_safe, rng_opt, sensor_pos, in_range_now, m, target_cov,
                               assignment, sensor, params)
    c_d = np.zeros((n_b, n_u))
    c_v = np.zeros((n_b, n_u))
    has_leg = np.zeros((n_b, n_u), dtype=bool)
    if params.guided:
        has_leg = ~np.isnan(legs[..., 0, 0])
        if params.terminal_range > 0 and m.shape[1]:
            a = assignment
            at = np.take_along_axis(m, np.maximum(a, 0)[..., None], axis=1)  # (B, U, 2)
            d_t = np.where(a >= 0, _distance(at, own), np.inf)
            has_leg &= d_t > params.terminal_range
        leg = np.where(np.isnan(legs), 0.0, legs)
        c_d, c_v = path_terms(q_safe, v, leg, cruise_speed, params.k_d, params.k_v)
        c_d = np.where(has_leg, c_d, 0.0)
        c_v = np.where(has_leg, c_v, 0.0)
    idle = ~has_leg & ~np.any(in_range_now, axis=-1)
    if params.guided:
        idle &= assignment < 0
    terms = {"C_E": c_e, "C_d": c_d, "C_v": c_v, "C_R": np.asarray(c_r, dtype=float)}
    none = np.isnan(q[..., 0])
    for name in TERMS:
        terms[name] = np.where(idle, 0.0, np.where(none, np.nan, terms[name]))
    return terms, idle


def _distance(a: FloatArray, b: FloatArray) -> FloatArray:
    """|a - b| over the last axis (2), m."""
    d = a - b
    return np.asarray(np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2))


def _estimation_cost(
    q: FloatArray, rng_opt: FloatArray, sensor_pos: FloatArray,
    in_range_own: NDArray[np.bool_], m: FloatArray, cov: FloatArray, assignment: IntArray,
    sensor: MeasurementModel, params: ControllerParams,
) -> FloatArray:
    """sum_{j in S} k_lambda lambda_max(P_j(k+1|k+1)) of each UAV's chosen option (B, U):
    :func:`hmpc.control.evaluation._estimation_cost` with one option per UAV and each
    UAV's own sensor positions.
    """
    n_u = q.shape[1]
    rows = np.arange(n_u)
    prior_info = inv(cov)  # (B, J, 2, 2)
    delta = m[:, None, None] - sensor_pos[:, :, :, None]  # (B, N, U, J, 2)
    in_all = _distance(m[:, None, None], sensor_pos[:, :, :, None]) <= sensor.detection_range
    info_all = np.where(in_all[..., None, None], sensor.information(delta), 0.0)
    # (B, N, J, 2, 2): the prior, the others' information, less the UAV's own
    others = prior_info[:, None] + info_all.sum(axis=2) - info_all[:, rows, rows]
    info_opt = sensor.information(m[:, None] - q[:, :, None])  # (B, N, J, 2, 2)
    info_opt = np.where((rng_opt <= sensor.detection_range)[..., None, None], info_opt, 0.0)
    if offers(sensor, JointEmission):
        # one emission received jointly: UAV n at its option, the others at sensor_pos[n]
        pos = sensor_pos.copy()
        pos[:, rows, rows] = q
        d = m[:, None, :, None, :] - pos[:, :, None, :, :]  # (B, N, J, U, 2)
        receiving = np.hypot(d[..., 0], d[..., 1]) <= sensor.detection_range
        info_opt = info_opt + cast(JointEmission, sensor).emission_information(d, receiving)
    lam = posterior_lambda_max(others + info_opt)  # (B, N, J)
    s_mask = target_set(in_range_own, assignment, params.guided)
    return np.asarray(params.k_lambda * np.sum(np.where(s_mask, lam, 0.0), axis=-1))
