"""Algorithm 5.2's cost evaluation compiled: ``numerics.kernels = "numba"`` (issue 13).

The loop of :func:`hmpc.control.evaluation.evaluate_sequential` for the fixed-wing decision
(:func:`hmpc.control.fixed_wing.decide_fixed_wing`), as scalar loops compiled by numba
(``@njit(cache=True)``).  The UAVs decide one after another (Algorithm 5.2); UAV i's cost
of option p is that of section 4.5 and 5.4,

    C_ip = C_R,ip + C_P,ip + k_lambda sum_{j in S_i} lambda_max(Y_ipj^-1),
    Y_ipj = P_j^-1 + sum_{k != i} R_kj^-1 + R_ipj^-1 ,

with ``P_j`` the predicted position covariance of target j, ``R_kj^-1`` the ES information
(section 4.3, :func:`hmpc.sensors.es.model.information_matrix`) of UAV k at its reference state (the
zero-turn extrapolation, or its chosen option once it has decided) if target j is in
detection range, ``R_ipj^-1`` that of the option's end state q_ip, C_P = k_d d^2 +
k_v v_diff^2 (eq. 6.5, :func:`hmpc.control.costs.path_cost`), C_R the range cost of
section 5.4 (:func:`hmpc.control.evaluation.range_cost`) or, with K_R = 0, the minimum-range
exclusion, and the idle rule (nothing assigned, nothing in range: the heading-keeping
deviation).  Each UAV picks as :func:`hmpc.control.fixed_wing._pick`: its lowest finite
cost, else the admissible option farthest from the nearest target, else the caller's
fallback (the option farthest from every zone, given as ``fallback``).

The numpy code stays the reference.  The arithmetic is the reference's term by term, in the
same order of summation over UAVs and targets, with two differences of rounding: the prior
information ``P_j^-1`` is the closed-form 2x2 inverse (numpy calls LAPACK), and numba's
``hypot`` and ``sqrt`` are the C library's.  Costs therefore differ from the reference's by
a few ulps relative (tests/test_sequential_numba.py bounds them), and a choice can differ
only where two options' costs tie to that precision.

This module imports numba: :func:`hmpc.control.fixed_wing.decide_fixed_wing` imports it only
when the option is on.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from hmpc.control.evaluation import OptionSet
from hmpc.control.one_step import ControllerParams, TargetPrediction
from hmpc.core.arrays import FloatArray, IntArray
from hmpc.core.components import ClosedFormInformation
from hmpc.kernels.numba.scalar import information as _info
from hmpc.kernels.numba.scalar import kernel_array

#: The reference's weight of the heading-keeping rule (evaluation._KEEP_HEADING_WEIGHT).
_KEEP_HEADING_WEIGHT = 1.0




class SequentialConstants(NamedTuple):
    """The scalars of the compiled Algorithm 5.2, one record (numba passes a named tuple as
    one argument): the sensor's ``detection_range`` (m), ``bearing_sigma`` (rad) and
    ``range_sigma_frac``, the weights ``k_lambda``, ``k_d``, ``k_v``, ``min_range`` (m),
    ``range_cost_k``, ``guided`` (bool) and ``terminal_range`` (m).
    """

    detection_range: float
    bearing_sigma: float
    range_sigma_frac: float
    k_lambda: float
    k_d: float
    k_v: float
    min_range: float
    range_cost_k: float
    guided: bool
    terminal_range: float


@njit(cache=True)
def sequential_nb(q: FloatArray, v: FloatArray, deviation: FloatArray,
                  admissible: NDArray[np.bool_], ref0: FloatArray, m: FloatArray,
                  pos_cov: FloatArray, assignment: IntArray,
                  legs: FloatArray, cruise: FloatArray, fallback: IntArray,
                  consts: SequentialConstants) -> tuple[FloatArray, IntArray]:  # pragma: no cover
    """Algorithm 5.2's costs (U, P) and choices (U,) (module docstring; SI units).

    ``q``, ``v`` (U, P, 2): option end states, m and m/s; ``deviation``, ``admissible``
    (U, P); ``ref0`` (U, 2), m: reference states; ``m`` (J, 2), m, ``pos_cov`` (J, 2, 2),
    m^2: predicted targets; ``assignment`` (U,); ``legs`` (U, 2, 2), m (NaN: none);
    ``cruise`` (U,) v_M, m/s; ``fallback`` (U,): the choice of a UAV with no admissible
    option.

    Kept as one function (the compiler's unit, not an oversight): Algorithm 5.2's loop over
    the UAVs carries the other UAVs' information table, replaced row by row after each
    choice, and sums each option's terms in the reference's order into buffers allocated
    once per call; split, every helper would take and hand back that table and buffers.
    Its scalars come as one record, :class:`SequentialConstants`.
    """
    sc = consts
    detection_range, sb, sr = sc.detection_range, sc.bearing_sigma, sc.range_sigma_frac
    k_lambda, k_d, k_v, min_range = sc.k_lambda, sc.k_d, sc.k_v, sc.min_range
    range_cost_k, guided, terminal_range = sc.range_cost_k, sc.guided, sc.terminal_range
    n_u, n_p = q.shape[0], q.shape[1]
    n_j = m.shape[0]
    cost = np.empty((n_u, n_p))
    choice = np.empty(n_u, dtype=np.int64)
    # Prior information P_j^-1 (closed-form inverse), entries xx, yy, xy.
    prior = np.empty((n_j, 3))
    for j in range(n_j):
        a, b = pos_cov[j, 0, 0], pos_cov[j, 0, 1]
        c, d = pos_cov[j, 1, 0], pos_cov[j, 1, 1]
        det = a * d - b * c
        prior[j, 0] = d / det
        prior[j, 1] = a / det
        prior[j, 2] = -b / det
    # Every UAV's information at its reference state, and whether each target is in range.
    in_now = np.zeros((n_u, n_j), dtype=np.bool_)
    info_all = np.zeros((n_u, n_j, 3))
    for k in range(n_u):
        for j in range(n_j):
            dx = m[j, 0] - ref0[k, 0]
            dy = m[j, 1] - ref0[k, 1]
            if math.sqrt(dx * dx + dy * dy) <= detection_range:
                in_now[k, j] = True
                xx, yy, xy = _info(dx, dy, sb, sr)
                info_all[k, j, 0] = xx
                info_all[k, j, 1] = yy
                info_all[k, j, 2] = xy
    opt_info = np.zeros((n_p, n_j, 3))
    rng = np.empty((n_p, n_j))
    for i in range(n_u):
        a_i = assignment[i]
        # The leg's C_P applies (guided, a leg, outside the terminal range).
        has_leg = False
        if guided:
            has_leg = not math.isnan(legs[i, 0, 0])
            if terminal_range > 0 and n_j > 0 and a_i >= 0:
                dx = m[a_i, 0] - ref0[i, 0]
                dy = m[a_i, 1] - ref0[i, 1]
                has_leg = has_leg and math.sqrt(dx * dx + dy * dy) > terminal_range
        any_in = False
        for j in range(n_j):
            any_in = any_in or in_now[i, j]
        idle = (not has_leg) and (not any_in)
        if guided:
            idle = idle and a_i < 0
        # Leg terms (NaN legs as zeros, as the reference).
        x1, y1, x2, y2 = legs[i, 0, 0], legs[i, 0, 1], legs[i, 1, 0], legs[i, 1, 1]
        x1 = 0.0 if math.isnan(x1) else x1
        y1 = 0.0 if math.isnan(y1) else y1
        x2 = 0.0 if math.isnan(x2) else x2
        y2 = 0.0 if math.isnan(y2) else y2
        ax, ay = x2 - x1, y2 - y1
        norm = math.hypot(ax, ay)
        # The other UAVs' information (the reference's sum over all UAVs, in order, minus i's).
        others = np.empty((n_j, 3))
        for j in range(n_j):
            for e in range(3):
                t = 0.0
                for k in range(n_u):
                    t += info_all[k, j, e]
                others[j, e] = prior[j, e] + t - info_all[i, j, e]
        for p in range(n_p):
            qx, qy = q[i, p, 0], q[i, p, 1]
            ok = admissible[i, p]
            c = 0.0
            nearest = math.inf
            for j in range(n_j):
                dx = m[j, 0] - qx
                dy = m[j, 1] - qy
                r = math.sqrt(dx * dx + dy * dy)
                rng[p, j] = r
                nearest = min(nearest, r)
                if r <= detection_range:
                    xx, yy, xy = _info(dx, dy, sb, sr)
                else:
                    xx, yy, xy = 0.0, 0.0, 0.0
                opt_info[p, j, 0] = xx
                opt_info[p, j, 1] = yy
                opt_info[p, j, 2] = xy
            if n_j > 0:
                if range_cost_k > 0:
                    c += range_cost_k * max((min_range - nearest) / min_range, 0.0)
                elif not nearest >= min_range:
                    ok = False
                s = 0.0
                for j in range(n_j):
                    yxx = others[j, 0] + opt_info[p, j, 0]
                    yyy = others[j, 1] + opt_info[p, j, 1]
                    yxy = others[j, 2] + opt_info[p, j, 2]
                    lam_min = 0.5 * (yxx + yyy - math.sqrt((yxx - yyy) ** 2 + 4 * yxy * yxy))
                    lam = 1.0 / lam_min
                    if in_now[i, j] and ((not guided) or a_i < 0 or j == a_i):
                        s += lam
                c += k_lambda * s
            if guided and has_leg:
                if norm > 0:
                    bx, by = qx - x1, qy - y1
                    d = abs(ax * by - ay * bx) / norm
                    vd = cruise[i] - (v[i, p, 0] * ax + v[i, p, 1] * ay) / norm
                    c += k_d * d ** 2 + k_v * vd ** 2
            if idle:
                c = _KEEP_HEADING_WEIGHT * deviation[i, p]
            cost[i, p] = c if ok else math.inf
        # The pick of fixed_wing._pick: np.argmin (a NaN first), finite; else farthest.
        best = 0
        for p in range(1, n_p):
            if math.isnan(cost[i, best]):
                break
            if math.isnan(cost[i, p]) or cost[i, p] < cost[i, best]:
                best = p
        if not math.isfinite(cost[i, best]):
            any_ok = False
            far = 0
            far_d = -math.inf
            for p in range(n_p):
                if admissible[i, p]:
                    dp = math.inf if n_j > 0 else 0.0
                    for j in range(n_j):
                        dp = min(dp, rng[p, j])
                    if not any_ok or dp > far_d:
                        far, far_d = p, dp
                    any_ok = True
            best = far if any_ok else fallback[i]
        choice[i] = best
        # The chosen option becomes UAV i's reference (its range-masked information).
        for j in range(n_j):
            for e in range(3):
                info_all[i, j, e] = opt_info[best, j, e]
    return cost, choice


def evaluate_sequential_numba(
    opts: OptionSet,
    sensor_pos: FloatArray,
    targets: TargetPrediction,
    assignment: IntArray,
    legs: FloatArray,
    cruise_speed: FloatArray,
    sensor: ClosedFormInformation,
    params: ControllerParams,
    fallback: IntArray,
) -> tuple[FloatArray, IntArray]:
    """:func:`hmpc.control.evaluation.evaluate_sequential` with the fixed-wing pick, compiled.

    Parameters as there, except ``fallback`` (U,) int: the option a UAV with no admissible
    option takes (the pick's last rule; read only for such a UAV).  Returns the (U, P) cost
    table (``inf`` where excluded) and the (U,) choices.
    """
    f = kernel_array
    return sequential_nb(
        f(opts.q, dtype=float), f(opts.v, dtype=float), f(opts.deviation, dtype=float),
        f(opts.admissible, dtype=np.bool_), f(sensor_pos, dtype=float),
        f(targets.pos, dtype=float).reshape(-1, 2),
        f(targets.pos_cov, dtype=float).reshape(-1, 2, 2),
        f(assignment, dtype=np.int64), f(legs, dtype=float), f(cruise_speed, dtype=float),
        f(fallback, dtype=np.int64), SequentialConstants(
            detection_range=float(sensor.detection_range),
            bearing_sigma=float(sensor.bearing_sigma),
            range_sigma_frac=float(sensor.range_sigma_frac), k_lambda=float(params.k_lambda),
            k_d=float(params.k_d), k_v=float(params.k_v), min_range=float(params.min_range),
            range_cost_k=float(params.range_cost_k), guided=bool(params.guided),
            terminal_range=float(params.terminal_range)))
