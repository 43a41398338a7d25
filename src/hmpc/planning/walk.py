"""The lock-step walk of Algorithm 4.1 (heuristic shortest path, thesis section 4.4.2).

:mod:`hmpc.planning.heuristic` describes the algorithm and gives its public functions; this
module runs it, all start-target pairs of a call together.

Implementation.  The recursion is unrolled into a front of live branches that advance in lock
step: each round costs one vectorized geometric test over every branch's candidate steps
(the thesis reports that the cost of the algorithm is O(N_S 2^N_NFZ) for N_S steps and
N_NFZ zones met; here the number of rounds is about N_S).  Vertices live in a tree of
parent pointers (:class:`Tree`), so branching copies nothing.  A straight run tests at most
``_STRAIGHT_CHUNK`` steps per round, plus the whole line to the target (a clear line has
clear steps).  A bypass step first tests the headings up to a little beyond the one the
branch used last, and the remaining headings only when none of those is clear; the result
is the same as testing all headings at once.

Termination.  A branch that takes more than ``max_steps`` steps is dropped (it is circling,
e.g. in a deep concavity), and once ``max_branches`` branches have been created for a pair,
a branch that would branch again is dropped.  A pair whose start or target is inside a zone
has no path and is rejected at once.  With a ``deadline`` (a
:func:`~hmpc.planning.clock.budget_clock` value, s; not in the thesis) the walk stops at
the first round that starts after it, and what was found by then is returned (possibly
nothing for some pairs).  With ``max_work`` (walk work units, :func:`work_per_vertex`; not
in the thesis) no round starts once the tree's vertices times the zones' pieces reach it:
the same stop on any machine, since the numpy and the compiled walks build the same tree.
:attr:`Tree.stopped` says which of the two stopped a walk ("work" is checked first).

Under ``PathParams.kernels = "numba"`` the rounds run compiled
(:mod:`hmpc.kernels.numba.walk`: the same batches of step tests, the same tree and found
branches, bit for bit).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.arrays import BoolArray, FloatArray, IntArray
from hmpc.core.backend import compiled
from hmpc.core.geometry import Zones, contains, segments_intersect
from hmpc.planning.clock import budget_clock
from hmpc.planning.obstacles import Obstacles
from hmpc.planning.params import PathParams, check_pairs

#: The segment test's signature (:func:`hmpc.core.geometry.segments_intersect`).
SegmentsFn = Callable[[Zones, FloatArray, FloatArray, float], BoolArray]

_STRAIGHT = 0
_ANTICLOCKWISE = 1
_CLOCKWISE = -1
# Straight steps tested per round.
_STRAIGHT_CHUNK = 8
# Headings tested beyond the one used last before falling back to all of them.
_WINDOW_SLACK = 4
#: Variable last step: it ends this far (m) before the zone it would otherwise enter.
LAST_STEP_BACKOFF_M = 1e-3


def work_per_vertex(zones: Zones) -> int:
    """Walk work units (not in the thesis) per vertex of Algorithm 4.1's walk: the zones'
    pieces, each circle and each polygon edge (at least 1).

    A vertex is one step of one branch; each round tests its branches' candidate steps
    against every piece, so vertices times pieces tracks the walk's time: 0.07-0.35 us a
    unit compiled (``kernels = "numba"``) and 0.7-2.6 us in numpy (CPU time over the fields
    of ``benchmarks/planner_fields.py`` on the 2-core development machine), where a vertex
    alone costs 1.2-8.2 us compiled and a rollout evaluation 0.005-7.5 ms.
    """
    return max(1, len(zones.circles) + sum(len(p) for p in zones.polygons))


@dataclass(frozen=True)
class _Setup:
    """Parameters shared by every branch of one call."""

    zones: Zones
    targets: FloatArray
    step: float
    margin: float
    max_steps: list[int]
    max_branches: int
    cos_k: FloatArray
    sin_k: FloatArray
    obstacles: Obstacles | None = None
    endpoint: bool = False
    segments: SegmentsFn = segments_intersect

    @property
    def chunk(self) -> int:
        """Straight steps tested per round (all of them when testing end points)."""
        return 1 << 30 if self.endpoint else _STRAIGHT_CHUNK

    def hits(self, a: FloatArray, b: FloatArray) -> BoolArray:
        """Whether each step ``a``-``b`` is "in obstacle"."""
        if self.endpoint:
            return np.asarray(contains(self.zones, b, self.margin))
        return self.segments(self.zones, a, b, self.margin)

    @property
    def n_head(self) -> int:
        return len(self.cos_k)


class _Branch:
    """One live branch: its last vertex in the tree, position (m), mode, steps, window."""

    __slots__ = ("label", "mode", "n_steps", "node", "pair", "window", "x", "y")

    def __init__(
        self,
        pair: int,
        x: float,
        y: float,
        node: int,
        mode: int,
        n_steps: int,
        window: int,
        label: tuple[int, ...] = (),
    ) -> None:
        self.pair, self.x, self.y, self.node = pair, x, y, node
        self.mode, self.n_steps, self.window = mode, n_steps, window
        self.label = label

    def fork(self, mode: int, window: int) -> _Branch:
        return _Branch(
            self.pair, self.x, self.y, self.node, mode, self.n_steps, window, (*self.label, mode)
        )


class Tree:
    """Vertices of all branches with the index of the previous vertex, so forks copy nothing.

    ``length[v]`` is the length (m) of the path from its start to vertex ``v``.  A tree made
    by :meth:`from_arrays` (the compiled walk's) keeps its vertices as the (N, 2) array
    ``points`` instead of the list ``xy`` and is not added to.  ``stopped`` is what stopped
    the walk that built it before its front was empty: "work" (``max_work``), "clock" (the
    deadline) or None (it ran to the end).
    """

    def __init__(self) -> None:
        self.xy: list[tuple[float, float]] = []
        self.parent: list[int] = []
        self.length: list[float] = []
        self.points: FloatArray | None = None
        self.stopped: str | None = None

    def __len__(self) -> int:
        """Number of vertices."""
        return len(self.parent)

    @classmethod
    def from_arrays(cls, points: FloatArray, parent: list[int], length: list[float]) -> Tree:
        """A finished tree of vertices ``points`` (N, 2), m, their previous vertices and
        path lengths (m).
        """
        tree = cls()
        tree.points, tree.parent, tree.length = points, parent, length
        return tree

    def add(self, x: float, y: float, parent: int) -> int:
        """Add vertex ``(x, y)`` (m) after vertex ``parent`` (-1: a start); its index."""
        if parent >= 0:
            px, py = self.xy[parent]
            self.length.append(self.length[parent] + math.hypot(x - px, y - py))
        else:
            self.length.append(0.0)
        self.xy.append((x, y))
        self.parent.append(parent)
        return len(self.parent) - 1

    def path(self, leaf: int) -> FloatArray:
        """The path (K, 2) from a start to ``leaf``."""
        chain = []
        node = leaf
        while node >= 0:
            chain.append(node)
            node = self.parent[node]
        if self.points is not None:
            return self.points[chain[::-1]]
        return np.array([self.xy[v] for v in reversed(chain)], dtype=float)


#: A branch that reached its target: (pair index, leaf vertex, branch label).
Found = tuple[int, int, tuple[int, ...]]


def _unit_toward(p: FloatArray, t: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Unit vectors from ``p`` toward ``t`` (B, 2) (zero where they coincide) and distances (B,)."""
    delta = t - p
    dist = np.hypot(delta[:, 0], delta[:, 1])
    return delta / np.where(dist > 0, dist, 1.0)[:, None], dist


def _straight_ends(p: FloatArray, t: FloatArray, step: float) -> tuple[FloatArray, IntArray]:
    """Ends of the straight steps from ``p`` to ``t`` (B, n_max, 2) and their number n (B,).

    Row b has ``n[b]`` steps of length ``step`` but the last, which ends on the target.
    """
    unit, dist = _unit_toward(p, t)
    n = np.maximum(1, np.ceil(dist / step).astype(np.int64))
    along = np.minimum(np.arange(1, int(n.max()) + 1) * step, dist[:, None])
    ends = p[:, None, :] + along[..., None] * unit[:, None, :]
    ends[np.arange(len(n)), n - 1] = t
    return ends, n


def _heading_ends(
    p: FloatArray, t: FloatArray, mode: FloatArray, s: _Setup
) -> tuple[FloatArray, FloatArray]:
    """Ends of every candidate bypass step (B, H, 2) and distances to target (B,), m.

    Heading k is ``k * heading_step`` from the direction of the target on the side given by
    ``mode`` (+1 anticlockwise, -1 clockwise); k = 0 is the straight step, shortened to land
    on the target when it is within one step.
    """
    unit, dist = _unit_toward(p, t)
    sin = mode[:, None] * s.sin_k
    ux, uy = unit[:, 0, None], unit[:, 1, None]
    length = np.full(sin.shape, s.step)
    length[:, 0] = np.minimum(s.step, dist)
    dx = (ux * s.cos_k - uy * sin) * length
    dy = (ux * sin + uy * s.cos_k) * length
    return p[:, None, :] + np.stack([dx, dy], axis=-1), dist


def _first_true(a: BoolArray) -> IntArray:
    """Index of the first True per row of ``a`` (B, H), -1 where none."""
    return np.where(a.any(axis=1), np.argmax(a, axis=1), -1)


@dataclass
class _Round:
    """The segments tested in one round, as lists of (n_i, 2) start and end parts, m."""

    a: list[FloatArray] = field(default_factory=list)
    b: list[FloatArray] = field(default_factory=list)

    def add(self, a: FloatArray, b: FloatArray) -> None:
        self.a.append(a)
        self.b.append(b)

    def test(self, s: _Setup) -> BoolArray:
        return s.hits(np.concatenate(self.a), np.concatenate(self.b))


def _straight(
    branches: list[_Branch],
    hit: list[bool],
    ends: FloatArray,
    n: list[int],
    s: _Setup,
    tree: Tree,
    n_created: list[int],
    found: list[Found],
) -> list[_Branch]:
    """StraightToTarget for each branch from its tested steps (``hit``: steps, then lines).

    A branch reaches the target, goes on next round (first ``_STRAIGHT_CHUNK`` steps clear,
    line blocked further on) or branches in two at the start of its first blocked step.
    """
    out: list[_Branch] = []
    i = 0
    lines = hit[sum(min(k, s.chunk) for k in n) :]
    outcome: list[tuple[bool, bool, int]] = []
    for j in range(len(branches)):
        m = min(n[j], s.chunk)
        steps = hit[i : i + m]
        i += m
        blocked = True in steps
        reached = not blocked and (m == n[j] or not lines[j])
        outcome.append((blocked, reached, steps.index(True) if blocked else n[j] if reached else m))
    partial = _partial_steps(branches, outcome, ends, s)
    for j, b in enumerate(branches):
        blocked, reached, n_free = outcome[j]
        for x, y in ends[j, :n_free].tolist():
            b.node = tree.add(x, y, b.node)
            b.x, b.y = x, y
        b.n_steps += n_free
        if reached:
            found.append((b.pair, b.node, b.label))
        elif not blocked:
            out.append(b)
        elif b.n_steps <= s.max_steps[b.pair] and n_created[b.pair] + 2 <= s.max_branches:
            if j in partial:
                b.x, b.y = partial[j]
                b.node = tree.add(b.x, b.y, b.node)
                b.n_steps += 1
            n_created[b.pair] += 2
            w0 = s.n_head // 4 + 1
            out += [b.fork(_ANTICLOCKWISE, w0), b.fork(_CLOCKWISE, w0)]
    return out


def _partial_steps(
    branches: list[_Branch], outcome: list[tuple[bool, bool, int]], ends: FloatArray, s: _Setup
) -> dict[int, tuple[float, float]]:
    """Variable last step: for each blocked straight run, the end of a step straight on that
    stops :data:`LAST_STEP_BACKOFF_M` short of the zone (omitted when shorter than that).
    """
    if s.obstacles is None:
        return {}
    rows = [j for j, (blocked, _, _) in enumerate(outcome) if blocked]
    if not rows:
        return {}
    k = np.array([outcome[j][2] for j in rows])
    r = np.array(rows)
    own = np.array([(branches[j].x, branches[j].y) for j in rows])
    a = np.where((k > 0)[:, None], ends[r, np.maximum(k - 1, 0)], own)
    b = ends[r, k]
    t = s.obstacles.first_entry(a, b)
    length = np.hypot(*(b - a).T)
    go = np.isfinite(t) & (t * length > 2 * LAST_STEP_BACKOFF_M)
    u = (b - a) / np.maximum(length, 1e-300)[:, None]
    p = a + (t * length - LAST_STEP_BACKOFF_M)[:, None] * u
    return {j: (float(p[q, 0]), float(p[q, 1])) for q, j in enumerate(rows) if go[q]}


def _round(
    front: list[_Branch],
    s: _Setup,
    tree: Tree,
    n_created: list[int],
    found: list[Found],
) -> list[_Branch]:
    """Advance every live branch by one StraightToTarget run or one bypass step.

    The straight runs (their first ``_STRAIGHT_CHUNK`` steps and the line to the target) and
    the bypass headings in each bypassing branch's window share one
    :func:`segments_intersect` call; a second call tests the remaining headings of the
    bypassing branches with no clear heading in their window.
    """
    straight = [b for b in front if b.mode == _STRAIGHT]
    bypass = [b for b in front if b.mode != _STRAIGHT]
    r = _Round()
    if straight:
        p = np.array([(b.x, b.y) for b in straight])
        t = s.targets[[b.pair for b in straight]]
        ends, n = _straight_ends(p, t, s.step)
        cols = np.arange(min(ends.shape[1], s.chunk))
        tested = cols < np.minimum(n, s.chunk)[:, None]
        prev = np.concatenate([p[:, None, :], ends[:, : len(cols) - 1]], axis=1)
        r.add(prev[tested], ends[:, : len(cols)][tested])
        r.add(p, t)
    if bypass:
        pb = np.array([(b.x, b.y) for b in bypass])
        tb = s.targets[[b.pair for b in bypass]]
        win = np.array([b.window for b in bypass])
        heads, dist = _heading_ends(pb, tb, np.array([float(b.mode) for b in bypass]), s)
        in_win = np.arange(s.n_head) < win[:, None]
        r.add(np.repeat(pb, win, axis=0), heads[in_win])
    hit = r.test(s)
    out: list[_Branch] = []
    n_straight = 0
    if straight:
        n_straight = len(r.a[0]) + len(straight)
        out += _straight(
            straight, hit[:n_straight].tolist(), ends, n.tolist(), s, tree, n_created, found
        )
    if not bypass:
        return out

    # BypassAnticlockwise / BypassClockwise: the smallest clear heading; k = 0 goes straight.
    free = np.zeros(in_win.shape, dtype=bool)
    free[in_win] = ~hit[n_straight:]
    k = _first_true(free)
    rest = np.flatnonzero((k < 0) & (win < s.n_head))
    if len(rest):
        out_win = ~in_win[rest]
        a = np.repeat(pb[rest], s.n_head - win[rest], axis=0)
        free_rest = np.zeros(out_win.shape, dtype=bool)
        free_rest[out_win] = ~s.hits(a, heads[rest][out_win])
        k[rest] = _first_true(free_rest)
    end = heads[np.arange(len(k)), k].tolist()
    for b, kb, (x, y), d in zip(bypass, k.tolist(), end, dist.tolist(), strict=True):
        if kb < 0:
            continue
        b.n_steps += 1
        if kb == 0 and d <= s.step:
            x, y = s.targets[b.pair].tolist()
            found.append((b.pair, tree.add(x, y, b.node), b.label))
            continue
        b.node = tree.add(x, y, b.node)
        b.x, b.y = x, y
        if kb == 0:
            b.mode = _STRAIGHT
        else:
            b.window = min(s.n_head, kb + 1 + _WINDOW_SLACK)
        if b.n_steps <= s.max_steps[b.pair]:
            out.append(b)
    return out


def segment_test(kernels: str) -> SegmentsFn:
    """The step test of ``PathParams.kernels``: :func:`hmpc.core.geometry.segments_intersect`
    (numpy) or :func:`hmpc.kernels.numba.segments.segments_intersect_numba` (the same
    booleans, compiled; numba is imported only here).
    """
    if kernels == "numba":
        fn: SegmentsFn = compiled("segments_intersect_numba")
        return fn
    return segments_intersect


def walk(
    starts: ArrayLike,
    targets: ArrayLike,
    zones: Zones,
    params: PathParams,
    deadline: float | None = None,
    max_work: int | None = None,
) -> tuple[FloatArray, FloatArray, Tree, list[Found]]:
    """Run Algorithm 4.1 on all pairs in lock step.

    Parameters
    ----------
    starts, targets : (P, 2) float arrays, m
        Pair ``p`` goes from ``starts[p]`` to ``targets[p]``.
    zones : Zones
        No-fly zones.
    params : PathParams
        Step, heading increment, margin, step test, variable last step, caps and kernels
        (``"numba"``: the rounds run compiled, :func:`hmpc.kernels.numba.walk.walk_numba`,
        and the steps are tested by :func:`segment_test`'s compiled test).
    deadline : float, optional
        :func:`~hmpc.planning.clock.budget_clock` value (s): no round starts after it.
    max_work : int, optional
        Walk work units (:func:`work_per_vertex` per vertex, the starts included): no round
        starts once the tree's vertices times the pieces reach it (deterministic).

    Returns
    -------
    starts, targets : (P, 2) float arrays, m
    tree : Tree
        Every vertex of every branch; ``tree.stopped`` says whether a budget stopped it.
    found : list of (pair, leaf vertex, branch label)
        The branches that reached their target, in the order they arrived.
    """
    p0, t = check_pairs(starts, targets)
    step, margin = params.step, params.margin
    n_head = params.n_headings
    angles = np.deg2rad(np.arange(n_head) * params.heading_step_deg)
    cos_k, sin_k = np.cos(angles), np.sin(angles)
    cos_k[0], sin_k[0] = 1.0, 0.0
    if params.max_steps is None:
        limit = ((4 * np.hypot(*(t - p0).T) / step).astype(np.int64) + 50).tolist()
    else:
        limit = [params.max_steps] * len(t)
    obstacles = Obstacles.from_zones(zones, margin) if params.variable_last_step else None
    s = _Setup(
        zones, t, step, margin, limit, params.max_branches, cos_k, sin_k, obstacles,
        params.endpoint, segment_test(params.kernels),
    )

    inside = np.asarray(contains(zones, np.stack([p0, t]), margin).any(axis=0)).tolist()
    # no round starts with max_vertices vertices: vertices * pieces >= max_work
    max_vertices = None if max_work is None else -(-max_work // work_per_vertex(zones))
    if params.kernels == "numba":
        compiled_tree: Tree
        compiled_found: list[Found]
        compiled_tree, compiled_found = compiled("walk_numba")(p0, inside, s, deadline,
                                                               max_vertices)
        return p0, t, compiled_tree, compiled_found
    tree = Tree()
    front = [
        _Branch(i, x, y, tree.add(x, y, -1), _STRAIGHT, 0, 1)
        for i, (x, y) in enumerate(p0.tolist())
        if not inside[i]
    ]
    n_created = [1] * len(p0)
    found: list[Found] = []
    while front:
        if max_vertices is not None and len(tree) >= max_vertices:
            tree.stopped = "work"
            break
        if deadline is not None and budget_clock() > deadline:
            tree.stopped = "clock"
            break
        front = _round(front, s, tree, n_created, found)
    return p0, t, tree, found

