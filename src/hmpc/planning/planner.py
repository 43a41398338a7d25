"""The planner step (thesis section 4.4), run by the simulation every T_P = 60 s.

A planner step computes the shortest path of every UAV to every known target with a
shortest-path algorithm, assigns teams of UAVs to targets (section 4.4.1,
:func:`hmpc.planning.assignment.assign_teams`), and stores the path and its first leg for
each assigned UAV; the one-step-ahead controller (section 4.5) follows the first legs until
the next planner step.

Shortest-path algorithms are callables ``(start, target, zones) -> (path | None, length)``
(:class:`ShortestPath`) chosen by name from :data:`SHORTEST_PATHS`.  One that also has a
``matrix(starts, targets, zones)`` method (:class:`ShortestPathMatrix`) computes all
UAV-target combinations in one call, which :func:`make_plan` then uses.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hmpc.geometry import Zones
from hmpc.planning.assignment import assign_teams
from hmpc.planning.heuristic import shortest_heuristic_path, shortest_heuristic_path_matrix

if TYPE_CHECKING:
    from hmpc.scenario import Planner as PlannerConfig

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: A UAV this close to its target (m) gets a zero-length first leg.
AT_TARGET_M = 1.0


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
    step : float, m
        Step length (thesis section 4.4.4: 2000 m).
    heading_step_deg : float, deg
        Heading increment of the bypass steps (thesis: 5 deg).
    margin : float, m
        Inflation of every zone.
    """

    step: float = 2000.0
    heading_step_deg: float = 5.0
    margin: float = 0.0

    def __call__(
        self, start: FloatArray, target: FloatArray, zones: Zones
    ) -> tuple[FloatArray | None, float]:
        """Shortest Algorithm 4.1 path and its length (m); (None, inf) if unreachable."""
        return shortest_heuristic_path(
            start, target, zones, self.step, self.heading_step_deg, self.margin
        )

    def matrix(
        self, starts: FloatArray, targets: FloatArray, zones: Zones
    ) -> tuple[list[list[FloatArray | None]], FloatArray]:
        """Algorithm 4.1 for every UAV-target combination in one vectorized run."""
        return shortest_heuristic_path_matrix(
            starts, targets, zones, self.step, self.heading_step_deg, self.margin
        )


#: Shortest-path algorithms by name: factories taking the algorithm's parameters.
SHORTEST_PATHS: dict[str, Callable[..., ShortestPath]] = {"heuristic": HeuristicShortestPath}


def get_shortest_path(name: str, **params: float) -> ShortestPath:
    """The shortest-path algorithm registered as ``name``, built with ``params``.

    Raises
    ------
    ValueError
        For an unknown name (the message lists the known ones) or unknown parameters.
    """
    try:
        factory = SHORTEST_PATHS[name]
    except KeyError:
        known = ", ".join(sorted(SHORTEST_PATHS))
        raise ValueError(f"unknown shortest-path planner {name!r}; known: {known}") from None
    try:
        return factory(**params)
    except TypeError as err:
        raise ValueError(f"bad parameters for shortest-path planner {name!r}: {err}") from err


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
    """

    time: float
    assignment: IntArray
    lengths: FloatArray
    paths: tuple[FloatArray | None, ...]
    legs: FloatArray
    cost: float = 0.0

    def leg(self, i: int) -> FloatArray:
        """First leg (2, 2) m of UAV ``i``: start and end; NaN when the UAV is unassigned."""
        return self.legs[i]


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

    Returns
    -------
    Plan
        UAVs that cannot reach any target stay unassigned.  A UAV within
        :data:`AT_TARGET_M` of its target gets a zero-length leg.
    """
    uavs = np.asarray(uav_positions, dtype=float).reshape(-1, 2)
    targets = np.asarray(target_positions, dtype=float).reshape(-1, 2)
    n_u = len(uavs)
    if len(targets):
        all_paths, lengths = _all_paths(uavs, targets, zones, shortest_path)
    else:
        all_paths, lengths = [[] for _ in range(n_u)], np.zeros((n_u, 0))
    result = assign_teams(lengths, team_size)
    paths: list[FloatArray | None] = [None] * n_u
    legs = np.full((n_u, 2, 2), np.nan)
    for i in np.flatnonzero(result.target >= 0):
        path = all_paths[i][result.target[i]]
        paths[i] = path
        if path is None:  # a finite length always comes with a path; guard odd algorithms
            continue
        if np.hypot(*(targets[result.target[i]] - uavs[i])) <= AT_TARGET_M or len(path) < 2:
            legs[i] = [uavs[i], uavs[i]]
        else:
            legs[i] = path[:2]
    return Plan(
        time=float(time),
        assignment=result.target,
        lengths=lengths,
        paths=tuple(paths),
        legs=legs,
        cost=result.cost,
    )


#: The planner step as the simulation calls it: ``(time, uav_positions, targets, zones)``.
PlannerFn = Callable[[float, ArrayLike, ArrayLike, Zones], Plan]


def build_planner(cfg: PlannerConfig) -> PlannerFn:
    """The planner step configured by a scenario's ``[planner]`` table.

    Raises
    ------
    ValueError
        For a planner or option not implemented (the message says which).
    """
    if cfg.name != "heuristic" or cfg.assignment != "exhaustive":
        raise ValueError(
            f"planner {cfg.name!r} with assignment {cfg.assignment!r} is not implemented yet"
        )
    sp = get_shortest_path(cfg.name, step=cfg.step_m, heading_step_deg=cfg.heading_step_deg)

    def step(time: float, uavs: ArrayLike, targets: ArrayLike, zones: Zones) -> Plan:
        return make_plan(time, uavs, targets, zones, sp, team_size=cfg.team_size)

    return step
