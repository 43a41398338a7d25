"""The team-assignment problem's result and team structure, shared by its two solvers.

:func:`hmpc.planning.assignment.assign_teams` (exhaustive search, thesis section 4.4.1)
and :func:`hmpc.planning.assignment_milp.assign_teams_milp` (the same problem as an integer
program) return an :class:`Assignment`; the rules for the cases the thesis leaves open
are in :mod:`hmpc.planning.assignment`'s docstring.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hmpc.core.arrays import IntArray


@dataclass(frozen=True, eq=False)
class Assignment:
    """Targets of the UAVs and the cost of the assignment.

    Attributes
    ----------
    target : (N_U,) int array
        Target index of each UAV, -1 for an unassigned UAV.
    cost : float, m
        Total cost C_Am: sum over the teams of the largest shortest distance of a member.
    bound : float, m, optional
        A proved lower bound on the least cost (among assignments covering as many
        targets); None: the solver proved ``cost`` optimal (the exhaustive search, the
        integer program).
    """

    target: IntArray
    cost: float
    bound: float | None = None

    @property
    def gap(self) -> float:
        """Certified relative excess over the optimum: cost / bound - 1 (0 when proved
        optimal).
        """
        if self.bound is None or self.cost <= self.bound:
            return 0.0
        return self.cost / self.bound - 1.0 if self.bound > 0.0 else math.inf

    @property
    def n_covered(self) -> int:
        """Number of targets with a team."""
        return len(np.unique(self.target[self.target >= 0]))

    def team(self, k: int) -> IntArray:
        """Indices of the UAVs assigned to target ``k`` (empty if none)."""
        return np.flatnonzero(self.target == k)


def _team_structure(n_u: int, n_t: int, team_size: int) -> tuple[int, int]:
    """P full teams at most and the size of the partial team (0: none), as in the module
    docstring.
    """
    p = min(n_t, n_u // team_size)
    return p, (n_u - p * team_size if p < n_t else 0)


def _check(d: ArrayLike, team_size: int) -> NDArray[np.float64]:
    dist = np.asarray(d, dtype=float)
    if dist.ndim != 2:
        raise ValueError(f"d must be an (N_U, N_T) array, got shape {dist.shape}")
    if np.isnan(dist).any() or (dist < 0).any():
        raise ValueError("d must hold distances >= 0 m or inf, without NaN")
    if team_size < 1:
        raise ValueError(f"team_size must be >= 1, got {team_size}")
    return dist
