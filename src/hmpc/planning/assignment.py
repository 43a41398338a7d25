"""Assignment of teams of UAVs to targets: thesis section 4.4.1, by exhaustive search.

Thesis rule.  With d_ik the shortest distance (m) of UAV i to target k, a pair of UAVs
(i, j) sent to target k costs C_ijk = max(d_ik, d_jk); among all assignments A_m of
disjoint pairs to all targets (N_U even, N_U >= 2 N_T: N_A of them, :func:`n_assignments`)
the one with the least total cost C_Am = sum C_ijk is chosen, excess UAVs unassigned.

Our design for the cases the thesis leaves open (any N_U, N_T, team size, unreachable
targets):

- Teams have ``team_size`` members (thesis: 2) and cost the largest d_ik of their members.
  P = min(N_T, floor(N_U / team_size)) full teams can go to P distinct targets.
- When UAVs are left over (N_U mod team_size of them) and targets remain uncovered
  (P < N_T), the leftover UAVs may form one partial team, of exactly that size, sent to one
  uncovered target with cost the largest d_ik of its members.  With P = N_T the excess
  UAVs stay unassigned, as in the thesis.
- A team with infinite cost (a member cannot reach the target) is never formed; its UAVs
  stay unassigned.  The team structure above is fixed by N_U, N_T and ``team_size``;
  unreachability only removes teams.
- The search minimises, lexicographically, (number of targets covered, descending; total
  cost).  Ties are broken by the lexicographically smallest target vector with
  "unassigned" ranked after every target: lower-index UAVs are assigned first, and to
  lower-index targets.

The search recurses over targets (full team, partial team or none for each) with branch
and bound: a branch stops when even covering every target it still can would not beat the
best coverage, or when its cost plus a lower bound on the cost of the targets it still has
to cover exceeds the best cost.

Scale (issues 13 and 34): the search is exact but its work grows like N_A; beyond
:data:`EXHAUSTIVE_MAX_ASSIGNMENTS` candidate assignments (12 UAVs and 6 targets already
take seconds) :func:`assign_teams` hands the same problem to ``large``: "lagrangian"
(default, :func:`~hmpc.planning.assignment_lagrange.assign_teams_lagrange`: a fixed number
of subgradient iterations and local searches, about 0.15 s CPU at 64 UAVs / 32 targets,
with a certified bound on its excess over the optimum, :attr:`Assignment.gap`, 1-2 % on
such fields, and a true excess of 0-0.9 %), or "milp" (the exact integer program,
:func:`~hmpc.planning.assignment_milp.assign_teams_milp`: the same coverage and least cost,
2-30 s at 64 / 32; among equal-cost assignments it may pick another).  With ``gap`` > 0
(scenario field ``planner.assignment_gap``) the Lagrangian stops once certified within
(1 + gap), and the integer program first rounds its LP relaxation and takes the rounding
when certified within (1 + gap) of the LP bound (else it solves exactly).
"""

from __future__ import annotations

import math
from itertools import combinations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hmpc.planning.assignment_lagrange import assign_teams_lagrange
from hmpc.planning.assignment_milp import assign_teams_milp
from hmpc.planning.teams import Assignment, _check, _team_structure


def n_assignments(n_u: int, n_t: int, team_size: int = 2) -> int:
    """Number N_A of ways to send disjoint teams to all targets (thesis section 4.4.1).

    N_A = prod_{k=1}^{N_T} C(N_U - team_size (k - 1), team_size); with team_size 2 this is
    the thesis formula.

    Parameters
    ----------
    n_u : int
        Number of UAVs N_U.
    n_t : int
        Number of targets N_T.
    team_size : int
        UAVs per team (thesis: 2).

    Returns
    -------
    int
        N_A; 0 when there are too few UAVs (N_U < team_size N_T).
    """
    if n_u < 0 or n_t < 0 or team_size < 1:
        raise ValueError(f"need n_u, n_t >= 0 and team_size >= 1, got {n_u}, {n_t}, {team_size}")
    out = 1
    for k in range(1, n_t + 1):
        out *= math.comb(max(n_u - team_size * (k - 1), 0), team_size)
    return out

def _teams(d: NDArray[np.float64], size: int) -> list[list[tuple[float, int, tuple[int, ...]]]]:
    """Per target, every finite-cost team of ``size`` UAVs as (cost, bit mask, members).

    Sorted by cost, then by members, so the cheapest available team comes first.
    """
    n_u, n_t = d.shape
    out: list[list[tuple[float, int, tuple[int, ...]]]] = [[] for _ in range(n_t)]
    if size < 1 or size > n_u:
        return out
    for members in combinations(range(n_u), size):
        cost = d[list(members)].max(axis=0)
        mask = sum(1 << i for i in members)
        for k in np.flatnonzero(np.isfinite(cost)):
            out[k].append((float(cost[k]), mask, members))
    for teams in out:
        teams.sort()
    return out


class _Search:
    """Branch and bound over targets: for each target a full team, the partial team, or none."""

    def __init__(self, d: NDArray[np.float64], team_size: int) -> None:
        self.n_u, self.n_t = d.shape
        p = min(self.n_t, self.n_u // team_size)
        self.partial_size = self.n_u - p * team_size if p < self.n_t else 0
        self.team_size = team_size
        self.full = _teams(d, team_size)
        self.partial = _teams(d, self.partial_size) if self.partial_size else []
        self.target = [-1] * self.n_u
        self.best: tuple[int, float, tuple[int, ...]] | None = None
        self.best_target: list[int] = list(self.target)

    def _cheapest(self, k: int, free: int, partial_free: bool) -> float:
        """Least cost of any team for target ``k`` from the free UAVs (inf if none)."""
        best = math.inf
        for cost, mask, _ in self.full[k]:
            if mask & free == mask:
                best = cost
                break
        if partial_free:
            for cost, mask, _ in self.partial[k]:
                if mask & free == mask:
                    return min(best, cost)
        return best

    def _prune(self, k: int, free: int, partial_free: bool, covered: int, cost: float) -> bool:
        if self.best is None:
            return False
        n_free = bin(free).count("1")
        n_teams = n_free // self.team_size
        if partial_free and n_free >= self.partial_size:
            n_teams = (n_free - self.partial_size) // self.team_size + 1
        reach = covered + min(self.n_t - k, n_teams)
        if reach < self.best[0]:
            return True
        if reach > self.best[0]:
            return False
        need = self.best[0] - covered
        if need <= 0:
            return cost > self.best[1]
        lows = sorted(self._cheapest(j, free, partial_free) for j in range(k, self.n_t))
        return sum(lows[:need]) + cost > self.best[1]

    def run(self, k: int, free: int, partial_free: bool, covered: int, cost: float) -> None:
        if self._prune(k, free, partial_free, covered, cost):
            return
        if k == self.n_t:
            key = tuple(t if t >= 0 else self.n_t for t in self.target)
            cand = (covered, cost, key)
            if self.best is None or (-cand[0], cand[1], cand[2]) < (
                -self.best[0],
                self.best[1],
                self.best[2],
            ):
                self.best = cand
                self.best_target = list(self.target)
            return
        options = [(c, m, mem, False) for c, m, mem in self.full[k]]
        if partial_free:
            options += [(c, m, mem, True) for c, m, mem in self.partial[k]]
        options.sort(key=lambda o: o[0])
        for c, mask, members, is_partial in options:
            if mask & free != mask:
                continue
            for i in members:
                self.target[i] = k
            self.run(k + 1, free & ~mask, partial_free and not is_partial, covered + 1, cost + c)
            for i in members:
                self.target[i] = -1
        self.run(k + 1, free, partial_free, covered, cost)


#: Candidate assignments (full teams to the targets they can cover) beyond which
#: :func:`assign_teams` solves by integer program instead of enumerating (8 UAVs and 4
#: targets: 2,520; 12 and 6: 7,484,400).
EXHAUSTIVE_MAX_ASSIGNMENTS = 1_000_000


def _search_size(n_u: int, n_t: int, team_size: int) -> int:
    """Full-team assignments of :func:`assign_teams`'s search: which P targets, then N_A."""
    p, _ = _team_structure(n_u, n_t, team_size)
    return math.comb(n_t, p) * n_assignments(n_u, p, team_size)


def assign_teams(d: ArrayLike, team_size: int = 2,
                 max_assignments: int | None = EXHAUSTIVE_MAX_ASSIGNMENTS,
                 gap: float = 0.0, large: str = "lagrangian",
                 previous: ArrayLike | None = None) -> Assignment:
    """Optimal assignment of teams of UAVs to targets (thesis section 4.4.1).

    Parameters
    ----------
    d : (N_U, N_T) float array, m
        Shortest distance d_ik of UAV i to target k; ``inf`` where unreachable.
    team_size : int
        UAVs per team (thesis: 2).
    max_assignments : int, optional
        Above this many candidate assignments the problem goes to ``large`` instead
        (module docstring, "Scale"); None: always enumerate.
    gap : float
        Passed to ``large`` when it is used (module docstring, "Scale").
    large : {"lagrangian", "milp"}
        The solver beyond ``max_assignments``: :func:`assign_teams_lagrange` (approximate,
        its certified gap in :attr:`Assignment.gap`) or the exact :func:`assign_teams_milp`.
    previous : (N_U,) int array, optional
        The previous plan's assignment, a start for the Lagrangian solver (else unused).

    Returns
    -------
    Assignment
        The assignment that covers the most targets and, among those, has the least total
        cost C_Am = sum over teams of max d_ik over the members (see the module docstring
        for the partial team and the tie-break).
    """
    dist = _check(d, team_size)
    n_u, n_t = dist.shape
    if large not in ("lagrangian", "milp"):
        raise ValueError(f"unknown large-size assignment {large!r}; known: lagrangian, milp")
    if max_assignments is not None and _search_size(n_u, n_t, int(team_size)) > max_assignments:
        if large == "milp":
            return assign_teams_milp(dist, team_size, gap=gap)
        return assign_teams_lagrange(dist, team_size, gap=gap, previous=previous)
    search = _Search(dist, int(team_size))
    search.run(0, (1 << search.n_u) - 1, search.partial_size > 0, 0, 0.0)
    cost = search.best[1] if search.best is not None else 0.0
    return Assignment(target=np.array(search.best_target, dtype=np.int64), cost=float(cost))
