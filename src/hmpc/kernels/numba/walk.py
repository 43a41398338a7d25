"""The lock-step walk of Algorithm 4.1, compiled: ``numerics.kernels = "numba"``.

:func:`hmpc.planning.walk.walk` (thesis section 4.4.2, module :mod:`hmpc.planning.walk`)
with the per-round Python replaced by three compiled passes over the front of live
branches, kept as arrays (pair, position, vertex, mode, steps, heading window, label), and
the vertex tree kept as growing arrays:

1. :func:`_build` lays out the round's first batch of steps exactly as the numpy round does
   (each straight run's first ``_STRAIGHT_CHUNK`` steps, then every run's line to the
   target, then each bypassing branch's window of headings);
2. :func:`_decide` reads the answers: the straight runs' outcomes, the segments of the
   variable last step, each bypass's smallest clear heading in its window, and the second
   batch (the remaining headings of the bypasses with none clear);
3. :func:`_apply` moves, branches, drops and finishes the branches in the numpy round's
   order (straight runs first, forks anticlockwise then clockwise, then the bypasses).

Between them Python calls the step test (``_Setup.hits``: the compiled segment test of
:mod:`hmpc.kernels.numba.segments` under this option, or the end-point test) on the same
batches as the numpy walk, so its call-wide details (the vertex-cut padding) see the same
segments; :meth:`hmpc.planning.obstacles.Obstacles.first_entry` and the backoff arithmetic
of the variable last step run in numpy as in :func:`hmpc.planning.walk._partial_steps`;
and the ``deadline`` and the vertex budget are checked before every round.

Bit for bit.  Every coordinate is the numpy walk's arithmetic, operation for operation
(``hypot`` of the unit vectors is the C library's in both), and a vertex's path length adds
:func:`~hmpc.kernels.numba.scalar._py_hypot`, a transcription of CPython 3.11's
``math.hypot`` (``vector_norm``: the scaled, compensated sum of squares with one correction
step), which the numpy walk's ``Tree.add`` calls; the C library's ``hypot`` differs from it
in the last bit on about 0.2 % of inputs.  So the found (pair, leaf path, label) come in
the same order with the same lengths (``tests/test_walk_numba.py``).

This module imports numba: :func:`hmpc.planning.walk.walk` imports it only when the option
is on.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from hmpc.core.arrays import BoolArray, FloatArray, IntArray
from hmpc.kernels.numba.scalar import (
    _heading_end,
    _n_straight,
    _py_hypot,
    _straight_end,
    _toward,
)
from hmpc.planning.clock import budget_clock, count_numba_compilation
from hmpc.planning.walk import (
    _ANTICLOCKWISE,
    _CLOCKWISE,
    _STRAIGHT,
    _WINDOW_SLACK,
    LAST_STEP_BACKOFF_M,
    Found,
    Tree,
    _Setup,
)

count_numba_compilation()  # the planner budget's clock skips compilation


# Columns of the front's integer array.
_PAIR, _NODE, _MODE, _NSTEPS, _WINDOW, _LABEL = range(6)


@njit(cache=True, error_model="numpy")
def _build(fx: FloatArray, fi: IntArray, targets: FloatArray, step: float, chunk: int,
           cos_k: FloatArray, sin_k: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The round's first batch of steps ``a``-``b`` (S, 2), m, in the numpy round's order."""
    nf = fi.shape[0]
    size = 0
    for j in range(nf):
        if fi[j, _MODE] == _STRAIGHT:
            _, _, dist = _toward(fx[j, 0], fx[j, 1], targets[fi[j, _PAIR], 0],
                                 targets[fi[j, _PAIR], 1])
            size += min(_n_straight(dist, step), chunk) + 1
        else:
            size += fi[j, _WINDOW]
    a = np.empty((size, 2))
    b = np.empty((size, 2))
    i = 0
    for j in range(nf):  # the straight runs' steps
        if fi[j, _MODE] != _STRAIGHT:
            continue
        px, py = fx[j, 0], fx[j, 1]
        tx, ty = targets[fi[j, _PAIR], 0], targets[fi[j, _PAIR], 1]
        ux, uy, dist = _toward(px, py, tx, ty)
        n = _n_straight(dist, step)
        ax, ay = px, py
        for k in range(min(n, chunk)):
            bx, by = _straight_end(px, py, ux, uy, dist, tx, ty, k, n, step)
            a[i, 0], a[i, 1], b[i, 0], b[i, 1] = ax, ay, bx, by
            ax, ay = bx, by
            i += 1
    for j in range(nf):  # their lines to the target
        if fi[j, _MODE] != _STRAIGHT:
            continue
        a[i, 0], a[i, 1] = fx[j, 0], fx[j, 1]
        b[i, 0], b[i, 1] = targets[fi[j, _PAIR], 0], targets[fi[j, _PAIR], 1]
        i += 1
    for j in range(nf):  # the bypasses' windows
        if fi[j, _MODE] == _STRAIGHT:
            continue
        px, py = fx[j, 0], fx[j, 1]
        ux, uy, dist = _toward(px, py, targets[fi[j, _PAIR], 0], targets[fi[j, _PAIR], 1])
        for k in range(fi[j, _WINDOW]):
            bx, by = _heading_end(px, py, ux, uy, dist, float(fi[j, _MODE]), k, step, cos_k,
                                  sin_k)
            a[i, 0], a[i, 1], b[i, 0], b[i, 1] = px, py, bx, by
            i += 1
    return a, b


@njit(cache=True, error_model="numpy")
def _decide(fx: FloatArray, fi: IntArray, targets: FloatArray, step: float, chunk: int,
            cos_k: FloatArray, sin_k: FloatArray, hit: BoolArray
            ) -> tuple[BoolArray, BoolArray, IntArray, FloatArray, FloatArray, FloatArray,
                       FloatArray, int]:
    """Read the first batch's answers ``hit``.

    Returns per branch: blocked and reached (straight runs), the clear steps taken (straight
    runs) or the smallest clear heading in the window (bypasses, -1: none); the segments of
    the variable last step (one per blocked run, in front order: from the last clear step's
    end, or the branch's position, to the blocked step's end); the second batch (the
    remaining headings of the bypasses with no clear heading in their window, in front
    order); and a bound on the vertices the round adds.
    """
    nf = fi.shape[0]
    n_head = cos_k.shape[0]
    blocked = np.zeros(nf, np.bool_)
    reached = np.zeros(nf, np.bool_)
    k_out = np.full(nf, -1, np.int64)
    n_run = 0
    n_line = 0
    for j in range(nf):
        if fi[j, _MODE] == _STRAIGHT:
            _, _, dist = _toward(fx[j, 0], fx[j, 1], targets[fi[j, _PAIR], 0],
                                 targets[fi[j, _PAIR], 1])
            n_line += min(_n_straight(dist, step), chunk)
    n_add = 0
    n_blocked = 0
    n_rest = 0
    i = 0
    for j in range(nf):
        px, py = fx[j, 0], fx[j, 1]
        tx, ty = targets[fi[j, _PAIR], 0], targets[fi[j, _PAIR], 1]
        _, _, dist = _toward(px, py, tx, ty)
        if fi[j, _MODE] == _STRAIGHT:
            n = _n_straight(dist, step)
            m = min(n, chunk)
            first = -1
            for k in range(m):
                if hit[i + k] and first < 0:
                    first = k
            i += m
            if first >= 0:
                blocked[j] = True
                k_out[j] = first
                n_blocked += 1
            elif m == n or not hit[n_line + n_run]:
                reached[j] = True
                k_out[j] = n
            else:
                k_out[j] = m
            n_run += 1
            n_add += k_out[j] + 1
        else:
            n_add += 1
    i = n_line + n_run
    for j in range(nf):
        if fi[j, _MODE] == _STRAIGHT:
            continue
        win = fi[j, _WINDOW]
        for k in range(win):
            if not hit[i + k]:
                k_out[j] = k
                break
        i += win
        if k_out[j] < 0 and win < n_head:
            n_rest += n_head - win
    pa, pb, ra, rb = _second_batch(fx, fi, targets, step, cos_k, sin_k, blocked, k_out,
                                   n_blocked, n_rest)
    return blocked, reached, k_out, pa, pb, ra, rb, n_add


@njit(cache=True, error_model="numpy")
def _second_batch(fx: FloatArray, fi: IntArray, targets: FloatArray, step: float,
                  cos_k: FloatArray, sin_k: FloatArray, blocked: BoolArray, k_out: IntArray,
                  n_blocked: int, n_rest: int
                  ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """:func:`_decide`'s segments: the variable last step's ``pa``-``pb`` (one per blocked
    run) and the second batch ``ra``-``rb`` (the remaining headings of the bypasses with
    none clear in their window), in front order, m.
    """
    nf = fi.shape[0]
    n_head = cos_k.shape[0]
    pa = np.empty((n_blocked, 2))
    pb = np.empty((n_blocked, 2))
    ra = np.empty((n_rest, 2))
    rb = np.empty((n_rest, 2))
    q = 0
    r = 0
    for j in range(nf):
        px, py = fx[j, 0], fx[j, 1]
        tx, ty = targets[fi[j, _PAIR], 0], targets[fi[j, _PAIR], 1]
        ux, uy, dist = _toward(px, py, tx, ty)
        if fi[j, _MODE] == _STRAIGHT:
            if not blocked[j]:
                continue
            n = _n_straight(dist, step)
            k = k_out[j]
            if k > 0:
                pa[q, 0], pa[q, 1] = _straight_end(px, py, ux, uy, dist, tx, ty, k - 1, n,
                                                   step)
            else:
                pa[q, 0], pa[q, 1] = px, py
            pb[q, 0], pb[q, 1] = _straight_end(px, py, ux, uy, dist, tx, ty, k, n, step)
            q += 1
        elif k_out[j] < 0 and fi[j, _WINDOW] < n_head:
            for k in range(fi[j, _WINDOW], n_head):
                ra[r, 0], ra[r, 1] = px, py
                rb[r, 0], rb[r, 1] = _heading_end(px, py, ux, uy, dist, float(fi[j, _MODE]),
                                                  k, step, cos_k, sin_k)
                r += 1
    return pa, pb, ra, rb


@njit(cache=True, error_model="numpy")
def _add(x: float, y: float, parent: int, tx: FloatArray, ty: FloatArray, tpar: IntArray,
         tlen: FloatArray, n: int) -> int:
    """``Tree.add`` on the tree arrays (room assured); the new vertex's index is ``n``."""
    tx[n], ty[n], tpar[n] = x, y, parent
    tlen[n] = tlen[parent] + _py_hypot(x - tx[parent], y - ty[parent])
    return n


@njit(cache=True, error_model="numpy")
def _apply(fx: FloatArray, fi: IntArray, targets: FloatArray, step: float, chunk: int,
           cos_k: FloatArray, sin_k: FloatArray, max_steps: IntArray, max_branches: int,
           n_created: IntArray, blocked: BoolArray, reached: BoolArray, k_out: IntArray,
           hit2: BoolArray, go: BoolArray, gx: FloatArray, gy: FloatArray, tx: FloatArray,
           ty: FloatArray, tpar: IntArray, tlen: FloatArray, n_tree: int, lpar: IntArray,
           lmode: IntArray, n_lab: int
           ) -> tuple[FloatArray, IntArray, IntArray, int, int]:
    """Advance the branches (``walk._straight`` and the bypass part of ``walk._round``).

    ``hit2``: the second batch's answers; ``go``, ``gx``, ``gy`` (per blocked run, in front
    order): whether a variable last step is taken and its end, m.  Updates the tree and the
    label tree (room assured) and ``n_created`` in place.  Returns the next front, the
    branches found this round (pair, leaf, label node) in arrival order and the new sizes
    of the tree and the label tree.
    """
    nf = fi.shape[0]
    out_x = np.empty((2 * nf, 2))
    out_i = np.empty((2 * nf, 6), np.int64)
    found = np.empty((nf, 3), np.int64)
    n_out, n_found, n_tree, n_lab = _apply_straight(
        fx, fi, targets, step, cos_k, max_steps, max_branches, n_created, blocked, reached,
        k_out, go, gx, gy, tx, ty, tpar, tlen, n_tree, lpar, lmode, n_lab, out_x, out_i, found)
    n_out, n_found, n_tree = _apply_bypass(
        fx, fi, targets, step, cos_k, sin_k, max_steps, k_out, hit2, tx, ty, tpar, tlen, n_tree,
        out_x, out_i, found, n_out, n_found)
    return out_x[:n_out].copy(), out_i[:n_out].copy(), found[:n_found].copy(), n_tree, n_lab


@njit(cache=True, error_model="numpy")
def _apply_straight(fx: FloatArray, fi: IntArray, targets: FloatArray, step: float,
                    cos_k: FloatArray, max_steps: IntArray, max_branches: int,
                    n_created: IntArray, blocked: BoolArray, reached: BoolArray,
                    k_out: IntArray, go: BoolArray, gx: FloatArray, gy: FloatArray,
                    tx: FloatArray, ty: FloatArray, tpar: IntArray, tlen: FloatArray,
                    n_tree: int, lpar: IntArray, lmode: IntArray, n_lab: int,
                    out_x: FloatArray, out_i: IntArray, found: IntArray
                    ) -> tuple[int, int, int, int]:
    """:func:`_apply`'s straight runs (``walk._straight``), in front order: each moves its
    clear steps, then arrives, runs on, or forks (its two bypasses appended to ``out_x``,
    ``out_i``); returns the sizes of the next front, the found list, the tree and the
    label tree.
    """
    nf = fi.shape[0]
    n_head = cos_k.shape[0]
    n_out = 0
    n_found = 0
    q = 0
    w0 = n_head // 4 + 1
    for j in range(nf):
        if fi[j, _MODE] != _STRAIGHT:
            continue
        px, py = fx[j, 0], fx[j, 1]
        pair = fi[j, _PAIR]
        tgx, tgy = targets[pair, 0], targets[pair, 1]
        ux, uy, dist = _toward(px, py, tgx, tgy)
        n = _n_straight(dist, step)
        node = fi[j, _NODE]
        x, y = px, py
        for k in range(k_out[j]):
            x, y = _straight_end(px, py, ux, uy, dist, tgx, tgy, k, n, step)
            node = _add(x, y, node, tx, ty, tpar, tlen, n_tree)
            n_tree += 1
        n_steps = fi[j, _NSTEPS] + k_out[j]
        if reached[j]:
            found[n_found, 0], found[n_found, 1] = pair, node
            found[n_found, 2] = fi[j, _LABEL]
            n_found += 1
        elif not blocked[j]:
            out_x[n_out, 0], out_x[n_out, 1] = x, y
            out_i[n_out] = fi[j]
            out_i[n_out, _NODE], out_i[n_out, _NSTEPS] = node, n_steps
            n_out += 1
        elif n_steps <= max_steps[pair] and n_created[pair] + 2 <= max_branches:
            if go[q]:
                x, y = gx[q], gy[q]
                node = _add(x, y, node, tx, ty, tpar, tlen, n_tree)
                n_tree += 1
                n_steps += 1
            n_created[pair] += 2
            for mode in (_ANTICLOCKWISE, _CLOCKWISE):
                lpar[n_lab], lmode[n_lab] = fi[j, _LABEL], mode
                out_x[n_out, 0], out_x[n_out, 1] = x, y
                out_i[n_out, _PAIR], out_i[n_out, _NODE] = pair, node
                out_i[n_out, _MODE], out_i[n_out, _NSTEPS] = mode, n_steps
                out_i[n_out, _WINDOW], out_i[n_out, _LABEL] = w0, n_lab
                n_lab += 1
                n_out += 1
        if blocked[j]:
            q += 1
    return n_out, n_found, n_tree, n_lab


@njit(cache=True, error_model="numpy")
def _apply_bypass(fx: FloatArray, fi: IntArray, targets: FloatArray, step: float,
                  cos_k: FloatArray, sin_k: FloatArray, max_steps: IntArray, k_out: IntArray,
                  hit2: BoolArray, tx: FloatArray, ty: FloatArray, tpar: IntArray,
                  tlen: FloatArray, n_tree: int, out_x: FloatArray, out_i: IntArray,
                  found: IntArray, n_out: int, n_found: int) -> tuple[int, int, int]:
    """:func:`_apply`'s bypasses (the bypass part of ``walk._round``), in front order after
    the straight runs: each takes its smallest clear heading (from the second batch
    ``hit2`` when none in its window was); returns the new sizes of the next front, the
    found list and the tree.
    """
    nf = fi.shape[0]
    n_head = cos_k.shape[0]
    r = 0
    for j in range(nf):
        mode = fi[j, _MODE]
        if mode == _STRAIGHT:
            continue
        win = fi[j, _WINDOW]
        k = k_out[j]
        if k < 0 and win < n_head:
            for h in range(n_head - win):
                if not hit2[r + h]:
                    k = win + h
                    break
            r += n_head - win
        if k < 0:
            continue
        px, py = fx[j, 0], fx[j, 1]
        pair = fi[j, _PAIR]
        ux, uy, dist = _toward(px, py, targets[pair, 0], targets[pair, 1])
        n_steps = fi[j, _NSTEPS] + 1
        if k == 0 and dist <= step:
            found[n_found, 0] = pair
            found[n_found, 1] = _add(targets[pair, 0], targets[pair, 1], fi[j, _NODE], tx, ty,
                                     tpar, tlen, n_tree)
            found[n_found, 2] = fi[j, _LABEL]
            n_tree += 1
            n_found += 1
            continue
        x, y = _heading_end(px, py, ux, uy, dist, float(mode), k, step, cos_k, sin_k)
        node = _add(x, y, fi[j, _NODE], tx, ty, tpar, tlen, n_tree)
        n_tree += 1
        if n_steps <= max_steps[pair]:
            out_x[n_out, 0], out_x[n_out, 1] = x, y
            out_i[n_out] = fi[j]
            out_i[n_out, _NODE], out_i[n_out, _NSTEPS] = node, n_steps
            if k == 0:
                out_i[n_out, _MODE] = _STRAIGHT
            else:
                out_i[n_out, _WINDOW] = min(n_head, k + 1 + _WINDOW_SLACK)
            n_out += 1
    return n_out, n_found, n_tree


def _grow(arrays: list[NDArray[np.generic]], need: int) -> list[NDArray[np.generic]]:
    """The arrays with room for ``need`` entries (doubling)."""
    if need <= len(arrays[0]):
        return arrays
    size = max(need, 2 * len(arrays[0]))
    return [np.concatenate([x, np.empty(size - len(x), x.dtype)]) for x in arrays]


def _partial(pa: FloatArray, pb: FloatArray, s: _Setup) -> tuple[BoolArray, FloatArray,
                                                                     FloatArray]:
    """``walk._partial_steps``' arithmetic on the blocked runs' segments: whether each takes
    a variable last step, and its end's x and y, m.
    """
    n = len(pa)
    if s.obstacles is None or n == 0:
        return np.zeros(n, dtype=bool), np.zeros(n), np.zeros(n)
    a, b = pa, pb
    t = s.obstacles.first_entry(a, b)
    length = np.hypot(*(b - a).T)
    go = np.isfinite(t) & (t * length > 2 * LAST_STEP_BACKOFF_M)
    u = (b - a) / np.maximum(length, 1e-300)[:, None]
    p = a + (t * length - LAST_STEP_BACKOFF_M)[:, None] * u
    return go, np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1])


def walk_numba(p0: FloatArray, inside: list[bool], s: _Setup, deadline: float | None,
               max_vertices: int | None = None) -> tuple[Tree, list[Found]]:
    """The rounds of :func:`hmpc.planning.walk.walk` from starts ``p0`` (P, 2), m (pairs
    with ``inside[p]`` rejected), compiled; the same tree vertices and found branches, and
    the same stops: no round starts once the tree has ``max_vertices`` vertices (then
    ``tree.stopped`` is "work") or after the ``deadline`` ("clock").
    """
    n_pairs = len(p0)
    live = [i for i in range(n_pairs) if not inside[i]]
    nf = len(live)
    cap = max(64, 8 * nf)
    tx, ty, tlen = np.zeros(cap), np.zeros(cap), np.zeros(cap)
    tpar = np.full(cap, -1, dtype=np.int64)
    tx[:nf], ty[:nf] = p0[live, 0], p0[live, 1]
    n_tree = nf
    lpar = np.full(64, -1, dtype=np.int64)
    lmode = np.zeros(64, dtype=np.int64)
    n_lab = 1  # label 0: the empty label
    fx = np.ascontiguousarray(p0[live], dtype=float).reshape(-1, 2)
    fi = np.zeros((nf, 6), dtype=np.int64)
    fi[:, _PAIR] = live
    fi[:, _NODE] = np.arange(nf)
    fi[:, _MODE] = _STRAIGHT
    fi[:, _WINDOW] = 1
    targets = np.ascontiguousarray(s.targets, dtype=float)
    max_steps = np.asarray(s.max_steps, dtype=np.int64)
    n_created = np.ones(n_pairs, dtype=np.int64)
    chunk = s.chunk
    cos_k = np.ascontiguousarray(s.cos_k)
    sin_k = np.ascontiguousarray(s.sin_k)
    found_parts: list[IntArray] = []
    stopped = None
    while len(fi):
        if max_vertices is not None and n_tree >= max_vertices:
            stopped = "work"
            break
        if deadline is not None and budget_clock() > deadline:
            stopped = "clock"
            break
        a, b = _build(fx, fi, targets, s.step, chunk, cos_k, sin_k)
        hit = np.ascontiguousarray(s.hits(a, b), dtype=np.bool_)
        blocked, reached, k_out, pa, pb, ra, rb, n_add = _decide(
            fx, fi, targets, s.step, chunk, cos_k, sin_k, hit)
        hit2 = (np.ascontiguousarray(s.hits(ra, rb), dtype=np.bool_) if len(ra)
                else np.zeros(0, dtype=np.bool_))
        go, gx, gy = _partial(pa, pb, s)
        tx, ty, tpar, tlen = _grow([tx, ty, tpar, tlen], n_tree + n_add)  # type: ignore[assignment]
        lpar, lmode = _grow([lpar, lmode], n_lab + 2 * len(fi))  # type: ignore[assignment]
        fx, fi, found, n_tree, n_lab = _apply(
            fx, fi, targets, s.step, chunk, cos_k, sin_k, max_steps, s.max_branches,
            n_created, blocked, reached, k_out, hit2, go, gx, gy, tx, ty, tpar, tlen, n_tree,
            lpar, lmode, n_lab)
        if len(found):
            found_parts.append(found)
    tree = Tree.from_arrays(np.column_stack([tx[:n_tree], ty[:n_tree]]),
                            tpar[:n_tree].tolist(), tlen[:n_tree].tolist())
    tree.stopped = stopped
    if not found_parts:
        return tree, []
    rows = np.concatenate(found_parts)
    start, modes = _labels(rows[:, 2].copy(), lpar, lmode)
    flat, cut = modes.tolist(), start.tolist()
    labels = [tuple(flat[cut[i]:cut[i + 1]]) for i in range(len(rows))]
    return tree, list(zip(rows[:, 0].tolist(), rows[:, 1].tolist(), labels, strict=True))


@njit(cache=True)
def _labels(nodes: IntArray, lpar: IntArray, lmode: IntArray) -> tuple[IntArray, IntArray]:
    """The labels of label-tree ``nodes`` (0: the empty label) as one flat array of modes
    and the offset of each label in it (F + 1,).
    """
    start = np.zeros(len(nodes) + 1, np.int64)
    for i in range(len(nodes)):
        node, depth = nodes[i], 0
        while node > 0:
            depth += 1
            node = lpar[node]
        start[i + 1] = start[i] + depth
    modes = np.empty(start[-1], np.int64)
    for i in range(len(nodes)):
        node, k = nodes[i], start[i + 1]
        while node > 0:
            k -= 1
            modes[k] = lmode[node]
            node = lpar[node]
    return start, modes
