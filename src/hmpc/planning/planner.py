"""The planner step (thesis section 4.4), run by the simulation every T_P = 60 s.

A planner step computes the shortest path of every UAV to every known target with a
shortest-path algorithm, assigns teams of UAVs to targets (section 4.4.1,
:func:`hmpc.planning.assignment.assign_teams`), and stores the path and its first leg for
each assigned UAV; the one-step-ahead controller (section 4.5) follows the first legs until
the next planner step.

Shortest-path algorithms are callables ``(start, target, zones) -> (path | None, length)``
(:class:`~hmpc.planning.algorithms.ShortestPath`) chosen by name from
:data:`~hmpc.planning.algorithms.SHORTEST_PATHS` (:mod:`hmpc.planning.algorithms`):
``heuristic`` (Algorithm 4.1), ``rollout`` (section 4.4.3) and ``exact`` (tangent
visibility graph, not in the thesis), each built from one
:class:`hmpc.planning.params.PathParams`; the assignment by name from :data:`ASSIGNERS`:
``exhaustive`` (section 4.4.1) and ``milp`` (integer program, not in the thesis).  An
algorithm that also has a ``matrix(starts, targets, zones)`` method
(:class:`~hmpc.planning.algorithms.ShortestPathMatrix`) computes all UAV-target
combinations in one call, which :func:`make_plan` then uses.

Never without a path where one exists (not in the thesis).  Algorithm 4.1 can find no path
where one exists (a UAV in a pocket open away from the target, a concave zone deeper than
its branch and step caps) and rollout inherits that; so can a planner cut short by its
budget (the deterministic ``walk_work_budget`` and ``rollout_max_evaluations``, or the
wall-clock safety net ``time_budget_s``: Algorithm 4.1 and rollout return the best complete
path found by then).  :func:`make_plan` with ``fallback`` (the default planner setting ``fallback =
"exact"``) then computes that pair's path with the exact planner and records it in
:attr:`Plan.fallback`; ``fallback = "none"`` keeps the thesis's behaviour (the pair cannot
be formed).  A pair whose UAV lies inside a zone has no path either way; one whose target
does is planned through observation points outside the zones (``standoff``,
:mod:`hmpc.planning.standoff`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hmpc.core.arrays import FloatArray, IntArray
from hmpc.core.closing import kept_pockets, pocket_zones, zones_with
from hmpc.core.geometry import Zones, contains
from hmpc.planning.algorithms import (
    SHORTEST_PATHS,
    BudgetHits,
    BudgetLog,
    ExactShortestPath,
    HeuristicShortestPath,
    RolloutShortestPath,
    ShortestPath,
    ShortestPathMatrix,
    get_shortest_path,
)
from hmpc.planning.assignment import assign_teams
from hmpc.planning.assignment_lagrange import assign_teams_lagrange
from hmpc.planning.assignment_milp import assign_teams_milp
from hmpc.planning.params import Kernels, PathParams
from hmpc.planning.standoff import Standoff, blocked, observation_points, pair_points
from hmpc.planning.teams import Assignment
from hmpc.planning.warm_start import WarmStartPaths

if TYPE_CHECKING:
    from hmpc.config.planner import Planner as PlannerConfig

__all__ = [
    "ASSIGNERS",
    "AT_TARGET_M",
    "ROLLOUT_MAX_EVALUATIONS",
    "SHORTEST_PATHS",
    "TIME_BUDGET_S",
    "WALK_WORK_BUDGET",
    "ExactShortestPath",
    "HeuristicShortestPath",
    "Plan",
    "PlannerFn",
    "RolloutShortestPath",
    "ShortestPath",
    "ShortestPathMatrix",
    "build_planner",
    "get_shortest_path",
    "make_plan",
]


#: A UAV this close to its target (m) gets a zero-length first leg.
AT_TARGET_M = 1.0
#: Default wall-clock safety net (s) of one heuristic or rollout call (planning period:
#: 60 s).  The work budgets below bind first: on the 2-core development machine a call
#: that spends ``WALK_WORK_BUDGET`` takes 10-16 s compiled (``kernels = "numba"``; 35 s at
#: the slowest rate measured) and 70-260 s in numpy, so the net (17 and 2.3 times that)
#: fires only on a machine many times slower or badly overloaded; each time it does, the
#: plan depends on the machine and is counted (:attr:`Plan.budget_hits`,
#: ``planner_budget_hits``).
TIME_BUDGET_S = 600.0
#: Default deterministic budget of one rollout call, base-policy evaluations: it bounds
#: rollouts on circle zones (closed-form evaluations, 0.005-0.1 ms each).  The digest
#: cases use up to 3,007 in a step (thesis-5.5, rollout "best"), the built-ins with
#: rollout "best" up to 10,567 (defended-emitter) and with "all" 40,596; thesis-5.5 with
#: "all" reaches it in 11 of its 30 steps (unbounded it takes up to 104,193).  Polygon fields
#: reach ``WALK_WORK_BUDGET`` first (at most 7,771 evaluations over 210 generated fields).
ROLLOUT_MAX_EVALUATIONS = 60000
#: Default deterministic budget of one heuristic or rollout call, walk work units
#: (:func:`hmpc.planning.walk.work_per_vertex`: a walk vertex times the zones' circles and
#: polygon edges; 0.07-0.35 us a unit compiled, 0.7-2.6 us in numpy).  The built-ins use
#: under 20,000 in a step (thesis-5.5's heuristic: 18,856), the 64-UAV field's heuristic
#: 963,000; the rollouts of 5 of 150 generated hard fields reach it (crescents, 1.0-1.6e8
#: units unbounded, 13-16 s compiled; 15 s where it stopped one), of 60 random ones none
#: (at most 1.4e7).
WALK_WORK_BUDGET = 100_000_000

#: Team assignments by name: ``(d, team_size) -> Assignment``.
ASSIGNERS: dict[str, Callable[[ArrayLike, int], Assignment]] = {
    "exhaustive": assign_teams,
    "milp": assign_teams_milp,
    "lagrangian": assign_teams_lagrange,
}
#: The :data:`ASSIGNERS` that take the previous step's assignment as a start (``previous``).
_WARM_ASSIGNERS = ("exhaustive", "lagrangian")


@dataclass(frozen=True, eq=False)
class Plan:
    """The result of one planner step.

    Attributes
    ----------
    time : float, s
        Simulation time of the planner step.
    assignment : (N_U,) int array
        Target index of each UAV, -1 for an unassigned UAV.
    lengths : (N_U, N_T) float array, m
        Shortest path length d_ik of every UAV to every target (``inf``: unreachable).
    paths : tuple of N_U (K, 2) float arrays (m) or None
        Path of each assigned UAV to its target; None for an unassigned UAV.
    legs : (N_U, 2, 2) float array, m
        First leg ``[[x1, y1], [x2, y2]]`` of each assigned UAV's path; NaN for an
        unassigned UAV.  A UAV within :data:`AT_TARGET_M` of its target has a zero-length
        leg (both rows its position): the controller must handle that case (e.g. loiter).
    cost : float, m
        Total assignment cost C_Am.
    fallback : (N_U, N_T) bool array, optional
        Pairs whose path came from the exact planner because the configured algorithm
        found none (module docstring); None: no fallback was configured.
    goals : (N_U, 2) float array, m, optional
        Where each assigned UAV's path leads: its target, or, for a target inside a zone,
        its observation point (:mod:`hmpc.planning.standoff`); NaN for an unassigned UAV.
        None: no target needed one.
    budget_hits : BudgetHits, optional
        The step's shortest-path calls cut short by the deterministic work budget
        (``work``) or by the wall-clock safety net (``clock``: then the plan depends on the
        machine); set by :func:`build_planner`'s step, None from :func:`make_plan` alone.
    assignment_gap : float
        Certified relative excess of the assignment's cost over the least cost on
        ``lengths`` (:attr:`hmpc.planning.teams.Assignment.gap`; 0: proved optimal, as by
        the exhaustive search and the integer program).
    target_ids : tuple of int, optional
        The emitter (track) id of each target, in the order of ``lengths``' columns; set by
        the mission that made the plan (:class:`hmpc.sim.mission.Mission`), None from the
        planner alone.
    """

    time: float
    assignment: IntArray
    lengths: FloatArray
    paths: tuple[FloatArray | None, ...]
    legs: FloatArray
    cost: float = 0.0
    fallback: NDArray[np.bool_] | None = None
    goals: FloatArray | None = None
    budget_hits: BudgetHits | None = None
    assignment_gap: float = 0.0
    target_ids: tuple[int, ...] | None = None

    @property
    def n_fallbacks(self) -> int:
        """Number of UAV-target pairs whose path came from the exact-planner fallback."""
        return 0 if self.fallback is None else int(np.count_nonzero(self.fallback))

    def leg(self, i: int) -> FloatArray:
        """First leg (2, 2) m of UAV ``i``: start and end; NaN when the UAV is unassigned."""
        return self.legs[i]

    @property
    def unreachable(self) -> tuple[int, ...]:
        """Targets that no UAV can reach (every d_ik infinite): reported, never assigned."""
        if self.lengths.size == 0:
            return ()
        return tuple(int(k) for k in np.flatnonzero(~np.isfinite(self.lengths).any(axis=0)))


def _all_paths(
    uavs: FloatArray, targets: FloatArray, zones: Zones, shortest_path: ShortestPath
) -> tuple[list[list[FloatArray | None]], FloatArray]:
    if isinstance(shortest_path, ShortestPathMatrix):
        return shortest_path.matrix(uavs, targets, zones)
    paths: list[list[FloatArray | None]] = []
    lengths = np.full((len(uavs), len(targets)), np.inf)
    for i, u in enumerate(uavs):
        row: list[FloatArray | None] = []
        for k, t in enumerate(targets):
            path, length = shortest_path(u, t, zones)
            row.append(path)
            lengths[i, k] = length
        paths.append(row)
    return paths, lengths


def make_plan(
    time: float,
    uav_positions: ArrayLike,
    target_positions: ArrayLike,
    zones: Zones,
    shortest_path: ShortestPath,
    team_size: int = 2,
    assign: Callable[[ArrayLike, int], Assignment] = assign_teams,
    refine: ShortestPath | None = None,
    fallback: ShortestPath | None = None,
    standoff: Standoff | None = None,
) -> Plan:
    """One planner step: shortest paths, team assignment, paths and first legs.

    Parameters
    ----------
    time : float, s
        Simulation time of the step.
    uav_positions : (N_U, 2) float array, m
        UAV positions.
    target_positions : (N_T, 2) float array, m
        Estimated target positions.
    zones : Zones
        No-fly zones.
    shortest_path : ShortestPath
        Shortest-path algorithm (see :func:`get_shortest_path`).
    team_size : int
        UAVs per target team (thesis: 2).
    assign : callable
        ``(d, team_size) -> Assignment`` (:data:`ASSIGNERS`; default exhaustive, 4.4.1).
    refine : ShortestPath, optional
        Recompute only the assigned UAVs' paths with this algorithm after the assignment
        (thesis section 4.4.3's "rollout just on the paths of the final assignments"); their
        lengths in ``lengths`` and ``cost`` are the refined ones.
    fallback : ShortestPath, optional
        Where ``shortest_path`` finds no path although the UAV and the target are outside
        every zone, take this one's (e.g. :class:`ExactShortestPath`); the pairs are
        marked in :attr:`Plan.fallback`.  None: the thesis's behaviour.
    standoff : Standoff, optional
        A target inside the zones inflated by its ``keep_out_m`` is planned to through
        observation points (:mod:`hmpc.planning.standoff`): each UAV's length to it is its
        length to the nearest point, and its team's UAVs get two points by the section
        4.4.1 geometry (:attr:`Plan.goals`).  None: the thesis's behaviour (no path).

    Returns
    -------
    Plan
        UAVs that cannot reach any target stay unassigned.  A UAV within
        :data:`AT_TARGET_M` of its target gets a zero-length leg.
    """
    uavs = np.asarray(uav_positions, dtype=float).reshape(-1, 2)
    targets = np.asarray(target_positions, dtype=float).reshape(-1, 2)
    n_u, n_t = len(uavs), len(targets)
    points = _observation_points(targets, zones, standoff)
    goals_of = targets if points is None else points.goals
    if len(goals_of):
        all_paths, lengths = _all_paths(uavs, goals_of, zones, shortest_path)
    else:
        all_paths, lengths = [[] for _ in range(n_u)], np.zeros((n_u, 0))
    used = None
    if fallback is not None:
        used = _fall_back(fallback, uavs, goals_of, zones, all_paths, lengths)
    full = (all_paths, lengths)  # with observation points: one column per point
    if points is not None:  # each target's length: to its nearest point
        all_paths, lengths, used = points.reduce(all_paths, lengths, used)
    result = assign(lengths, team_size)
    cost = result.cost
    goal = targets[np.maximum(result.target, 0)] if n_t else np.zeros((n_u, 2))
    if points is not None:
        goal = points.choose(result.target, full, all_paths, lengths)
    if refine is not None:
        cost = _refine(refine, uavs, goal, zones, result.target, all_paths, lengths)
    paths: list[FloatArray | None] = [None] * n_u
    legs = np.full((n_u, 2, 2), np.nan)
    for i in np.flatnonzero(result.target >= 0):
        path = all_paths[i][result.target[i]]
        paths[i] = path
        if path is None:  # a finite length always comes with a path; guard odd algorithms
            continue
        if np.hypot(*(goal[i] - uavs[i])) <= AT_TARGET_M or len(path) < 2:
            legs[i] = [uavs[i], uavs[i]]
        else:
            legs[i] = path[:2]
    goals = None
    if points is not None:
        goals = np.where((result.target >= 0)[:, None], goal, np.nan)
    return Plan(
        time=float(time),
        assignment=result.target,
        lengths=lengths,
        paths=tuple(paths),
        legs=legs,
        cost=cost,
        fallback=used,
        goals=goals,
        assignment_gap=result.gap,
    )


@dataclass(frozen=True)
class _Points:
    """The observation points of one planner step's blocked targets
    (:mod:`hmpc.planning.standoff`), as extra columns of the path table.

    ``goals`` (G, 2): the targets, a blocked target's column holding its first point, then
    its other points; ``columns[k]``: target k's columns in ``goals``; ``angles[k]``: its
    points' directions (rad; empty for an unblocked target).
    """

    goals: FloatArray
    columns: list[list[int]]
    angles: list[FloatArray]

    def reduce(self, all_paths: list[list[FloatArray | None]], lengths: FloatArray,
               used: NDArray[np.bool_] | None
               ) -> tuple[list[list[FloatArray | None]], FloatArray, NDArray[np.bool_] | None]:
        """The (N_U, N_T) table: each target's length and path to its nearest column,
        and ``used`` likewise.
        """
        n_u, n_t = len(lengths), len(self.columns)
        out_len = np.full((n_u, n_t), np.inf)
        out_paths: list[list[FloatArray | None]] = [[None] * n_t for _ in range(n_u)]
        out_used = None if used is None else np.zeros((n_u, n_t), dtype=bool)
        for k, cols in enumerate(self.columns):
            sub = lengths[:, cols]
            best = np.argmin(sub, axis=1)
            for i in range(n_u):
                c = cols[int(best[i])]
                out_len[i, k] = lengths[i, c]
                out_paths[i][k] = all_paths[i][c]
                if out_used is not None and used is not None:
                    out_used[i, k] = used[i, c]
        return out_paths, out_len, out_used

    def choose(self, target: IntArray,
               full: tuple[list[list[FloatArray | None]], FloatArray],
               all_paths: list[list[FloatArray | None]], lengths: FloatArray) -> FloatArray:
        """Each assigned UAV's goal (N_U, 2), m: its target, or the observation point
        :func:`~hmpc.planning.standoff.pair_points` gives it in its team, from ``full`` (the
        paths and lengths to every column of :attr:`goals`); ``all_paths`` and ``lengths``
        (the reduced table of :meth:`reduce`) get that point's path and length.
        """
        full_paths, full_len = full
        goal = np.zeros((len(target), 2))
        for k, cols in enumerate(self.columns):
            team = np.flatnonzero(target == k)
            goal[team] = self.goals[cols[0]]
            if len(cols) == 1 or not len(team):
                continue
            picks = pair_points(full_len[np.ix_(team, np.array(cols))], self.angles[k])
            for i, a in zip(team.tolist(), picks, strict=True):
                c = cols[a]
                if np.isfinite(full_len[i, c]):
                    goal[i] = self.goals[c]
                    all_paths[i][k], lengths[i, k] = full_paths[i][c], full_len[i, c]
        return goal


def _observation_points(targets: FloatArray, zones: Zones,
                        standoff: Standoff | None) -> _Points | None:
    """The observation points of the targets that need them, or None (no stand-off, or
    no target inside the inflated zones: the thesis's table, untouched).
    """
    if standoff is None or not len(targets):
        return None
    inside = blocked(zones, targets, standoff)
    if not inside.any():
        return None
    goals = [t for t in targets]
    columns: list[list[int]] = [[k] for k in range(len(targets))]
    angles: list[FloatArray] = [np.zeros(0) for _ in range(len(targets))]
    for k in np.flatnonzero(inside).tolist():
        pts, ang = observation_points(targets[k], zones, standoff)
        if not len(pts):
            continue  # no point within reach: the target stays as it is (no path)
        goals[k] = pts[0]
        columns[k] = [k, *range(len(goals), len(goals) + len(pts) - 1)]
        goals.extend(pts[1:])
        angles[k] = ang
    return _Points(goals=np.array(goals, dtype=float).reshape(-1, 2), columns=columns,
                   angles=angles)


def _fall_back(
    fallback: ShortestPath,
    uavs: FloatArray,
    targets: FloatArray,
    zones: Zones,
    all_paths: list[list[FloatArray | None]],
    lengths: FloatArray,
) -> NDArray[np.bool_]:
    """Fill in (in place) the pairs without a path from ``fallback``; which were filled.

    Only pairs whose UAV and target are both outside every zone (inflated by the
    fallback's ``margin``) are tried: elsewhere no path exists.
    """
    used = np.zeros(lengths.shape, dtype=bool)
    missing = ~np.isfinite(lengths)
    if not missing.any():
        return used
    margin = float(getattr(fallback, "margin", 0.0))
    free_u = ~np.asarray(contains(zones, uavs, margin), dtype=bool)
    free_t = ~np.asarray(contains(zones, targets, margin), dtype=bool)
    missing &= free_u[:, None] & free_t[None, :]
    rows, cols = np.nonzero(missing)
    if not len(rows):
        return used
    if isinstance(fallback, ShortestPathMatrix):
        ui, ti = np.unique(rows), np.unique(cols)
        sub_paths, sub_len = fallback.matrix(uavs[ui], targets[ti], zones)
        at_u = {int(i): n for n, i in enumerate(ui)}
        at_t = {int(k): n for n, k in enumerate(ti)}
        new = [(sub_paths[at_u[i]][at_t[k]], float(sub_len[at_u[i], at_t[k]]))
               for i, k in zip(rows.tolist(), cols.tolist(), strict=True)]
    else:
        new = [fallback(uavs[i], targets[k], zones)
               for i, k in zip(rows.tolist(), cols.tolist(), strict=True)]
    for i, k, (path, length) in zip(rows.tolist(), cols.tolist(), new, strict=True):
        if path is not None and np.isfinite(length):
            all_paths[i][k], lengths[i, k] = path, length
            used[i, k] = True
    return used


def _refine(
    refine: ShortestPath,
    uavs: FloatArray,
    goal: FloatArray,
    zones: Zones,
    target: IntArray,
    all_paths: list[list[FloatArray | None]],
    lengths: FloatArray,
) -> float:
    """Replace the assigned pairs' paths and lengths (in place) by ``refine``'s, each to
    its UAV's ``goal`` (N_U, 2), m (its target or its observation point); new cost.
    """
    idx = np.flatnonzero(target >= 0)
    if len(idx):
        if isinstance(refine, RolloutShortestPath):  # all pairs in lock step
            res = refine.pairs(uavs[idx], goal[idx], zones)
            new = [(r.path, r.length) for r in res]
        else:
            new = [refine(uavs[i], goal[i], zones) for i in idx]
        for i, (path, length) in zip(idx, new, strict=True):
            if path is not None and length <= lengths[i, target[i]]:
                all_paths[i][target[i]] = path
                lengths[i, target[i]] = length
    return sum(
        float(lengths[target == k, k].max()) for k in range(lengths.shape[1]) if (target == k).any()
    )


def _shortest_paths(cfg: PlannerConfig, params: PathParams, budget: float | None,
                    log: BudgetLog | None = None) -> tuple[ShortestPath, ShortestPath | None]:
    """:func:`build_planner`'s shortest-path algorithm of ``cfg.name`` and, for the
    "assigned" rollout, the rollout that refines the assigned paths (else None); the
    heuristic and rollout count their budget stops in ``log``.
    """
    refine: ShortestPath | None = None
    if cfg.name == "heuristic":
        sp = get_shortest_path("heuristic", params, time_budget_s=budget, log=log)
    elif cfg.name == "rollout":
        if cfg.rollout_variant not in ("best", "all", "assigned"):
            raise ValueError(f"unknown rollout_variant {cfg.rollout_variant!r}")
        if cfg.rollout_variant == "assigned":
            sp = get_shortest_path("heuristic", params, time_budget_s=budget, log=log)
            refine = get_shortest_path("rollout", params, variant="best", time_budget_s=budget,
                                       log=log)
        else:
            sp = get_shortest_path("rollout", params, variant=cfg.rollout_variant,
                                   time_budget_s=budget, log=log)
    else:
        sp = get_shortest_path(cfg.name, params)
    return sp, refine


def _assigner(cfg: PlannerConfig) -> Callable[[ArrayLike, int], Assignment]:
    """:func:`build_planner`'s team assignment ``cfg.assignment``, with ``assignment_gap``."""
    try:
        assign = ASSIGNERS[cfg.assignment]
    except KeyError:
        raise ValueError(
            f"unknown assignment {cfg.assignment!r}; known: {', '.join(sorted(ASSIGNERS))}"
        ) from None
    gap = float(getattr(cfg, "assignment_gap", 0.0))
    kw: dict[str, object] = {"gap": gap} if gap > 0.0 else {}
    if cfg.assignment == "exhaustive":
        kw["large"] = getattr(cfg, "assignment_large", "lagrangian")
    if kw:
        keyed: Callable[..., Assignment] = assign  # every ASSIGNER takes ``gap``
        assign = functools.partial(keyed, **kw)
    return assign


#: The planner step as the simulation calls it: ``(time, uav_positions, targets, zones)``.
PlannerFn = Callable[[float, ArrayLike, ArrayLike, Zones], Plan]


def build_planner(cfg: PlannerConfig, shortcut: bool = False, warm_start: bool = False,
                  kernels: Kernels = "numpy", standoff: Standoff | None = None,
                  pockets: tuple[FloatArray, ...] = ()) -> PlannerFn:
    """The planner step configured by a scenario's ``[planner]`` table.

    ``name``: heuristic (Algorithm 4.1), rollout (section 4.4.3; ``rollout_variant`` best,
    all, or assigned: heuristic lengths for the assignment, then rollout on the assigned
    paths), exact (tangent visibility graph).  ``variable_last_step`` applies to the
    heuristic and to the rollout's base policy (the exact planner has no steps).
    ``assignment``: exhaustive (section 4.4.1; beyond its enumeration limit
    ``assignment_large``), milp or lagrangian; ``assignment_gap`` > 0 lets the integer
    program take a rounded LP solution certified within (1 + gap) of the optimum
    (:func:`hmpc.planning.assignment_milp.assign_teams_milp`) and the Lagrangian stop once
    certified within it (:func:`hmpc.planning.assignment_lagrange.assign_teams_lagrange`,
    which also starts from the previous step's assignment).  ``shortcut`` (or
    ``cfg.shortcut``, default true; the thesis scenarios set false) shortens the rollout's
    paths by string pulling (:func:`hmpc.planning.shortcut.shortcut_path`).  The path
    parameters become one :class:`hmpc.planning.params.PathParams`, validated here.
    ``fallback``: "exact" (default) fills in the pairs the heuristic or rollout leaves
    without a path with the exact planner's, "none" keeps the thesis's behaviour.  Budgets
    (not in the thesis), each per shortest-path call (one per step, two with the "assigned"
    rollout): ``walk_work_budget`` (walk work units of Algorithm 4.1's lock-step walks, the
    heuristic's and the rollout's base policy's) and ``rollout_max_evaluations`` are
    deterministic, the same on any machine; ``time_budget_s`` is the wall-clock safety net
    behind them (module docstring).  Each step's plan counts the calls they cut short
    (:attr:`Plan.budget_hits`).  ``warm_start`` (not a planner field:
    ``numerics.planner_warm_start``, not in the thesis) reuses the previous step's paths
    where they still hold and goes straight where the line to the target is clear
    (:class:`hmpc.planning.warm_start.WarmStartPaths`, tolerances half of ``step_m``); the
    heuristic and rollout only, the exact planner is left as is.  ``kernels`` (not a planner
    field: ``numerics.kernels``) becomes ``PathParams.kernels``: "numba" runs the rollout's
    circle walk compiled (:mod:`hmpc.kernels.numba.circle_walk`), Algorithm 4.1's lock-step
    walk compiled (:mod:`hmpc.kernels.numba.walk`), and the step tests of Algorithm 4.1's
    walk and of the rollout with the compiled segment test
    (:mod:`hmpc.kernels.numba.segments`), and with circle zones the rollout's whole step
    (:mod:`hmpc.kernels.numba.rollout_step`).  ``standoff`` (from the scenario's
    ``planner.standoff``, its dynamics and sensor: :func:`hmpc.sim.assembly.standoff_of`)
    plans targets inside a zone through observation points (:func:`make_plan`). ``pockets``
    (from ``planner.closing`` and the dynamics: :func:`hmpc.planning.closing.pockets_of`)
    are planned around as extra zones, except one that holds a UAV at that step
    (:func:`hmpc.core.closing.with_pockets`; built once per set of kept pockets).

    Raises
    ------
    ValueError
        For an unknown planner, variant or assignment, or a path parameter out of range
        (the message says which).
    """
    budget = getattr(cfg, "time_budget_s", TIME_BUDGET_S)
    fallback_name = getattr(cfg, "fallback", "exact")
    if fallback_name not in ("exact", "none"):
        raise ValueError(f"unknown fallback {fallback_name!r}; known: exact, none")
    params = PathParams(
        step=cfg.step_m,
        heading_step_deg=cfg.heading_step_deg,
        variable_last_step=cfg.variable_last_step,
        shortcut=shortcut or bool(getattr(cfg, "shortcut", False)),
        max_evaluations=getattr(cfg, "rollout_max_evaluations", ROLLOUT_MAX_EVALUATIONS),
        max_walk_work=getattr(cfg, "walk_work_budget", WALK_WORK_BUDGET),
        kernels=kernels,
    )
    log = BudgetLog()
    sp, refine = _shortest_paths(cfg, params, budget, log)
    assign = _assigner(cfg)
    if warm_start and cfg.name != "exact" and isinstance(sp, ShortestPathMatrix):
        tol = 0.5 * params.step
        sp = WarmStartPaths(sp, step=params.step, margin=params.margin, target_tol=tol,
                            deviation_tol=tol, min_leg=tol)
    team_size = cfg.team_size
    fb: ShortestPath | None = None
    if fallback_name == "exact" and cfg.name != "exact":
        fb = get_shortest_path("exact", params)

    warm = cfg.assignment in _WARM_ASSIGNERS
    previous: list[IntArray] = []  # the last step's assignment: the next one's start
    # the planner's zones with the pockets kept, built once per (zones, kept pockets)
    each_pocket = pocket_zones(pockets) if pockets else ()
    planned: dict[tuple[int, ...], tuple[Zones, Zones]] = {}

    def step(time: float, uavs: ArrayLike, targets: ArrayLike, zones: Zones) -> Plan:
        before = log.hits
        keyed: Callable[..., Assignment] = assign
        this = functools.partial(keyed, previous=previous[-1]) if warm and previous else assign
        if pockets:
            kept = kept_pockets(pockets, np.asarray(uavs, dtype=float), each_pocket)
            memo = planned.get(kept)
            if memo is None or memo[0] is not zones:
                memo = planned[kept] = (zones, zones_with(zones, pockets, kept))
            zones = memo[1]
        plan = make_plan(time, uavs, targets, zones, sp, team_size=team_size, assign=this,
                         refine=refine, fallback=fb, standoff=standoff)
        previous[:] = [plan.assignment]
        return replace(plan, budget_hits=log.hits - before)

    return step
