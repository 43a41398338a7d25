"""Shortest-path algorithms of the planner step, behind one small protocol (thesis 4.4).

A shortest-path algorithm is a callable ``(start, target, zones) -> (path | None, length)``
(:class:`ShortestPath`); one that also has a ``matrix(starts, targets, zones)`` method
(:class:`ShortestPathMatrix`) computes all UAV-target combinations in one call.  Three are
registered by name in :data:`SHORTEST_PATHS`: ``heuristic`` (Algorithm 4.1, section
4.4.2), ``rollout`` (section 4.4.3) and ``exact`` (tangent visibility graph, not in the
thesis); :func:`get_shortest_path` builds one from a :class:`hmpc.planning.params.
PathParams` and its own options.  The planner step itself is :mod:`hmpc.planning.planner`.

Budgets (not in the thesis).  The heuristic and the rollout stop on a deterministic work
budget (``PathParams.max_walk_work``, and ``max_evaluations`` for the rollout), the same
on any machine, or on the wall-clock safety net ``time_budget_s``; a :class:`BudgetLog`
given to them counts the calls each cut short (the planner step's
:attr:`~hmpc.planning.planner.Plan.budget_hits`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from hmpc.core.arrays import FloatArray
from hmpc.core.geometry import Zones
from hmpc.planning.clock import budget_clock, load_planner_kernels
from hmpc.planning.exact import ExactField, zone_graph
from hmpc.planning.heuristic import heuristic_matrix_run
from hmpc.planning.params import DEFAULT_PARAMS, PathParams
from hmpc.planning.rollout import RolloutResult, rollout_all_branches, rollout_paths


def _deadline(budget_s: float | None, params: PathParams) -> float | None:
    """The :func:`~hmpc.planning.clock.budget_clock` deadline of a ``budget_s`` (s) call,
    numba and the planner's kernel modules imported first where ``params`` use them (so
    that neither their import nor their compilation is spent from the budget).
    """
    if budget_s is None:
        return None
    if params.kernels == "numba":
        load_planner_kernels()
    return budget_clock() + budget_s


@dataclass(frozen=True)
class BudgetHits:
    """Shortest-path calls a budget cut short (not in the thesis).

    Attributes
    ----------
    clock : int
        Calls the wall-clock safety net (``time_budget_s``) cut short: their result
        depends on the machine and its load.
    work : int
        Calls the deterministic work budget (``max_walk_work``, ``max_evaluations``)
        stopped: the same on any machine.
    """

    clock: int = 0
    work: int = 0

    def __sub__(self, other: BudgetHits) -> BudgetHits:
        return BudgetHits(self.clock - other.clock, self.work - other.work)


@dataclass(eq=False)
class BudgetLog:
    """A running count of the calls cut short (:class:`BudgetHits`), kept by the algorithms
    that are given it (their ``log``); the planner step reads it before and after a step.
    """

    hits: BudgetHits = field(default_factory=BudgetHits)

    def record(self, stopped: str | None) -> None:
        """Count one call that ``stopped`` ("clock", "work"; None: not cut short)."""
        if stopped == "clock":
            self.hits = BudgetHits(self.hits.clock + 1, self.hits.work)
        elif stopped == "work":
            self.hits = BudgetHits(self.hits.clock, self.hits.work + 1)


def _record(log: BudgetLog | None, stopped: str | None) -> None:
    if log is not None:
        log.record(stopped)


class ShortestPath(Protocol):
    """A shortest-path algorithm around no-fly zones."""

    def __call__(
        self, start: FloatArray, target: FloatArray, zones: Zones
    ) -> tuple[FloatArray | None, float]:
        """Path (K, 2) m from ``start`` to ``target`` and its length (m); (None, inf) if none."""
        ...


@runtime_checkable
class ShortestPathMatrix(Protocol):
    """A shortest-path algorithm that also solves all UAV-target combinations at once."""

    def __call__(
        self, start: FloatArray, target: FloatArray, zones: Zones
    ) -> tuple[FloatArray | None, float]:
        """As :meth:`ShortestPath.__call__`."""
        ...

    def matrix(
        self, starts: FloatArray, targets: FloatArray, zones: Zones
    ) -> tuple[list[list[FloatArray | None]], FloatArray]:
        """Paths ``[i][k]`` (or None) and lengths (N_U, N_T) m for every combination."""
        ...


@dataclass(frozen=True)
class HeuristicShortestPath:
    """Heuristic shortest path, thesis Algorithm 4.1 (section 4.4.2).

    Attributes
    ----------
    params : PathParams
        Step (thesis section 4.4.4: 2000 m), heading increment (5 deg), margin, step test
        ("endpoint" reproduces the thesis's numbers; its paths cut zone edges), variable
        last step (the thesis's untested remedy for kinks), caps
        (:mod:`hmpc.planning.heuristic`) and ``max_walk_work`` (a deterministic budget of
        one call, walk work units: no round of the walk starts once it is spent).
    time_budget_s : float, s, optional
        Wall-clock budget of one call (the safety net behind ``max_walk_work``); the walk
        stops when it is spent and each pair keeps the shortest path found by then (None:
        no budget; not in the thesis).
    log : BudgetLog, optional
        Counts the calls a budget cut short.
    """

    params: PathParams = DEFAULT_PARAMS
    time_budget_s: float | None = None
    log: BudgetLog | None = field(default=None, compare=False, repr=False)

    @property
    def margin(self) -> float:
        """Inflation of every zone, m."""
        return self.params.margin

    def __call__(
        self, start: FloatArray, target: FloatArray, zones: Zones
    ) -> tuple[FloatArray | None, float]:
        """Shortest Algorithm 4.1 path and its length (m); (None, inf) if unreachable."""
        paths, lengths = self.matrix(np.asarray(start, float)[None],
                                     np.asarray(target, float)[None], zones)
        return paths[0][0], float(lengths[0, 0])

    def matrix(
        self, starts: FloatArray, targets: FloatArray, zones: Zones
    ) -> tuple[list[list[FloatArray | None]], FloatArray]:
        """Algorithm 4.1 for every UAV-target combination in one vectorized run."""
        paths, lengths, stopped = heuristic_matrix_run(
            starts, targets, zones, self.params,
            deadline=_deadline(self.time_budget_s, self.params),
            max_work=self.params.max_walk_work)
        _record(self.log, stopped)
        return paths, lengths


@dataclass(frozen=True)
class RolloutShortestPath:
    """Policy rollout shortest path, thesis section 4.4.3 (equations 4.5-4.7), Algorithm 4.1
    as the base policy.

    Attributes
    ----------
    params : PathParams
        As in :class:`HeuristicShortestPath`, for the rollout and its base policy; the
        rollout's own heading options are every ``heading_step_deg`` over the circle, its
        steps ``step`` except the last.  The rollout's own fields: ``fortified`` (never
        return a path longer than the base policy's), ``shortcut`` (string pulling; not in
        the thesis), ``max_evaluations`` and ``max_walk_work`` (deterministic budgets of
        one call, in base-policy evaluations and walk work units), ``prune`` and
        ``rollout_max_steps`` (:mod:`hmpc.planning.rollout`).
    variant : {"best", "all"}
        Rollout on the best heuristic path per pair (the thesis's choice) or on every
        heuristic branch (:mod:`hmpc.planning.rollout`).  The third variant, rollout on the
        assigned paths only, is a planner setting (:func:`build_planner`).
    time_budget_s : float, s, optional
        Wall-clock budget of one call (the safety net behind the work budgets): when
        spent, unfinished rollouts finish along the best complete path found so far (None:
        no budget; not in the thesis).
    log : BudgetLog, optional
        Counts the calls a budget cut short.
    """

    params: PathParams = DEFAULT_PARAMS
    variant: str = "best"
    time_budget_s: float | None = None
    log: BudgetLog | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.variant not in ("best", "all"):
            raise ValueError(f"rollout variant must be 'best' or 'all', got {self.variant!r}")

    @property
    def margin(self) -> float:
        """Inflation of every zone, m."""
        return self.params.margin

    def pairs(self, starts: FloatArray, targets: FloatArray, zones: Zones) -> list[RolloutResult]:
        """Rollout results for start-target pairs ``(P, 2)``, all in lock step."""
        fn = rollout_paths if self.variant == "best" else rollout_all_branches
        res = fn(starts, targets, zones, self.params,
                 deadline=_deadline(self.time_budget_s, self.params))
        _record(self.log, res[0].stopped if res else None)
        return res

    def __call__(
        self, start: FloatArray, target: FloatArray, zones: Zones
    ) -> tuple[FloatArray | None, float]:
        """Rollout path and its length (m); (None, inf) if the base policy finds none."""
        r = self.pairs(np.asarray(start, float)[None], np.asarray(target, float)[None], zones)[0]
        return r.path, r.length

    def matrix(
        self, starts: FloatArray, targets: FloatArray, zones: Zones
    ) -> tuple[list[list[FloatArray | None]], FloatArray]:
        """Rollout for every UAV-target combination, all in lock step."""
        u = np.asarray(starts, dtype=float).reshape(-1, 2)
        t = np.asarray(targets, dtype=float).reshape(-1, 2)
        res = self.pairs(np.repeat(u, len(t), axis=0), np.tile(t, (len(u), 1)), zones)
        paths = [[res[i * len(t) + k].path for k in range(len(t))] for i in range(len(u))]
        lengths = np.array([r.length for r in res], dtype=float).reshape(len(u), len(t))
        return paths, lengths


@dataclass(frozen=True)
class ExactShortestPath:
    """Exact shortest path: tangent visibility graph and Dijkstra (not in the thesis,
    :mod:`hmpc.planning.exact`).

    Paths are polylines whose arcs are drawn by circumscribed chords (never inside a zone);
    lengths are the true lengths (arcs as arcs).  A target inside a zone is reached at the
    nearest admissible point.

    Attributes
    ----------
    params : PathParams
        Only ``margin`` (inflation of every zone, m) is read; the others are accepted for
        a uniform interface.
    """

    params: PathParams = DEFAULT_PARAMS

    @property
    def margin(self) -> float:
        """Inflation of every zone, m."""
        return self.params.margin

    def __call__(
        self, start: FloatArray, target: FloatArray, zones: Zones
    ) -> tuple[FloatArray | None, float]:
        """Shortest path and its true length (m); (None, inf) if unreachable."""
        return ExactField(zone_graph(zones, self.margin), target).path(start)

    def matrix(
        self, starts: FloatArray, targets: FloatArray, zones: Zones
    ) -> tuple[list[list[FloatArray | None]], FloatArray]:
        """One Dijkstra per target, then every UAV's path to it (:meth:`ExactField.paths`:
        the same paths as one :meth:`ExactField.path` call per pair, bit for bit).
        """
        u = np.asarray(starts, dtype=float).reshape(-1, 2)
        t = np.asarray(targets, dtype=float).reshape(-1, 2)
        graph = zone_graph(zones, self.margin)
        paths: list[list[FloatArray | None]] = [[None] * len(t) for _ in range(len(u))]
        lengths = np.full((len(u), len(t)), np.inf)
        for k, tk in enumerate(t):
            for i, (path, length) in enumerate(ExactField(graph, tk).paths(u)):
                paths[i][k], lengths[i, k] = path, length
        return paths, lengths


#: Shortest-path algorithms by name: factories ``(params, **options) -> ShortestPath``.
SHORTEST_PATHS: dict[str, Callable[..., ShortestPath]] = {
    "heuristic": HeuristicShortestPath,
    "rollout": RolloutShortestPath,
    "exact": ExactShortestPath,
}
def get_shortest_path(
    name: str, params: PathParams = DEFAULT_PARAMS, **options: Any
) -> ShortestPath:
    """The shortest-path algorithm registered as ``name``, built with ``params``.

    Parameters
    ----------
    name : str
        A key of :data:`SHORTEST_PATHS`.
    params : PathParams
        The path parameters (step, heading increment, margin, ...).
    **options
        The algorithm's own settings, e.g. ``time_budget_s``, or ``variant`` for rollout.

    Raises
    ------
    ValueError
        For an unknown name (the message lists the known ones) or unknown options.
    """
    try:
        factory = SHORTEST_PATHS[name]
    except KeyError:
        known = ", ".join(sorted(SHORTEST_PATHS))
        raise ValueError(f"unknown shortest-path planner {name!r}; known: {known}") from None
    try:
        return factory(params, **options)
    except TypeError as err:
        raise ValueError(f"bad parameters for shortest-path planner {name!r}: {err}") from err

