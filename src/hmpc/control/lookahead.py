"""Multi-step no-fly-zone look-ahead for fixed-wing UAVs (thesis section 5.2).

Algorithm 5.1 admits a first-step control only if, from the state it leads to, some
sequence of the subset controls (straight, hard left, hard right) keeps the UAV out of every
zone for the following N_s - 1 updates.  The thesis writes it as a recursive depth-first
search that stops at the first clear sequence; here the same question ("does a clear
sequence exist?") is answered for all first-step options of all UAVs at once by expanding
the search tree level by level over numpy arrays, keeping only clear nodes.  The answer is
identical (existence of a clear leaf); the work is bounded by N_c (N'_c)^(N_s-1) nodes per
UAV, as in the thesis's count, and skipped entirely when a UAV is farther from every zone
than it can fly in N_s updates.

The simple variant of section 5.2 tests only "hard left for N_s - 1 updates" and "hard
right for N_s - 1 updates".  Both are selectable, and so is no look-ahead at all (only the
first step is checked), which the property tests use to show what the look-ahead prevents.

Every step is checked along its arc, as ``substeps`` chords, not only at its end point, so
no recorded position between updates can lie inside a zone either.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray

from hmpc.dynamics import coordinated_turn
from hmpc.geometry import Zones, distance_to_zones, segments_intersect

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
Variant = Literal["dfs", "hard-turns", "none"]


def arc_clear(
    zones: Zones,
    pos: FloatArray,
    vel: FloatArray,
    accel: FloatArray | float,
    dt: float,
    margin: float,
    substeps: int = 3,
) -> tuple[BoolArray, FloatArray, FloatArray]:
    """Whether each coordinated-turn arc of ``dt`` s stays out of every (inflated) zone.

    Parameters
    ----------
    zones : Zones
        No-fly zones.
    pos, vel : (..., 2) float arrays
        Start position (m) and velocity (m/s).
    accel : float or (...) float array
        Transverse acceleration, m/s^2.
    dt : float
        Duration, s.
    margin : float
        Zone inflation, m; the chords' sagitta (0.6 m for 1 s at 30 m/s and 5 m/s^2) must
        be well inside it.
    substeps : int
        Chords per arc.

    Returns
    -------
    clear : (...) bool array
    pos, vel : (..., 2) float arrays
        State at the end of the arc.
    """
    times = dt * np.arange(1, substeps + 1) / substeps  # (S,)
    a = np.asarray(accel, dtype=float)[..., None]
    pts, vels = coordinated_turn(pos[..., None, :], vel[..., None, :], a, times)  # (..., S, 2)
    start = np.concatenate([np.broadcast_to(pos[..., None, :], pts[..., :1, :].shape),
                            pts[..., :-1, :]], axis=-2)
    clear = ~np.any(segments_intersect(zones, start, pts, margin), axis=-1)
    return clear, pts[..., -1, :], vels[..., -1, :]


def can_avoid(
    zones: Zones,
    pos: FloatArray,
    vel: FloatArray,
    subset: FloatArray,
    n_steps: int,
    dt: float,
    margin: float,
    variant: Variant = "dfs",
) -> BoolArray:
    """Algorithm 5.1's *NoFlyZoneTest* from states already reached by a first step.

    Parameters
    ----------
    zones : Zones
        No-fly zones.
    pos, vel : (N, 2) float arrays
        States after the first step (m, m/s).
    subset : (K,) float array
        Transverse accelerations tried at steps 2..N_s, m/s^2 (thesis: 0, +5, -5).
    n_steps : int
        Further updates to look ahead (N_s - 1).
    dt : float
        Update interval, s.
    margin : float
        Zone inflation, m.
    variant : {"dfs", "hard-turns", "none"}
        Algorithm 5.1, its hard-left/hard-right variant, or no look-ahead (always True).

    Returns
    -------
    (N,) bool array
        True where some sequence of ``n_steps`` subset controls stays clear.
    """
    n = len(pos)
    if variant == "none" or n_steps <= 0 or zones.empty or n == 0:
        return np.ones(n, dtype=bool)
    speed = np.hypot(vel[:, 0], vel[:, 1])
    reach = speed * dt * n_steps + margin
    ok = distance_to_zones(zones, pos) > reach  # nothing within reach: every path is clear
    todo = np.flatnonzero(~ok)
    if len(todo) == 0:
        return ok
    if variant == "hard-turns":
        a_max = float(np.max(np.abs(subset)))
        for a in (a_max, -a_max):
            p, v = pos[todo], vel[todo]
            clear = np.ones(len(todo), dtype=bool)
            for _ in range(n_steps):
                c, p, v = arc_clear(zones, p, v, a, dt, margin)
                clear &= c
            ok[todo] |= clear
        return ok
    # Algorithm 5.1: level-by-level expansion of the depth-first search tree, clear nodes only.
    # A node farther from every zone than it can fly in the remaining steps proves its root
    # (every continuation is clear), so that root's other nodes are dropped: the vectorized
    # counterpart of the depth-first search returning at its first clear path.
    root = todo
    p, v = pos[todo], vel[todo]
    k = len(subset)
    for level in range(n_steps):
        p_rep = np.repeat(p, k, axis=0)
        v_rep = np.repeat(v, k, axis=0)
        a_rep = np.tile(subset, len(p))
        clear, p_new, v_new = arc_clear(zones, p_rep, v_rep, a_rep, dt, margin)
        root = np.repeat(root, k)[clear]
        p, v = p_new[clear], v_new[clear]
        remaining = n_steps - level - 1
        if remaining == 0 or len(root) == 0:
            break
        far = distance_to_zones(zones, p) > np.hypot(v[:, 0], v[:, 1]) * dt * remaining + margin
        ok[np.unique(root[far])] = True
        keep = ~ok[root]
        root, p, v = root[keep], p[keep], v[keep]
        if len(root) == 0:
            break
    ok[np.unique(root)] = True
    return ok
