"""Warm-started planner steps: reuse the previous plan's paths where they still hold (not in
the thesis; issue 13, option ``numerics.planner_warm_start``).

The thesis's planner (section 4.4) computes every UAV-target path from scratch at every
planner step (every T_P = 60 s).  Between two steps a UAV flies a few kilometres along (or
near) its previous path and the target estimates move little, so most paths of the
previous step are still good paths from the new positions.  :class:`WarmStartPaths` wraps
a :class:`~hmpc.planning.algorithms.ShortestPathMatrix` (e.g. the rollout of section
4.4.3) and, for every UAV-target pair:

0. takes the straight path (waypoints every ``step`` m, the last on the target) when the
   straight segment from the UAV to the target clears every zone: it is the shortest path,
   which the rollout also finds there (up to rounding), at no rollout's cost;
1. otherwise matches the target to the nearest target of the previous step (within
   ``target_tol`` m) and takes that pair's previous path P = (p_0, ..., p_K);
2. finds the segment of P nearest the UAV's new position u; if u is within
   ``deviation_tol`` m of it (segment j), the *shifted path* is u, p_{j+1}, ..., p_{K-1},
   then the new target estimate (the waypoints already passed are dropped, and so are
   leading waypoints closer to u than ``min_leg`` m, which would give a degenerate first
   leg);
3. keeps the shifted path only if every one of its segments clears every zone inflated by
   the planner's margin (:func:`hmpc.core.geometry.segments_intersect`, the strict test, whatever
   the planner's ``step_test``) and u lies outside them.

Every other pair (no previous path, target or UAV moved too far, shifted path blocked) is
computed by the wrapped algorithm, all of them in one call, exactly as without the option
(for the rollout: the same lock-step run, on fewer pairs, so its evaluation budget binds
later if at all).  Hence:

* a returned path never cuts a zone (the shifted paths are tested; the others are the
  wrapped algorithm's own);
* a pair never goes without a path where the wrapped algorithm finds one (a shifted path
  exists only where a path was found, and a pair without one is computed afresh);
* the loss against a path from scratch is bounded: by the triangle inequality the shifted
  path is at most ``2 d_u + 2 d_t`` longer than the previous path's remainder from the
  UAV's projection on it, with ``d_u <= deviation_tol`` the UAV's distance from the path
  and ``d_t <= target_tol`` the target's move; the remainder of a near-shortest path is a
  near-shortest path (Bellman), so the loss does not accumulate over steps beyond that of
  the path it came from.  ``max_age`` (planner steps) bounds how long a path lives before
  it is computed afresh.

The first leg (the controller's guidance, :attr:`hmpc.planning.planner.Plan.legs`) of a
shifted path ends on a waypoint of the previous path, so it can be shorter than the
``step`` of a path computed from scratch.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from hmpc.core.arrays import FloatArray
from hmpc.core.geometry import Zones, contains, segments_intersect
from hmpc.core.segments import point_segment_distance
from hmpc.planning.algorithms import ShortestPathMatrix
from hmpc.planning.heuristic import path_length

__all__ = ["WarmStartPaths", "shift_path", "straight_path"]



def straight_path(start: FloatArray, target: FloatArray, step: float) -> FloatArray:
    """The straight path (K, 2) m from ``start`` to ``target``, a waypoint every ``step`` m,
    the last on the target.
    """
    d = target - start
    dist = float(np.hypot(d[0], d[1]))
    n = max(1, int(np.ceil(dist / step - 1e-9)))
    s = np.minimum(np.arange(n + 1) * step, dist) / dist if dist > 0 else np.zeros(n + 1)
    p = start[None, :] + s[:, None] * d[None, :]
    p[-1] = target
    return p


def shift_path(path: FloatArray, start: FloatArray, target: FloatArray, deviation_tol: float,
               min_leg: float) -> FloatArray | None:
    """The previous ``path`` (K, 2) m shifted to a new ``start`` and ``target`` (module
    docstring, step 2), untested against the zones; None when ``start`` is farther than
    ``deviation_tol`` (m) from it.
    """
    if len(path) < 2:
        return None
    d = point_segment_distance(start[None, :], path[:-1], path[1:])
    j = int(np.argmin(d))
    if not d[j] <= deviation_tol:
        return None
    rest = path[j + 1 : -1]
    near = np.linalg.norm(rest - start, axis=-1) < min_leg
    drop = int(np.argmin(near)) if not near.all() else len(rest)  # leading near ones
    return np.vstack([start[None, :], rest[drop:], target[None, :]])


@dataclass
class WarmStartPaths:
    """A :class:`~hmpc.planning.algorithms.ShortestPathMatrix` that reuses the previous
    call's paths where they still hold (module docstring).

    Attributes
    ----------
    inner : ShortestPathMatrix
        The algorithm that computes the other pairs.
    step : float, m
        Waypoint spacing of the straight paths (the planner's step).
    margin : float, m
        Zone inflation of the clearance test (the planner's).
    target_tol : float, m
        A target matches a previous one within this distance.
    deviation_tol : float, m
        A UAV farther than this from its previous path gets a path computed afresh.
    min_leg : float, m
        Leading waypoints of a shifted path closer than this to the UAV are dropped.
    max_age : int
        Planner steps a path may be reused before it is computed afresh.
    """

    inner: ShortestPathMatrix
    step: float = 2000.0
    margin: float = 0.0
    target_tol: float = 500.0
    deviation_tol: float = 500.0
    min_leg: float = 500.0
    max_age: int = 10
    _targets: FloatArray | None = field(default=None, repr=False)
    _paths: list[list[FloatArray | None]] = field(default_factory=list, repr=False)
    _age: NDArray[np.int64] | None = field(default=None, repr=False)
    #: Pairs reused / computed afresh, over all calls (diagnostics).
    reused: int = 0
    computed: int = 0

    def __call__(self, start: FloatArray, target: FloatArray, zones: Zones
                 ) -> tuple[FloatArray | None, float]:
        """One pair by the wrapped algorithm (no warm start)."""
        return self.inner(start, target, zones)

    def _shifted(self, u: FloatArray, t: FloatArray, zones: Zones
                 ) -> tuple[list[list[FloatArray | None]], NDArray[np.int64]]:
        n_u, n_t = len(u), len(t)
        out: list[list[FloatArray | None]] = [[None] * n_t for _ in range(n_u)]
        age = np.zeros((n_u, n_t), dtype=np.int64)
        prev_t = self._targets
        if prev_t is None or self._age is None or len(self._paths) != n_u or not len(prev_t):
            return out, age
        free = ~np.asarray(contains(zones, u, self.margin), dtype=bool)
        for k in range(n_t):
            dt = np.linalg.norm(prev_t - t[k], axis=-1)
            kp = int(np.argmin(dt))
            if not dt[kp] <= self.target_tol:
                continue
            for i in range(n_u):
                prev = self._paths[i][kp]
                if prev is None or not free[i] or self._age[i, kp] >= self.max_age:
                    continue
                p = shift_path(prev, u[i], t[k], self.deviation_tol, self.min_leg)
                if p is None:
                    continue
                if segments_intersect(zones, p[:-1], p[1:], self.margin).any():
                    continue
                out[i][k] = p
                age[i, k] = self._age[i, kp] + 1
        return out, age

    def matrix(self, starts: FloatArray, targets: FloatArray, zones: Zones
               ) -> tuple[list[list[FloatArray | None]], FloatArray]:
        """Paths and lengths (m) for every UAV-target combination, reusing the previous
        call's where they hold; the others from ``inner`` in one call.
        """
        u = np.asarray(starts, dtype=float).reshape(-1, 2)
        t = np.asarray(targets, dtype=float).reshape(-1, 2)
        paths, age = self._shifted(u, t, zones)
        if len(u) and len(t):
            a = np.broadcast_to(u[:, None, :], (len(u), len(t), 2))
            b = np.broadcast_to(t[None, :, :], (len(u), len(t), 2))
            free = ~np.asarray(contains(zones, u, self.margin), dtype=bool)[:, None]
            los = free & ~segments_intersect(zones, a, b, self.margin)
            for i, k in zip(*np.nonzero(los), strict=True):
                paths[i][k] = straight_path(u[i], t[k], self.step)
                age[i, k] = 0
        lengths = np.full((len(u), len(t)), np.inf)
        cold = [(i, k) for i in range(len(u)) for k in range(len(t)) if paths[i][k] is None]
        for i in range(len(u)):
            for k in range(len(t)):
                p = paths[i][k]
                if p is not None:
                    lengths[i, k] = path_length(p)
        if cold:
            rows = np.array([c[0] for c in cold])
            cols = np.array([c[1] for c in cold])
            res = self._inner_pairs(u[rows], t[cols], zones)
            for (i, k), (p, length) in zip(cold, res, strict=True):
                paths[i][k], lengths[i, k] = p, length
        self.reused += len(u) * len(t) - len(cold)
        self.computed += len(cold)
        self._targets, self._age = t.copy(), age
        self._paths = [list(row) for row in paths]
        return paths, lengths

    def _inner_pairs(self, u: FloatArray, t: FloatArray, zones: Zones
                     ) -> list[tuple[FloatArray | None, float]]:
        """The wrapped algorithm on the pairs (u[n], t[n]): one lock-step call where it has
        one (``pairs``), else per distinct UAV through ``matrix``.
        """
        pairs = getattr(self.inner, "pairs", None)
        if pairs is not None:
            return [(r.path, r.length) for r in pairs(u, t, zones)]
        out: list[tuple[FloatArray | None, float]] = []
        for n in range(len(u)):
            p, length = self.inner.matrix(u[n : n + 1], t[n : n + 1], zones)
            out.append((p[0][0], float(length[0, 0])))
        return out
