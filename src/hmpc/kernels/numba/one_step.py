"""The section 4.5 decision of the idealized UAV compiled: ``numerics.kernels = "numba"``.

:func:`hmpc.control.one_step.decide` with the ES sensor
(:class:`~hmpc.sensors.es.model.SensorModel`)
as one pass of scalar loops compiled by numba (``@njit(cache=True)``), UAV by UAV and
option by option, instead of :func:`~hmpc.control.fused._fused_costs`' (U, P + 1, J)
arrays: for each option p of UAV i the straight segment flown until the next tick at the
latest is tested against the zones; the measurement it buys at ``x_i + v_p H`` gives
``Y = P^-1(k+1|k) + sum_{others} R^-1 + R_p^-1`` for each target j in range (section 4.3's
R^-1, :func:`hmpc.sensors.es.model.information_components`), ``C_E = k_lambda / lambda_min(Y)``
(eq. (4.12)'s lambda_max of the posterior), summed over the set S; then C_d + C_v of the
planner leg (:func:`hmpc.control.costs.path_cost`), C_R or the minimum-range exclusion,
the idle rule, the argmin and the fallbacks of :func:`~hmpc.control.one_step.decide`.

Arithmetic.  The same formulas in the same order as the numpy code, except that the C
library's ``sin``, ``cos`` and ``hypot`` may differ from numpy's in the last bit, and the
2x2 prior inverse is the closed form rather than LAPACK's: costs agree to a few ulp
relative (tests/test_one_step_numba.py), so a chosen option can differ from the
reference's only where two options' costs tie to that precision.

Admissibility is conservative (the no-fly-zone guarantee, issue 9): a segment is rejected
when it passes within ``margin + KERNEL_TOLERANCE_M`` of a circle's or polygon edge's
inflated boundary, or starts inside a polygon
(:func:`hmpc.kernels.numba.lookahead._chord_hits`).  Whatever the reference rejects
(circles: closer than ``r + margin``; polygons: entering the interior, or closer than the
margin to an edge) is rejected here, since the compiled end points differ from the
reference's by ~1e-11 m at these coordinates, far below the 1e-6 m added: the kernel
**never admits an option that the reference rejects**.  It may reject one that the
reference admits, only where a segment passes within 1e-6 m of an inflated zone (counted in
the tests: none on thesis-4.6.1 and random fields).

This module imports numba: :func:`hmpc.control.one_step.decide` imports it only when
``ControllerParams.kernels`` is "numba".
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from hmpc.core.arrays import BoolArray, FloatArray, IntArray
from hmpc.core.geometry import Zones
from hmpc.kernels.numba.lookahead import KERNEL_TOLERANCE_M, _chord_hits, _zone_data
from hmpc.kernels.numba.scalar import information as _info
from hmpc.kernels.numba.scalar import kernel_array

_TWO_PI = 2.0 * math.pi




class DecisionConstants(NamedTuple):
    """The scalars of one compiled decision, one record (numba passes a named tuple as one
    argument): the zone test on (bool), ``horizon`` and ``t_check`` (s), the zone margin
    ``zone_m`` (m, widened by :data:`KERNEL_TOLERANCE_M`), the sensor's ``detection_range``
    (m), ``bearing_sigma`` (rad) and ``range_sigma_frac``, the weights ``k_lambda``, ``k_d``,
    ``k_v``, ``min_range`` and ``terminal_range`` (m), ``range_cost_k``, ``guided`` (bool)
    and the keep-heading weight.
    """

    zone_test: bool
    horizon: float
    t_check: float
    zone_m: float
    detection_range: float
    bearing_sigma: float
    range_sigma_frac: float
    k_lambda: float
    k_d: float
    k_v: float
    min_range: float
    range_cost_k: float
    terminal_range: float
    guided: bool
    keep_weight: float


@njit(cache=True)
def _may_reach(px: float, py: float, reach: float, circles: FloatArray, box: FloatArray
               ) -> bool:  # pragma: no cover - compiled
    """False only where no point within ``reach`` m of ``(px, py)`` (m) can be within
    ``reach``'s slack of a circle or a polygon's bounding box: the caller adds the margin
    and 1 m (far above any rounding) to ``reach``, so every segment from ``(px, py)`` no
    longer than the speed times the check time then misses every inflated zone
    (:func:`hmpc.control.fused._may_reach_zones`' rule; NaN counts as near).
    """
    for j in range(circles.shape[0]):
        dx, dy = px - circles[j, 0], py - circles[j, 1]
        lim = circles[j, 2] + reach
        if not dx * dx + dy * dy > lim * lim:
            return True
    for p in range(box.shape[0]):
        if not (px < box[p, 0] - reach or px > box[p, 2] + reach
                or py < box[p, 1] - reach or py > box[p, 3] + reach):
            return True
    return False


@njit(cache=True)
def _decide(pos: FloatArray, heading_now: FloatArray, h: FloatArray, sp: FloatArray,
            m: FloatArray, cov: FloatArray, assignment: IntArray, legs: FloatArray,
            cruise: FloatArray, circles: FloatArray, edges: FloatArray, start: IntArray,
            box: FloatArray, consts: DecisionConstants
            ) -> tuple[FloatArray, bool]:  # pragma: no cover - compiled
    """One flat array (one result to hand back): the costs (U, P), zone admissibility
    (U, P) as 1.0 / 0.0, and the chosen heading (U,) rad, speed (U,) m/s and option (U,)
    (-1: emergency stop), in that order (:func:`decide_numba` takes it apart); the flag is
    False when a prior covariance is singular (the caller then runs the reference).

    Kept as one function (the compiler's unit, not an oversight): the loop over UAVs adds
    each option's cost terms in the reference's order into scratch tables (information
    entries, ranges, nearest target) allocated once per call, and the argmin and fallbacks
    read them in the same loop nest; helpers would pass those tables through every call.
    Its scalars come as one record, :class:`DecisionConstants`.
    """
    dc = consts
    zone_test, horizon, t_check, zone_m = dc.zone_test, dc.horizon, dc.t_check, dc.zone_m
    detection_range, bearing_sigma = dc.detection_range, dc.bearing_sigma
    range_sigma_frac, k_lambda, k_d, k_v = dc.range_sigma_frac, dc.k_lambda, dc.k_d, dc.k_v
    min_range, range_cost_k = dc.min_range, dc.range_cost_k
    terminal_range, guided, keep_weight = dc.terminal_range, dc.guided, dc.keep_weight
    n_u, n_p = h.shape
    n_j = m.shape[0]
    up = n_u * n_p
    buf = np.zeros(2 * up + 3 * n_u)
    cost = buf[:up].reshape((n_u, n_p))
    zone_ok = np.ones((n_u, n_p), dtype=np.bool_)
    nearest = np.full((n_u, n_p), np.inf)
    # The prior information P^-1(k+1|k) (xx, yy, xy) of each target.
    prior = np.empty((3, n_j))
    for j in range(n_j):
        a, b, c, d = cov[j, 0, 0], cov[j, 0, 1], cov[j, 1, 0], cov[j, 1, 1]
        det = a * d - b * c
        if not det > 0.0:
            return buf, False
        prior[0, j] = d / det
        prior[1, j] = a / det
        prior[2, j] = -b / det
    # Every UAV's information at its current position, if in range, and the ranges.
    now = np.zeros((3, n_u, n_j))
    rng_now = np.empty((n_u, n_j))
    for i in range(n_u):
        for j in range(n_j):
            ex, ey = m[j, 0] - pos[i, 0], m[j, 1] - pos[i, 1]
            rng_now[i, j] = math.sqrt(ex * ex + ey * ey)
            if rng_now[i, j] <= detection_range:
                xx, yy, xy = _info(ex, ey, bearing_sigma, range_sigma_frac)
                now[0, i, j], now[1, i, j], now[2, i, j] = xx, yy, xy
    total = np.zeros((3, n_j))
    for i in range(n_u):
        for j in range(n_j):
            for k in range(3):
                total[k, j] += now[k, i, j]
    heading = buf[2 * up:2 * up + n_u]
    speed = buf[2 * up + n_u:2 * up + 2 * n_u]
    choice = buf[2 * up + 2 * n_u:]
    for i in range(n_u):
        px, py = pos[i, 0], pos[i, 1]
        a_i = assignment[i]
        any_now = False
        for j in range(n_j):
            any_now = any_now or rng_now[i, j] <= detection_range
        has_leg = False
        if guided:
            has_leg = not math.isnan(legs[i, 0])
            if terminal_range > 0 and n_j > 0:
                d_t = rng_now[i, a_i] if a_i >= 0 else math.inf
                has_leg = has_leg and d_t > terminal_range
        idle = not has_leg and not any_now and (not guided or a_i < 0)
        l0x, l0y, l1x, l1y = legs[i, 0], legs[i, 1], legs[i, 2], legs[i, 3]
        if math.isnan(l0x) or math.isnan(l0y) or math.isnan(l1x) or math.isnan(l1y):
            l0x = 0.0 if math.isnan(l0x) else l0x
            l0y = 0.0 if math.isnan(l0y) else l0y
            l1x = 0.0 if math.isnan(l1x) else l1x
            l1y = 0.0 if math.isnan(l1y) else l1y
        ax, ay = l1x - l0x, l1y - l0y
        norm = math.hypot(ax, ay)
        test_i = zone_test
        if test_i:  # no zone within reach: every option's segment is clear
            reach = 0.0
            finite = True
            for p in range(n_p):
                reach = max(reach, abs(sp[i, p]))
                finite = finite and math.isfinite(sp[i, p])
            test_i = not finite or _may_reach(px, py, reach * t_check + zone_m + 1.0,
                                              circles, box)
        for p in range(n_p):
            vx = math.cos(h[i, p]) * sp[i, p]
            vy = math.sin(h[i, p]) * sp[i, p]
            if test_i:
                zone_ok[i, p] = not _chord_hits(px, py, px + vx * t_check, py + vy * t_check,
                                                circles, edges, start, box, zone_m)
            qx, qy = px + vx * horizon, py + vy * horizon
            c_p = 0.0
            near = math.inf
            ce = 0.0
            for j in range(n_j):
                ex, ey = m[j, 0] - qx, m[j, 1] - qy
                r = math.sqrt(ex * ex + ey * ey)
                near = min(near, r)
                if not rng_now[i, j] <= detection_range:
                    continue
                if guided and a_i >= 0 and j != a_i:
                    continue
                y0 = prior[0, j] + total[0, j] - now[0, i, j]
                y1 = prior[1, j] + total[1, j] - now[1, i, j]
                y2 = prior[2, j] + total[2, j] - now[2, i, j]
                if r <= detection_range:
                    xx, yy, xy = _info(ex, ey, bearing_sigma, range_sigma_frac)
                    y0 += xx
                    y1 += yy
                    y2 += xy
                dyy = y0 - y1
                ce += 1.0 / (0.5 * (y0 + y1 - math.sqrt(dyy * dyy + 4.0 * y2 * y2)))
            admissible = zone_ok[i, p]
            if n_j > 0:
                nearest[i, p] = near
                if range_cost_k > 0:
                    c_p += range_cost_k * max((min_range - near) / min_range, 0.0)
                else:
                    admissible = admissible and near >= min_range
                c_p += k_lambda * ce
            if has_leg:
                if norm > 0:
                    bx, by = qx - l0x, qy - l0y
                    d = abs(ax * by - ay * bx) / norm
                    vd = cruise[i] - (ax * vx + ay * vy) / norm
                    c_p += k_d * d ** 2 + k_v * vd ** 2
            if idle:
                dh = abs((h[i, p] - heading_now[i] + math.pi) % _TWO_PI - math.pi)
                c_p = keep_weight * (dh + (0.0 if sp[i, p] > 0 else _TWO_PI))
            cost[i, p] = c_p if admissible else math.inf
        # The lowest cost (numpy.argmin: the first minimum, a NaN first).
        best = 0
        for p in range(1, n_p):
            if math.isnan(cost[i, best]):
                break
            if cost[i, p] < cost[i, best] or math.isnan(cost[i, p]):
                best = p
        if not math.isfinite(cost[i, best]):  # stuck: the zone-admissible option farthest away
            best = 0
            far = -math.inf
            for p in range(n_p):
                d = (nearest[i, p] if n_j > 0 else 0.0) if zone_ok[i, p] else -math.inf
                if d > far:
                    far, best = d, p
        if zone_ok[i, best]:
            heading[i], speed[i], choice[i] = h[i, best], sp[i, best], best
        else:  # nothing is zone-admissible: an emergency stop, heading kept
            heading[i], speed[i], choice[i] = heading_now[i], 0.0, -1
    zone = buf[up:2 * up].reshape((n_u, n_p))
    for i in range(n_u):
        for p in range(n_p):
            zone[i, p] = 1.0 if zone_ok[i, p] else 0.0
    return buf, True


def decide_numba(pos: FloatArray, heading_now: FloatArray, h: FloatArray, sp: FloatArray,
                 target_pos: FloatArray, target_cov: FloatArray, assignment: IntArray,
                 legs: FloatArray, cruise: FloatArray, zones: Zones, detection_range: float,
                 bearing_sigma: float, range_sigma_frac: float, horizon: float,
                 t_check: float, margin: float, k_lambda: float, k_d: float, k_v: float,
                 min_range: float, range_cost_k: float, terminal_range: float,
                 guided: bool, keep_weight: float
                 ) -> tuple[FloatArray, BoolArray, FloatArray, FloatArray, IntArray] | None:
    """The compiled decision (module docstring): ``(cost, zone_ok, heading, speed,
    choice)``, or None where a prior covariance is singular (the reference raises).

    Positions m (U, 2), headings rad, speeds m/s, option headings and speeds (U, P),
    targets (J, 2) m and covariances (J, 2, 2) m^2, legs (U, 2, 2) m, times s.
    """
    circles, edges, start, box = _zone_data(zones)
    f = kernel_array
    out = _decide(f(pos, dtype=float), f(heading_now, dtype=float), f(h, dtype=float),
                  f(sp, dtype=float), f(target_pos, dtype=float).reshape(-1, 2),
                  f(target_cov, dtype=float).reshape(-1, 2, 2),
                  f(assignment, dtype=np.int64), f(legs, dtype=float).reshape(-1, 4),
                  f(cruise, dtype=float), circles, edges, start, box,
                  decision_constants(zones, detection_range, bearing_sigma, range_sigma_frac,
                                     horizon, t_check, margin, k_lambda, k_d, k_v, min_range,
                                     range_cost_k, terminal_range, guided, keep_weight))
    buf, ok = out
    if not ok:
        return None
    n_u, n_p = np.shape(h)
    up = n_u * n_p
    return (buf[:up].reshape(n_u, n_p), buf[up:2 * up].reshape(n_u, n_p) > 0.0,
            buf[2 * up:2 * up + n_u], buf[2 * up + n_u:2 * up + 2 * n_u],
            buf[2 * up + 2 * n_u:].astype(np.int64))


@njit(cache=True)
def _decide_idealized(pos: FloatArray, heading_now: FloatArray, dh: FloatArray,
                      sp: FloatArray, m: FloatArray, cov: FloatArray, assignment: IntArray,
                      legs: FloatArray, cruise: FloatArray, circles: FloatArray,
                      edges: FloatArray, start: IntArray, box: FloatArray,
                      consts: DecisionConstants
                      ) -> tuple[FloatArray, bool]:  # pragma: no cover - compiled
    """:func:`_decide` on the idealized UAV's options built here: headings ``heading_now +
    dh`` (the same sums as :meth:`hmpc.world.dynamics.IdealizedDynamics.options`) and, when
    ``sp`` has a column more than ``dh``, the stop option at the current heading; the
    scalars packed in ``consts`` (:func:`decide_idealized_numba`).
    """
    n_u, n_p = sp.shape
    n_dh = dh.shape[0]
    h = np.empty((n_u, n_p))
    for i in range(n_u):
        for p in range(n_dh):
            h[i, p] = heading_now[i] + dh[p]
        for p in range(n_dh, n_p):
            h[i, p] = heading_now[i]
    return _decide(pos, heading_now, h, sp, m, cov, assignment, legs, cruise, circles, edges,
                   start, box, consts)


def decision_constants(zones: Zones, detection_range: float, bearing_sigma: float,
                       range_sigma_frac: float, horizon: float, t_check: float, margin: float,
                       k_lambda: float, k_d: float, k_v: float, min_range: float,
                       range_cost_k: float, terminal_range: float, guided: bool,
                       keep_weight: float) -> DecisionConstants:
    """:func:`decide_numba`'s scalar arguments as the one record the kernel takes (the
    margin widened by :data:`KERNEL_TOLERANCE_M`; the same float64 values).
    """
    return DecisionConstants(
        zone_test=not zones.empty, horizon=float(horizon), t_check=float(t_check),
        zone_m=float(margin) + KERNEL_TOLERANCE_M, detection_range=float(detection_range),
        bearing_sigma=float(bearing_sigma), range_sigma_frac=float(range_sigma_frac),
        k_lambda=float(k_lambda), k_d=float(k_d), k_v=float(k_v), min_range=float(min_range),
        range_cost_k=float(range_cost_k), terminal_range=float(terminal_range),
        guided=bool(guided), keep_weight=float(keep_weight))


def decide_idealized_numba(pos: FloatArray, heading_now: FloatArray, dh: FloatArray,
                           sp: FloatArray, target_pos: FloatArray, target_cov: FloatArray,
                           assignment: IntArray, legs: FloatArray, cruise: FloatArray,
                           zones: Zones, consts: DecisionConstants
                           ) -> tuple[FloatArray, FloatArray, IntArray] | None:
    """:func:`decide_numba` on the idealized UAV's options (heading changes ``dh`` (P_h,),
    rad, and the option speeds ``sp`` (U, P), m/s, of
    :meth:`hmpc.world.dynamics.IdealizedDynamics.options`, built in the kernel with the same
    sums) and the scalars of :func:`decision_constants`: the chosen ``(heading, speed,
    choice)``, the same values as :func:`decide_numba`'s, or None where a prior covariance
    is singular.
    """
    circles, edges, start, box = _zone_data(zones)
    f = kernel_array
    buf, ok = _decide_idealized(
        f(pos, dtype=float), f(heading_now, dtype=float), f(dh, dtype=float),
        f(sp, dtype=float), f(target_pos, dtype=float).reshape(-1, 2),
        f(target_cov, dtype=float).reshape(-1, 2, 2), f(assignment, dtype=np.int64),
        f(legs, dtype=float).reshape(-1, 4), f(cruise, dtype=float), circles, edges, start,
        box, consts)
    if not ok:
        return None
    n_u = len(heading_now)
    at = 2 * n_u * np.shape(sp)[1]
    return (buf[at:at + n_u], buf[at + n_u:at + 2 * n_u],
            buf[at + 2 * n_u:].astype(np.int64))
