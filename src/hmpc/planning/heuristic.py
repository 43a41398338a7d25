"""Heuristic shortest path around no-fly zones: thesis Algorithm 4.1 (section 4.4.2).

Algorithm 4.1 walks from the UAV toward the target in fixed steps (StraightToTarget).
Whenever the next step would enter a no-fly zone the walk branches in two: one branch
bypasses the zone anticlockwise (BypassAnticlockwise), the other clockwise
(BypassClockwise).  A bypass step goes at the smallest multiple of the heading increment,
anticlockwise (resp. clockwise) from the direction of the target, whose step is clear;
after each bypass step, as soon as a step straight toward the target is clear, the branch
takes it and goes straight again, and may branch again at the next obstacle.  Every branch
that reaches the target gives a candidate path; the shortest is the heuristic shortest path.

"A step is in obstacle" means that the straight segment of the step enters a zone (inflated
by ``margin``), as tested by :func:`hmpc.core.geometry.segments_intersect`, so no returned path
crosses a zone.  ``step_test="endpoint"`` tests only the step's end point instead, which
reproduces the thesis's published section 4.4.4 lengths to the metre (46288, 47772, 44115,
43445 m): the thesis's implementation evidently tested end points, so its paths cut across
the edges of zones (by up to about 100 m with 2000 m steps and 4-5 km radii).  It exists to
reproduce the thesis; its paths are not admissible.

Termination and speed: a branch longer than ``max_steps`` steps is dropped, at most
``max_branches`` branches are created per pair, a pair whose start or target is inside a
zone has no path, and with a ``deadline`` or a ``max_work`` (walk work units,
:func:`hmpc.planning.walk.work_per_vertex`; both not in the thesis) the walk stops early
and returns what it found by then (the planner then falls back to the exact planner,
:mod:`hmpc.planning.planner`).  The walk runs every branch of every pair in lock step
(:mod:`hmpc.planning.walk`).

Variable last step (``variable_last_step=True``, not in the thesis's results).  Section
4.4.4 suggests, untested, that the rollout's "kinks" come from the fixed step: "making the
size of the last step in the heuristic algorithm just prior to hitting a no-fly zone
variable, i.e., making this step just reach the no-fly-zone without a change in heading".
With the option, a StraightToTarget run whose next step is blocked first takes a shorter
step straight on, ending :data:`LAST_STEP_BACKOFF_M` before the zone boundary, and branches
there.  It is off by default (the thesis's algorithm).

Branch labels.  Each path carries the sequence of bypass directions it took at its
branchings (+1 anticlockwise, -1 clockwise), as :func:`heuristic_search` reports; the
rollout planner's "all" variant uses it to follow one branch.

Parameters.  Every function takes the step, heading increment, margin, step test, variable
last step and caps as one :class:`hmpc.planning.params.PathParams`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.arrays import FloatArray, IntArray
from hmpc.core.geometry import Zones
from hmpc.planning.params import DEFAULT_PARAMS, PathParams, check_points
from hmpc.planning.walk import LAST_STEP_BACKOFF_M, Tree, walk, work_per_vertex

__all__ = [
    "LAST_STEP_BACKOFF_M",
    "HeuristicSearch",
    "heuristic_paths",
    "heuristic_matrix_run",
    "heuristic_paths_many",
    "heuristic_search",
    "path_length",
    "shortest_heuristic_path",
    "shortest_heuristic_path_matrix",
]



def heuristic_paths_many(
    starts: ArrayLike, targets: ArrayLike, zones: Zones, params: PathParams = DEFAULT_PARAMS
) -> list[list[FloatArray]]:
    """All paths of Algorithm 4.1 for many start-target pairs at once.

    Parameters
    ----------
    starts, targets : (P, 2) float arrays, m
        Pair ``p`` goes from ``starts[p]`` to ``targets[p]``.
    zones, params
        As in :func:`heuristic_paths` (the default ``max_steps`` is per pair).

    Returns
    -------
    list of P lists of (K, 2) float arrays, m
        ``result[p]`` is what :func:`heuristic_paths` returns for pair ``p``.
    """
    p0, _, tree, found = walk(starts, targets, zones, params)
    paths: list[list[FloatArray]] = [[] for _ in range(len(p0))]
    for pair, leaf, _ in found:
        paths[pair].append(tree.path(leaf))
    return paths


@dataclass(frozen=True, eq=False)
class HeuristicSearch:
    """Every path Algorithm 4.1 found for many start-target pairs, without building them.

    Attributes
    ----------
    pair : (L,) int array
        Pair index of each path (leaf).
    length : (L,) float array, m
        Path lengths.
    label : list of L tuples of int
        Bypass directions taken at the path's branchings (+1 anticlockwise, -1 clockwise).
    work : int
        Walk work units the search took (its vertices times
        :func:`hmpc.planning.walk.work_per_vertex`; a deterministic count).
    """

    pair: IntArray
    length: FloatArray
    label: list[tuple[int, ...]]
    _tree: Tree
    _leaf: list[int]
    work: int = 0

    @property
    def stopped(self) -> str | None:
        """What stopped the walk early: "work" (``max_work``), "clock" (the deadline), None."""
        return self._tree.stopped

    def path(self, i: int) -> FloatArray:
        """Path (K, 2) m of leaf ``i``."""
        return self._tree.path(self._leaf[i])

    def best(self, n_pairs: int) -> IntArray:
        """Index of the shortest leaf of each pair (first found on ties), -1 where none."""
        out = np.full(n_pairs, -1, dtype=np.int64)
        best = np.full(n_pairs, np.inf)
        for i, (p, length) in enumerate(zip(self.pair.tolist(), self.length.tolist(), strict=True)):
            if length < best[p]:
                best[p], out[p] = length, i
        return out


def heuristic_search(
    starts: ArrayLike,
    targets: ArrayLike,
    zones: Zones,
    params: PathParams = DEFAULT_PARAMS,
    deadline: float | None = None,
    max_work: int | None = None,
) -> HeuristicSearch:
    """Algorithm 4.1 for many pairs at once, as leaves with lengths and branch labels.

    Parameters are those of :func:`heuristic_paths_many`; ``deadline`` (s, a
    :func:`~hmpc.planning.clock.budget_clock` value) and ``max_work`` (walk work units)
    stop the walk early (module docstring).
    """
    _, _, tree, found = walk(starts, targets, zones, params, deadline, max_work)
    return HeuristicSearch(
        pair=np.array([f[0] for f in found], dtype=np.int64),
        length=np.array([tree.length[f[1]] for f in found], dtype=float),
        label=[f[2] for f in found],
        _tree=tree,
        _leaf=[f[1] for f in found],
        work=len(tree) * work_per_vertex(zones),
    )


def heuristic_paths(
    start: ArrayLike, target: ArrayLike, zones: Zones, params: PathParams = DEFAULT_PARAMS
) -> list[FloatArray]:
    """All paths found by Algorithm 4.1 (heuristic shortest path) from ``start`` to ``target``.

    Parameters
    ----------
    start, target : (2,) float array, m
        UAV position and target position.
    zones : Zones
        No-fly zones to avoid.
    params : PathParams
        ``step`` (every step but the last of a path has this length), ``heading_step_deg``
        (of the bypass steps; thesis section 4.4.4: 5 deg), ``margin``, ``step_test``
        ("segment": paths never cross a zone; "endpoint": the thesis's numbers, module
        docstring), ``variable_last_step`` (the thesis's untested remedy for rollout
        kinks), ``max_steps`` and ``max_branches`` (caps; module docstring).

    Returns
    -------
    list of (K, 2) float arrays, m
        One path per branch of Algorithm 4.1 that reached the target, in the order they
        arrived; each starts at ``start`` and ends exactly at ``target``, and no segment
        enters a zone.  Empty when no branch reaches the target (in particular when the
        start or the target is inside a zone).
    """
    p0, t = _one_pair(start, target)
    return heuristic_paths_many(p0[None], t[None], zones, params)[0]


def path_length(path: ArrayLike) -> float:
    """Length of a polyline path, m.

    Parameters
    ----------
    path : (K, 2) float array, m
        Vertices.

    Returns
    -------
    float, m
        Sum of the segment lengths (0 for a single vertex).
    """
    v = np.asarray(path, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2:
        raise ValueError(f"path must be a (K, 2) array, got shape {v.shape}")
    return float(np.sum(np.hypot(*np.diff(v, axis=0).T)))


def _one_pair(start: ArrayLike, target: ArrayLike) -> tuple[FloatArray, FloatArray]:
    p0 = np.asarray(start, dtype=float)
    t = np.asarray(target, dtype=float)
    if p0.shape != (2,) or t.shape != (2,):
        raise ValueError(f"start and target must be (2,) points, got {p0.shape} and {t.shape}")
    return p0, t


def _shortest_many(
    starts: ArrayLike,
    targets: ArrayLike,
    zones: Zones,
    params: PathParams,
    deadline: float | None = None,
    max_work: int | None = None,
) -> tuple[list[tuple[FloatArray | None, float]], Tree]:
    """Shortest Algorithm 4.1 path and its length per pair (only those paths are built),
    and the walk's tree (``tree.stopped``: whether a budget stopped it).
    """
    p0, _, tree, found = walk(starts, targets, zones, params, deadline, max_work)
    best: list[int] = [-1] * len(p0)
    for pair, leaf, _ in found:
        if best[pair] < 0 or tree.length[leaf] < tree.length[best[pair]]:
            best[pair] = leaf
    out: list[tuple[FloatArray | None, float]] = []
    for leaf in best:
        path = tree.path(leaf) if leaf >= 0 else None
        out.append((path, path_length(path)) if path is not None else (None, math.inf))
    return out, tree


def shortest_heuristic_path(
    start: ArrayLike, target: ArrayLike, zones: Zones, params: PathParams = DEFAULT_PARAMS
) -> tuple[FloatArray | None, float]:
    """Heuristic shortest path: the shortest of the Algorithm 4.1 paths.

    Parameters are those of :func:`heuristic_paths`.

    Returns
    -------
    path : (K, 2) float array, m, or None
        The shortest path found (the first on ties); None when the target is unreachable.
    length : float, m
        Its length; ``inf`` when unreachable.
    """
    p0, t = _one_pair(start, target)
    return _shortest_many(p0[None], t[None], zones, params)[0][0]


def shortest_heuristic_path_matrix(
    starts: ArrayLike,
    targets: ArrayLike,
    zones: Zones,
    params: PathParams = DEFAULT_PARAMS,
    deadline: float | None = None,
) -> tuple[list[list[FloatArray | None]], FloatArray]:
    """Heuristic shortest path (Algorithm 4.1) for every start-target combination at once.

    Parameters
    ----------
    starts : (N_U, 2) float array, m
        UAV positions.
    targets : (N_T, 2) float array, m
        Target positions.
    zones, params
        As in :func:`heuristic_paths`.
    deadline : float, optional
        :func:`~hmpc.planning.clock.budget_clock` value (s) after which the walk stops;
        the pairs keep what was found by then (module docstring).

    Returns
    -------
    paths : N_U lists of N_T (K, 2) float arrays (m) or None
        ``paths[i][k]`` is the shortest path of UAV ``i`` to target ``k``.
    lengths : (N_U, N_T) float array, m
        Their lengths d_ik (``inf`` where unreachable).
    """
    paths, lengths, _ = heuristic_matrix_run(starts, targets, zones, params, deadline)
    return paths, lengths


def heuristic_matrix_run(
    starts: ArrayLike,
    targets: ArrayLike,
    zones: Zones,
    params: PathParams = DEFAULT_PARAMS,
    deadline: float | None = None,
    max_work: int | None = None,
) -> tuple[list[list[FloatArray | None]], FloatArray, str | None]:
    """:func:`shortest_heuristic_path_matrix` with a work budget, and what stopped it.

    ``max_work`` (walk work units, :func:`hmpc.planning.walk.work_per_vertex`; not in the
    thesis): no round of the walk starts once it is spent, the same on any machine.
    Returns the paths, the lengths (m) and the stop: "work", "clock" (``deadline``) or
    None (the walk ran to the end).
    """
    u = check_points("starts", starts)
    t = check_points("targets", targets)
    n_u, n_t = len(u), len(t)
    best, tree = _shortest_many(np.repeat(u, n_t, axis=0), np.tile(t, (n_u, 1)), zones, params,
                                deadline, max_work)
    paths = [[best[i * n_t + k][0] for k in range(n_t)] for i in range(n_u)]
    lengths = np.array([b[1] for b in best], dtype=float).reshape(n_u, n_t)
    return paths, lengths, tree.stopped
