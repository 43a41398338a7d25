"""Local search over team assignments, and its least-sum start (issues 13 and 34; not in the
thesis).

Shared by the two approximate team assignments: the rounded LP relaxation of
:mod:`hmpc.planning.assignment_milp` and the Lagrangian relaxation of
:mod:`hmpc.planning.assignment_lagrange`.  Teams are ``members`` (a list of UAV indices per
team) and ``slot_target`` (each team's target); a team costs its farthest member's
distance, as in section 4.4.1.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: Above this many UAVs :func:`local_search` skips three-cycles (their N_U^3 table).
CYCLE_MAX_UAVS = 160

Teams = tuple[list[list[int]], list[int]]


def team_cost(dist: NDArray[np.float64], members: list[list[int]],
              slot_target: list[int]) -> float:
    """Total cost (m): the sum over teams of the farthest member's distance."""
    return float(sum(float(dist[m, k].max()) for m, k in zip(members, slot_target, strict=True)))


def lsa_teams(dist: NDArray[np.float64], slot_target: list[int],
              size: list[int]) -> Teams | None:
    """A start: the least-sum assignment of UAVs to the teams' places (cost d_ik per member
    instead of the team's largest), by :func:`scipy.optimize.linear_sum_assignment`; None
    when some place can only be filled with an infinite distance.
    """
    from scipy.optimize import linear_sum_assignment

    place = np.repeat(np.arange(len(slot_target)), size)
    cols = dist[:, np.array(slot_target, dtype=np.int64)[place]]
    finite = np.isfinite(cols)
    big = (float(cols[finite].sum()) + 1.0) if finite.any() else 1.0
    rows, cidx = linear_sum_assignment(np.where(finite, cols, big))
    if len(rows) < len(place) or not finite[rows, cidx].all():
        return None
    members: list[list[int]] = [[] for _ in slot_target]
    for i, c in zip(rows, cidx, strict=True):
        members[int(place[c])].append(int(i))
    return members, list(slot_target)


def local_search(dist: NDArray[np.float64], members: list[list[int]],
                 slot_target: list[int]) -> Teams:
    """Improve teams until no move lowers the total cost by more than 1e-12 relative.

    Moves, best first in this order: a swap of two UAVs of different teams (or of a team
    member and a free UAV); a swap of two teams' targets (or a team's move to an
    uncovered target); a cyclic exchange of one UAV among three teams (a into b's place, b
    into c's, c into a's; up to :data:`CYCLE_MAX_UAVS` UAVs).  Never forms a team with an
    infinite distance.  Each move's gain for every candidate at once, over arrays: teams as
    an (N_S, team size) table of UAVs, padded with -1 (a smaller partial team).
    """
    n_u, n_t = dist.shape
    n_s = len(members)
    slot_target = list(slot_target)
    if n_s == 0:
        return [list(m) for m in members], slot_target
    width = max(len(m) for m in members)
    table = np.full((n_s, width), -1, dtype=np.int64)
    for s, mem in enumerate(members):
        table[s, : len(mem)] = mem
    ks = np.array(slot_target, dtype=np.int64)
    real = table >= 0
    tol = 1e-12 * max(1.0, float(np.max(np.where(np.isfinite(dist), dist, 0.0))))
    cols = np.arange(width)
    for _ in range(20 * (n_u + n_t) + 20):
        safe = np.where(real, table, 0)
        slot = np.full(n_u, -1, dtype=np.int64)
        slot[table[real]] = np.nonzero(real)[0]
        dm = np.where(real, dist[safe, ks[:, None]], 0.0)  # (N_S, width), pads 0
        cost = dm.max(axis=1)
        top = np.argmax(dm, axis=1)
        second = np.where(cols[None, :] == top[:, None], 0.0, dm).max(axis=1)
        other_m = np.where(cols[None, :] == top[:, None], second[:, None], cost[:, None])
        other = np.zeros(n_u)  # largest distance of the other members of one's team
        other[table[real]] = other_m[real]
        assigned = slot >= 0
        sl = np.maximum(slot, 0)
        # x[a, b]: cost change of b's team when a takes b's place (b free: 0).
        x = np.where(assigned[None, :],
                     np.maximum(other[None, :], dist[:, ks[sl]]) - cost[sl][None, :], 0.0)
        same = slot[:, None] == slot[None, :]
        swap = x + x.T
        swap[same] = np.inf
        a, b = divmod(int(np.argmin(swap)), n_u)
        if swap[a, b] < -tol:
            _move(table, slot, [(a, b), (b, a)])
            continue
        tc = np.where(real[:, :, None], dist[safe], 0.0).max(axis=1)  # (N_S, N_T)
        owner = np.full(n_t, -1, dtype=np.int64)
        owner[ks] = np.arange(n_s)
        own = owner >= 0
        ow = np.maximum(owner, 0)
        # delta[s, k]: team s to target k, k's team (if any) to s's target.
        delta = (tc - cost[:, None] + np.where(own, tc[ow][:, ks].T - cost[ow], 0.0))
        delta[np.arange(n_s), ks] = np.inf
        s, k = divmod(int(np.argmin(delta)), n_t)
        if delta[s, k] < -tol:
            t = int(owner[k])
            if t >= 0:
                ks[t] = ks[s]
            ks[s] = k
            continue
        # Three-cycles a -> b's place -> c's place -> a's place, distinct teams.
        if n_u > CYCLE_MAX_UAVS:
            break
        x3 = np.where(same, np.inf, x)
        cyc = x3[:, :, None] + x3[None, :, :] + x3.T[:, None, :]
        a, b, c = np.unravel_index(int(np.argmin(cyc)), cyc.shape)
        if cyc[a, b, c] < -tol:
            _move(table, slot, [(int(a), int(b)), (int(b), int(c)), (int(c), int(a))])
            continue
        break
    return [[int(i) for i in row if i >= 0] for row in table], [int(k) for k in ks]


def _move(table: NDArray[np.int64], slot: NDArray[np.int64],
          moves: list[tuple[int, int]]) -> None:
    """Apply simultaneous moves (a, b): UAV a takes UAV b's place (in b's team or free)."""
    places = []
    for a, b in moves:
        s = int(slot[b])
        if s >= 0:
            places.append((s, int(np.flatnonzero(table[s] == b)[0]), a))
    for s, j, a in places:
        table[s, j] = a
