"""Team assignment at scale by Lagrangian relaxation (issue 34; not in the thesis).

:func:`assign_teams_lagrange` solves the problem of :func:`hmpc.planning.assignment.assign_teams`
(section 4.4.1: disjoint teams of ``team_size`` UAVs, a team costing its farthest member's
shortest distance, the most targets covered, then the least total cost) approximately, with
a certified bound on how far from the optimum it may be.  It runs in a fixed number of
iterations over numpy arrays, so the same distances give the same assignment on any
machine, in about 0.1 s at 64 UAVs / 32 targets where the exact integer program
(:mod:`hmpc.planning.assignment_milp`) takes 2-30 s.

The bound.  Relax "each UAV serves at most one target" with multipliers lambda_i >= 0 (m).
For fixed lambda the problem splits by target: the cheapest team for target k has a leader
of rank r in k's order of UAVs by (d_ik, index) and its team_size - 1 helpers of least
lambda among the UAVs ranked before r, reduced cost

    c_k(lambda) = min_r [d_(r)k + lambda_(r) + sum of the team_size - 1 least lambda_(q<r)],

and L(lambda) = sum of the cheapest ``covered`` c_k - sum_i lambda_i is a lower bound on the
least cost for every lambda >= 0 (weak duality).  It is raised by projected subgradient
ascent (usage_i - 1 for UAV i, Polyak steps towards the best cost found, the step factor
halved after 10 iterations without a better bound); its limit is the bound of the LP
relaxation over all teams, which lies 0.3-2 % below the optimum on random 64 / 32 fields.

The assignment.  Starts, each improved by the swap, team-move and three-cycle local search
of :func:`hmpc.planning.team_search.local_search`: the previous plan's assignment
(``previous``, a warm start), the least-sum assignment of UAVs to the teams' places, and
every ``repair_every`` iterations the subproblem's teams made disjoint (cheapest reduced
cost first; targets left short take their nearest free UAVs).  The best is returned with
its bound: :attr:`~hmpc.planning.teams.Assignment.gap` = cost / bound - 1, an upper bound
on the excess over the optimum, 0 when the two meet.

Scope: every distance finite, so that the number of covered targets is known (P, plus the
partial team of :mod:`hmpc.planning.assignment`'s rules).  With an unreachable pair the
exact integer program runs instead, and teams of one are the linear assignment problem
(:func:`scipy.optimize.linear_sum_assignment`, exact).  The bound is weakest with a partial
team (5 UAVs, 4 targets: a certified 9 % where the true excess is 1 %); the exhaustive
search, which :func:`~hmpc.planning.assignment.assign_teams` uses below 1e6 candidate
assignments, is exact there.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hmpc.core.arrays import IntArray
from hmpc.planning.assignment_milp import assign_teams_milp
from hmpc.planning.team_search import local_search, lsa_teams, team_cost
from hmpc.planning.teams import Assignment, _check, _team_structure

#: Subgradient iterations of :func:`assign_teams_lagrange` (fewer when the bound meets the
#: cost).
ITERATIONS = 200
#: Iterations between two repairs of the subproblem's teams into an assignment.
REPAIR_EVERY = 20
#: Iterations without a better bound before the step factor is halved.
_STALL = 10


def assign_teams_lagrange(d: ArrayLike, team_size: int = 2, iterations: int = ITERATIONS,
                          gap: float = 0.0, previous: ArrayLike | None = None,
                          repair_every: int = REPAIR_EVERY) -> Assignment:
    """Assignment of teams to targets by Lagrangian relaxation, with a certified gap
    (module docstring; not in the thesis).

    Parameters
    ----------
    d : (N_U, N_T) float array, m
        Shortest distances; with any ``inf`` the exact :func:`assign_teams_milp` runs.
    team_size : int
        UAVs per team (thesis: 2).
    iterations : int
        Subgradient iterations at most (deterministic work).
    gap : float
        Stop as soon as the certified gap is at most this (0: only when proved optimal).
    previous : (N_U,) int array, optional
        A previous assignment (target per UAV, -1 unassigned) to start from; ignored
        when its shape or team sizes do not fit.
    repair_every : int
        Iterations between repairs of the subproblem's teams.

    Returns
    -------
    Assignment
        With ``bound`` the best Lagrangian bound (m).
    """
    if not gap >= 0.0:
        raise ValueError(f"gap must be >= 0, got {gap}")
    if iterations < 1 or repair_every < 1:
        raise ValueError(f"iterations and repair_every must be >= 1, got {iterations}, "
                         f"{repair_every}")
    dist = _check(d, team_size)
    n_u, n_t = dist.shape
    t = int(team_size)
    p, partial = _team_structure(n_u, n_t, t)
    if n_u == 0 or n_t == 0 or p == 0 and partial == 0:
        return Assignment(np.full(n_u, -1, dtype=np.int64), 0.0)
    if not np.isfinite(dist).all():
        return assign_teams_milp(dist, t)
    if t == 1:  # teams of one: the linear assignment problem, solved exactly
        from scipy.optimize import linear_sum_assignment

        rows, cols = linear_sum_assignment(dist)
        target = np.full(n_u, -1, dtype=np.int64)
        target[rows] = cols
        return Assignment(target=target, cost=float(dist[rows, cols].sum()))
    rel = _Relaxation(dist, t, p, partial)
    best: tuple[float, list[list[int]], list[int]] | None = None
    seen: set[tuple[tuple[int, ...], ...]] = set()

    def consider(members: list[list[int]], slots: list[int]) -> None:
        nonlocal best
        key = tuple(sorted(tuple(sorted(m)) for m in members))
        if key in seen:
            return
        seen.add(key)
        members, slots = local_search(dist, members, slots)
        cost = team_cost(dist, members, slots)
        if best is None or cost < best[0] - 1e-12 * max(cost, 1.0):
            best = (cost, members, slots)

    lam = np.zeros(n_u)
    sol = rel.solve(lam)
    start = _previous_teams(previous, n_u, n_t, t, partial)
    if start is not None:
        consider(*start)
    lsa = lsa_teams(dist, sol.slots, sol.sizes)
    if lsa is not None:
        consider(*lsa)
    consider(*rel.repair(sol))
    assert best is not None
    bound, theta, stall = -math.inf, 2.0, 0
    for it in range(iterations):
        if sol.value > bound:
            bound, stall = sol.value, 0
        else:
            stall += 1
            if stall >= _STALL:
                theta, stall = 0.5 * theta, 0
        if best[0] <= (1.0 + gap) * bound + 1e-9 * best[0]:
            break
        if it % repair_every == repair_every - 1:
            consider(*rel.repair(sol))
        g = sol.usage - 1.0
        g[(lam <= 0.0) & (g < 0.0)] = 0.0  # the projection onto lambda >= 0 keeps these
        nn = float(np.sum(g * g))
        if nn == 0.0:  # disjoint teams, complementary slackness: optimal
            consider(*rel.repair(sol))
            break
        lam = np.maximum(lam + theta * (best[0] - sol.value) / nn * g, 0.0)
        sol = rel.solve(lam)
    cost, members, slots = best
    target = np.full(n_u, -1, dtype=np.int64)
    for mem, k in zip(members, slots, strict=True):
        target[mem] = k
    return Assignment(target=target, cost=cost, bound=min(float(bound), cost))


def _previous_teams(previous: ArrayLike | None, n_u: int, n_t: int, team_size: int,
                    partial: int) -> tuple[list[list[int]], list[int]] | None:
    """The previous assignment's teams and targets, or None where they do not fit the
    team structure (module :mod:`hmpc.planning.assignment`'s rules).
    """
    if previous is None:
        return None
    prev = np.asarray(previous)
    if prev.shape != (n_u,) or not np.issubdtype(prev.dtype, np.integer):
        return None
    if ((prev < -1) | (prev >= n_t)).any():
        return None
    p, _ = _team_structure(n_u, n_t, team_size)
    slots = [int(k) for k in np.unique(prev[prev >= 0])]
    members = [np.flatnonzero(prev == k).tolist() for k in slots]
    sizes = sorted(len(m) for m in members)
    want = sorted([team_size] * p + ([partial] if partial else []))
    return (members, slots) if sizes == want else None


class _Solution:
    """The relaxed problem's solution for one lambda: its value L(lambda), the covered
    targets (``slots``) with their team sizes and members, and each UAV's usage.
    """

    def __init__(self, value: float, slots: list[int], sizes: list[int],
                 members: list[list[int]], reduced: list[float], usage: NDArray[np.float64]
                 ) -> None:
        self.value, self.slots, self.sizes = value, slots, sizes
        self.members, self.reduced, self.usage = members, reduced, usage


class _Relaxation:
    """The Lagrangian subproblem of :func:`assign_teams_lagrange` (module docstring)."""

    def __init__(self, dist: NDArray[np.float64], team_size: int, p: int, partial: int) -> None:
        self.dist = dist
        self.n_u, self.n_t = dist.shape
        self.team_size, self.p, self.partial = team_size, p, partial
        #: (N_T, N_U): UAVs of each target by (d_ik, index), and their distances.
        self.order = np.argsort(dist.T, axis=1, kind="stable")
        self.d_rank = np.take_along_axis(dist.T, self.order, axis=1)

    def _teams(self, lam_rank: NDArray[np.float64], size: int
               ) -> tuple[NDArray[np.float64], IntArray]:
        """Per target the least reduced cost of a team of ``size`` and its members' ranks
        (N_T, size: leader first).
        """
        n_t, n_u = lam_rank.shape
        rows = np.arange(n_t)
        h = size - 1
        if h == 0:
            c = self.d_rank + lam_rank
            r = np.argmin(c, axis=1)
            return c[rows, r], r[:, None]
        if h == 1:
            prefix = np.minimum.accumulate(lam_rank, axis=1)
            c = np.full((n_t, n_u), np.inf)
            c[:, 1:] = self.d_rank[:, 1:] + lam_rank[:, 1:] + prefix[:, :-1]
        else:  # the h least lambda before each rank, kept sorted
            c = np.full((n_t, n_u), np.inf)
            least = np.full((n_t, h), np.inf)
            for r in range(n_u):
                if r >= h:
                    c[:, r] = self.d_rank[:, r] + lam_rank[:, r] + least.sum(axis=1)
                least = np.sort(np.concatenate([least, lam_rank[:, r : r + 1]], axis=1),
                                axis=1)[:, :h]
        r = np.argmin(c, axis=1)
        before = np.where(np.arange(n_u)[None, :] < r[:, None], lam_rank, np.inf)
        helpers = np.argsort(before, axis=1, kind="stable")[:, :h]
        return c[rows, r], np.concatenate([r[:, None], helpers], axis=1)

    def solve(self, lam: NDArray[np.float64]) -> _Solution:
        """The subproblem's optimum for multipliers ``lam`` (N_U,)."""
        lam_rank = lam[self.order]
        full_c, full_m = self._teams(lam_rank, self.team_size)
        by = np.argsort(full_c, kind="stable")
        if self.partial:
            part_c, part_m = self._teams(lam_rank, self.partial)
            pos = np.empty(self.n_t, dtype=np.int64)
            pos[by] = np.arange(self.n_t)
            cum = np.concatenate([[0.0], np.cumsum(full_c[by])])
            # the p cheapest full teams other than target k's
            with np.errstate(invalid="ignore"):  # inf - inf where no full team fits
                others = np.where(pos >= self.p, cum[self.p], cum[self.p + 1] - full_c)
            k0 = int(np.argmin(part_c + others))
            fulls = [int(k) for k in by if k != k0][: self.p]
            picks = [(k0, self.partial, part_m[k0], float(part_c[k0]))]
            picks += [(k, self.team_size, full_m[k], float(full_c[k])) for k in fulls]
        else:
            picks = [(int(k), self.team_size, full_m[k], float(full_c[k]))
                     for k in by[: self.p]]
        usage = np.zeros(self.n_u)
        slots, sizes, members, reduced = [], [], [], []
        for k, size, ranks, c in picks:
            mem = self.order[k, ranks].tolist()
            usage[mem] += 1.0
            slots.append(k)
            sizes.append(size)
            members.append(mem)
            reduced.append(c)
        value = float(np.sum(reduced)) - float(np.sum(lam))
        return _Solution(value, slots, sizes, members, reduced, usage)

    def repair(self, sol: _Solution) -> tuple[list[list[int]], list[int]]:
        """The subproblem's teams made disjoint: cheapest reduced cost first; a team that
        shares a UAV with an earlier one is filled from the free UAVs nearest its target.
        """
        free = np.ones(self.n_u, dtype=bool)
        out: list[list[int] | None] = [None] * len(sol.slots)
        for s in np.argsort(np.asarray(sol.reduced), kind="stable"):
            mem = sol.members[s]
            if free[mem].all():
                out[s] = list(mem)
                free[mem] = False
        for s, k in enumerate(sol.slots):
            if out[s] is None:
                col = np.where(free, self.dist[:, k], np.inf)
                pick = np.argsort(col, kind="stable")[: sol.sizes[s]]
                out[s] = [int(i) for i in pick]
                free[pick] = False
        return [m for m in out if m is not None], list(sol.slots)
