"""Algorithm 4.1 in closed form for circle zones, compiled: ``numerics.kernels = "numba"``.

The same algorithm as :func:`hmpc.planning.circle_walk.circle_walk` (thesis section 4.4.2,
the rollout's base policy of section 4.4.3), written as scalar loops over branches and
circles and compiled by numba (``@njit(cache=True)``; issue 13, docs/performance.md).  The
branches advance in the same lock-step rounds, with the same branch-and-bound bound, the
same per-pair branch cap and the same leaf order, so every decision is the numpy kernel's.
Only rounding can differ: numba calls the C library's ``atan2``, ``hypot``, ``asin``,
``acos``, ``sin`` and ``cos`` where numpy may use its own vectorized versions, which can
differ in the last bit.  Each step end then moves by a few ulp of the coordinates, and a
leaf's length by at most a few ulp per step (``tests/test_kernels_numba.py`` bounds it by
``1e-12`` relative and checks the labels are the same); a decision flips only on an exact
tie within that rounding.

This module imports numba: import it only when the option is on
(:func:`hmpc.kernels.numba.circle_walk.circle_walk_numba` via
:func:`hmpc.planning.rollout_step.walk_kernel`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hmpc.core.arrays import FloatArray, IntArray
from hmpc.planning.circle_walk import Leaves
from hmpc.planning.clock import count_numba_compilation
from hmpc.planning.params import PathParams
from hmpc.planning.walk import LAST_STEP_BACKOFF_M

count_numba_compilation()  # the planner budget's clock skips compilation


_TWO_PI = 2.0 * math.pi
#: A squared distance above ``(r + step)**2`` times this is surely ``>= r + step`` after
#: ``hypot``'s rounding (far above the few ulp either side can be off), so the circle is
#: skipped without ``hypot`` and ``atan2``; nearer circles take the exact test.
_FAR = 1.0 + 1e-9


def circle_walk_numba(
    starts: FloatArray,
    targets: FloatArray,
    circles: FloatArray,
    params: PathParams,
    max_steps: IntArray,
    want_n: IntArray | None = None,
    want_bits: IntArray | None = None,
) -> Leaves:
    """:func:`hmpc.planning.circle_walk.circle_walk`, compiled: the same arguments (m) and
    the same leaves (pairs, labels, order), lengths (m) equal to within rounding.
    """
    has_want = want_n is not None and want_bits is not None
    n = len(starts)
    wn = np.ascontiguousarray(want_n if has_want else np.zeros(n), dtype=np.int64)
    wb = np.ascontiguousarray(want_bits if has_want else np.zeros(n), dtype=np.int64)
    pair, length, lab_n, lab_bits = _walk(
        np.ascontiguousarray(starts, dtype=np.float64),
        np.ascontiguousarray(targets, dtype=np.float64),
        np.ascontiguousarray(circles, dtype=np.float64).reshape(-1, 3),
        float(params.step), int(params.n_headings), float(params.heading_step_rad),
        int(params.max_branches), bool(params.variable_last_step),
        np.ascontiguousarray(max_steps, dtype=np.int64), has_want, wn, wb,
        float(LAST_STEP_BACKOFF_M))
    return Leaves(pair, length, lab_n, lab_bits)


@njit(cache=True, error_model="numpy")
def _clip1(v: float) -> float:
    """``np.clip(v, -1, 1)`` (NaN stays NaN)."""
    if v > 1.0:
        return 1.0
    if v < -1.0:
        return -1.0
    return v


@njit(cache=True, error_model="numpy")
def _half_width(dd: float, r: float, s: float) -> float:
    """Half-width (rad) of the headings whose step of length ``s`` (m) from distance ``dd``
    (m) enters a circle of radius ``r`` (m); 0: none (``circle_walk._half_width_sq``).
    """
    dd2, r2, s2 = dd**2, r**2, s**2
    if not dd < r + s:
        return 0.0
    if dd2 - r2 <= s2:
        return math.asin(_clip1(r / dd))
    return math.acos(_clip1((dd2 + s2 - r2) / (2 * dd * s)))


@njit(cache=True, error_model="numpy")
def _rem(a: float) -> float:
    """``np.remainder(a, 2 pi)``: in [0, 2 pi), the sign of the divisor.

    Within one turn of 0 the remainder is exact without ``fmod``: ``fmod(a, 2 pi)`` is ``a``
    itself for ``0 < |a| < 2 pi``, and numpy (like Python's float modulo) then adds the
    divisor when the signs differ, so ``a`` or ``a + 2 pi``, bit for bit.  Other values (0,
    one turn or more, NaN) take the general path.
    """
    if 0.0 < a < _TWO_PI:
        return a
    if -_TWO_PI < a < 0.0:
        return a + _TWO_PI
    return a % _TWO_PI  # numba: Python's float modulo, numpy's algorithm (fmod, adjusted)


@njit(cache=True, error_model="numpy")
def _walk(starts: FloatArray, targets: FloatArray, circles: FloatArray, step: float,
          n_head: int, heading_step: float, max_branches: int, variable_last_step: bool,
          max_steps: IntArray, has_want: bool, want_n: IntArray, want_bits: IntArray,
          backoff: float) -> tuple[IntArray, FloatArray, IntArray, IntArray]:
    """The rounds of :func:`hmpc.planning.circle_walk.circle_walk`, one branch at a time
    (``circle_walk_numba``'s arguments unpacked; lengths in m, angles in rad).

    Kept as one function (the compiler's unit, not an oversight): each round's bypass and
    straight phases read and write a branch's ten state arrays and the scratch ``lo`` and
    ``alpha`` in one loop over the branches, all allocated once per call; split, every
    helper would take and hand back that whole state.
    """
    n_c = circles.shape[0]
    cx, cy, cr = circles[:, 0], circles[:, 1], circles[:, 2]
    n_pairs = starts.shape[0]
    # Pairs whose start or target is inside a zone get no leaf.
    n_b = 0
    pair = np.empty(n_pairs, np.int64)
    for p in range(n_pairs):
        inside = False
        for q in (starts[p], targets[p]):
            for c in range(n_c):
                if (q[0] - cx[c]) ** 2 + (q[1] - cy[c]) ** 2 < cr[c] ** 2:
                    inside = True
        if not inside:
            pair[n_b] = p
            n_b += 1
    pair = pair[:n_b]
    x = np.empty(n_b)
    y = np.empty(n_b)
    for i in range(n_b):
        x[i], y[i] = starts[pair[i], 0], starts[pair[i], 1]
    mode = np.zeros(n_b, np.int64)
    # dist_to[i]: hypot of the branch's offset to its target, known from the last round's
    # bound for a branch that goes on (the same arguments, so the same value); NaN: not yet.
    dist_to = np.full(n_b, np.nan)
    n_steps = np.zeros(n_b, np.int64)
    length = np.zeros(n_b)
    lab_n = np.zeros(n_b, np.int64)
    lab_bits = np.zeros(n_b, np.int64)
    created = np.ones(n_pairs, np.int64)
    best = np.full(n_pairs, np.inf)
    out_pair, out_len, out_n, out_bits = [0], [0.0], [0], [0]
    out_pair.pop()
    out_len.pop()
    out_n.pop()
    out_bits.pop()
    lo = np.empty(n_c)
    alpha = np.empty(n_c)
    while n_b:
        keep = np.ones(n_b, np.bool_)
        reach = np.zeros(n_b, np.bool_)
        fork = np.zeros(n_b, np.bool_)
        partial = np.zeros(n_b, np.int64)
        nx = x.copy()
        togo = np.empty(n_b)
        ny = y.copy()
        for i in range(n_b):
            p = pair[i]
            tx, ty = targets[p, 0], targets[p, 1]
            dx, dy = tx - x[i], ty - y[i]
            dist = dist_to[i]
            if math.isnan(dist):
                dist = math.hypot(dx, dy)
            if mode[i] != 0:
                # BypassAnticlockwise / BypassClockwise: the smallest clear heading.
                m = float(mode[i])
                phi_t = math.atan2(dy, dx)
                s0 = min(step, dist)
                blocked = False
                n_near = 0  # circles a step can enter: the others block no heading
                for c in range(n_c):
                    ox, oy = cx[c] - x[i], cy[c] - y[i]
                    reach_c = cr[c] + step
                    if ox * ox + oy * oy > reach_c * reach_c * _FAR:
                        continue  # hypot(ox, oy) >= r + step: half-widths 0 (_half_width)
                    dd = math.hypot(ox, oy)
                    if not dd < reach_c:
                        continue
                    beta = math.atan2(oy, ox)
                    a = _half_width(dd, cr[c], step)
                    a0 = _half_width(dd, cr[c], s0) if s0 < step else a
                    gamma0 = abs(_rem(phi_t - beta + math.pi) - math.pi)
                    if gamma0 < a0:
                        blocked = True
                    alpha[n_near] = a
                    lo[n_near] = _rem(m * (beta - phi_t) - a)
                    n_near += 1
                k = 1 if blocked else 0
                if blocked:
                    for _ in range(n_c + 1):
                        kh = k * heading_step
                        k_new = 0
                        for c in range(n_near):
                            two_a = 2 * alpha[c]
                            rel = _rem(kh - lo[c])
                            if rel > 0 and rel < two_a:
                                cand = int(np.ceil((kh + two_a - rel) / heading_step - 1e-12))
                            else:
                                cand = k
                            k_new = max(k_new, cand)
                        if k_new == k:
                            break
                        k = k_new
                        if k >= n_head:  # k never decreases: dead whatever k becomes
                            break
                straight = k == 0
                if straight and dist <= step:
                    reach[i] = True
                    length[i] += dist
                elif k >= n_head:
                    keep[i] = False
                else:
                    turn = phi_t + m * k * heading_step
                    sl = s0 if straight else step
                    nx[i] = x[i] + sl * math.cos(turn)
                    ny[i] = y[i] + sl * math.sin(turn)
                    length[i] += sl
                    n_steps[i] += 1
                    if straight:
                        mode[i] = 0
                    keep[i] = n_steps[i] <= max_steps[p]
            if mode[i] == 0 and keep[i] and not reach[i]:
                # StraightToTarget: the whole run in one go.
                sx, sy = tx - nx[i], ty - ny[i]
                sd = math.hypot(sx, sy)
                sd1 = sd if sd > 0 else 1.0
                ux, uy = sx / sd1, sy / sd1
                j = np.inf
                for c in range(n_c):
                    ox, oy = cx[c] - nx[i], cy[c] - ny[i]
                    proj = ox * ux + oy * uy
                    r2 = cr[c] ** 2
                    h2 = ox**2 + oy**2 - proj**2
                    w = math.sqrt(max(r2 - h2, 0.0))
                    t_in = proj - w
                    if h2 < r2 and proj + w > 0 and t_in < sd:
                        j = min(j, np.floor(max(t_in, 0.0) / step))
                if not math.isfinite(j):
                    reach[i] = True
                    length[i] += sd
                else:
                    along = j * step
                    x0, y0 = nx[i], ny[i]
                    nx[i] += along * ux
                    ny[i] += along * uy
                    length[i] += along
                    n_steps[i] += int(j)
                    if variable_last_step:
                        end = min(along + step, sd)
                        entry = np.inf
                        for c in range(n_c):
                            ox, oy = cx[c] - x0, cy[c] - y0
                            proj = ox * ux + oy * uy
                            r2 = cr[c] ** 2
                            h2 = ox**2 + oy**2 - proj**2
                            w = math.sqrt(max(r2 - h2, 0.0))
                            t_in, t_out = proj - w, proj + w
                            if (h2 < r2 and t_out > 0 and t_in < sd and t_in < end
                                    and t_out > along):
                                entry = min(entry, max(t_in, along))
                        part = entry - backoff - along
                        if part > backoff:
                            nx[i] += part * ux
                            ny[i] += part * uy
                            length[i] += part
                            partial[i] = 1
                    fork[i] = True
            if reach[i]:
                out_pair.append(p)
                out_len.append(length[i])
                out_n.append(lab_n[i])
                out_bits.append(lab_bits[i])
                ln = lab_n[i]
                if (not has_want or want_n[p] < 0 or (
                        ln <= want_n[p] and (want_bits[p] & ((1 << ln) - 1)) == lab_bits[i])):
                    best[p] = min(best[p], length[i])
        # The bound, after every leaf of the round is known.
        n_new = 0
        for i in range(n_b):
            p = pair[i]
            if reach[i]:
                keep[i] = False
            if keep[i]:
                togo[i] = math.hypot(targets[p, 0] - nx[i], targets[p, 1] - ny[i])
                if not length[i] + togo[i] < best[p]:
                    keep[i] = False
        # Forks: the branch in straight mode met a zone; cap per pair as in heuristic.py.
        allowed = np.zeros(n_b, np.bool_)
        n_fork = 0
        for i in range(n_b):
            if fork[i]:
                p = pair[i]
                ok = n_steps[i] <= max_steps[p]
                n_steps[i] += partial[i]
                if ok and created[p] + 2 <= max_branches:
                    created[p] += 2
                    allowed[i] = True
                    n_fork += 1
                keep[i] = False
            if keep[i]:
                n_new += 1
        tot = n_new + 2 * n_fork
        pair2 = np.empty(tot, np.int64)
        x2, y2, len2 = np.empty(tot), np.empty(tot), np.empty(tot)
        dist2 = np.full(tot, np.nan)
        steps2, mode2 = np.empty(tot, np.int64), np.empty(tot, np.int64)
        bits2, n2 = np.empty(tot, np.int64), np.empty(tot, np.int64)
        o = 0
        for i in range(n_b):
            if keep[i]:
                pair2[o], x2[o], y2[o], len2[o] = pair[i], nx[i], ny[i], length[i]
                dist2[o] = togo[i]
                steps2[o], mode2[o], bits2[o], n2[o] = n_steps[i], mode[i], lab_bits[i], lab_n[i]
                o += 1
        for side in (1, -1):
            for i in range(n_b):
                if allowed[i]:
                    pair2[o], x2[o], y2[o], len2[o] = pair[i], nx[i], ny[i], length[i]
                    steps2[o], mode2[o] = n_steps[i], side
                    bits2[o] = lab_bits[i] * 2 + (1 if side == 1 else 0)
                    n2[o] = lab_n[i] + 1
                    o += 1
        pair, x, y, length, n_steps, dist_to = pair2, x2, y2, len2, steps2, dist2
        mode, lab_bits, lab_n = mode2, bits2, n2
        n_b = tot
    n_out = len(out_pair)
    r_pair = np.empty(n_out, np.int64)
    r_len = np.empty(n_out)
    r_n = np.empty(n_out, np.int64)
    r_bits = np.empty(n_out, np.int64)
    for i in range(n_out):
        r_pair[i], r_len[i], r_n[i], r_bits[i] = out_pair[i], out_len[i], out_n[i], out_bits[i]
    return r_pair, r_len, r_n, r_bits
