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

Algorithm 5.1 as written proves N_s updates of clearance, not that the UAV can get out
afterwards (a notch where two overlapping circles meet can lead it in step by step).  With a
terminal set (:mod:`hmpc.control.terminal`, the default ``controller.terminal = "loiter"``)
a continuation counts only if it ends on a loiter circle clear of every zone, which makes
the look-ahead recursively feasible: see docs/safety.md.

The simple variant of section 5.2 tests only "hard left for N_s - 1 updates" and "hard
right for N_s - 1 updates".  Both are selectable, and so is no look-ahead at all (only the
first step is checked), which the property tests use to show what the look-ahead prevents.

Every step is checked along its arc, as ``substeps`` chords, not only at its end point, so
no recorded position between updates can lie inside a zone either.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from hmpc.control.terminal import LoiterSet, chord_sagitta, loiter_clear, loiter_reach
from hmpc.dynamics import coordinated_turn
from hmpc.geometry import Zones, distance_to_zones, segments_intersect

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
Variant = Literal["dfs", "hard-turns", "none"]
#: Chords per update in the arc checks (1 s chords at T = 3 s).
ARC_SUBSTEPS = 3


def arc_clear(
    zones: Zones,
    pos: FloatArray,
    vel: FloatArray,
    accel: FloatArray | float,
    dt: float,
    margin: float,
    substeps: int = ARC_SUBSTEPS,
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
        Zone inflation, m.  The chords are tested with ``max(margin, sagitta)``, the
        sagitta being the largest gap between an arc and its chord (0.63 m for 1 s at
        30 m/s and 5 m/s^2), so the arc itself never enters a zone even with no margin.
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
    clear = ~np.any(segments_intersect(zones, start, pts, arc_margin(vel, a, dt / substeps,
                                                                      margin)), axis=-1)
    return clear, pts[..., -1, :], vels[..., -1, :]


def arc_margin(vel: FloatArray, accel: FloatArray | float, chord_time: float,
               margin: float) -> float:
    """``max(margin, sagitta)`` (m) for chords of ``chord_time`` s of the given turns."""
    a = np.abs(np.asarray(accel, dtype=float))
    a_max = float(np.max(a)) if a.size else 0.0
    if a_max <= 0 or vel.size == 0:
        return margin
    speed = np.hypot(vel[..., 0], vel[..., 1])
    v_min = float(np.min(speed))
    if v_min <= 0:
        return margin
    s = float(np.max(chord_sagitta(v_min**2 / a_max, np.max(speed), chord_time)))
    return max(margin, s)


def can_avoid(
    zones: Zones,
    pos: FloatArray,
    vel: FloatArray,
    subset: FloatArray,
    n_steps: int,
    dt: float,
    margin: float,
    variant: Variant = "dfs",
    terminal: LoiterSet | None = None,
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
        Algorithm 5.1, its hard-left/hard-right variant, or no look-ahead.
    terminal : LoiterSet, optional
        The safe terminal set (:mod:`hmpc.control.terminal`): a continuation counts only if
        its last state has a loiter circle clear of every zone.  None: Algorithm 5.1 as
        written (any clear continuation of ``n_steps`` updates counts; "none" admits all).

    Returns
    -------
    (N,) bool array
        True where some sequence of ``n_steps`` subset controls stays clear (and, with a
        terminal set, ends in it).
    """
    n = len(pos)
    if n == 0 or zones.empty:
        return np.ones(n, dtype=bool)
    if variant == "none" or n_steps <= 0:
        if terminal is None:
            return np.ones(n, dtype=bool)
        return loiter_clear(zones, pos, vel, terminal, margin)
    speed = np.hypot(vel[:, 0], vel[:, 1])
    extra = 0.0 if terminal is None else loiter_reach(speed, terminal)
    reach = speed * dt * n_steps + margin + extra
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
            if terminal is not None:
                # The hard turn's own circle: the whole continuation lies on it, so the
                # shifted sequence (one more hard turn) is again a candidate next tick.
                same = LoiterSet(np.array([a]), terminal.chord_time)
                clear &= loiter_clear(zones, p, v, same, margin)
            ok[todo] |= clear
        return ok
    # Cheap proofs first: "straight for k updates, then the hardest turn" for every k, the
    # continuations a depth-first search usually finds first.  Proving a root this way is
    # a proof of existence like any other, so the answer is unchanged.
    for ks in ((0, n_steps), range(1, n_steps)):  # hard turn or straight first: cheapest
        ok[todo] = _straight_then_turn(zones, pos[todo], vel[todo], subset, n_steps, dt,
                                       margin, terminal, ks)
        todo = todo[~ok[todo]]
        if len(todo) == 0:
            return ok
    # Algorithm 5.1: level-by-level expansion of the depth-first search tree, clear nodes only.
    # A node farther from every zone than it can fly in the remaining steps (and its loiter
    # circle) proves its root, so that root's other nodes are dropped: the vectorized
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
        sp = np.hypot(v[:, 0], v[:, 1])
        extra = 0.0 if terminal is None else loiter_reach(sp, terminal)
        far = distance_to_zones(zones, p) > sp * dt * remaining + margin + extra
        ok[np.unique(root[far])] = True
        keep = ~ok[root]
        root, p, v = root[keep], p[keep], v[keep]
        if len(root) == 0:
            break
    if terminal is not None and len(root):
        root = root[loiter_clear(zones, p, v, terminal, margin)]
    ok[np.unique(root)] = True
    return ok


def _straight_then_turn(
    zones: Zones, pos: FloatArray, vel: FloatArray, subset: FloatArray, n_steps: int,
    dt: float, margin: float, terminal: LoiterSet | None, ks: Sequence[int],
) -> BoolArray:
    """Whether "0 for k updates, then +-a_max to the end" is clear for some k in ``ks`` (N,).

    Only sequences of the subset are tried (straight only if 0 is in it), so a True is a
    valid answer of Algorithm 5.1's search; a False proves nothing.
    """
    s = np.asarray(subset, dtype=float)
    a_max = float(np.max(np.abs(s)))
    turns = [a for a in (a_max, -a_max) if a != 0 and np.any(s == a)]
    if not np.any(s == 0):
        ks = [k for k in ks if k == 0]
    seqs = np.array([[0.0] * k + [a] * (n_steps - k) for k in ks for a in turns
                     if k < n_steps or a == turns[0]]).reshape(-1, n_steps)
    if len(seqs) == 0:
        return np.zeros(len(pos), dtype=bool)
    n, c = len(pos), len(seqs)
    p = np.repeat(pos, c, axis=0)
    v = np.repeat(vel, c, axis=0)
    acc = np.tile(seqs, (n, 1))  # (N C, n_steps)
    alive = np.arange(n * c)
    for level in range(n_steps):
        clear, p_new, v_new = arc_clear(zones, p[alive], v[alive], acc[alive, level], dt,
                                        margin)
        alive = alive[clear]
        p[alive], v[alive] = p_new[clear], v_new[clear]
        if len(alive) == 0:
            break
    if terminal is not None and len(alive):
        # The loiter in the direction of the final turn (if the sequence ends turning) is
        # the circle it is already on; any clear loiter circle is a valid terminal state.
        alive = alive[loiter_clear(zones, p[alive], v[alive], terminal, margin)]
    ok = np.zeros(n, dtype=bool)
    ok[np.unique(alive // c)] = True
    return ok
