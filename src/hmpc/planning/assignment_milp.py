"""Assignment of teams of UAVs to targets as an integer program (issue 13; not in the thesis).

:func:`assign_teams_milp` solves the problem of :func:`hmpc.planning.assignment.assign_teams`
(the same coverage and least cost, the rules of that module's docstring) with HiGHS
through :func:`scipy.optimize.milp`, for sizes the exhaustive search cannot enumerate;
with ``gap`` > 0 its LP relaxation is rounded and the rounding taken when certified
within (1 + gap) of the LP bound.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hmpc.planning.team_search import local_search, lsa_teams
from hmpc.planning.teams import Assignment, _check, _team_structure


def assign_teams_milp(d: ArrayLike, team_size: int = 2, time_limit_s: float = 60.0,
                      gap: float = 0.0) -> Assignment:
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

    With ``gap`` > 0 the integer program is first replaced by its LP relaxation, rounded
    (:func:`_round_lp`: LP-guided greedy teams, then a local search of swaps and team
    moves); the rounded assignment is returned when it covers the LP's bound on the number
    of targets and its cost is at most (1 + gap) times the LP's bound on the cost, so
    within (1 + gap) of the optimum (a certified bound; HiGHS's LP tolerances apart).
    Otherwise the exact integer program runs as with ``gap`` = 0.

    Parameters
    ----------
    d : (N_U, N_T) float array, m
        Shortest distances; ``inf`` where unreachable.
    team_size : int
        UAVs per team (thesis: 2).
    time_limit_s : float, s
        HiGHS time limit per solve; a solve that stops before proving optimality raises
        RuntimeError.
    gap : float
        Accepted relative excess cost over the optimum (>= 0; 0: exact, the default).

    Returns
    -------
    Assignment
    """
    from scipy.optimize import LinearConstraint, milp

    if not gap >= 0.0:
        raise ValueError(f"gap must be >= 0, got {gap}")
    dist = _check(d, team_size)
    n_u, n_t = dist.shape
    p, partial = _team_structure(n_u, n_t, team_size)
    finite = np.isfinite(dist)
    if n_u == 0 or n_t == 0 or not finite.any():
        return Assignment(np.full(n_u, -1, dtype=np.int64), 0.0)
    model = _LeaderModel(dist, team_size, partial)
    opts = {"disp": False, "mip_rel_gap": 0.0, "time_limit": float(time_limit_s)}
    cons = [model.constraint()]
    known: int | None = None  # the most targets that can be covered, when proved
    if gap > 0.0:
        rounded, known = _round_lp(model, dist, team_size, partial, float(gap), opts)
        if rounded is not None:
            return rounded
    if finite.all():
        covered = p + (1 if partial else 0)
    elif known is not None:  # the rounding attained the cover LP's bound: that is the optimum
        covered = known
    else:
        res = milp(-model.cover, constraints=cons, bounds=model.bounds(),
                   integrality=model.integrality, options=opts)
        _ok(res)
        covered = int(round(-res.fun))
    cons.append(LinearConstraint(model.cover[None, :], covered, covered))
    res = milp(model.cost, constraints=cons, bounds=model.bounds(),
               integrality=model.integrality, options=opts)
    _ok(res)
    return _decode(model, dist, res.x)


def _decode(model: _LeaderModel, dist: NDArray[np.float64],
            sol: NDArray[np.float64]) -> Assignment:
    """The assignment of :func:`assign_teams_milp`'s solution ``sol`` and its cost."""
    x = model.members(sol)
    target = np.where(x.any(axis=1), np.argmax(x, axis=1), -1).astype(np.int64)
    cost = sum(float(dist[target == k, k].max()) for k in range(dist.shape[1])
               if (target == k).any())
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


def _round_lp(model: _LeaderModel, dist: NDArray[np.float64], team_size: int, partial: int,
              gap: float, opts: Mapping[str, object]) -> tuple[Assignment | None, int | None]:
    """Rounded LP relaxation of :func:`assign_teams_milp`, or None where not certified;
    and the most targets that can be covered where this proved it (else None).

    The number of covered targets is bounded by the cover LP (skipped when every d_ik is
    finite), the cost by the cost LP with that many covered; the rounding must reach the
    first bound exactly and the second within the factor (1 + gap).  A rounding with finite
    cost covers the cover LP's bound, so it proves that bound is the integer program's
    optimum, and the exact solve after a failed certificate can skip its cover solve.
    """
    from scipy.optimize import LinearConstraint, milp

    n_u, n_t = dist.shape
    lp_opts = {k: v for k, v in opts.items() if k != "mip_rel_gap"}
    cons = [model.constraint()]
    no_int = np.zeros(model.n_var)
    p = min(n_t, n_u // team_size)
    if model.finite.all():
        covered = p + (1 if partial else 0)
    else:
        res = milp(-model.cover, constraints=cons, bounds=model.bounds(),
                   integrality=no_int, options=lp_opts)
        if res.status != 0:
            return None, None
        covered = int(math.floor(-res.fun + 1e-6))
    if covered <= 0:
        return None, None
    cons.append(LinearConstraint(model.cover[None, :], covered, covered))
    res = milp(model.cost, constraints=cons, bounds=model.bounds(), integrality=no_int,
               options=lp_opts)
    if res.status != 0 or res.x is None:
        return None, None
    bound = float(res.fun)
    nx = n_u * n_t
    x = (res.x[:nx] + res.x[nx : 2 * nx]).reshape(n_u, n_t)
    z = res.x[model.iz : model.iz + n_t]
    w = res.x[model.iw : model.iw + n_t]
    teams = _lp_teams(dist, x, z, w, team_size, partial, covered)
    if teams is None:
        return None, None
    best: Assignment | None = None
    starts = [teams, lsa_teams(dist, teams[1], [len(m) for m in teams[0]])]
    for start in starts:
        if start is None:
            continue
        members, slot_target = local_search(dist, *start)
        target = np.full(n_u, -1, dtype=np.int64)
        for s, mem in enumerate(members):
            target[mem] = slot_target[s]
        cost = sum(float(dist[target == k, k].max()) for k in range(n_t) if (target == k).any())
        if math.isfinite(cost) and (best is None or cost < best.cost):
            best = Assignment(target=target, cost=cost, bound=bound)
        if best is not None and best.cost <= (1.0 + gap) * bound + 1e-9:
            return best, covered
    proved = best is not None and not model.finite.all() and _covers(best, covered, team_size,
                                                                    partial)
    return None, (covered if proved else None)


def _covers(a: Assignment, covered: int, team_size: int, partial: int) -> bool:
    """Whether ``a`` covers ``covered`` targets with teams the integer program allows: full
    teams of ``team_size`` and at most one partial team of ``partial``.
    """
    sizes = np.bincount(a.target[a.target >= 0]).tolist()
    teams = [n for n in sizes if n > 0]
    n_partial = sum(1 for n in teams if n != team_size)
    return len(teams) == covered and (n_partial == 0 or (
        n_partial == 1 and partial > 0 and teams.count(partial) >= 1))


def _lp_teams(dist: NDArray[np.float64], x: NDArray[np.float64], z: NDArray[np.float64],
              w: NDArray[np.float64], team_size: int, partial: int,
              covered: int) -> tuple[list[list[int]], list[int]] | None:
    """Greedy teams guided by the LP memberships ``x`` (N_U, N_T) and team values z, w.

    ``covered`` slots: the partial team (when the LP uses it, at its largest w_k) and full
    teams at the largest z_k; members by decreasing x_ik, then increasing d_ik; slots
    still short take the free UAV nearest their target.  None when some slot cannot be
    filled with finite distances.
    """
    n_u, n_t = dist.shape
    n_partial = 1 if partial and w.sum() > 0.5 else 0
    n_full = covered - n_partial
    if n_full < 0 or n_full * team_size + n_partial * partial > n_u:
        return None
    taken = np.zeros(n_t, dtype=bool)
    slot_target: list[int] = []
    size: list[int] = []
    if n_partial:
        k = int(np.argmax(w))
        taken[k] = True
        slot_target.append(k)
        size.append(partial)
    for k in np.argsort(-z, kind="stable"):
        if len(slot_target) == covered:
            break
        if not taken[k]:
            taken[k] = True
            slot_target.append(int(k))
            size.append(team_size)
    if len(slot_target) != covered:
        return None
    slot_of = {k: s for s, k in enumerate(slot_target)}
    members: list[list[int]] = [[] for _ in slot_target]
    free = np.ones(n_u, dtype=bool)
    ks = np.array(slot_target)
    sub = x[:, ks]
    cand = [(-float(sub[i, s]), float(dist[i, ks[s]]), i, s) for i in range(n_u)
            for s in range(len(ks)) if sub[i, s] > 1e-6 and math.isfinite(dist[i, ks[s]])]
    for _, _, i, s in sorted(cand):
        if free[i] and len(members[s]) < size[s]:
            members[s].append(i)
            free[i] = False
    for k in slot_target:
        s = slot_of[k]
        while len(members[s]) < size[s]:
            col = np.where(free, dist[:, k], np.inf)
            i = int(np.argmin(col))
            if not math.isfinite(col[i]):
                return None
            members[s].append(i)
            free[i] = False
    return members, slot_target


def _ok(res: object) -> None:
    if getattr(res, "status", 1) != 0:
        msg = getattr(res, "message", "")
        raise RuntimeError(f"assignment MILP did not solve to optimality: {msg}")
