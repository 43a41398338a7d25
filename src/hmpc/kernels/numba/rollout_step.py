"""One rollout step's Q-factors for circle zones, compiled: ``numerics.kernels = "numba"``.

:func:`hmpc.planning.rollout_step._q_factors` (thesis section 4.4.3, equations 4.5-4.7)
for circle-only zones and the segment step test, as one compiled call per rollout step
instead of some forty small numpy operations and one :func:`evaluate` per batch: the option
ends and lengths, whether each option's step and the line from its end to the target are
clear (``segments_numba.hit_one``, geometry's arithmetic), the lower bounds g_k + straight
distance, the pruning against the best Q-factor and (fortified) the incumbent, the batches
of at most :data:`hmpc.planning.rollout_step.BATCH` options per rollout in lower-bound
order, the base policy H_{k+1} (4.6) of each batch by the compiled circle walk
(``circle_walk_numba._walk``, called directly), its labels, and the argmin (4.7) with ties
broken by :func:`hmpc.planning.rollout_step._preference`.

The only rounding-sensitive functions stay numpy's: the headings' ``arctan2``, ``cos`` and
``sin`` are evaluated by numpy before the call (numpy's vectorized versions can differ from
the C library's in the last bit, and an option's end point is part of the plan); ``hypot``
is the C library's in both.  Every other operation is the numpy path's, in the same order,
without fused multiply-adds, so the Q-factors, labels and choices are those of the numpy
step with the compiled walk, bit for bit (``tests/test_rollout_step_numba.py``).

This module imports numba: import it only when the option is on
(:func:`hmpc.planning.rollout_step.q_kernel`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from hmpc.core.arrays import FloatArray, IntArray
from hmpc.kernels.numba.circle_walk import _walk
from hmpc.kernels.numba.segments import hit_one
from hmpc.planning.clock import count_numba_compilation
from hmpc.planning.params import PathParams
from hmpc.planning.walk import LAST_STEP_BACKOFF_M

count_numba_compilation()  # the planner budget's clock skips compilation



class StepConstants(NamedTuple):
    """The scalars of one compiled rollout step, one record (numba passes a named tuple as
    one argument): the ``step`` (m), ``n_head`` options ``heading_step`` (rad) apart, the
    base policy's ``max_branches``, ``variable_last_step`` and ``max_steps`` (-1: none),
    ``prune`` and ``fortified``, the ``batch`` size, ``eps`` (m) and the last step's
    ``backoff`` (m).
    """

    step: float
    n_head: int
    heading_step: float
    max_branches: int
    variable_last_step: bool
    max_steps: int
    prune: bool
    fortified: bool
    batch: int
    eps: float
    backoff: float


@dataclass(frozen=True, eq=False)
class CompiledQ:
    """The compiled Q-factors of one rollout call: what its steps share, prepared once
    (:meth:`of`), and the step itself (:meth:`__call__`).
    """

    cx: FloatArray  # circle centres (C,), m
    cy: FloatArray
    r2: FloatArray  # (r + margin)**2 as geometry squares it (C,), m^2
    walk_circles: FloatArray  # (cx, cy, r + margin) (C, 3), m, as evaluate inflates them
    params: PathParams
    n_head: int
    offsets: FloatArray  # heading offsets k * heading_step (H,), rad
    prune: bool
    fortified: bool
    pref: IntArray
    batch: int
    eps: float

    @classmethod
    def of(cls, circles: FloatArray, margin: float, params: PathParams, prune: bool,
           fortified: bool, pref: IntArray, batch: int, eps: float) -> CompiledQ:
        """The step's constants.

        Parameters
        ----------
        circles : (C, 3) float array, m
            ``(cx, cy, r)`` of the zones, without the margin.
        margin : float, m
            Zone inflation.
        params : PathParams
            Step, heading options and the base policy's parameters.
        prune, fortified : bool
            :attr:`RolloutContext.prune`, :attr:`RolloutContext.fortified`.
        pref : (H,) int array
            Tie-break order of the options (:func:`hmpc.planning.rollout_step._preference`).
        batch, eps : int, float (m)
            :data:`hmpc.planning.rollout_step.BATCH`, :data:`hmpc.planning.rollout_step.EPS`.
        """
        c = np.ascontiguousarray(circles, dtype=np.float64).reshape(-1, 3)
        n_head = int(params.n_headings)
        return cls(np.ascontiguousarray(c[:, 0]), np.ascontiguousarray(c[:, 1]),
                   np.array([(r + margin) ** 2 for r in c[:, 2]]),  # as segments_numba
                   np.ascontiguousarray(c + np.array([0.0, 0.0, margin])), params, n_head,
                   np.asarray(np.arange(n_head) * params.heading_step_rad, dtype=np.float64),
                   bool(prune), bool(fortified),
                   np.ascontiguousarray(pref, dtype=np.int64), int(batch), float(eps))

    def __call__(self, pos: FloatArray, targets: FloatArray, room: FloatArray,
                 want_n: IntArray, want_bits: IntArray
                 ) -> tuple[FloatArray, FloatArray, FloatArray, IntArray, IntArray, IntArray,
                            IntArray]:
        """Q-factors (4.5) of every heading option of S rollouts and the argmin (4.7).

        Parameters
        ----------
        pos, targets : (S, 2) float arrays, m
            Each rollout's state x_k and its target.
        room : (S,) float array, m
            The incumbent's length less the length travelled (fortified pruning).
        want_n, want_bits : (S,) int arrays
            The remaining branch label of each rollout (n < 0: any; its bits 0 then), as
            the circle walk takes it.

        Returns
        -------
        q, ends, length : (S, H), (S, H, 2), (S, H) float arrays, m
            Q-factors (inf: not admissible or pruned), option ends and step lengths.
        lab_n, lab_bits : (S, H) int arrays
            The label of each option's base path (``lab_n`` -1: "any", None; not
            evaluated: 0).
        evals : (S,) int array
            Base-policy evaluations made per rollout.
        best : (S,) int array
            The chosen option of each rollout.
        """
        p = self.params
        delta = targets - pos
        dist = np.hypot(delta[:, 0], delta[:, 1])  # as _options_of computes them
        ang = np.arctan2(delta[:, 1], delta[:, 0])[:, None] + self.offsets
        return _step(
            pos, targets, dist, np.cos(ang), np.sin(ang), room, want_n, want_bits, self.cx,
            self.cy, self.r2, self.walk_circles, self.pref, StepConstants(
                step=float(p.step), n_head=self.n_head, heading_step=float(p.heading_step_rad),
                max_branches=int(p.max_branches), variable_last_step=bool(p.variable_last_step),
                max_steps=-1 if p.max_steps is None else int(p.max_steps), prune=self.prune,
                fortified=self.fortified, batch=self.batch, eps=self.eps,
                backoff=float(LAST_STEP_BACKOFF_M)))


@njit(cache=True, error_model="numpy")
def _step(pos: FloatArray, targets: FloatArray, dist: FloatArray, cos_a: FloatArray,
          sin_a: FloatArray, room: FloatArray, want_n: IntArray, want_bits: IntArray,
          cx: FloatArray, cy: FloatArray, r2: FloatArray, walk_circles: FloatArray,
          pref: IntArray, consts: StepConstants
          ) -> tuple[FloatArray, FloatArray, FloatArray, IntArray, IntArray, IntArray,
                     IntArray]:
    """:class:`CompiledQ`'s arrays unpacked (``max_steps`` -1: none): the numpy
    ``_q_factors`` and ``rollout_step``'s argmin, one option at a time.

    Kept as one function (the compiler's unit, not an oversight): the options' ends, bounds
    and labels, the batches of base-policy walks picked from them and the Q-factors those
    walks return share (S, H) tables allocated once per call, updated batch after batch in
    one loop; split, every helper would take and hand back all of them.  Its scalars come
    as one record, :class:`StepConstants`.
    """
    sc = consts
    step, n_head, heading_step, max_branches = (sc.step, sc.n_head, sc.heading_step,
                                                sc.max_branches)
    variable_last_step, max_steps, prune, fortified = (sc.variable_last_step, sc.max_steps,
                                                       sc.prune, sc.fortified)
    batch, eps, backoff = sc.batch, sc.eps, sc.backoff
    n_s = pos.shape[0]
    q = np.full((n_s, n_head), np.inf)
    ends = np.empty((n_s, n_head, 2))
    length = np.empty((n_s, n_head))
    lower = np.full((n_s, n_head), np.inf)
    todo = np.zeros((n_s, n_head), np.bool_)
    lab_n = np.zeros((n_s, n_head), np.int64)
    lab_bits = np.zeros((n_s, n_head), np.int64)
    evals = np.zeros(n_s, np.int64)
    any_todo = False
    for s in range(n_s):
        px, py = pos[s, 0], pos[s, 1]
        tx, ty = targets[s, 0], targets[s, 1]
        near = dist[s] <= step
        for h in range(n_head):  # _options_of: ends, lengths, whether the step is clear
            ln = step
            if h == 0:
                ln = min(step, dist[s])
            length[s, h] = ln
            if h == 0 and near:
                ex, ey = tx, ty
            else:
                ex, ey = px + ln * cos_a[s, h], py + ln * sin_a[s, h]
            ends[s, h, 0], ends[s, h, 1] = ex, ey
            todo[s, h] = not hit_one(px, py, ex, ey, cx, cy, r2)
        if todo[s, 0] and near:  # the target within one clear step: Q = its distance
            q[s, 0] = dist[s]
            for h in range(n_head):
                todo[s, h] = False
            continue
        for h in range(n_head):
            if not todo[s, h]:
                continue
            ex, ey = ends[s, h, 0], ends[s, h, 1]
            if not hit_one(ex, ey, tx, ty, cx, cy, r2):  # a clear line: straight
                q[s, h] = length[s, h] + math.hypot(tx - ex, ty - ey)
                todo[s, h] = False
            else:
                lower[s, h] = length[s, h]
                any_todo = True
    if prune and any_todo:  # circles: the straight distance
        for s in range(n_s):
            tx, ty = targets[s, 0], targets[s, 1]
            for h in range(n_head):
                if todo[s, h]:
                    lower[s, h] += math.hypot(tx - ends[s, h, 0], ty - ends[s, h, 1])
                    if fortified and not lower[s, h] < room[s] + eps:
                        todo[s, h] = False  # cannot beat the incumbent
    order = np.empty(n_head, np.int64)
    while True:
        n_pick = 0
        pick_s = np.empty(n_s * n_head, np.int64)
        pick_h = np.empty(n_s * n_head, np.int64)
        for s in range(n_s):
            bound = np.inf
            if prune:
                bound = q[s, 0]
                for h in range(1, n_head):
                    bound = min(bound, q[s, h])
                bound -= eps
            n_row = 0
            for h in range(n_head):
                if todo[s, h] and prune and not lower[s, h] < bound:
                    todo[s, h] = False
                if todo[s, h]:
                    # insertion by (lower, h): np.lexsort's stable order of the row
                    j = n_row
                    while prune and j > 0 and lower[s, order[j - 1]] > lower[s, h]:
                        order[j] = order[j - 1]
                        j -= 1
                    order[j] = h
                    n_row += 1
            if prune:
                n_row = min(n_row, batch)
            for j in range(n_row):
                pick_s[n_pick], pick_h[n_pick] = s, order[j]
                n_pick += 1
        if n_pick == 0:
            break
        # evaluate: H_{k+1} (4.6) from each picked end by the circle walk, in one run
        starts = np.empty((n_pick, 2))
        goals = np.empty((n_pick, 2))
        limit = np.empty(n_pick, np.int64)
        wn = np.empty(n_pick, np.int64)
        wb = np.empty(n_pick, np.int64)
        any_label = True
        for i in range(n_pick):
            s, h = pick_s[i], pick_h[i]
            starts[i, 0], starts[i, 1] = ends[s, h, 0], ends[s, h, 1]
            goals[i, 0], goals[i, 1] = targets[s, 0], targets[s, 1]
            if max_steps < 0:
                d = math.hypot(goals[i, 0] - starts[i, 0], goals[i, 1] - starts[i, 1])
                limit[i] = int(4 * d / step) + 50
            else:
                limit[i] = max_steps
            wn[i], wb[i] = want_n[s], want_bits[s]
            if want_n[s] >= 0:
                any_label = False
        if any_label:
            for i in range(n_pick):
                wn[i], wb[i] = -1, 0
        # ``has_want`` as a runtime bool, not the literal True: a literal argument would
        # compile (and cache) a second specialization of the whole walk
        has_want = n_pick >= 0
        lv_pair, lv_len, lv_n, lv_bits = _walk(
            starts, goals, walk_circles, step, n_head, heading_step, max_branches,
            variable_last_step, limit, has_want, wn, wb, backoff)
        hh = np.full(n_pick, np.inf)
        hn = np.zeros(n_pick, np.int64)
        hb = np.zeros(n_pick, np.int64)
        for i in range(lv_pair.shape[0]):  # the first shortest leaf whose label fits
            p = lv_pair[i]
            ln = lv_n[i]
            fits = wn[p] < 0 or (ln <= wn[p] and (wb[p] & ((1 << ln) - 1)) == lv_bits[i])
            if fits and lv_len[i] < hh[p]:
                hh[p], hn[p], hb[p] = lv_len[i], ln, lv_bits[i]
        for i in range(n_pick):
            s, h = pick_s[i], pick_h[i]
            q[s, h] = length[s, h] + hh[i]
            todo[s, h] = False
            if any_label:
                lab_n[s, h], lab_bits[s, h] = -1, 0
            else:
                lab_n[s, h], lab_bits[s, h] = hn[i], hb[i]
            evals[s] += 1
    best = np.empty(n_s, np.int64)
    for s in range(n_s):  # 4.7: the first minimum in preference order
        u = pref[0]
        for k in range(1, n_head):
            if q[s, pref[k]] < q[s, u]:
                u = pref[k]
        best[s] = u
    return q, ends, length, lab_n, lab_bits, evals, best
