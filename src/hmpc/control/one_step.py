"""The one-step-ahead controller of thesis section 4.5, and its myopic baseline (4.6.1).

At each tick every track is predicted to ``t + horizon`` (thesis: 2.5 s).  For every UAV i
and control option p the controller computes, in one vectorized step, the expected
posterior position covariance of each target j from a measurement taken at the option's
predicted position, the other UAVs being held fixed at their current states (the thesis's
coordinate-wise approximation to one-step-ahead dynamic programming), and the cost

    C_pi = C_d,pi + C_v,pi + sum_{j in S} C_E,pij ,   C_E = k_lambda * lambda_max .

S is the assigned target (if in range) for an assigned UAV, every target in range for an
unassigned one.  Options whose straight segment enters a no-fly zone, or that come closer
than the minimum range to an estimated target, are excluded.  An unassigned UAV with no
target in range keeps as near as possible to its current heading (the thesis's rule).

The myopic controller is the same with H = 0: no planner, no C_P, S = every target in range.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hmpc.control.costs import path_cost, posterior_lambda_max
from hmpc.dynamics import ControlOptions, UavState
from hmpc.geometry import Zones, segments_intersect
from hmpc.sensing import SensorModel, information_matrix

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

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
    """

    horizon: float
    k_lambda: float
    k_d: float
    k_v: float
    min_range: float
    nfz_margin: float
    guided: bool = True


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


def option_costs(
    state: UavState,
    opts: ControlOptions,
    targets: TargetPrediction,
    assignment: IntArray,
    legs: FloatArray,
    cruise_speed: FloatArray,
    zones: Zones,
    sensor: SensorModel,
    params: ControllerParams,
) -> FloatArray:
    """Cost of every option of every UAV, ``inf`` where excluded.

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
    sensor : SensorModel
        ES sensor model (R of the expected measurements, detection range).
    params : ControllerParams
        Weights, horizon, minimum range.

    Returns
    -------
    (U, P) float array
    """
    tau = params.horizon
    v_opt = opts.vel  # (U, P, 2)
    q = state.pos[:, None, :] + v_opt * tau  # (U, P, 2)
    n_u, n_p = opts.heading.shape
    admissible = ~segments_intersect(zones, state.pos[:, None, :], q, params.nfz_margin)
    m = targets.pos
    n_t = len(m)
    cost = np.zeros((n_u, n_p))
    if n_t:
        rng_opt = np.linalg.norm(m[None, None, :, :] - q[:, :, None, :], axis=-1)  # (U,P,J)
        admissible &= np.all(rng_opt >= params.min_range, axis=-1)
        cost += _estimation_cost(state, q, rng_opt, targets, assignment, sensor, params)
    if params.guided:
        leg = np.where(np.isnan(legs), 0.0, legs)
        has_leg = ~np.isnan(legs[:, 0, 0])
        cp = path_cost(q, v_opt, leg[:, None, :, :], cruise_speed[:, None], params.k_d, params.k_v)
        cost += np.where(has_leg[:, None], cp, 0.0)
    else:
        has_leg = np.zeros(n_u, dtype=bool)
    # Thesis rule: no assignment (or no leg) and nothing in range -> keep the current path.
    in_range_now = _in_range(state.pos, m, sensor.detection_range)  # (U, J)
    idle = ~has_leg & ~np.any(in_range_now, axis=1)
    if np.any(idle):
        dh = np.abs(np.angle(np.exp(1j * (opts.heading - state.heading[:, None]))))
        keep = _KEEP_HEADING_WEIGHT * dh + np.where(opts.speed > 0, 0.0, 2 * np.pi)
        cost = np.where(idle[:, None], keep, cost)
    return np.where(admissible, cost, np.inf)


def _in_range(pos: FloatArray, m: FloatArray, detection_range: float) -> NDArray[np.bool_]:
    if len(m) == 0:
        return np.zeros((len(pos), 0), dtype=bool)
    return np.asarray(np.linalg.norm(m[None, :, :] - pos[:, None, :], axis=-1) <= detection_range)


def _estimation_cost(
    state: UavState,
    q: FloatArray,
    rng_opt: FloatArray,
    targets: TargetPrediction,
    assignment: IntArray,
    sensor: SensorModel,
    params: ControllerParams,
) -> FloatArray:
    """sum_{j in S} k_lambda lambda_max(P_pij(k+1|k+1)), (U, P)."""
    m = targets.pos
    bs, rf = sensor.bearing_sigma, sensor.range_sigma_frac
    prior_info = np.linalg.inv(targets.pos_cov)  # (J, 2, 2)
    # Information from every UAV at its current (held fixed) position, if in range.
    in_now = _in_range(state.pos, m, sensor.detection_range)  # (U, J)
    info_now = information_matrix(m[None, :, :] - state.pos[:, None, :], bs, rf)  # (U,J,2,2)
    info_now = np.where(in_now[..., None, None], info_now, 0.0)
    others = prior_info[None] + info_now.sum(axis=0)[None] - info_now  # (U, J, 2, 2)
    info_opt = information_matrix(m[None, None, :, :] - q[:, :, None, :], bs, rf)  # (U,P,J,2,2)
    info_opt = np.where((rng_opt <= sensor.detection_range)[..., None, None], info_opt, 0.0)
    lam = posterior_lambda_max(others[:, None] + info_opt)  # (U, P, J)
    # The set S: assigned target only (hierarchical, assigned), else all targets in range.
    s_mask = in_now.copy()
    if params.guided:
        assigned = assignment >= 0
        only = np.zeros_like(s_mask)
        only[np.nonzero(assigned)[0], assignment[assigned]] = True
        s_mask = np.where(assigned[:, None], s_mask & only, s_mask)
    return np.asarray(params.k_lambda * np.sum(np.where(s_mask[:, None, :], lam, 0.0), axis=-1))


def decide(
    state: UavState,
    opts: ControlOptions,
    targets: TargetPrediction,
    assignment: IntArray,
    legs: FloatArray,
    cruise_speed: FloatArray,
    zones: Zones,
    sensor: SensorModel,
    params: ControllerParams,
) -> Decision:
    """Pick the lowest-cost admissible option of every UAV (section 4.5).

    If every option of a UAV is excluded (e.g. a target drifts onto a stopped UAV), the
    zone-admissible option farthest from the nearest estimated target is taken, so the
    minimum-range rule degrades gracefully and no-fly zones stay inviolable.
    """
    cost = option_costs(
        state, opts, targets, assignment, legs, cruise_speed, zones, sensor, params
    )
    choice = np.argmin(cost, axis=1)
    stuck = ~np.isfinite(cost[np.arange(len(choice)), choice])
    if np.any(stuck):
        q = state.pos[:, None, :] + opts.vel * params.horizon
        free = ~segments_intersect(zones, state.pos[:, None, :], q, params.nfz_margin)
        if len(targets.pos):
            d = np.linalg.norm(targets.pos[None, None] - q[:, :, None], axis=-1).min(axis=-1)
        else:
            d = np.zeros(q.shape[:2])
        fallback = np.argmax(np.where(free, d, -np.inf), axis=1)
        choice = np.where(stuck, fallback, choice)
    idx = np.arange(len(choice))
    return Decision(
        heading=opts.heading[idx, choice],
        speed=opts.speed[idx, choice],
        choice=choice.astype(np.int64),
        cost=cost,
    )

