"""One step of policy rollout: Q-factors (4.5) over base-policy lengths (4.6), argmin (4.7).

:mod:`hmpc.planning.rollout` (thesis section 4.4.3) describes the rollout and runs it; this
module holds one step of it for every unfinished rollout of a call at once
(:func:`rollout_step`): the heading options and whether their steps are clear, their lower
bounds and pruning, the base policy's lengths H_{k+1} (:func:`evaluate`: Algorithm 4.1,
section 4.4.2, by :func:`hmpc.planning.circle_walk.circle_walk` for circles or
:func:`hmpc.planning.heuristic.heuristic_search` otherwise), the Q-factors and the
fortified choice.  Under ``kernels = "numba"`` with circle-only zones and the segment test,
the Q-factors and the argmin are one compiled call per step
(:mod:`hmpc.kernels.numba.rollout_step`, the same results bit for bit); :func:`_q_factors`
is the reference and the default.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from dataclasses import field as dataclass_field

import numpy as np
from numpy.typing import NDArray

from hmpc.core.arrays import FloatArray, IntArray
from hmpc.core.backend import compiled
from hmpc.core.geometry import Zones, contains, segments_intersect
from hmpc.planning.circle_walk import Leaves, circle_walk
from hmpc.planning.exact import ExactField
from hmpc.planning.heuristic import HeuristicSearch, heuristic_search
from hmpc.planning.params import PathParams

Label = tuple[int, ...]
#: The circle walk's signature (:func:`hmpc.planning.circle_walk.circle_walk`).
CircleWalkFn = Callable[..., Leaves]
#: The segment test's signature (:func:`hmpc.core.geometry.segments_intersect`).
SegmentsFn = Callable[[Zones, FloatArray, FloatArray, float], NDArray[np.bool_]]
#: The compiled Q-factors' signature (:class:`hmpc.kernels.numba.rollout_step.CompiledQ`):
#: states, targets, room, wanted labels in; Q-factors, ends, lengths, labels, evaluations
#: and the chosen options out.
CompiledQFn = Callable[..., tuple[FloatArray, FloatArray, FloatArray, IntArray, IntArray,
                                  IntArray, IntArray]]

#: Options per rollout whose base path is evaluated in one batch (in lower-bound order);
#: one batch per step (all options that can still win) measured fastest.
BATCH = 72
#: Slack (m) on lower-bound pruning and on the fortification comparison.
EPS = 1e-6


@dataclass(eq=False)
class RolloutState:
    """One rollout in progress."""

    pair: int  # index into the caller's starts/targets
    verts: list[FloatArray]
    base_path: FloatArray | None  # None: built only if it is returned
    base_length: float
    label: Label | None  # remaining branch label ("all" variant); None: any
    label_at_start: Label | None
    limit: int
    traveled: float = 0.0
    incumbent: float = math.inf  # best complete length seen (set to base_length)
    inc_at: int = -1  # the incumbent: verts[:inc_at] + base path from inc_end (-1: base)
    inc_end: FloatArray | None = None
    inc_label: Label | None = None
    evaluations: int = 0
    finished: bool = False
    fallback: bool = False

    @property
    def pos(self) -> FloatArray:
        """The rollout's current state x_k (its last vertex), m."""
        return self.verts[-1]


@dataclass(eq=False)
class WalkLog:
    """What one rollout call's Algorithm 4.1 runs have done so far (one per call, added to
    as they run; not in the thesis).

    Attributes
    ----------
    work : int
        Walk work units of the call's lock-step walks
        (:attr:`hmpc.planning.heuristic.HeuristicSearch.work`; the closed-form circle walk
        builds no vertices and counts nothing: its cost is bounded by ``max_evaluations``).
    clock : bool
        Whether the deadline cut one of them short.
    """

    work: int = 0
    clock: bool = False

    def add(self, search: HeuristicSearch) -> None:
        """Count one run."""
        self.work += search.work
        self.clock = self.clock or search.stopped == "clock"


@dataclass(frozen=True)
class RolloutContext:
    """What every rollout of one call shares: zones, parameters, deadline.

    Attributes
    ----------
    zones : Zones
        No-fly zones.
    params : PathParams
        The call's parameters.
    base : PathParams
        The parameters of the base-policy runs (:func:`evaluate`, :func:`base_paths`): the
        call's, with the heading step converted to radians and back (``math.degrees(
        math.radians(x))``, which is ``x`` for 5 deg but not for every value, e.g. 6 deg),
        as the rollout has always run them.
    deadline : float, optional
        :func:`~hmpc.planning.clock.budget_clock` value (s) when the rollouts stop (module
        docstring of :mod:`hmpc.planning.rollout`, "Budgets").
    walk : callable, optional
        The circle walk for circle-only zones (``params.kernels``, :func:`walk_kernel`);
        None: :func:`hmpc.planning.circle_walk.circle_walk`.
    segments : callable, optional
        The segment test (``params.kernels``, :func:`segment_kernel`); None:
        :func:`hmpc.core.geometry.segments_intersect`.
    compiled : callable, optional
        The compiled Q-factors :func:`rollout_step` takes
        (:class:`hmpc.kernels.numba.rollout_step.CompiledQ`; ``kernels = "numba"`` with
        circle-only zones and the segment test, :func:`q_kernel`); None: :func:`_q_factors`.
    log : WalkLog
        The call's Algorithm 4.1 runs, counted (shared by the contexts derived from it).
    """

    zones: Zones
    params: PathParams
    base: PathParams
    deadline: float | None = None
    walk: CircleWalkFn | None = None
    segments: SegmentsFn | None = None
    compiled: CompiledQFn | None = None
    log: WalkLog = dataclass_field(default_factory=WalkLog)

    @classmethod
    def of(cls, zones: Zones, params: PathParams, deadline: float | None = None
           ) -> RolloutContext:
        """The context of a call with ``params``: the base policy's parameters derived."""
        base = replace(params, heading_step_deg=math.degrees(params.heading_step_rad))
        segments = segment_kernel(params.kernels, bool(zones.polygons))
        o = cls(zones, params, base, deadline, walk_kernel(params.kernels), segments)
        return replace(o, compiled=q_kernel(o))

    @property
    def step(self) -> float:
        """Step length, m."""
        return self.params.step

    @property
    def n_head(self) -> int:
        """Heading options per step (over the whole circle)."""
        return self.params.n_headings

    @property
    def heading_step(self) -> float:
        """Heading increment, rad."""
        return self.params.heading_step_rad

    @property
    def margin(self) -> float:
        """Zone inflation, m."""
        return self.params.margin

    @property
    def endpoint(self) -> bool:
        """Whether "in obstacle" tests end points only."""
        return self.params.endpoint

    @property
    def fortified(self) -> bool:
        """Whether the fortified rule applies."""
        return self.params.fortified

    @property
    def prune(self) -> bool:
        """Whether options are pruned by their lower bounds (never with end-point tests)."""
        return self.params.prune and not self.params.endpoint

    @property
    def circles_only(self) -> bool:
        """Whether the closed-form base policy applies (circles, segment test)."""
        return not self.zones.polygons and not self.endpoint

    def hits(self, a: FloatArray, b: FloatArray) -> NDArray[np.bool_]:
        """Whether steps ``a``-``b`` are "in obstacle" (as the base policy tests them)."""
        if self.endpoint:
            return np.asarray(contains(self.zones, b, self.margin))
        return self.crosses(a, b)

    def crosses(self, a: FloatArray, b: FloatArray) -> NDArray[np.bool_]:
        """Whether segments ``a``-``b`` (..., 2, m) enter a zone (the segment test)."""
        seg = segments_intersect if self.segments is None else self.segments
        return seg(self.zones, a, b, self.margin)


def _fits(label: Label, remaining: Label | None) -> bool:
    """Whether ``label`` is a suffix of ``remaining`` (None: anything fits)."""
    return remaining is None or label == remaining[len(remaining) - len(label) :]


@functools.lru_cache(maxsize=8)
def _preference(n_head: int) -> IntArray:
    """Tie-break order of heading options: straight, then smallest turn, anticlockwise first
    (cached: do not modify the array).
    """
    k = np.arange(n_head)
    key = np.minimum(k, n_head - k) * 2 + (k > n_head // 2)
    return np.asarray(np.argsort(key, kind="stable"), dtype=np.int64)


def evaluate(
    ends: FloatArray, targets: FloatArray, labels: list[Label | None], o: RolloutContext
) -> tuple[FloatArray, list[Label | None]]:
    """H_{k+1} (4.6) from each option end (N, 2): the shortest Algorithm 4.1 length whose
    branch label fits, and that label (None, "any", when no label was asked for).
    """
    n = len(ends)
    h = np.full(n, np.inf)
    out: list[Label | None] = [()] * n
    if o.circles_only:
        if o.base.max_steps is None:
            limit = (4 * np.hypot(*(targets - ends).T) / o.step).astype(np.int64) + 50
        else:
            limit = np.full(n, o.base.max_steps, dtype=np.int64)
        any_label = all(lb is None for lb in labels)  # the thesis's variant: no labels
        if any_label:
            want_n, want_bits = np.full(n, -1, dtype=np.int64), np.zeros(n, dtype=np.int64)
        else:
            want_n = np.array([-1 if lb is None else len(lb) for lb in labels], dtype=np.int64)
            want_bits = np.array([_bits(lb) for lb in labels], dtype=np.int64)
        circles = o.zones.circles + np.array([0.0, 0.0, o.margin])
        walk = circle_walk if o.walk is None else o.walk
        lv = walk(ends, targets, circles, o.params, limit, want_n, want_bits)
        if any_label:
            np.minimum.at(h, lv.pair, lv.length)
            return h, [None] * n
        for i, (pr, length) in enumerate(zip(lv.pair.tolist(), lv.length.tolist(), strict=True)):
            if length < h[pr]:
                lb = _label(int(lv.lab_n[i]), int(lv.lab_bits[i]))
                if _fits(lb, labels[pr]):
                    h[pr], out[pr] = length, lb
        return h, out
    search = heuristic_search(ends, targets, o.zones, o.base, deadline=o.deadline)
    o.log.add(search)
    for i, (pr, length) in enumerate(zip(search.pair.tolist(), search.length.tolist(),
                                         strict=True)):
        if length < h[pr] and _fits(search.label[i], labels[pr]):
            h[pr], out[pr] = length, search.label[i]
    return h, out


def walk_kernel(kernels: str) -> CircleWalkFn | None:
    """The circle walk of ``PathParams.kernels``: None (numpy, :func:`circle_walk`) or the
    numba kernel, imported only here (numba's import and compilation cost nothing otherwise).
    """
    if kernels == "numba":
        fn: CircleWalkFn = compiled("circle_walk_numba")
        return fn
    return None


def segment_kernel(kernels: str, polygons: bool = False) -> SegmentsFn | None:
    """The segment test of ``PathParams.kernels``: None (numpy,
    :func:`hmpc.core.geometry.segments_intersect`) or a numba kernel with the same booleans,
    imported only here: the circle test for circle-only zones, the general one when the
    zones have ``polygons``.
    """
    if kernels == "numba":
        seg: SegmentsFn = compiled("segments_intersect_numba" if polygons
                                   else "segments_hit_circles_numba")
        return seg
    return None


def q_kernel(o: RolloutContext) -> CompiledQFn | None:
    """The compiled Q-factors for ``o`` (``kernels = "numba"``, circle-only zones, segment
    test: :class:`hmpc.kernels.numba.rollout_step.CompiledQ`, imported only here), else None.
    """
    if o.params.kernels != "numba" or not o.circles_only:
        return None
    q: CompiledQFn = compiled("CompiledQ").of(o.zones.circles, o.margin, o.params, o.prune,
                                              o.fortified, _preference(o.n_head), BATCH, EPS)
    return q


def _bits(label: Label | None) -> int:
    out = 0
    for d in label or ():
        out = out * 2 + (d > 0)
    return out


def _label(n: int, bits: int) -> Label:
    return tuple(1 if (bits >> (n - 1 - i)) & 1 else -1 for i in range(n))


def base_paths(starts: FloatArray, targets: FloatArray, labels: list[Label | None],
               o: RolloutContext) -> list[FloatArray | None]:
    """The base policy's paths from ``starts`` (S, 2) to ``targets`` (S, 2): the shortest
    Algorithm 4.1 path whose label fits, all in one lock-step run.
    """
    if not len(starts):
        return []
    search = heuristic_search(starts, targets, o.zones, o.base)
    o.log.add(search)
    best = [-1] * len(starts)
    best_len = [math.inf] * len(starts)
    for i, (pr, length) in enumerate(zip(search.pair.tolist(), search.length.tolist(),
                                         strict=True)):
        if length < best_len[pr] and _fits(search.label[i], labels[pr]):
            best[pr], best_len[pr] = i, length
    return [search.path(b) if b >= 0 else None for b in best]


def _options_of(states: list[RolloutState], targets: FloatArray, o: RolloutContext
                ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_], FloatArray]:
    """Ends (S, H, 2) and lengths (S, H) of every heading option, whether each step is
    clear, and the distance to the target (S,).
    """
    p = np.array([st.pos for st in states])
    t = targets[[st.pair for st in states]]
    delta = t - p
    dist = np.hypot(delta[:, 0], delta[:, 1])
    ang = np.arctan2(delta[:, 1], delta[:, 0])[:, None] + np.arange(o.n_head) * o.heading_step
    length = np.full(ang.shape, o.step)
    length[:, 0] = np.minimum(o.step, dist)
    ends = p[:, None, :] + length[..., None] * np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    ends[:, 0] = np.where((dist <= o.step)[:, None], t, ends[:, 0])
    clear = ~o.hits(np.broadcast_to(p[:, None, :], ends.shape), ends)
    return ends, length, clear, dist


def _q_factors(
    states: list[RolloutState],
    targets: FloatArray,
    fields: dict[int, ExactField],
    o: RolloutContext,
) -> tuple[FloatArray, FloatArray, FloatArray, dict[tuple[int, int], Label | None]]:
    """Q-factors (4.5) of every option (S, H), inf where not admissible or not needed
    (an option pruned by its lower bound cannot be the argmin).
    """
    ends, length, clear, dist = _options_of(states, targets, o)
    n_s, n_h = length.shape
    t = targets[[st.pair for st in states]]
    q = np.full((n_s, n_h), np.inf)
    labels: dict[tuple[int, int], Label | None] = {}
    arrive = clear[:, 0] & (dist <= o.step)
    q[arrive, 0] = dist[arrive]  # the target within one clear step: Q = its distance
    todo = clear & ~arrive[:, None]
    if not o.endpoint:  # a clear line to the target: Algorithm 4.1 goes straight
        los = todo & ~o.crosses(ends, np.broadcast_to(t[:, None, :], ends.shape))
        q[los] = (length + np.hypot(*(t[:, None, :] - ends).transpose(2, 0, 1)))[los]
        todo &= ~los
    lower = np.where(todo, length, np.inf)
    if o.prune and todo.any() and not fields:  # circles: the straight distance
        lower += np.hypot(*(t[:, None, :] - ends).transpose(2, 0, 1))
    if o.prune and todo.any():
        for field in {id(f): f for f in fields.values()}.values():
            rows = np.array([fields[st.pair] is field for st in states])
            sel = todo & rows[:, None]
            lower[sel] += field.distance(ends[sel])
        if o.fortified:  # an option that cannot beat the incumbent is never taken
            room = np.array([st.incumbent - st.traveled for st in states])
            todo &= lower < room[:, None] + EPS
    while True:
        if o.prune:
            todo &= lower < q.min(axis=1)[:, None] - EPS
        rows, cols = np.nonzero(todo)
        if not len(rows):
            break
        if o.prune:  # the BATCH options with the lowest bounds of each rollout
            order = np.lexsort((lower[rows, cols], rows))
            rows, cols = rows[order], cols[order]
            first = np.searchsorted(rows, rows)
            pick = np.arange(len(rows)) - first < BATCH
            rows, cols = rows[pick], cols[pick]
        h, hl = evaluate(ends[rows, cols], t[rows], [states[r].label for r in rows], o)
        q[rows, cols] = length[rows, cols] + h
        todo[rows, cols] = False
        labels.update(zip(zip(rows.tolist(), cols.tolist(), strict=True), hl, strict=True))
        for r, n_eval in enumerate(np.bincount(rows, minlength=n_s).tolist()):
            states[r].evaluations += n_eval
    return q, ends, length, labels


def rollout_step(
    states: list[RolloutState],
    targets: FloatArray,
    fields: dict[int, ExactField],
    o: RolloutContext,
) -> None:
    """One rollout step, equations 4.5-4.7, for every unfinished rollout."""
    if o.compiled is not None:
        q, ends, length, label_of, best = _q_compiled(states, targets, o.compiled)
    else:
        q, ends, length, labels = _q_factors(states, targets, fields, o)
        pref = _preference(q.shape[1])
        best = pref[np.argmin(q[:, pref], axis=1)].tolist()  # 4.7; ties to the smallest turn

        def label_of(s: int, u: int) -> Label | None:
            return labels.get((s, u), ())

    for s, st in enumerate(states):
        u = best[s]
        qs = float(q[s, u])
        total = st.traveled + qs
        if not math.isfinite(qs) or (o.fortified and total > st.incumbent + EPS):
            st.fallback = st.finished = True
            continue
        if total < st.incumbent - EPS:
            st.incumbent, st.inc_at = total, len(st.verts)
            st.inc_end, st.inc_label = ends[s, u].copy(), label_of(s, u)
        if st.label is not None:
            st.label = label_of(s, u)
        end = ends[s, u].copy()
        st.verts.append(end)
        st.traveled += float(length[s, u])
        if end[0] == targets[st.pair, 0] and end[1] == targets[st.pair, 1]:  # on the target
            st.finished = True
        elif len(st.verts) > st.limit:
            st.fallback = st.finished = True


def _q_compiled(states: list[RolloutState], targets: FloatArray, kernel: CompiledQFn
                ) -> tuple[FloatArray, FloatArray, FloatArray,
                           Callable[[int, int], Label | None], list[int]]:
    """:func:`_q_factors` and the argmin (4.7) by the compiled kernel
    (:class:`hmpc.kernels.numba.rollout_step.CompiledQ`): Q-factors, ends and lengths
    (S, H), each option's label, the chosen options; the evaluations added to the states.
    """
    n_s = len(states)
    want_n = np.full(n_s, -1, dtype=np.int64)
    want_bits = np.zeros(n_s, dtype=np.int64)
    for i, st in enumerate(states):
        if st.label is not None:
            want_n[i], want_bits[i] = len(st.label), _bits(st.label)
    q, ends, length, lab_n, lab_bits, evals, best = kernel(
        np.array([st.pos for st in states]), targets[[st.pair for st in states]],
        np.array([st.incumbent - st.traveled for st in states]), want_n, want_bits)
    for st, n_eval in zip(states, evals.tolist(), strict=True):
        st.evaluations += n_eval

    def label_of(s: int, u: int) -> Label | None:
        n = int(lab_n[s, u])
        return None if n < 0 else _label(n, int(lab_bits[s, u]))

    return q, ends, length, label_of, best.tolist()
