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
the target within ``rollout_max_steps``); :attr:`RolloutResult.fallback` tells whether the
incumbent was used.

Speed (not in the thesis, and it changes no result): H_{k+1} is evaluated for all options
of all UAV-target pairs at once (one vectorized Algorithm 4.1 run per step), and only for
options that can still win: a lower bound on H_{k+1} (the straight distance for zones made
of circles; the exact shortest distance, :class:`hmpc.planning.exact.ExactField`, with
polygons, where each evaluation costs more) skips an option whose g_k + bound cannot beat
the best Q-factor found, nor (fortified) the incumbent.  Options with a clear line to the
target have H_{k+1} = the straight distance (Algorithm 4.1 goes straight), without a run.
For zones made of circles Algorithm 4.1 runs in closed form per round
(:mod:`hmpc.planning.circle_walk`, tested against :mod:`hmpc.planning.heuristic`).

Kinks (section 4.4.4: "still not quite optimal with some kinks").  Two remedies, both off
by default and measured in ``benchmarks/bench_planner.py``: the thesis's untested one, a
variable last step in the base policy (``variable_last_step``), and, beyond the thesis,
``shortcut``: the finished path is shortened by string pulling
(:func:`hmpc.planning.shortcut.shortcut_path`: from each vertex, straight to the farthest
later vertex in clear view), which can only shorten it and keeps it clear of the zones,
but gives up the fixed 2000 m steps.

Variants (section 4.4.3): rollout on the best heuristic path per pair (the thesis's choice,
:func:`rollout_paths`), on every heuristic branch (:func:`rollout_all_branches`: branch b's
base policy from a state is the shortest Algorithm 4.1 path from there whose branch label,
the sequence of bypass directions, is a suffix of b's remaining label; the best rolled-out
branch wins, and the unrestricted rollout of the best path is one of the candidates, so
"all" is never longer than "best"), or only on the paths of the final assignment (done by
the planner, :func:`hmpc.planning.planner.build_planner`).

Budgets (not in the thesis).  Two deterministic ones bound the work of a call:
``max_evaluations`` (base-policy evaluations) and ``max_walk_work`` (walk work units of
the call's Algorithm 4.1 lock-step walks, :func:`hmpc.planning.walk.work_per_vertex`: the
unit that tracks the cost of an evaluation on polygon zones, where one evaluation costs
0.1-7.5 ms compiled, against 0.005-0.1 ms for the closed-form circle walk, which counts
no walk work).  Both are checked between rollout steps, so a call stops at the same step on
any machine and under any load.  ``deadline`` (a :func:`~hmpc.planning.clock.budget_clock`
value, s) is the wall-clock safety net.  Once a budget is spent, every unfinished rollout
finishes along its incumbent, the best complete path found so far (as the fortified rule
does), :attr:`RolloutResult.fallback` is set, and :attr:`RolloutResult.stopped` says which
budget it was ("work" is checked first).  A deadline also cuts the Algorithm 4.1 runs
short (:mod:`hmpc.planning.heuristic`), and the rollout stops early enough for that finish
(it reserves twice the time the base policy took from the starts), so a call overruns its
deadline by about one Algorithm 4.1 round at most.

Parameters and modules.  Every function takes its parameters as one
:class:`hmpc.planning.params.PathParams` (the rollout's own fields: ``fortified``,
``prune``, ``shortcut``, ``rollout_max_steps``, ``max_evaluations``; the others are shared
with its base policy).  One rollout step, equations 4.5-4.7, is
:mod:`hmpc.planning.rollout_step`; this module runs the steps and finishes the paths.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.arrays import FloatArray
from hmpc.core.geometry import Zones
from hmpc.planning.clock import budget_clock
from hmpc.planning.exact import ExactField, zone_graph
from hmpc.planning.heuristic import heuristic_search, path_length
from hmpc.planning.params import DEFAULT_PARAMS, PathParams, check_pairs
from hmpc.planning.rollout_step import (
    EPS,
    Label,
    RolloutContext,
    RolloutState,
    base_paths,
    evaluate,
    rollout_step,
)
from hmpc.planning.shortcut import shortcut_path

__all__ = ["RolloutResult", "rollout_all_branches", "rollout_paths", "shortcut_path"]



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
        rollout did not reach the target within ``rollout_max_steps``).
    evaluations : int
        Number of base-policy evaluations H_{k+1} made (Algorithm 4.1 runs from an
        option's end).
    stopped : {"work", "clock"} or None
        The budget that cut the call short ("work": ``max_evaluations`` or
        ``max_walk_work``; "clock": the deadline), the same for every result of a call (its
        rollouts run in lock step); None: no budget was spent.
    """

    path: FloatArray | None
    length: float
    base_length: float
    fallback: bool = False
    evaluations: int = 0
    stopped: str | None = None


def rollout_paths(
    starts: ArrayLike,
    targets: ArrayLike,
    zones: Zones,
    params: PathParams = DEFAULT_PARAMS,
    deadline: float | None = None,
) -> list[RolloutResult]:
    """Policy rollout shortest paths (thesis section 4.4.3, equations 4.5-4.7), base policy
    the best Algorithm 4.1 path: the thesis's variant, for many start-target pairs at once.

    Parameters
    ----------
    starts, targets : (P, 2) float arrays, m
        Pair ``p`` goes from ``starts[p]`` to ``targets[p]``.
    zones : Zones
        No-fly zones.
    params : PathParams
        ``step`` (of the rollout and of the base policy; thesis: 2000 m),
        ``heading_step_deg`` (spacing of the heading options; thesis: 5 deg), ``margin``,
        ``variable_last_step`` (base policy with the thesis's untested kink remedy),
        ``step_test`` (for the options and the base policy; "endpoint" reproduces the
        thesis's section 4.4.4 numbers, its paths cut zone edges, and nothing is pruned),
        ``max_branches`` and ``max_steps`` (of the base policy), ``fortified`` (never
        return a path longer than the base policy's), ``prune`` (skip options whose lower
        bound cannot win; no effect on the result), ``rollout_max_steps`` (steps before
        giving up and returning the incumbent), ``shortcut`` (string pulling, not in the
        thesis) and ``max_evaluations`` (base-policy evaluations, all pairs together,
        after which unfinished rollouts finish along their incumbents; a step under way
        completes, so the count can exceed it by one step's evaluations), and
        ``max_walk_work`` (walk work units, the same way; module docstring, "Budgets").
    deadline : float, optional
        :func:`~hmpc.planning.clock.budget_clock` value (s) after which unfinished rollouts
        finish along their incumbents (module docstring, "Budgets").

    Returns
    -------
    list of RolloutResult
        One per pair; ``path`` None and ``length`` inf where the base policy finds no path
        from the start.
    """
    p0, t = check_pairs(starts, targets)
    o = RolloutContext.of(zones, params, deadline)
    t_base = budget_clock()
    base, kept = _base_from_starts(p0, t, o)  # the base policy from the starts
    o = _reserve(o, budget_clock() - t_base)
    init = [(p, float(b), None, None) for p, b in enumerate(base.tolist()) if math.isfinite(b)]
    out = [RolloutResult(None, math.inf, math.inf)] * len(p0)
    ran, stopped = _run(p0, t, init, o, kept)
    for pair, res in ran:
        out[pair] = _shortened(res, zones, o.margin) if params.shortcut else res
    return _stamped(out, stopped)


def rollout_all_branches(
    starts: ArrayLike,
    targets: ArrayLike,
    zones: Zones,
    params: PathParams = DEFAULT_PARAMS,
    deadline: float | None = None,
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
    p0, t = check_pairs(starts, targets)
    o = RolloutContext.of(zones, params, deadline)
    base = heuristic_search(p0, t, zones, params, deadline=deadline)
    o.log.add(base)
    t_base = budget_clock()
    best, kept = _base_from_starts(p0, t, o)  # as rollout_paths starts
    o = _reserve(o, budget_clock() - t_base)
    init: list[tuple[int, float, FloatArray | None, Label | None]] = [
        (p, float(b), None, None) for p, b in enumerate(best.tolist()) if math.isfinite(b)]
    init += [(int(p), float(base.length[i]), base.path(i), base.label[i])
             for i, p in enumerate(base.pair.tolist())]
    out = [RolloutResult(None, math.inf, math.inf)] * len(p0)
    base_len = np.full(len(p0), np.inf)
    np.minimum.at(base_len, base.pair, base.length)
    np.minimum.at(base_len, np.arange(len(p0)), best)
    evals = np.zeros(len(p0), dtype=np.int64)
    ran, stopped = _run(p0, t, init, o, kept)
    for pair, res in ran:
        evals[pair] += res.evaluations
        res = _shortened(res, zones, o.margin) if params.shortcut else res
        if res.length < out[pair].length:
            out[pair] = res
    return _stamped([
        RolloutResult(r.path, r.length, float(base_len[i]), r.fallback, int(evals[i]))
        for i, r in enumerate(out)
    ], stopped)


def _stamped(out: list[RolloutResult], stopped: str | None) -> list[RolloutResult]:
    """``out`` with the call's :attr:`RolloutResult.stopped`."""
    return out if stopped is None else [replace(r, stopped=stopped) for r in out]


#: The base policy's path from pair ``p``'s start (None: none), kept from the first run.
KeptPaths = Callable[[int], FloatArray | None]


def _base_from_starts(starts: FloatArray, targets: FloatArray, o: RolloutContext
                      ) -> tuple[FloatArray, KeptPaths | None]:
    """H from the starts (the base lengths, as :func:`evaluate` gives them) and, where the
    base policy is Algorithm 4.1's lock-step walk and it ran to the end, its best paths.

    :func:`_finish_all` needs the base path of every rollout that falls back or ends longer
    than its base policy; it is the shortest leaf of this same run (each pair's branches
    advance on their own, so a run over fewer pairs finds the same leaves), kept here
    instead of walked again.  A run the deadline may have cut short (it returned after the
    deadline) is not kept, and the finish walks afresh without a deadline as before.
    The closed-form circle walk builds no paths: nothing is kept.
    """
    if o.circles_only:
        return evaluate(starts, targets, [None] * len(starts), o)[0], None
    search = heuristic_search(starts, targets, o.zones, o.base, deadline=o.deadline)
    o.log.add(search)
    h = np.full(len(starts), np.inf)
    leaf = [-1] * len(starts)
    for i, (pr, length) in enumerate(zip(search.pair.tolist(), search.length.tolist(),
                                         strict=True)):
        if length < h[pr]:  # evaluate's rule (any label fits): the first shortest leaf
            h[pr], leaf[pr] = length, i
    if o.deadline is not None and budget_clock() > o.deadline:
        return h, None

    def kept(p: int) -> FloatArray | None:
        return search.path(leaf[p]) if leaf[p] >= 0 else None

    return h, kept


def _shortened(r: RolloutResult, zones: Zones, margin: float) -> RolloutResult:
    if r.path is None:
        return r
    p = shortcut_path(r.path, zones, margin)
    return replace(r, path=p, length=path_length(p))


def _finish_all(states: list[RolloutState], targets: FloatArray, o: RolloutContext,
                kept: KeptPaths | None = None) -> list[RolloutResult]:
    """:func:`_finish` for every state, the base paths it needs computed in one run
    (``kept``: the unrestricted base paths from the starts, :func:`_base_from_starts`).
    """
    need: list[tuple[int, str, FloatArray, Label | None]] = []
    for i, st in enumerate(states):
        if not st.fallback and st.traveled <= st.base_length + EPS:
            continue
        if st.base_path is None and kept is not None and st.label_at_start is None:
            st.base_path = kept(st.pair)
        if st.base_path is None:
            need.append((i, "base", st.verts[0], st.label_at_start))
        if st.fallback and st.inc_at >= 0 and st.inc_end is not None:
            need.append((i, "tail", st.inc_end, st.inc_label))
    got = base_paths(np.array([n[2] for n in need]).reshape(-1, 2),
                     targets[[states[n[0]].pair for n in need]].reshape(-1, 2),
                     [n[3] for n in need], o)
    found = {(n[0], n[1]): path for n, path in zip(need, got, strict=True)}
    return [_finish(st, targets, found.get((i, "base")), found.get((i, "tail")))
            for i, st in enumerate(states)]


def _finish(st: RolloutState, targets: FloatArray, base: FloatArray | None,
            tail: FloatArray | None) -> RolloutResult:
    """The result: the rolled-out path, or the incumbent when the rollout fell back
    (``base``: the base path from the start unless kept; ``tail``: the incumbent's).
    """
    if not st.fallback and st.traveled <= st.base_length + EPS:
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


def _reserve(o: RolloutContext, base_s: float) -> RolloutContext:
    """Stop rolling out early enough to finish in time: finishing along the incumbents
    costs about two base-policy runs from the starts (``base_s`` each, s).
    """
    return o if o.deadline is None else replace(o, deadline=o.deadline - 2.0 * base_s)


def _run(
    starts: FloatArray,
    targets: FloatArray,
    init: Sequence[tuple[int, float, FloatArray | None, Label | None]],
    o: RolloutContext,
    kept: KeptPaths | None = None,
) -> tuple[list[tuple[int, RolloutResult]], str | None]:
    """Run rollouts ``(pair, base length, base path or None, branch label)`` in lock step;
    once ``params.max_evaluations``, ``params.max_walk_work`` or the deadline is spent, the
    unfinished ones fall back.  Also returns what cut the call short: "work", "clock" (the
    deadline, here or in one of the call's Algorithm 4.1 runs) or None.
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
        limit = o.params.rollout_max_steps
        if limit is None:
            limit = int(4 * np.hypot(*(targets[pair] - starts[pair])) / o.step) + 50
        st = RolloutState(pair, [starts[pair].copy()], path, length, label, label, limit,
                          incumbent=length)
        st.finished = bool(np.array_equal(starts[pair], targets[pair]))
        states.append(st)
    stopped: str | None = None
    while True:
        active = [st for st in states if not st.finished]
        if not active:
            break
        if _work_spent(states, o):  # first: deterministic
            stopped = "work"
        elif o.deadline is not None and budget_clock() > o.deadline:
            stopped = "clock"
        if stopped is not None:
            for st in active:
                st.fallback = st.finished = True
            break
        rollout_step(active, targets, fields, o)
    if stopped is None and o.log.clock:  # the deadline cut an Algorithm 4.1 run short
        stopped = "clock"
    # The incumbents' base paths were all found once within the budget: no deadline here.
    untimed = replace(o, deadline=None)
    return [(st.pair, r) for st, r in zip(states, _finish_all(states, targets, untimed, kept),
                                          strict=True)], stopped


def _work_spent(states: list[RolloutState], o: RolloutContext) -> bool:
    """Whether ``max_evaluations`` (over ``states``) or ``max_walk_work`` (the call's
    walks so far, ``o.log``) is spent.
    """
    evals, work = o.params.max_evaluations, o.params.max_walk_work
    return ((evals is not None and sum(st.evaluations for st in states) >= evals)
            or (work is not None and o.log.work >= work))

