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
from typing import cast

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


@dataclass(frozen=True)
class _Field:
    """:func:`circle_walk`'s constants: the circles down the first axis, (C, 1) arrays,
    m and m^2, whose element-wise operations with (B,) arrays run along the branches; the
    full step ``s_full`` (0-d), m, its square and ``r + s``; the heading increments.
    """

    c_x: FloatArray
    c_y: FloatArray
    c_r: FloatArray
    c_r2: FloatArray
    s_full: FloatArray
    s_full2: FloatArray
    reach_full: FloatArray
    step: float
    n_head: int
    heading_step: float
    n_circles: int
    variable_last_step: bool
    cx: FloatArray
    cy: FloatArray
    cr2: FloatArray

    @classmethod
    def of(cls, circles: FloatArray, params: PathParams) -> _Field:
        """The constants of ``circles`` (C, 3), m, and ``params``."""
        step, n_head, heading_step = params.step, params.n_headings, params.heading_step_rad
        cx, cy, cr = circles[:, 0], circles[:, 1], circles[:, 2]
        cr2 = cr**2
        s_full = np.asarray(step, dtype=float)
        s_full2 = s_full**2
        # Circles down the first axis, branches along the second: (C, B) arrays, whose
        # element-wise operations run along the branches.
        c_x, c_y, c_r, c_r2 = cx[:, None], cy[:, None], cr[:, None], cr2[:, None]
        reach_full = (cr + s_full)[:, None]
        return cls(c_x, c_y, c_r, c_r2, s_full, s_full2, reach_full, step, n_head,
                   heading_step, len(cr), params.variable_last_step, cx, cy, cr2)

    def within(self, p: FloatArray) -> NDArray[np.bool_]:
        """Whether each point ``p`` (N, 2), m, is strictly inside a circle."""
        cx, cy, cr2 = self.cx, self.cy, self.cr2
        return np.asarray(np.any((p[:, 0, None] - cx) ** 2 + (p[:, 1, None] - cy) ** 2 < cr2, 1))


@dataclass
class _Front:
    """The live branches, (B,) arrays: pair, position, target, mode (0 straight, +1/-1 the
    bypass's side), steps taken, length so far (m) and label (count, bits).
    """

    pair: IntArray
    x: FloatArray
    y: FloatArray
    tx: FloatArray
    ty: FloatArray
    mode: IntArray
    n_steps: IntArray
    length: FloatArray
    lab_n: IntArray
    lab_bits: IntArray

    @classmethod
    def start(cls, starts: FloatArray, targets: FloatArray, ok: NDArray[np.bool_]) -> _Front:
        """One straight branch per pair ``ok`` (P,), at its start, with no length or label."""
        pair = np.flatnonzero(ok)
        x, y = starts[pair, 0].copy(), starts[pair, 1].copy()
        tx, ty = targets[pair, 0], targets[pair, 1]
        mode = np.zeros(len(pair), dtype=np.int64)
        n_steps = np.zeros(len(pair), dtype=np.int64)
        length = np.zeros(len(pair))
        lab_n = np.zeros(len(pair), dtype=np.int64)
        lab_bits = np.zeros(len(pair), dtype=np.int64)
        return cls(pair, x, y, tx, ty, mode, n_steps, length, lab_n, lab_bits)


@dataclass
class _Round:
    """One round's outcome per branch (B,): the new position, whether the branch is kept,
    reached its target or forks, and whether a variable last step was taken.
    """

    dx: FloatArray
    dy: FloatArray
    dist: FloatArray
    nx: FloatArray
    ny: FloatArray
    keep: NDArray[np.bool_]
    reach: NDArray[np.bool_]
    fork: NDArray[np.bool_]
    partial: IntArray

    @classmethod
    def start(cls, fr: _Front) -> _Round:
        """Nothing moved yet: every branch kept, at its position."""
        n_p = len(fr.pair)
        dx, dy = fr.tx - fr.x, fr.ty - fr.y
        dist = np.hypot(dx, dy)
        keep = np.ones(n_p, dtype=bool)
        reach = np.zeros(n_p, dtype=bool)
        fork = np.zeros(n_p, dtype=bool)
        nx, ny = fr.x.copy(), fr.y.copy()
        partial = np.zeros(n_p, dtype=np.int64)
        return cls(dx, dy, dist, nx, ny, keep, reach, fork, partial)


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
    fld = _Field.of(circles, params)
    fr = _Front.start(starts, targets, ~fld.within(starts) & ~fld.within(targets))
    created = [1] * len(starts)
    best = np.full(len(starts), np.inf)
    leaves: list[tuple[IntArray, FloatArray, IntArray, IntArray]] = []
    # The operations of circle_walk_reference (tests/reference/circle_walk.py), in
    # the same order on the same values (bit for bit), with fewer numpy calls: values
    # gathered once per round, the k iteration only on the branches still moving.
    while len(fr.pair):
        rnd = _Round.start(fr)
        # BypassAnticlockwise / BypassClockwise: the smallest clear heading.
        bp = np.flatnonzero(fr.mode != 0)
        if len(bp):
            _bypass_steps(fld, fr, rnd, bp, max_steps)
        # StraightToTarget: the whole run in one go.
        # (A branch whose bypass step just went straight runs on in the same round.)
        st = np.flatnonzero((fr.mode == 0) & rnd.keep & ~rnd.reach)
        if len(st):
            _straight_runs(fld, fr, rnd, st)
        if rnd.reach.any():
            _record_leaves(fr, rnd, best, leaves, want_n, want_bits)
        rnd.keep &= fr.length + np.hypot(fr.tx - rnd.nx, fr.ty - rnd.ny) < best[fr.pair]
        fr = _next_front(fr, rnd, created, max_steps, params.max_branches)
    if not leaves:
        e = np.zeros(0, dtype=np.int64)
        return Leaves(e, np.zeros(0), e, e)
    cat = [np.concatenate(v) for v in zip(*leaves, strict=True)]
    return Leaves(cat[0], cat[1], cat[2], cat[3])


def _bypass_steps(fld: _Field, fr: _Front, rnd: _Round, bp: IntArray,
                  max_steps: IntArray) -> None:
    """:func:`circle_walk`'s bypass step of the bypassing branches ``bp``: each takes its
    smallest clear heading (or goes straight, or arrives, or dies), in place on ``fr`` and
    ``rnd``.
    """
    step, n_head, heading_step = fld.step, fld.n_head, fld.heading_step
    x, y, mode, length, n_steps = fr.x, fr.y, fr.mode, fr.length, fr.n_steps
    xb, yb, db = x[bp], y[bp], rnd.dist[bp]
    m = mode[bp].astype(float)
    phi_t = np.arctan2(rnd.dy[bp], rnd.dx[bp])
    s0 = np.minimum(step, db)
    k = _clear_heading(fld, xb, yb, m, phi_t, s0)
    straight = k == 0
    arrive = straight & (db <= step)
    b_arr = bp[arrive]
    rnd.reach[b_arr] = True
    length[b_arr] += db[arrive]
    dead = k >= n_head
    turn = phi_t + m * k * heading_step
    mv = ~arrive & ~dead
    sl = np.where(straight, s0, step)
    b_mv = bp[mv]
    sl_mv, turn_mv = sl[mv], turn[mv]
    rnd.nx[b_mv] = xb[mv] + sl_mv * np.cos(turn_mv)
    rnd.ny[b_mv] = yb[mv] + sl_mv * np.sin(turn_mv)
    length[b_mv] += sl_mv
    n_steps[b_mv] += 1
    mode[bp[mv & straight]] = 0
    rnd.keep[bp[dead]] = False
    rnd.keep[b_mv] = n_steps[b_mv] <= max_steps[fr.pair[b_mv]]


def _clear_heading(fld: _Field, xb: FloatArray, yb: FloatArray, m: FloatArray,
                   phi_t: FloatArray, s0: FloatArray) -> IntArray:
    """The smallest clear heading index k (B,) of bypassing branches at ``(xb, yb)``, m,
    on side ``m`` of the target direction ``phi_t`` (rad) with first step ``s0`` (m),
    found by skipping the circles' blocked arcs (k >= ``n_head``: none clear).
    """
    c_x, c_y, c_r, c_r2 = fld.c_x, fld.c_y, fld.c_r, fld.c_r2
    step, n_head, heading_step = fld.step, fld.n_head, fld.heading_step
    ox, oy = c_x - xb, c_y - yb
    dd = np.hypot(ox, oy)
    dd2 = dd**2
    beta = np.arctan2(oy, ox)
    alpha = _half_width_sq(dd, dd2, c_r, c_r2, fld.s_full, fld.s_full2, fld.reach_full)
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
    k = cast(IntArray, k0_blocked.astype(np.int64))
    rows = np.flatnonzero(k0_blocked)  # k = 0 stays 0
    if len(rows):
        # Blocked arcs in "k space" (angle turned from the target direction, side m).
        lo = np.remainder(m[rows] * (beta[:, rows] - phi_t[rows]) - alpha[:, rows],
                          TWO_PI)
        two_a = 2 * alpha[:, rows]
        kr = k[rows]
        for _ in range(fld.n_circles + 1):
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
    return k


def _straight_runs(fld: _Field, fr: _Front, rnd: _Round, st: IntArray) -> None:
    """:func:`circle_walk`'s straight runs of the branches ``st``: each to its target, or to
    its first blocked step (then, with the variable last step, a partial step) where it
    forks; in place on ``fr`` and ``rnd``.
    """
    step = fld.step
    c_x, c_y, c_r2 = fld.c_x, fld.c_y, fld.c_r2
    nx, ny, length, n_steps = rnd.nx, rnd.ny, fr.length, fr.n_steps
    nxs, nys = nx[st], ny[st]
    sx, sy = fr.tx[st] - nxs, fr.ty[st] - nys
    sd = np.hypot(sx, sy)
    rnd.dist[st] = sd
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
    rnd.reach[s_done] = True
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
        if fld.variable_last_step:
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
                rnd.partial[g] = 1
        rnd.fork[b] = True


def _record_leaves(fr: _Front, rnd: _Round, best: FloatArray,
                   leaves: list[tuple[IntArray, FloatArray, IntArray, IntArray]],
                   want_n: IntArray | None, want_bits: IntArray | None) -> None:
    """The branches that reached their target this round become leaves (appended to
    ``leaves``; each pair's ``best`` lowered by those whose label fits) and are dropped.
    """
    reach, keep = rnd.reach, rnd.keep
    r_i = np.flatnonzero(reach)
    pr = fr.pair[r_i]
    lr = fr.length[r_i]
    leaves.append((pr, lr, fr.lab_n[r_i], fr.lab_bits[r_i]))
    if want_n is not None and want_bits is not None:
        wn, wb = want_n[pr], want_bits[pr]
        ln_r = fr.lab_n[r_i]
        fit = (wn < 0) | ((ln_r <= wn) & ((wb & ((1 << ln_r) - 1)) == fr.lab_bits[r_i]))
        np.minimum.at(best, pr[fit], lr[fit])
    else:
        np.minimum.at(best, pr, lr)
    keep &= ~reach


def _next_front(fr: _Front, rnd: _Round, created: list[int], max_steps: IntArray,
                max_branches: int) -> _Front:
    """The next round's branches: those kept, then each allowed fork's anticlockwise and
    clockwise children (forks capped per pair as in heuristic.py; ``created`` counts them).
    """
    keep, partial = rnd.keep, rnd.partial
    mode, n_steps, lab_bits, lab_n, pair = fr.mode, fr.n_steps, fr.lab_bits, fr.lab_n, fr.pair
    # Forks: the branch in straight mode met a zone; cap per pair as in heuristic.py.
    f = np.flatnonzero(rnd.fork)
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
    return _Front(pair[idx], rnd.nx[idx], rnd.ny[idx], fr.tx[idx], fr.ty[idx], new_mode,
                  n_steps[idx], fr.length[idx], new_n, new_bits)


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
