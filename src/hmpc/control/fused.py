"""The idealized controller's option costs in one pass, bit for bit the reference's.

:func:`_fused_costs` is :func:`hmpc.control.one_step.idealized_options` then
:func:`hmpc.control.evaluation.evaluate_options` for every UAV with fewer, larger numpy
calls (the ES sensor); :func:`hmpc.control.one_step.decide` runs it by default.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from hmpc.control.costs import min_eigenvalue_sym
from hmpc.control.evaluation import _KEEP_HEADING_WEIGHT, range_cost
from hmpc.core.angles import wrap_angle
from hmpc.core.arrays import FloatArray, IntArray
from hmpc.core.components import ClosedFormInformation
from hmpc.core.geometry import Zones, _edge_table, segments_intersect
from hmpc.core.linalg import inv
from hmpc.world.dynamics import ControlOptions, UavState

if TYPE_CHECKING:
    from hmpc.control.one_step import ControllerParams, TargetPrediction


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
    sensor: ClosedFormInformation,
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
    zone_ok = _zone_ok(zones, pos, p_t, v, sp, params)
    # Evaluation points: the options' positions at the horizon, then the current ones.
    g = np.empty((2, n_u, n_p + 1))
    np.add(p_t, v * params.horizon, out=g[:, :, :n_p])
    g[:, :, n_p] = pos.T
    admissible = zone_ok
    cost = np.zeros((n_u, n_p))
    n_j = len(targets.pos)
    nearest: FloatArray | None = None
    if n_j:
        admissible, nearest, rng, in_now = _estimation_terms(cost, g, zone_ok, targets,
                                                             assignment, sensor, params)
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


def _zone_ok(zones: Zones, pos: FloatArray, p_t: FloatArray, v: FloatArray, sp: FloatArray,
             params: ControllerParams) -> NDArray[np.bool_]:
    """:func:`_fused_costs`' zone admissibility (U, P) of the straight segments flown until
    the next tick at the latest, from ``pos`` (U, 2) and ``p_t`` (2, U, 1), m, at the
    velocities ``v`` (2, U, P), m/s, of the speeds ``sp`` (U, P), m/s.
    """
    n_u, n_p = sp.shape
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
    return zone_ok


def _estimation_terms(
    cost: FloatArray, g: FloatArray, zone_ok: NDArray[np.bool_], targets: TargetPrediction,
    assignment: IntArray, sensor: ClosedFormInformation, params: ControllerParams,
) -> tuple[NDArray[np.bool_], FloatArray, FloatArray, NDArray[np.bool_]]:
    """:func:`_fused_costs`' terms of the J > 0 targets on the (2, U, P + 1) grid ``g``, m:
    C_R and C_E added to ``cost`` (U, P) in place.

    Returns
    -------
    admissible : (U, P) bool array
        ``zone_ok`` and the minimum-range rule (``zone_ok`` itself with C_R).
    nearest : (U, P) float array, m
    rng : (U, P + 1, J) float array, m
        Ranges from the grid's points to the targets.
    in_now : (U, J) bool array
        Targets in range of each UAV's current position.
    """
    n_u, n_p1 = g.shape[1:]
    n_p = n_p1 - 1
    m = targets.pos
    n_j = len(m)
    admissible = zone_ok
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
    sensor.information_entries(ex, ey, out=(info[0], info[1], info[2]))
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
    return admissible, nearest, rng, in_now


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
