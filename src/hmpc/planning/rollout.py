"""Shortest path by policy rollout: thesis section 4.4.3, equations 4.5-4.7.

At each step k, from the state x_k (the UAV's planned position), every heading option u_k
is tried: heading k * ``heading_step_deg`` from the direction of the target, over the whole
circle (thesis section 4.4.4: every 5 deg), with a step of ``step`` metres except the
straight one, which stops on the target when it is within one step.  For each option

    Q_k(x_k, u_k) = g_k(x_k, u_k) + H_{k+1}(f_k(x_k, u_k))                      (4.5)

with g_k the step's length and H_{k+1} the length (4.6) of the base policy's path from the
next state: the base policy is Algorithm 4.1 (:mod:`hmpc.planning.heuristic`), the shortest
of its paths.  The rollout control is the argmin (4.7); the step is taken and the process
repeats until the target is reached.  Options whose step enters a zone, or from whose end
the base policy finds no path, are not admissible.

Guarantee: never longer than the base policy.  Rollout is no worse than its base policy
when the base policy is sequentially consistent (Bertsekas, Prop. 6.3.1, cited in thesis
section 6.2); Algorithm 4.1 is not quite (a fresh run from a point of its own path can
differ, and branches are capped), so the *fortified* rollout of Bertsekas is used by
default: the best complete path seen so far (the steps taken + the base path from the
state reached, over all steps) is kept, and when the best Q-factor would make the path
longer than it, the rollout finishes along that path instead.  The result is never
longer than the base policy's path from the start.  ``fortified=False`` runs the plain
rollout of the thesis (and still returns the incumbent if the plain rollout fails to reach
the target within ``max_steps``); :attr:`RolloutResult.fallback` tells whether the
incumbent was used.

Speed (not in the thesis, and it changes no result): H_{k+1} is evaluated for all options
of all UAV-target pairs at once (one vectorized Algorithm 4.1 run per step), and only for
options that can still win: a lower bound on H_{k+1} (the straight distance for zones made
of circles; the exact shortest distance, :class:`hmpc.planning.exact.ExactField`, with
polygons, where each evaluation costs more) skips an option whose g_k + bound cannot beat
the best Q-factor found, nor (fortified) the incumbent.  Options with a clear line to the
target have H_{k+1} = the straight distance (Algorithm 4.1 goes straight), without a run.
For zones made of circles Algorithm 4.1 runs in closed form per round
(:func:`_circle_walk`, tested against :mod:`hmpc.planning.heuristic`).

Kinks (section 4.4.4: "still not quite optimal with some kinks").  Two remedies, both off
by default and measured in ``benchmarks/bench_planner.py``: the thesis's untested one, a
variable last step in the base policy (``variable_last_step``), and, beyond the thesis,
``shortcut``: the finished path is shortened by string pulling (:func:`shortcut_path`:
from each vertex, straight to the farthest later vertex in clear view), which can only
shorten it and keeps it clear of the zones, but gives up the fixed 2000 m steps.

Variants (section 4.4.3): rollout on the best heuristic path per pair (the thesis's choice,
:func:`rollout_paths`), on every heuristic branch (:func:`rollout_all_branches`: branch b's
base policy from a state is the shortest Algorithm 4.1 path from there whose branch label,
the sequence of bypass directions, is a suffix of b's remaining label; the best rolled-out
branch wins, and the unrestricted rollout of the best path is one of the candidates, so
"all" is never longer than "best"), or only on the paths of the final assignment (done by
the planner, :func:`hmpc.planning.planner.build_planner`).

Budgets (not in the thesis).  ``deadline`` (a :func:`time.perf_counter` value, s) and
``max_evaluations`` (base-policy evaluations per call) bound the work: once either is
spent, every unfinished rollout finishes along its incumbent, the best complete path found
so far (as the fortified rule does), and :attr:`RolloutResult.fallback` is set.  A
deadline also cuts the Algorithm 4.1 runs short (:mod:`hmpc.planning.heuristic`), and the
rollout stops early enough for that finish (it reserves twice the time the base policy
took from the starts), so a call overruns its deadline by about one Algorithm 4.1 round
at most.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hmpc.geometry import Zones, contains, segments_intersect
from hmpc.planning.exact import ExactField, zone_graph
from hmpc.planning.heuristic import LAST_STEP_BACKOFF_M, heuristic_search, path_length

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Label = tuple[int, ...]

#: Options per rollout whose base path is evaluated in one batch (in lower-bound order);
#: one batch per step (all options that can still win) measured fastest.
BATCH = 72
_EPS = 1e-6  # m: slack on lower-bound pruning and on the fortification comparison
_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, eq=False)
class RolloutResult:
    """A rolled-out path.

    Attributes
    ----------
    path : (K, 2) float array, m, or None
        From the start to the target; None when unreachable.
    length : float, m
        Its length (``inf`` when unreachable).
    base_length : float, m
        The base policy's (Algorithm 4.1) length from the start: ``length <= base_length``.
    fallback : bool
        Whether the path finishes along the incumbent (fortified rule, or the plain
        rollout did not reach the target within ``max_steps``).
    evaluations : int
        Number of base-policy evaluations H_{k+1} made (Algorithm 4.1 runs from an
        option's end).
    """

    path: FloatArray | None
    length: float
    base_length: float
    fallback: bool = False
    evaluations: int = 0


@dataclass(eq=False)
class _State:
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
        return self.verts[-1]


@dataclass(frozen=True)
class _Options:
    """Parameters of one rollout run."""

    zones: Zones
    step: float
    n_head: int
    heading_step: float
    margin: float
    variable_last_step: bool
    endpoint: bool
    fortified: bool
    prune: bool
    max_branches: int
    deadline: float | None = None

    @property
    def circles_only(self) -> bool:
        """Whether the closed-form base policy applies (circles, segment test)."""
        return not self.zones.polygons and not self.endpoint

    def hits(self, a: FloatArray, b: FloatArray) -> NDArray[np.bool_]:
        """Whether steps ``a``-``b`` are "in obstacle" (as the base policy tests them)."""
        if self.endpoint:
            return np.asarray(contains(self.zones, b, self.margin))
        return segments_intersect(self.zones, a, b, self.margin)


def _fits(label: Label, remaining: Label | None) -> bool:
    """Whether ``label`` is a suffix of ``remaining`` (None: anything fits)."""
    return remaining is None or label == remaining[len(remaining) - len(label) :]


def _preference(n_head: int) -> IntArray:
    """Tie-break order of heading options: straight, then smallest turn, anticlockwise first."""
    k = np.arange(n_head)
    key = np.minimum(k, n_head - k) * 2 + (k > n_head // 2)
    return np.asarray(np.argsort(key, kind="stable"), dtype=np.int64)


def _evaluate(
    ends: FloatArray, targets: FloatArray, labels: list[Label | None], o: _Options
) -> tuple[FloatArray, list[Label | None]]:
    """H_{k+1} (4.6) from each option end (N, 2): the shortest Algorithm 4.1 length whose
    branch label fits, and that label (None, "any", when no label was asked for).
    """
    n = len(ends)
    h = np.full(n, np.inf)
    out: list[Label | None] = [()] * n
    limit = (4 * np.hypot(*(targets - ends).T) / o.step).astype(np.int64) + 50
    if o.circles_only:
        want_n = np.array([-1 if lb is None else len(lb) for lb in labels], dtype=np.int64)
        want_bits = np.array([_bits(lb) for lb in labels], dtype=np.int64)
        circles = o.zones.circles + np.array([0.0, 0.0, o.margin])
        lv = _circle_walk(ends, targets, circles, o.step, o.n_head, o.heading_step, limit,
                          o.max_branches, o.variable_last_step, want_n, want_bits)
        if all(lb is None for lb in labels):  # the thesis's variant: any branch, no labels
            np.minimum.at(h, lv.pair, lv.length)
            return h, [None] * n
        for i, (pr, length) in enumerate(zip(lv.pair.tolist(), lv.length.tolist(), strict=True)):
            if length < h[pr]:
                lb = _label(int(lv.lab_n[i]), int(lv.lab_bits[i]))
                if _fits(lb, labels[pr]):
                    h[pr], out[pr] = length, lb
        return h, out
    search = heuristic_search(
        ends, targets, o.zones, o.step, math.degrees(o.heading_step), o.margin,
        max_branches=o.max_branches, variable_last_step=o.variable_last_step,
        step_test="endpoint" if o.endpoint else "segment", deadline=o.deadline,
    )
    for i, (pr, length) in enumerate(zip(search.pair.tolist(), search.length.tolist(),
                                         strict=True)):
        if length < h[pr] and _fits(search.label[i], labels[pr]):
            h[pr], out[pr] = length, search.label[i]
    return h, out


def _bits(label: Label | None) -> int:
    out = 0
    for d in label or ():
        out = out * 2 + (d > 0)
    return out


def _label(n: int, bits: int) -> Label:
    return tuple(1 if (bits >> (n - 1 - i)) & 1 else -1 for i in range(n))


def _base_paths(starts: FloatArray, targets: FloatArray, labels: list[Label | None],
                o: _Options) -> list[FloatArray | None]:
    """The base policy's paths from ``starts`` (S, 2) to ``targets`` (S, 2): the shortest
    Algorithm 4.1 path whose label fits, all in one lock-step run.
    """
    if not len(starts):
        return []
    search = heuristic_search(
        starts, targets, o.zones, o.step, math.degrees(o.heading_step), o.margin,
        max_branches=o.max_branches, variable_last_step=o.variable_last_step,
        step_test="endpoint" if o.endpoint else "segment",
    )
    best = [-1] * len(starts)
    best_len = [math.inf] * len(starts)
    for i, (pr, length) in enumerate(zip(search.pair.tolist(), search.length.tolist(),
                                         strict=True)):
        if length < best_len[pr] and _fits(search.label[i], labels[pr]):
            best[pr], best_len[pr] = i, length
    return [search.path(b) if b >= 0 else None for b in best]


def _options_of(states: list[_State], targets: FloatArray, o: _Options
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
    states: list[_State], targets: FloatArray, fields: dict[int, ExactField], o: _Options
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
        los = todo & ~segments_intersect(o.zones, ends, t[:, None, :], o.margin)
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
            todo &= lower < room[:, None] + _EPS
    while True:
        if o.prune:
            todo &= lower < q.min(axis=1)[:, None] - _EPS
        rows, cols = np.nonzero(todo)
        if not len(rows):
            break
        if o.prune:  # the BATCH options with the lowest bounds of each rollout
            order = np.lexsort((lower[rows, cols], rows))
            rows, cols = rows[order], cols[order]
            first = np.searchsorted(rows, rows)
            pick = np.arange(len(rows)) - first < BATCH
            rows, cols = rows[pick], cols[pick]
        h, hl = _evaluate(ends[rows, cols], t[rows], [states[r].label for r in rows], o)
        q[rows, cols] = length[rows, cols] + h
        todo[rows, cols] = False
        for i, (r, c) in enumerate(zip(rows.tolist(), cols.tolist(), strict=True)):
            labels[r, c] = hl[i]
            states[r].evaluations += 1
    return q, ends, length, labels


def _step(
    states: list[_State], targets: FloatArray, fields: dict[int, ExactField], o: _Options
) -> None:
    """One rollout step, equations 4.5-4.7, for every unfinished rollout."""
    q, ends, length, labels = _q_factors(states, targets, fields, o)
    pref = _preference(q.shape[1])
    for s, st in enumerate(states):
        u = int(pref[np.argmin(q[s, pref])])  # 4.7; ties to the smallest turn
        qs = float(q[s, u])
        total = st.traveled + qs
        if not math.isfinite(qs) or (o.fortified and total > st.incumbent + _EPS):
            st.fallback = st.finished = True
            continue
        if total < st.incumbent - _EPS:
            st.incumbent, st.inc_at = total, len(st.verts)
            st.inc_end, st.inc_label = ends[s, u].copy(), labels.get((s, u), ())
        if st.label is not None:
            st.label = labels.get((s, u), ())
        st.verts.append(ends[s, u].copy())
        st.traveled += float(length[s, u])
        if np.array_equal(st.pos, targets[st.pair]):
            st.finished = True
        elif len(st.verts) > st.limit:
            st.fallback = st.finished = True


def _finish_all(states: list[_State], targets: FloatArray, o: _Options
                ) -> list[RolloutResult]:
    """:func:`_finish` for every state, the base paths it needs computed in one run."""
    need: list[tuple[int, str, FloatArray, Label | None]] = []
    for i, st in enumerate(states):
        if not st.fallback and st.traveled <= st.base_length + _EPS:
            continue
        if st.base_path is None:
            need.append((i, "base", st.verts[0], st.label_at_start))
        if st.fallback and st.inc_at >= 0 and st.inc_end is not None:
            need.append((i, "tail", st.inc_end, st.inc_label))
    got = _base_paths(np.array([n[2] for n in need]).reshape(-1, 2),
                      targets[[states[n[0]].pair for n in need]].reshape(-1, 2),
                      [n[3] for n in need], o)
    found = {(n[0], n[1]): path for n, path in zip(need, got, strict=True)}
    return [_finish(st, targets, found.get((i, "base")), found.get((i, "tail")))
            for i, st in enumerate(states)]


def _finish(st: _State, targets: FloatArray, base: FloatArray | None,
            tail: FloatArray | None) -> RolloutResult:
    """The result: the rolled-out path, or the incumbent when the rollout fell back
    (``base``: the base path from the start unless kept; ``tail``: the incumbent's).
    """
    if not st.fallback and st.traveled <= st.base_length + _EPS:
        path = np.array(st.verts)
        return RolloutResult(path, path_length(path), st.base_length, False, st.evaluations)
    base = st.base_path if st.base_path is not None else base
    cands: list[FloatArray] = [base] if base is not None else []
    if not st.fallback:
        cands.append(np.array(st.verts))
    elif tail is not None:
        cands.append(np.vstack([np.array(st.verts[: st.inc_at]), tail]))
    lengths = [path_length(c) for c in cands]
    k = int(np.argmin(lengths[::-1]))  # the rollout's own path on ties
    k = len(cands) - 1 - k
    return RolloutResult(cands[k], lengths[k], st.base_length, st.fallback, st.evaluations)


def _reserve(o: _Options, base_s: float) -> _Options:
    """Stop rolling out early enough to finish in time: finishing along the incumbents
    costs about two base-policy runs from the starts (``base_s`` each, s).
    """
    return o if o.deadline is None else replace(o, deadline=o.deadline - 2.0 * base_s)


def _run(
    starts: FloatArray,
    targets: FloatArray,
    init: Sequence[tuple[int, float, FloatArray | None, Label | None]],
    o: _Options,
    max_steps: int | None,
    max_evaluations: int | None = None,
) -> list[tuple[int, RolloutResult]]:
    """Run rollouts ``(pair, base length, base path or None, branch label)`` in lock step;
    once the deadline or ``max_evaluations`` is spent, the unfinished ones fall back.
    """
    fields: dict[int, ExactField] = {}
    if o.prune and not o.endpoint and not o.circles_only:
        graph = zone_graph(o.zones, o.margin)
        by_target: dict[tuple[float, float], ExactField] = {}
        for pair, _, _, _ in init:
            key = (float(targets[pair, 0]), float(targets[pair, 1]))
            if key not in by_target:
                by_target[key] = ExactField(graph, targets[pair])
            fields[pair] = by_target[key]
    states = []
    for pair, length, path, label in init:
        limit = max_steps if max_steps is not None else int(
            4 * np.hypot(*(targets[pair] - starts[pair])) / o.step) + 50
        st = _State(pair, [starts[pair].copy()], path, length, label, label, limit,
                    incumbent=length)
        st.finished = bool(np.array_equal(starts[pair], targets[pair]))
        states.append(st)
    while True:
        active = [st for st in states if not st.finished]
        if not active:
            break
        spent = max_evaluations is not None and sum(
            st.evaluations for st in states) >= max_evaluations
        if spent or (o.deadline is not None and time.perf_counter() > o.deadline):
            for st in active:
                st.fallback = st.finished = True
            break
        _step(active, targets, fields, o)
    # The incumbents' base paths were all found once within the budget: no deadline here.
    untimed = replace(o, deadline=None)
    return [(st.pair, r) for st, r in zip(states, _finish_all(states, targets, untimed),
                                          strict=True)]


def _options(
    zones: Zones, step: float, heading_step_deg: float, margin: float, variable_last_step: bool,
    step_test: str, fortified: bool, prune: bool, max_branches: int,
    deadline: float | None = None,
) -> _Options:
    if not step > 0:
        raise ValueError(f"step must be > 0 m, got {step}")
    if not 0 < heading_step_deg <= 180:
        raise ValueError(f"heading_step_deg must be in (0, 180], got {heading_step_deg}")
    if step_test not in ("segment", "endpoint"):
        raise ValueError(f"step_test must be 'segment' or 'endpoint', got {step_test!r}")
    n_head = int(np.ceil(360.0 / heading_step_deg - 1e-9))
    endpoint = step_test == "endpoint"
    return _Options(
        zones, float(step), n_head, math.radians(heading_step_deg), float(margin),
        bool(variable_last_step), endpoint, bool(fortified), bool(prune) and not endpoint,
        int(max_branches), deadline,
    )


def _points(starts: ArrayLike, targets: ArrayLike) -> tuple[FloatArray, FloatArray]:
    out = []
    for name, value in (("starts", starts), ("targets", targets)):
        p = np.asarray(value, dtype=float)
        if p.ndim != 2 or p.shape[1] != 2 or not np.all(np.isfinite(p)):
            raise ValueError(f"{name} must be finite (N, 2) points in metres, got {p.shape}")
        out.append(p)
    if out[0].shape != out[1].shape:
        raise ValueError(f"starts {out[0].shape} and targets {out[1].shape} differ in shape")
    return out[0], out[1]


def rollout_paths(
    starts: ArrayLike,
    targets: ArrayLike,
    zones: Zones,
    step: float = 2000.0,
    heading_step_deg: float = 5.0,
    margin: float = 0.0,
    variable_last_step: bool = False,
    step_test: str = "segment",
    fortified: bool = True,
    prune: bool = True,
    max_steps: int | None = None,
    max_branches: int = 64,
    shortcut: bool = False,
    deadline: float | None = None,
    max_evaluations: int | None = None,
) -> list[RolloutResult]:
    """Policy rollout shortest paths (thesis section 4.4.3, equations 4.5-4.7), base policy
    the best Algorithm 4.1 path: the thesis's variant, for many start-target pairs at once.

    Parameters
    ----------
    starts, targets : (P, 2) float arrays, m
        Pair ``p`` goes from ``starts[p]`` to ``targets[p]``.
    zones : Zones
        No-fly zones.
    step : float, m
        Step length of the rollout and of the base policy (thesis: 2000 m).
    heading_step_deg : float, deg
        Spacing of the heading options (thesis: 5 deg).
    margin : float, m
        Inflation of every zone.
    variable_last_step : bool
        Base policy with the variable last step before a zone (the thesis's untested
        remedy for kinks, :mod:`hmpc.planning.heuristic`).
    step_test : {"segment", "endpoint"}
        What "in obstacle" tests, for the options and the base policy: the step's segment
        (default) or its end point only (reproduces the thesis's section 4.4.4 numbers; the
        paths then cut zone edges; no pruning).
    fortified : bool
        Keep the best complete path and never return a longer one (module docstring).
    prune : bool
        Skip options whose exact lower bound cannot win (no effect on the result).
    max_steps : int, optional
        Rollout steps before giving up on the rollout and returning the incumbent;
        default ``4 |target - start| / step + 50``.
    max_branches : int
        As in :func:`hmpc.planning.heuristic.heuristic_paths`.
    shortcut : bool
        Shorten the finished path by string pulling (:func:`shortcut_path`; not in the
        thesis).
    deadline : float, optional
        :func:`time.perf_counter` value (s) after which unfinished rollouts finish along
        their incumbents (module docstring, "Budgets").
    max_evaluations : int, optional
        Base-policy evaluations (all pairs together) after which the same happens; a step
        under way completes, so the count can exceed it by one step's evaluations.

    Returns
    -------
    list of RolloutResult
        One per pair; ``path`` None and ``length`` inf where the base policy finds no path
        from the start.
    """
    p0, t = _points(starts, targets)
    o = _options(zones, step, heading_step_deg, margin, variable_last_step, step_test,
                 fortified, prune, max_branches, deadline)
    t_base = time.perf_counter()
    base, _ = _evaluate(p0, t, [None] * len(p0), o)  # the base policy from the starts
    o = _reserve(o, time.perf_counter() - t_base)
    init = [(p, float(b), None, None) for p, b in enumerate(base.tolist()) if math.isfinite(b)]
    out = [RolloutResult(None, math.inf, math.inf)] * len(p0)
    for pair, res in _run(p0, t, init, o, max_steps, max_evaluations):
        out[pair] = _shortened(res, zones, o.margin) if shortcut else res
    return out


def rollout_all_branches(
    starts: ArrayLike,
    targets: ArrayLike,
    zones: Zones,
    step: float = 2000.0,
    heading_step_deg: float = 5.0,
    margin: float = 0.0,
    variable_last_step: bool = False,
    step_test: str = "segment",
    fortified: bool = True,
    prune: bool = True,
    max_steps: int | None = None,
    max_branches: int = 64,
    shortcut: bool = False,
    deadline: float | None = None,
    max_evaluations: int | None = None,
) -> list[RolloutResult]:
    """Policy rollout on every Algorithm 4.1 branch (thesis section 4.4.3, the first other
    variant), the shortest rolled-out branch per pair.

    Each branch b of Algorithm 4.1 from the start is rolled out with a base policy that
    follows b: from a state, the shortest Algorithm 4.1 path whose branch label is a suffix
    of what remains of b's label.  The unrestricted rollout of :func:`rollout_paths` runs
    beside them (the same states, so the same result), which makes "all" never longer than
    "best", shortcut or not.  Parameters and result as :func:`rollout_paths`
    (``base_length``: the shortest branch; ``evaluations``: summed over the branches).
    """
    p0, t = _points(starts, targets)
    o = _options(zones, step, heading_step_deg, margin, variable_last_step, step_test,
                 fortified, prune, max_branches, deadline)
    base = heuristic_search(p0, t, zones, o.step, heading_step_deg, o.margin,
                            max_branches=o.max_branches, variable_last_step=o.variable_last_step,
                            step_test=step_test, deadline=deadline)
    t_base = time.perf_counter()
    best, _ = _evaluate(p0, t, [None] * len(p0), o)  # as rollout_paths starts
    o = _reserve(o, time.perf_counter() - t_base)
    init: list[tuple[int, float, FloatArray | None, Label | None]] = [
        (p, float(b), None, None) for p, b in enumerate(best.tolist()) if math.isfinite(b)]
    init += [(int(p), float(base.length[i]), base.path(i), base.label[i])
             for i, p in enumerate(base.pair.tolist())]
    out = [RolloutResult(None, math.inf, math.inf)] * len(p0)
    base_len = np.full(len(p0), np.inf)
    np.minimum.at(base_len, base.pair, base.length)
    np.minimum.at(base_len, np.arange(len(p0)), best)
    evals = np.zeros(len(p0), dtype=np.int64)
    for pair, res in _run(p0, t, init, o, max_steps, max_evaluations):
        evals[pair] += res.evaluations
        res = _shortened(res, zones, o.margin) if shortcut else res
        if res.length < out[pair].length:
            out[pair] = res
    return [
        RolloutResult(r.path, r.length, float(base_len[i]), r.fallback, int(evals[i]))
        for i, r in enumerate(out)
    ]


def shortcut_path(path: ArrayLike, zones: Zones, margin: float = 0.0) -> FloatArray:
    """String pulling (not in the thesis): from each vertex, go straight to the farthest
    later vertex whose segment enters no zone (:func:`hmpc.geometry.segments_intersect`).

    Parameters
    ----------
    path : (K, 2) float array, m
        A path whose segments are clear.
    zones : Zones
        No-fly zones.
    margin : float, m
        Inflation of every zone.

    Returns
    -------
    (M, 2) float array, m
        A sub-sequence of the vertices, same ends, never longer (triangle inequality).
    """
    p = np.asarray(path, dtype=float).reshape(-1, 2)
    out = [0]
    i = 0
    while i < len(p) - 1:
        later = p[i + 1 :]
        clear = ~segments_intersect(zones, np.broadcast_to(p[i], later.shape), later, margin)
        clear[0] = True  # the path's own next segment
        i = i + 1 + int(np.flatnonzero(clear).max())
        out.append(i)
    return p[out]


def _shortened(r: RolloutResult, zones: Zones, margin: float) -> RolloutResult:
    if r.path is None:
        return r
    p = shortcut_path(r.path, zones, margin)
    return RolloutResult(p, path_length(p), r.base_length, r.fallback, r.evaluations)


# ---------------------------------------------------------------------------------------------
# Base-policy lengths for circle-only zones: Algorithm 4.1 in closed form per round.


@dataclass(frozen=True)
class _Leaves:
    """Lengths and labels of the Algorithm 4.1 paths found, by pair."""

    pair: IntArray
    length: FloatArray
    lab_n: IntArray
    lab_bits: IntArray


def _wrap(a: FloatArray) -> FloatArray:
    return np.asarray(np.mod(a, _TWO_PI))


def _circle_walk(
    starts: FloatArray,
    targets: FloatArray,
    circles: FloatArray,
    step: float,
    n_head: int,
    heading_step: float,
    max_steps: IntArray,
    max_branches: int,
    variable_last_step: bool,
    want_n: IntArray | None = None,
    want_bits: IntArray | None = None,
) -> _Leaves:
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
    """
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
            gamma0 = np.abs(_wrap(phi_t[:, None] - beta + math.pi) - math.pi)
            k0_blocked = (gamma0 < alpha0).any(axis=1)
            # Blocked arcs in "k space" (angle turned from the target direction, side m).
            lo = _wrap(m[:, None] * (beta - phi_t[:, None]) - alpha)
            k = np.where(k0_blocked, 1, 0)
            for _ in range(len(cr) + 1):
                rel = _wrap(k[:, None] * heading_step - lo)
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
        return _Leaves(e, np.zeros(0), e, e)
    cat = [np.concatenate(v) for v in zip(*leaves, strict=True)]
    return _Leaves(cat[0], cat[1], cat[2], cat[3])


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
