"""The reference implementation of :func:`hmpc.planning.circle_walk.circle_walk`.

Kept unchanged from before issue 13's speed-ups (fewer numpy calls per round in
:mod:`hmpc.planning.circle_walk`): the fast kernel is tested against it for bit
identity (``tests/test_circle_walk_fast.py``).  A test oracle only: the planner never uses
it, so it lives under ``tests/``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from hmpc.core.angles import wrap_angle, wrap_positive
from hmpc.core.arrays import FloatArray, IntArray
from hmpc.planning.circle_walk import Leaves
from hmpc.planning.params import PathParams
from hmpc.planning.walk import LAST_STEP_BACKOFF_M


def circle_walk_reference(
    starts: FloatArray,
    targets: FloatArray,
    circles: FloatArray,
    params: PathParams,
    max_steps: IntArray,
    want_n: IntArray | None = None,
    want_bits: IntArray | None = None,
) -> Leaves:
    """The reference implementation of :func:`hmpc.planning.circle_walk.circle_walk`
    (the code as it was before issue 13's speed-ups): the same arguments, the same leaves,
    bit for bit (``tests/test_rollout.py``).
    """
    step, n_head, heading_step = params.step, params.n_headings, params.heading_step_rad
    max_branches, variable_last_step = params.max_branches, params.variable_last_step
    cx, cy, cr = circles[:, 0], circles[:, 1], circles[:, 2]
    def within(p: FloatArray) -> NDArray[np.bool_]:
        return np.asarray(np.any((p[:, 0, None] - cx) ** 2 + (p[:, 1, None] - cy) ** 2 < cr**2, 1))

    ok = ~within(starts) & ~within(targets)
    pair = np.flatnonzero(ok)
    x, y = starts[pair, 0].copy(), starts[pair, 1].copy()
    mode = np.zeros(len(pair), dtype=np.int64)
    n_steps = np.zeros(len(pair), dtype=np.int64)
    length = np.zeros(len(pair))
    lab_n = np.zeros(len(pair), dtype=np.int64)
    lab_bits = np.zeros(len(pair), dtype=np.int64)
    created = np.ones(len(starts), dtype=np.int64)
    best = np.full(len(starts), np.inf)
    leaves: list[tuple[IntArray, FloatArray, IntArray, IntArray]] = []
    while len(pair):
        tx, ty = targets[pair, 0], targets[pair, 1]
        dx, dy = tx - x, ty - y
        dist = np.hypot(dx, dy)
        keep = np.ones(len(pair), dtype=bool)
        reach = np.zeros(len(pair), dtype=bool)
        fork = np.zeros(len(pair), dtype=bool)
        nx, ny = x.copy(), y.copy()
        partial = np.zeros(len(pair), dtype=np.int64)
        # BypassAnticlockwise / BypassClockwise: the smallest clear heading.
        bp = np.flatnonzero(mode != 0)
        if len(bp):
            m = mode[bp].astype(float)
            phi_t = np.arctan2(dy[bp], dx[bp])
            ox, oy = cx - x[bp, None], cy - y[bp, None]
            dd = np.hypot(ox, oy)
            beta = np.arctan2(oy, ox)
            s0 = np.minimum(step, dist[bp])
            alpha = _half_width(dd, cr, step)
            short = s0 < step
            alpha0 = alpha.copy()
            if short.any():
                alpha0[short] = _half_width(dd[short], cr, s0[short])
            gamma0 = np.abs(wrap_angle(phi_t[:, None] - beta))
            k0_blocked = (gamma0 < alpha0).any(axis=1)
            # Blocked arcs in "k space" (angle turned from the target direction, side m).
            lo = wrap_positive(m[:, None] * (beta - phi_t[:, None]) - alpha)
            k = np.where(k0_blocked, 1, 0)
            for _ in range(len(cr) + 1):
                rel = wrap_positive(k[:, None] * heading_step - lo)
                inside = (rel > 0) & (rel < 2 * alpha) & (alpha > 0) & (k[:, None] > 0)
                k_new = np.where(
                    inside,
                    np.ceil((k[:, None] * heading_step + 2 * alpha - rel) / heading_step - 1e-12),
                    k[:, None],
                ).max(axis=1, initial=0).astype(np.int64)
                if np.array_equal(k_new, k):
                    break
                k = k_new
            straight = k == 0
            arrive = straight & (dist[bp] <= step)
            reach[bp[arrive]] = True
            length[bp[arrive]] += dist[bp[arrive]]
            dead = k >= n_head
            turn = phi_t + m * k * heading_step
            mv = ~arrive & ~dead
            sl = np.where(straight, s0, step)
            nx[bp[mv]] = x[bp[mv]] + sl[mv] * np.cos(turn[mv])
            ny[bp[mv]] = y[bp[mv]] + sl[mv] * np.sin(turn[mv])
            length[bp[mv]] += sl[mv]
            n_steps[bp[mv]] += 1
            mode[bp[mv & straight]] = 0
            keep[bp[dead]] = False
            keep[bp[mv]] = n_steps[bp[mv]] <= max_steps[pair[bp[mv]]]
        # StraightToTarget: the whole run in one go.
        # (A branch whose bypass step just went straight runs on in the same round.)
        st = np.flatnonzero((mode == 0) & keep & ~reach)
        if len(st):
            sx, sy = tx[st] - nx[st], ty[st] - ny[st]
            sd = np.hypot(sx, sy)
            dist[st] = sd
            ux, uy = sx / np.where(sd > 0, sd, 1.0), sy / np.where(sd > 0, sd, 1.0)
            ox, oy = cx - nx[st, None], cy - ny[st, None]
            proj = ox * ux[:, None] + oy * uy[:, None]
            h2 = ox**2 + oy**2 - proj**2
            w = np.sqrt(np.maximum(cr**2 - h2, 0.0))
            t_in, t_out = proj - w, proj + w
            hit = (h2 < cr**2) & (t_out > 0) & (t_in < dist[st, None])
            # initial: no circle at all (zones empty) is a clear run
            j = np.where(hit, np.floor(np.maximum(t_in, 0.0) / step), np.inf).min(
                axis=1, initial=np.inf)
            done = ~np.isfinite(j)
            reach[st[done]] = True
            length[st[done]] += dist[st[done]]
            b = st[~done]
            jb = j[~done]
            along = jb * step
            nx[b] += along * ux[~done]
            ny[b] += along * uy[~done]
            length[b] += along
            n_steps[b] += jb.astype(np.int64)
            if variable_last_step and len(b):
                end = np.minimum(along + step, dist[b])
                blk = hit[~done] & (t_in[~done] < end[:, None]) & (t_out[~done] > along[:, None])
                entry = np.where(blk, np.maximum(t_in[~done], along[:, None]), np.inf).min(
                    axis=1, initial=np.inf)
                part = entry - LAST_STEP_BACKOFF_M - along
                go = part > LAST_STEP_BACKOFF_M
                g = b[go]
                nx[g] += part[go] * ux[~done][go]
                ny[g] += part[go] * uy[~done][go]
                length[g] += part[go]
                partial[g] = 1
            fork[b] = True
        if reach.any():
            leaves.append((pair[reach], length[reach], lab_n[reach], lab_bits[reach]))
            fit = reach.copy()
            if want_n is not None and want_bits is not None:
                wn, wb = want_n[pair], want_bits[pair]
                fit &= (wn < 0) | ((lab_n <= wn) & ((wb & ((1 << lab_n) - 1)) == lab_bits))
            np.minimum.at(best, pair[fit], length[fit])
        keep &= ~reach
        keep &= length + np.hypot(targets[pair, 0] - nx, targets[pair, 1] - ny) < best[pair]
        # Forks: the branch in straight mode met a zone; cap per pair as in heuristic.py.
        f = np.flatnonzero(fork)
        if len(f):
            allowed = n_steps[f] <= max_steps[pair[f]]
            n_steps[f] += partial[f]
            for i, fi in enumerate(f.tolist()):
                if allowed[i] and created[pair[fi]] + 2 <= max_branches:
                    created[pair[fi]] += 2
                else:
                    allowed[i] = False
            keep[f[~allowed]] = False
            g = f[allowed]
            keep[g] = False
            idx = np.concatenate([np.flatnonzero(keep), g, g])
            one = np.ones(len(g), np.int64)
            new_mode = np.concatenate([mode[keep], one, -one])
            new_bits = np.concatenate([lab_bits[keep], lab_bits[g] * 2 + 1, lab_bits[g] * 2])
            new_n = np.concatenate([lab_n[keep], lab_n[g] + 1, lab_n[g] + 1])
        else:
            idx = np.flatnonzero(keep)
            new_mode, new_bits, new_n = mode[keep], lab_bits[keep], lab_n[keep]
        pair, x, y = pair[idx], nx[idx], ny[idx]
        n_steps, length = n_steps[idx], length[idx]
        mode, lab_bits, lab_n = new_mode, new_bits, new_n
    if not leaves:
        e = np.zeros(0, dtype=np.int64)
        return Leaves(e, np.zeros(0), e, e)
    cat = [np.concatenate(v) for v in zip(*leaves, strict=True)]
    return Leaves(cat[0], cat[1], cat[2], cat[3])


def _half_width(dd: FloatArray, r: FloatArray, s: float | FloatArray) -> FloatArray:
    """Half-width (rad) of the headings whose step of length s from distance dd enters a
    circle of radius r (0: none).
    """
    s = np.asarray(s, dtype=float)
    s = s[:, None] if s.ndim == 1 else s
    with np.errstate(divide="ignore", invalid="ignore"):
        tangent = np.arcsin(np.clip(r / dd, -1.0, 1.0))
        end = np.arccos(np.clip((dd**2 + s**2 - r**2) / (2 * dd * s), -1.0, 1.0))
    reach_tangent = dd**2 - r**2 <= s**2
    out = np.where(reach_tangent, tangent, end)
    return np.asarray(np.where(dd < r + s, out, 0.0))
