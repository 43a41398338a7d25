"""Algorithm 4.1 in closed form for zones made of circles: the rollout's base policy.

The rollout (thesis section 4.4.3, :mod:`hmpc.planning.rollout`) evaluates its base policy,
the shortest Algorithm 4.1 path (section 4.4.2), from every heading option it may take:
thousands of runs per step.  For zones made only of circles (the thesis's zones) and the
segment step test, every decision of Algorithm 4.1 has a closed form, so
:func:`circle_walk` advances all branches of all runs at once, a whole straight run or one
bypass step per round, and keeps only lengths and branch labels.  It makes the same
decisions as :mod:`hmpc.planning.walk` (tested against it in ``tests/test_rollout.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hmpc.core.angles import TWO_PI
from hmpc.core.arrays import FloatArray, IntArray
from hmpc.planning.params import PathParams
from hmpc.planning.walk import LAST_STEP_BACKOFF_M


@dataclass(frozen=True)
class Leaves:
    """Lengths and labels of the Algorithm 4.1 paths found, by pair.

    Attributes
    ----------
    pair : (L,) int array
        Pair index of each leaf.
    length : (L,) float array, m
        Path lengths.
    lab_n, lab_bits : (L,) int arrays
        Branch labels: number of branchings and their directions as bits (1:
        anticlockwise), first branching most significant.
    """

    pair: IntArray
    length: FloatArray
    lab_n: IntArray
    lab_bits: IntArray



def circle_walk(
    starts: FloatArray,
    targets: FloatArray,
    circles: FloatArray,
    params: PathParams,
    max_steps: IntArray,
    want_n: IntArray | None = None,
    want_bits: IntArray | None = None,
) -> Leaves:
    """Algorithm 4.1 (segment test) for circle-only zones, every branch of every pair at
    once, lengths and labels only.  Same decisions as :mod:`hmpc.planning.heuristic`:

    - a straight run's first blocked step is found in closed form (the ray meets circle c
      on (t_in, t_out); step j on [j s, (j + 1) s] is blocked when it overlaps that);
    - a bypass step of length s from p is blocked by circle c (distance D, direction beta)
      exactly for headings within alpha of beta, alpha = asin(r / D) when the tangent point
      is within reach (sqrt(D^2 - r^2) <= s), else acos((D^2 + s^2 - r^2) / (2 D s)) (the
      step's end touches), none when D >= r + s; the smallest clear multiple of the heading
      increment is found by skipping blocked arcs.

    Branch and bound: only the shortest leaf per pair is wanted, so a branch whose length
    plus straight distance to the target reaches the best leaf so far is dropped; with
    ``want_n``/``want_bits`` (per pair; n < 0: any) only leaves whose label is a suffix of
    that label count.  The shortest (fitting) leaf is the same as without the bound, except
    where the ``max_branches`` cap binds.

    Parameters
    ----------
    starts, targets : (P, 2) float arrays, m
        The pairs.
    circles : (C, 3) float array, m
        ``(cx, cy, r)``, the margin already added to r.
    params : PathParams
        ``step``, ``heading_step_deg``, ``max_branches`` and ``variable_last_step`` are
        read (the margin is in ``circles``; the segment test is implied).
    max_steps : (P,) int array
        Per pair, the steps after which a branch is dropped.
    want_n, want_bits : (P,) int arrays, optional
        Label wanted per pair: its length (< 0: any label) and its directions as bits
        (1: anticlockwise), first branching most significant.

    Returns
    -------
    Leaves
        Every leaf kept (the shortest fitting one of each pair among them).
    """
    step, n_head, heading_step = params.step, params.n_headings, params.heading_step_rad
    max_branches, variable_last_step = params.max_branches, params.variable_last_step
    cx, cy, cr = circles[:, 0], circles[:, 1], circles[:, 2]
    cr2 = cr**2
    s_full = np.asarray(step, dtype=float)
    s_full2 = s_full**2
    # Circles down the first axis, branches along the second: (C, B) arrays, whose
    # element-wise operations run along the branches.
    c_x, c_y, c_r, c_r2 = cx[:, None], cy[:, None], cr[:, None], cr2[:, None]
    reach_full = (cr + s_full)[:, None]
    def within(p: FloatArray) -> NDArray[np.bool_]:
        return np.asarray(np.any((p[:, 0, None] - cx) ** 2 + (p[:, 1, None] - cy) ** 2 < cr2, 1))

    ok = ~within(starts) & ~within(targets)
    pair = np.flatnonzero(ok)
    x, y = starts[pair, 0].copy(), starts[pair, 1].copy()
    tx, ty = targets[pair, 0], targets[pair, 1]
    mode = np.zeros(len(pair), dtype=np.int64)
    n_steps = np.zeros(len(pair), dtype=np.int64)
    length = np.zeros(len(pair))
    lab_n = np.zeros(len(pair), dtype=np.int64)
    lab_bits = np.zeros(len(pair), dtype=np.int64)
    created = [1] * len(starts)
    best = np.full(len(starts), np.inf)
    leaves: list[tuple[IntArray, FloatArray, IntArray, IntArray]] = []
    # The operations of circle_walk_reference (tests/reference/circle_walk.py), in
    # the same order on the same values (bit for bit), with fewer numpy calls: values
    # gathered once per round, the k iteration only on the branches still moving.
    while len(pair):
        n_p = len(pair)
        dx, dy = tx - x, ty - y
        dist = np.hypot(dx, dy)
        keep = np.ones(n_p, dtype=bool)
        reach = np.zeros(n_p, dtype=bool)
        fork = np.zeros(n_p, dtype=bool)
        nx, ny = x.copy(), y.copy()
        partial = np.zeros(n_p, dtype=np.int64)
        is_bp = mode != 0
        # BypassAnticlockwise / BypassClockwise: the smallest clear heading.
        bp = np.flatnonzero(is_bp)
        if len(bp):
            xb, yb, db = x[bp], y[bp], dist[bp]
            m = mode[bp].astype(float)
            phi_t = np.arctan2(dy[bp], dx[bp])
            ox, oy = c_x - xb, c_y - yb
            dd = np.hypot(ox, oy)
            dd2 = dd**2
            beta = np.arctan2(oy, ox)
            s0 = np.minimum(step, db)
            alpha = _half_width_sq(dd, dd2, c_r, c_r2, s_full, s_full2, reach_full)
            short = s0 < step
            alpha0 = alpha
            if short.any():
                alpha0 = alpha.copy()
                sh = np.flatnonzero(short)
                s_sh = s0[sh]
                alpha0[:, sh] = _half_width_sq(dd[:, sh], dd2[:, sh], c_r, c_r2, s_sh,
                                               s_sh**2, c_r + s_sh)
            gamma0 = np.abs(np.remainder(phi_t - beta + np.pi, TWO_PI) - np.pi)
            k0_blocked = (gamma0 < alpha0).any(axis=0)
            k = k0_blocked.astype(np.int64)
            rows = np.flatnonzero(k0_blocked)  # k = 0 stays 0
            if len(rows):
                # Blocked arcs in "k space" (angle turned from the target direction, side m).
                lo = np.remainder(m[rows] * (beta[:, rows] - phi_t[rows]) - alpha[:, rows],
                                  TWO_PI)
                two_a = 2 * alpha[:, rows]
                kr = k[rows]
                for _ in range(len(cr) + 1):
                    kh = kr * heading_step
                    rel = np.remainder(kh - lo, TWO_PI)
                    inside = (rel > 0) & (rel < two_a)
                    k_new = np.where(
                        inside, np.ceil((kh + two_a - rel) / heading_step - 1e-12), kr
                    ).max(axis=0, initial=0).astype(np.int64)
                    # k never decreases: a branch at k >= n_head is dead whatever k becomes.
                    # Store every change, a jump past n_head too (the reference does), and
                    # iterate on the branches still moving below it.
                    moved = (k_new != kr) & (k_new < n_head)
                    k[rows] = k_new
                    if not moved.any():
                        break
                    mv_r = np.flatnonzero(moved)
                    rows, kr, lo, two_a = rows[mv_r], k_new[mv_r], lo[:, mv_r], two_a[:, mv_r]
            straight = k == 0
            arrive = straight & (db <= step)
            b_arr = bp[arrive]
            reach[b_arr] = True
            length[b_arr] += db[arrive]
            dead = k >= n_head
            turn = phi_t + m * k * heading_step
            mv = ~arrive & ~dead
            sl = np.where(straight, s0, step)
            b_mv = bp[mv]
            sl_mv, turn_mv = sl[mv], turn[mv]
            nx[b_mv] = xb[mv] + sl_mv * np.cos(turn_mv)
            ny[b_mv] = yb[mv] + sl_mv * np.sin(turn_mv)
            length[b_mv] += sl_mv
            n_steps[b_mv] += 1
            mode[bp[mv & straight]] = 0
            keep[bp[dead]] = False
            keep[b_mv] = n_steps[b_mv] <= max_steps[pair[b_mv]]
        # StraightToTarget: the whole run in one go.
        # (A branch whose bypass step just went straight runs on in the same round.)
        st = np.flatnonzero((mode == 0) & keep & ~reach)
        if len(st):
            nxs, nys = nx[st], ny[st]
            sx, sy = tx[st] - nxs, ty[st] - nys
            sd = np.hypot(sx, sy)
            dist[st] = sd
            sd1 = np.where(sd > 0, sd, 1.0)
            ux, uy = sx / sd1, sy / sd1
            ox, oy = c_x - nxs, c_y - nys
            proj = ox * ux + oy * uy
            h2 = ox**2 + oy**2 - proj**2
            w = np.sqrt(np.maximum(c_r2 - h2, 0.0))
            t_in = proj - w
            hit = (h2 < c_r2) & (proj + w > 0) & (t_in < sd)
            # initial: no circle at all (zones empty) is a clear run
            j = np.where(hit, np.floor(np.maximum(t_in, 0.0) / step), np.inf).min(
                axis=0, initial=np.inf)
            done = ~np.isfinite(j)
            s_done = st[done]
            reach[s_done] = True
            length[s_done] += sd[done]
            nd = np.flatnonzero(~done)
            b = st[nd]
            if len(b):
                jb = j[nd]
                along = jb * step
                uxb, uyb = ux[nd], uy[nd]
                nx[b] += along * uxb
                ny[b] += along * uyb
                length[b] += along
                n_steps[b] += jb.astype(np.int64)
                if variable_last_step:
                    t_in_b, t_out_b = t_in[:, nd], proj[:, nd] + w[:, nd]
                    end = np.minimum(along + step, sd[nd])
                    blk = hit[:, nd] & (t_in_b < end) & (t_out_b > along)
                    entry = np.where(blk, np.maximum(t_in_b, along), np.inf).min(
                        axis=0, initial=np.inf)
                    part = entry - LAST_STEP_BACKOFF_M - along
                    go = np.flatnonzero(part > LAST_STEP_BACKOFF_M)
                    if len(go):
                        g, pg = b[go], part[go]
                        nx[g] += pg * uxb[go]
                        ny[g] += pg * uyb[go]
                        length[g] += pg
                        partial[g] = 1
                fork[b] = True
        if reach.any():
            r_i = np.flatnonzero(reach)
            pr = pair[r_i]
            lr = length[r_i]
            leaves.append((pr, lr, lab_n[r_i], lab_bits[r_i]))
            if want_n is not None and want_bits is not None:
                wn, wb = want_n[pr], want_bits[pr]
                ln_r = lab_n[r_i]
                fit = (wn < 0) | ((ln_r <= wn) & ((wb & ((1 << ln_r) - 1)) == lab_bits[r_i]))
                np.minimum.at(best, pr[fit], lr[fit])
            else:
                np.minimum.at(best, pr, lr)
            keep &= ~reach
        keep &= length + np.hypot(tx - nx, ty - ny) < best[pair]
        # Forks: the branch in straight mode met a zone; cap per pair as in heuristic.py.
        f = np.flatnonzero(fork)
        if len(f):
            allowed = n_steps[f] <= max_steps[pair[f]]
            n_steps[f] += partial[f]
            pf = pair[f].tolist()
            for i, ok_i in enumerate(allowed.tolist()):
                pi = pf[i]
                if ok_i and created[pi] + 2 <= max_branches:
                    created[pi] += 2
                else:
                    allowed[i] = False
            keep[f[~allowed]] = False
            g = f[allowed]
            keep[g] = False
            kept = np.flatnonzero(keep)
            idx = np.concatenate([kept, g, g])
            one = np.ones(len(g), np.int64)
            new_mode = np.concatenate([mode[kept], one, -one])
            bits_g, n_g = lab_bits[g], lab_n[g] + 1
            new_bits = np.concatenate([lab_bits[kept], bits_g * 2 + 1, bits_g * 2])
            new_n = np.concatenate([lab_n[kept], n_g, n_g])
        else:
            idx = np.flatnonzero(keep)
            new_mode, new_bits, new_n = mode[idx], lab_bits[idx], lab_n[idx]
        pair, x, y, tx, ty = pair[idx], nx[idx], ny[idx], tx[idx], ty[idx]
        n_steps, length = n_steps[idx], length[idx]
        mode, lab_bits, lab_n = new_mode, new_bits, new_n
    if not leaves:
        e = np.zeros(0, dtype=np.int64)
        return Leaves(e, np.zeros(0), e, e)
    cat = [np.concatenate(v) for v in zip(*leaves, strict=True)]
    return Leaves(cat[0], cat[1], cat[2], cat[3])


def _half_width_sq(dd: FloatArray, dd2: FloatArray, r: FloatArray, r2: FloatArray,
                   s: FloatArray, s2: FloatArray, r_plus_s: FloatArray) -> FloatArray:
    """The reference kernel's ``_half_width`` (``tests/reference/circle_walk.py``) on
    (C, B) arrays with ``dd**2``, ``r**2``, ``s**2`` and ``r + s`` given (the same operations
    on the same values, bit for bit; ``r``, ``r2``: (C, 1); ``s``: 0-d or (B,)).
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        tangent = np.arcsin(np.clip(r / dd, -1.0, 1.0))
        end = np.arccos(np.clip((dd2 + s2 - r2) / (2 * dd * s), -1.0, 1.0))
    return np.asarray(np.where(dd < r_plus_s, np.where(dd2 - r2 <= s2, tangent, end), 0.0))
