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

from hmpc.control.terminal import LoiterSet, chord_sagitta, loiter_clear, loiter_reach
from hmpc.core.arrays import BoolArray, FloatArray, IntArray
from hmpc.core.geometry import Zones, distance_to_zones, segments_intersect
from hmpc.world.dynamics import coordinated_turn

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
        sagitta being the largest gap between an arc and its chord (0.62 m for 1 s at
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
    shared: bool = True,
    table: bool = False,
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
    shared : bool
        Evaluate the cheap "straight, then hardest turn" proofs as one prefix tree
        (:func:`_sequences_clear`: each shared prefix flown once, every level tested in one
        call; the same answer, bit for bit) instead of level by level per sequence.
    table : bool
        ``numerics.lookahead_table``: those proofs from a manoeuvre table flown once per
        speed in a canonical frame, rotated and translated to each state
        (:func:`_table_sequences_clear`); the search that follows is unchanged.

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
        _hard_turns(zones, pos, vel, subset, n_steps, dt, margin, terminal, ok, todo)
        return ok
    todo = _cheap_proofs(zones, pos, vel, subset, n_steps, dt, margin, terminal, shared, table,
                         ok, todo)
    if len(todo) == 0:
        return ok
    _search(zones, pos, vel, subset, n_steps, dt, margin, terminal, ok, todo)
    return ok


def _hard_turns(zones: Zones, pos: FloatArray, vel: FloatArray, subset: FloatArray,
                n_steps: int, dt: float, margin: float, terminal: LoiterSet | None,
                ok: BoolArray, todo: IntArray) -> None:
    """:func:`can_avoid`'s "hard-turns" variant: ``ok[todo]`` set where the hardest turn
    either way stays clear for ``n_steps`` updates (and, with a terminal set, on its own
    loiter circle).
    """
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


def _cheap_proofs(zones: Zones, pos: FloatArray, vel: FloatArray, subset: FloatArray,
                  n_steps: int, dt: float, margin: float, terminal: LoiterSet | None,
                  shared: bool, table: bool, ok: BoolArray, todo: IntArray) -> IntArray:
    """:func:`can_avoid`'s cheap proofs: ``ok[todo]`` set where "straight for k updates,
    then the hardest turn" stays clear for some k; returns the states still unproved.
    """
    # Cheap proofs first: "straight for k updates, then the hardest turn" for every k, the
    # continuations a depth-first search usually finds first.  Proving a root this way is
    # a proof of existence like any other, so the answer is unchanged.
    groups = ((0, n_steps), range(1, n_steps))  # hard turn or straight first: cheapest
    proved = None
    if table:
        seqs = np.concatenate([_turn_sequences(subset, n_steps, ks) for ks in groups])
        proved = _table_sequences_clear(zones, pos[todo], vel[todo], seqs, dt, margin,
                                        terminal)
    elif shared:
        seqs = np.concatenate([_turn_sequences(subset, n_steps, ks) for ks in groups])
        proved = _sequences_clear(zones, pos[todo], vel[todo], seqs, dt, margin, terminal)
    if proved is not None:
        ok[todo] = proved
        return todo[~proved]
    for ks in groups:
        ok[todo] = _straight_then_turn(zones, pos[todo], vel[todo], subset, n_steps, dt,
                                       margin, terminal, ks)
        todo = todo[~ok[todo]]
        if len(todo) == 0:
            return todo
    return todo


def _search(zones: Zones, pos: FloatArray, vel: FloatArray, subset: FloatArray,
            n_steps: int, dt: float, margin: float, terminal: LoiterSet | None,
            ok: BoolArray, todo: IntArray) -> None:
    """:func:`can_avoid`'s search (Algorithm 5.1) from the states ``todo`` left unproved:
    ``ok`` set at each root with a clear continuation (ending in the terminal set).
    """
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


def _straight_then_turn(
    zones: Zones, pos: FloatArray, vel: FloatArray, subset: FloatArray, n_steps: int,
    dt: float, margin: float, terminal: LoiterSet | None, ks: Sequence[int],
) -> BoolArray:
    """Whether "0 for k updates, then +-a_max to the end" is clear for some k in ``ks`` (N,).

    Only sequences of the subset are tried (straight only if 0 is in it), so a True is a
    valid answer of Algorithm 5.1's search; a False proves nothing.
    """
    seqs = _turn_sequences(subset, n_steps, ks)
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


def _turn_sequences(subset: FloatArray, n_steps: int, ks: Sequence[int]) -> FloatArray:
    """The (C, n_steps) sequences "0 for k updates, then +-a_max" of the subset, m/s^2."""
    s = np.asarray(subset, dtype=float)
    a_max = float(np.max(np.abs(s)))
    turns = [a for a in (a_max, -a_max) if a != 0 and np.any(s == a)]
    if not np.any(s == 0):
        ks = [k for k in ks if k == 0]
    return np.array([[0.0] * k + [a] * (n_steps - k) for k in ks for a in turns
                     if k < n_steps or a == turns[0]]).reshape(-1, n_steps)


def _prefix_tree(seqs: FloatArray) -> list[tuple[IntArray, IntArray, FloatArray]]:
    """Per level l: (node of each sequence (C,), parent node of each node, node controls).

    Sequences sharing their first l + 1 controls share the level-l node.  Cached by value.
    """
    key = (seqs.shape, seqs.tobytes())
    tree = _PREFIX_TREES.get(key)
    if tree is None:
        tree = _PREFIX_TREES[key] = _build_prefix_tree(seqs)
    return tree


_PREFIX_TREES: dict[tuple[tuple[int, ...], bytes], list[tuple[IntArray, IntArray, FloatArray]]]
_PREFIX_TREES = {}


def _build_prefix_tree(seqs: FloatArray) -> list[tuple[IntArray, IntArray, FloatArray]]:
    out = []
    prev: dict[tuple[float, ...], int] = {}
    for level in range(seqs.shape[1]):
        nodes: dict[tuple[float, ...], int] = {}
        of_seq = []
        for row in seqs:
            key = tuple(float(x) for x in row[: level + 1])
            of_seq.append(nodes.setdefault(key, len(nodes)))
        keys = list(nodes)
        parent = [prev[k[:-1]] if level else 0 for k in keys]
        out.append((np.array(of_seq, dtype=np.intp), np.array(parent, dtype=np.intp),
                    np.array([k[-1] for k in keys])))
        prev = nodes
    return out


def _sequences_clear(
    zones: Zones, pos: FloatArray, vel: FloatArray, seqs: FloatArray, dt: float,
    margin: float, terminal: LoiterSet | None, substeps: int = ARC_SUBSTEPS,
) -> BoolArray | None:
    """Whether some sequence of ``seqs`` (C, L) is clear from each state (N, 2) (and ends
    on a clear loiter circle): :func:`_straight_then_turn` over all its groups at once.

    Every (state, sequence prefix) arc is flown once, with the arithmetic of
    :func:`arc_clear`, and all arcs are tested in one :func:`segments_intersect` call.  The
    reference tests each level with ``arc_margin`` of the rows still alive; that is the
    plain ``margin`` for every batch when ``margin`` exceeds the largest sagitta of any
    arc here, the only case handled.  Otherwise None (the caller falls back).
    """
    n = len(pos)
    if len(seqs) == 0:
        return np.zeros(n, dtype=bool)
    tree = _prefix_tree(seqs)
    times = dt * np.arange(1, substeps + 1) / substeps
    p, v = pos[:, None, :], vel[:, None, :]
    starts, ends, speeds, states = [], [], [], []
    for _, parent, acc in tree:
        p0, v0 = p[:, parent], v[:, parent]  # (N, u, 2)
        pts, vels = coordinated_turn(p0[..., None, :], v0[..., None, :],
                                     np.broadcast_to(acc[:, None], p0.shape[:-1] + (1,)),
                                     times)  # (N, u, S, 2)
        starts.append(np.concatenate([p0[..., None, :], pts[..., :-1, :]], axis=-2))
        ends.append(pts)
        speeds.append(np.hypot(v0[..., 0], v0[..., 1]).ravel())
        p, v = pts[..., -1, :], vels[..., -1, :]
        states.append((p, v))
    a_max = float(np.max(np.abs(seqs)))
    if a_max > 0:
        sp = np.concatenate(speeds)
        v_min = float(np.min(sp))
        if v_min <= 0:
            return None
        sag = float(np.max(chord_sagitta(v_min**2 / a_max, np.max(sp), dt / substeps)))
        if not margin > sag * (1.0 + 1e-6):
            return None
    sizes = [e.shape[1] for e in ends]
    a_all = np.concatenate(starts, axis=1)
    b_all = np.concatenate(ends, axis=1)
    hit = np.any(segments_intersect(zones, a_all, b_all, margin), axis=-1)  # (N, nodes)
    clear = np.ones((n, len(seqs)), dtype=bool)
    off = 0
    for (of_seq, _, _), size in zip(tree, sizes, strict=True):
        clear &= ~hit[:, off + of_seq]
        off += size
    if terminal is not None:
        rows, cols = np.nonzero(clear)
        if len(rows):
            p_end, v_end = states[-1]
            node = tree[-1][0][cols]
            clear[rows, cols] = loiter_clear(zones, p_end[rows, node], v_end[rows, node],
                                             terminal, margin)
    return np.asarray(clear.any(axis=1))


#: Extra clearance (m) of the table proofs: far above the ~1e-11 m by which a rotated
#: table point and the reference's chained arcs differ, far below any margin.
TABLE_TOLERANCE_M = 1e-6
_Table = tuple[FloatArray, FloatArray, FloatArray, FloatArray]
_TABLES: dict[tuple[float, float, int, tuple[int, ...], bytes], _Table] = {}


def _manoeuvre_table(speed: float, seqs: FloatArray, dt: float, substeps: int) -> _Table:
    """The prefix tree of ``seqs`` flown from the origin at velocity ``(speed, 0)``.

    Returns chord starts and ends (nodes, S, 2) of every level's nodes (concatenated),
    and the end position and velocity (C, 2) of every sequence, m and m/s.  Cached.
    """
    key = (speed, dt, substeps, seqs.shape, seqs.tobytes())
    out = _TABLES.get(key)
    if out is None:
        tree = _prefix_tree(seqs)
        times = dt * np.arange(1, substeps + 1) / substeps
        p, v = np.zeros((1, 2)), np.array([[speed, 0.0]])
        starts, ends = [], []
        for _, parent, acc in tree:
            p0, v0 = p[parent], v[parent]
            pts, vels = coordinated_turn(p0[:, None, :], v0[:, None, :], acc[:, None], times)
            starts.append(np.concatenate([p0[:, None, :], pts[:, :-1, :]], axis=1))
            ends.append(pts)
            p, v = pts[:, -1, :], vels[:, -1, :]
        last = tree[-1][0]
        out = (np.concatenate(starts), np.concatenate(ends), p[last], v[last])
        _TABLES[key] = out
    return out


def _table_sequences_clear(
    zones: Zones, pos: FloatArray, vel: FloatArray, seqs: FloatArray, dt: float,
    margin: float, terminal: LoiterSet | None, substeps: int = ARC_SUBSTEPS,
) -> BoolArray:
    """:func:`_sequences_clear` from a rotated and translated :func:`_manoeuvre_table`.

    The table is flown at each state's speed (rounded to 1e-9 m/s; one table per distinct
    speed), so its points differ from the reference's chained arcs by rounding only
    (~1e-11 m over N_s updates).  The chords are tested with :func:`arc_margin` of these
    states (the margin, or the sagitta where larger) plus :data:`TABLE_TOLERANCE_M`, so a
    sequence proved here is clear in the reference's arithmetic too; a root not proved
    here goes on to the exact search.  The answer of
    :func:`can_avoid` is therefore the reference's unless an arc passes within
    :data:`TABLE_TOLERANCE_M` of the inflated zone.
    """
    n = len(pos)
    out = np.zeros(n, dtype=bool)
    if len(seqs) == 0 or n == 0:
        return out
    speed = np.hypot(vel[:, 0], vel[:, 1])
    key = np.round(speed, 9)
    for sp in np.unique(key):
        rows = np.flatnonzero(key == sp)
        if sp <= 0:
            continue
        m = arc_margin(vel[rows], seqs, dt / substeps, margin) + TABLE_TOLERANCE_M
        a_tab, b_tab, p_end, v_end = _manoeuvre_table(float(sp), seqs, dt, substeps)
        c = (vel[rows, 0] / speed[rows])[:, None, None]
        s = (vel[rows, 1] / speed[rows])[:, None, None]
        px, py = pos[rows, 0, None, None], pos[rows, 1, None, None]

        placed = [np.stack([px + c * t[..., 0] - s * t[..., 1],
                            py + s * t[..., 0] + c * t[..., 1]], axis=-1)
                  for t in (a_tab, b_tab)]
        hit = np.any(segments_intersect(zones, placed[0], placed[1], m), axis=-1)
        clear = np.ones((len(rows), len(seqs)), dtype=bool)
        off = 0
        for of_seq, parent, _ in _prefix_tree(seqs):
            clear &= ~hit[:, off + of_seq]
            off += len(parent)
        if terminal is not None:
            r, k = np.nonzero(clear)
            if len(r):
                cr, sr = c[r, 0, 0], s[r, 0, 0]
                pe = np.stack([pos[rows[r], 0] + cr * p_end[k, 0] - sr * p_end[k, 1],
                               pos[rows[r], 1] + sr * p_end[k, 0] + cr * p_end[k, 1]], -1)
                ve = np.stack([cr * v_end[k, 0] - sr * v_end[k, 1],
                               sr * v_end[k, 0] + cr * v_end[k, 1]], -1)
                clear[r, k] = loiter_clear(zones, pe, ve, terminal, m)
        out[rows] = clear.any(axis=1)
    return out
