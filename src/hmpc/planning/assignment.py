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

Scale (issue 13): the search is exact but its work grows like N_A; beyond
:data:`EXHAUSTIVE_MAX_ASSIGNMENTS` candidate assignments (12 UAVs and 6 targets already
take seconds) :func:`assign_teams` solves the same problem as an integer program
(:func:`assign_teams_milp`: the same coverage and least cost; among equal-cost
assignments it may pick another).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import combinations

import numpy as np
from numpy.typing import ArrayLike, NDArray

IntArray = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class Assignment:
    """Targets of the UAVs and the cost of the assignment.

    Attributes
    ----------
    target : (N_U,) int array
        Target index of each UAV, -1 for an unassigned UAV.
    cost : float, m
        Total cost C_Am: sum over the teams of the largest shortest distance of a member.
    """

    target: IntArray
    cost: float

    @property
    def n_covered(self) -> int:
        """Number of targets with a team."""
        return len(np.unique(self.target[self.target >= 0]))

    def team(self, k: int) -> IntArray:
        """Indices of the UAVs assigned to target ``k`` (empty if none)."""
        return np.flatnonzero(self.target == k)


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
                 max_assignments: int | None = EXHAUSTIVE_MAX_ASSIGNMENTS) -> Assignment:
    """Optimal assignment of teams of UAVs to targets (thesis section 4.4.1).

    Parameters
    ----------
    d : (N_U, N_T) float array, m
        Shortest distance d_ik of UAV i to target k; ``inf`` where unreachable.
    team_size : int
        UAVs per team (thesis: 2).
    max_assignments : int, optional
        Above this many candidate assignments the problem is solved by
        :func:`assign_teams_milp` instead (module docstring, "Scale"); None: always
        enumerate.

    Returns
    -------
    Assignment
        The assignment that covers the most targets and, among those, has the least total
        cost C_Am = sum over teams of max d_ik over the members (see the module docstring
        for the partial team and the tie-break).
    """
    dist = _check(d, team_size)
    n_u, n_t = dist.shape
    if max_assignments is not None and _search_size(n_u, n_t, int(team_size)) > max_assignments:
        return assign_teams_milp(dist, team_size)
    search = _Search(dist, int(team_size))
    search.run(0, (1 << search.n_u) - 1, search.partial_size > 0, 0, 0.0)
    cost = search.best[1] if search.best is not None else 0.0
    return Assignment(target=np.array(search.best_target, dtype=np.int64), cost=float(cost))


def _team_structure(n_u: int, n_t: int, team_size: int) -> tuple[int, int]:
    """P full teams at most and the size of the partial team (0: none), as in the module
    docstring.
    """
    p = min(n_t, n_u // team_size)
    return p, (n_u - p * team_size if p < n_t else 0)


def assign_teams_milp(d: ArrayLike, team_size: int = 2, time_limit_s: float = 60.0) -> Assignment:
    """The assignment of :func:`assign_teams` as an integer program (not in the thesis).

    The same objective and rules (covered targets first, then the least total cost; the
    partial team; unreachable teams never formed) for any size, solved with HiGHS through
    :func:`scipy.optimize.milp`.  A team's cost is its *leader*'s distance, the member
    ranked last in target k's order of UAVs by (d_ik, index); the others are *helpers*
    ranked before it.  Binary variables, for UAV i and target k: l_ik (leader), h_ik
    (helper), fixed to 0 where d_ik is infinite; z_k (full team), w_k (partial team).
    Constraints:

    - sum_k (l_ik + h_ik) <= 1 (a UAV serves one target);
    - sum_i l_ik = z_k + w_k; sum_i h_ik = (team_size - 1) z_k + (partial - 1) w_k;
    - z_k + w_k <= 1; sum_k w_k <= 1 (0 without a partial team);
    - staircase: for each rank r, helpers ranked r or later <= (team_size - 1) times
      leaders ranked after r (cumulative sums as continuous variables keep it sparse).

    Cost sum_ik d_ik l_ik.  Per target the staircase polytope is that of the target's
    teams, so the LP bound equals that of one variable per (team, target), with
    O(N_U N_T) variables instead of O(N_U^team_size N_T).  Two solves: the most targets
    that can be covered (skipped when every d_ik is finite: then P plus the partial
    team), then the least cost with that many covered.  Ties may pick a different
    assignment of equal cost than :func:`assign_teams`.

    Parameters
    ----------
    d : (N_U, N_T) float array, m
        Shortest distances; ``inf`` where unreachable.
    team_size : int
        UAVs per team (thesis: 2).
    time_limit_s : float, s
        HiGHS time limit per solve; a solve that stops before proving optimality raises
        RuntimeError.

    Returns
    -------
    Assignment
    """
    from scipy.optimize import LinearConstraint, milp

    dist = _check(d, team_size)
    n_u, n_t = dist.shape
    p, partial = _team_structure(n_u, n_t, team_size)
    finite = np.isfinite(dist)
    if n_u == 0 or n_t == 0 or not finite.any():
        return Assignment(np.full(n_u, -1, dtype=np.int64), 0.0)
    model = _LeaderModel(dist, team_size, partial)
    opts = {"disp": False, "mip_rel_gap": 0.0, "time_limit": float(time_limit_s)}
    cons = [model.constraint()]
    if finite.all():
        covered = p + (1 if partial else 0)
    else:
        res = milp(-model.cover, constraints=cons, bounds=model.bounds(),
                   integrality=model.integrality, options=opts)
        _ok(res)
        covered = int(round(-res.fun))
    cons.append(LinearConstraint(model.cover[None, :], covered, covered))
    res = milp(model.cost, constraints=cons, bounds=model.bounds(),
               integrality=model.integrality, options=opts)
    _ok(res)
    x = model.members(res.x)
    target = np.where(x.any(axis=1), np.argmax(x, axis=1), -1).astype(np.int64)
    cost = sum(float(dist[target == k, k].max()) for k in range(n_t) if (target == k).any())
    return Assignment(target=target, cost=cost)


class _LeaderModel:
    """Variables and constraints of :func:`assign_teams_milp`.

    Layout: l (N_U N_T), h (N_U N_T), z (N_T), w (N_T), then per target the cumulative
    helper counts H_r (N_U + 1) and leader counts L_r (N_U + 1).
    """

    def __init__(self, d: NDArray[np.float64], team_size: int, partial: int) -> None:
        n_u, n_t = d.shape
        self.shape = (n_u, n_t)
        nx = n_u * n_t
        self.il, self.ih, self.iz, self.iw = 0, nx, 2 * nx, 2 * nx + n_t
        self.ic = 2 * nx + 2 * n_t
        self.n_var = self.ic + 2 * n_t * (n_u + 1)
        self.finite = np.isfinite(d)
        rows: list[NDArray[np.int64]] = []
        cols: list[NDArray[np.int64]] = []
        vals: list[NDArray[np.float64]] = []
        lo: list[float] = []
        hi: list[float] = []

        def add(c: list[int], v: list[float], lb: float, ub: float) -> None:
            rows.append(np.full(len(c), len(lo), dtype=np.int64))
            cols.append(np.asarray(c, dtype=np.int64))
            vals.append(np.asarray(v, dtype=float))
            lo.append(lb)
            hi.append(ub)

        li = lambda i, k: self.il + i * n_t + k  # noqa: E731
        hj = lambda i, k: self.ih + i * n_t + k  # noqa: E731
        hc = lambda k, r: self.ic + k * (n_u + 1) + r  # noqa: E731
        lc = lambda k, r: self.ic + (n_t + k) * (n_u + 1) + r  # noqa: E731
        for i in range(n_u):
            add([li(i, k) for k in range(n_t)] + [hj(i, k) for k in range(n_t)], [1.0] * 2 * n_t,
                -np.inf, 1.0)
        t1 = float(team_size - 1)
        for k in range(n_t):
            add([li(i, k) for i in range(n_u)] + [self.iz + k, self.iw + k],
                [1.0] * n_u + [-1.0, -1.0], 0.0, 0.0)
            add([hj(i, k) for i in range(n_u)] + [self.iz + k, self.iw + k],
                [1.0] * n_u + [-t1, -float(max(partial - 1, 0))], 0.0, 0.0)
            add([self.iz + k, self.iw + k], [1.0, 1.0], -np.inf, 1.0)
            order = sorted(range(n_u), key=lambda i: (d[i, k], i))
            add([hc(k, n_u)], [1.0], 0.0, 0.0)
            add([lc(k, n_u)], [1.0], 0.0, 0.0)
            add([lc(k, n_u - 1)], [1.0], 0.0, 0.0)
            for r in range(n_u):  # H_r = sum of helpers ranked >= r; L_r: leaders ranked > r
                add([hc(k, r), hc(k, r + 1), hj(order[r], k)], [1.0, -1.0, -1.0], 0.0, 0.0)
                if r < n_u - 1:
                    add([lc(k, r), lc(k, r + 1), li(order[r + 1], k)], [1.0, -1.0, -1.0],
                        0.0, 0.0)
                add([hc(k, r), lc(k, r)], [1.0, -t1], -np.inf, 0.0)
        add(list(range(self.iw, self.iw + n_t)), [1.0] * n_t, -np.inf, 1.0 if partial else 0.0)
        from scipy.sparse import coo_matrix

        self.matrix = coo_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(len(lo), self.n_var),
        ).tocsr()
        self.lo, self.hi = np.array(lo), np.array(hi)
        self.cost = np.zeros(self.n_var)
        self.cost[: nx] = np.where(self.finite, d, 0.0).ravel()
        self.cover = np.zeros(self.n_var)
        self.cover[self.iz : self.iw + n_t] = 1.0
        self.integrality = np.zeros(self.n_var)
        self.integrality[: self.ic] = 1.0

    def constraint(self) -> object:
        """All constraints as one :class:`scipy.optimize.LinearConstraint`."""
        from scipy.optimize import LinearConstraint

        return LinearConstraint(self.matrix, self.lo, self.hi)

    def bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Variable bounds: binaries in [0, 1] (0 where unreachable), counts in [0, N_U]."""
        nx = self.shape[0] * self.shape[1]
        ub = np.full(self.n_var, float(self.shape[0]))
        ub[: self.ic] = 1.0
        ub[:nx] = self.finite.ravel()
        ub[nx : 2 * nx] = self.finite.ravel()
        return np.zeros(self.n_var), ub

    def members(self, sol: NDArray[np.float64]) -> NDArray[np.bool_]:
        """UAV-target membership (N_U, N_T) of a solution."""
        nx = self.shape[0] * self.shape[1]
        x = np.round(sol[:nx]) + np.round(sol[nx : 2 * nx])
        return np.asarray(x.reshape(self.shape) > 0.5)


def _ok(res: object) -> None:
    if getattr(res, "status", 1) != 0:
        msg = getattr(res, "message", "")
        raise RuntimeError(f"assignment MILP did not solve to optimality: {msg}")


def _check(d: ArrayLike, team_size: int) -> NDArray[np.float64]:
    dist = np.asarray(d, dtype=float)
    if dist.ndim != 2:
        raise ValueError(f"d must be an (N_U, N_T) array, got shape {dist.shape}")
    if np.isnan(dist).any() or (dist < 0).any():
        raise ValueError("d must hold distances >= 0 m or inf, without NaN")
    if team_size < 1:
        raise ValueError(f"team_size must be >= 1, got {team_size}")
    return dist
