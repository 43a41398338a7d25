"""``numerics.kernels = "numba"`` on fields with polygons: the compiled segment test
(:func:`hmpc.kernels.numba.segments.segments_intersect_numba`) against the numpy reference
:func:`hmpc.core.geometry.segments_intersect`, and Algorithm 4.1's lock-step walk
(:mod:`hmpc.planning.walk`) with it against the numpy walk.

Oracle.  The kernel makes the reference's arithmetic operation for operation (no rounding
choices), so its booleans must equal the reference's on every segment, degenerate ones
included (through vertices, along edges, ending on a boundary or on the margin ring, zero
length), and hand-made cases must give the answers the geometry dictates.  With the same
step tests, the walk makes the same decisions on the same coordinates: same leaves, labels,
order and lengths, bit for bit.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hmpc.config.scenario import Scenario
from hmpc.core.geometry import Zones, make_zones, segments_intersect
from hmpc.kernels.numba.segments import segments_intersect_numba  # noqa: E402
from hmpc.planning.heuristic import heuristic_search
from hmpc.planning.params import PathParams
from hmpc.planning.planner import build_planner
from polygon_fields import polygon_field


def _random_zones(rng: np.random.Generator) -> Zones:
    zones = []
    for z in range(int(rng.integers(1, 4))):
        circles = [(rng.uniform(0, 100), rng.uniform(0, 100), rng.uniform(2, 15))
                   for _ in range(int(rng.integers(0, 3)))]
        polys = []
        for _ in range(int(rng.integers(1, 3))):
            n = int(rng.integers(3, 9))
            ang = np.sort(rng.uniform(0, 2 * np.pi, n))
            rad = rng.uniform(5, 30, n)  # star-shaped about the centre: concave too
            v = rng.uniform(20, 80, 2) + np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])
            polys.append(np.round(v) if rng.random() < 0.5 else v)  # integers: exact collinearity
        zones.append((f"z{z}", circles, polys))
    return make_zones(zones)


def _segments(rng: np.random.Generator, zones: Zones, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Random segments, a quarter from a vertex, a quarter to one, a quarter along the line
    through two vertices (on an edge, through a vertex, beyond it), a few of zero length.
    """
    verts = np.concatenate(zones.polygons)
    a = rng.uniform(-10, 110, (n, 2))
    b = rng.uniform(-10, 110, (n, 2))
    m = n // 4
    a[:m] = verts[rng.integers(0, len(verts), m)]
    b[m:2 * m] = verts[rng.integers(0, len(verts), m)]
    i, j = rng.integers(0, len(verts), m), rng.integers(0, len(verts), m)
    a[2 * m:3 * m] = verts[i]
    along = rng.choice([0.5, 1.0, 2.0, -1.0], m)[:, None]
    b[2 * m:3 * m] = verts[i] + along * (verts[j] - verts[i])
    b[-5:] = a[-5:]
    if rng.random() < 0.5:
        a, b = np.round(a), np.round(b)
    return a, b


def test_random_fields_match_reference() -> None:
    rng = np.random.default_rng(23)
    n_hit = n_seg = n_margin_only = 0
    for _ in range(40):
        zones = _random_zones(rng)
        a, b = _segments(rng, zones, 400)
        for margin in (0.0, 1.0, 3.7):
            ref = segments_intersect(zones, a, b, margin)
            got = segments_intersect_numba(zones, a, b, margin)
            assert got.dtype == ref.dtype and got.shape == ref.shape
            assert np.array_equal(got, ref)
            n_hit += int(ref.sum())
            n_seg += len(ref)
        n_margin_only += int((segments_intersect(zones, a, b, 3.7)
                              & ~segments_intersect(zones, a, b, 0.0)).sum())
    assert 0.2 * n_seg < n_hit < 0.9 * n_seg  # both answers are common
    assert n_margin_only > 100  # the margin test decides many segments


def test_batches_of_one_match_the_batch() -> None:
    # the reference pads a call's vertex-cut segments to the call's largest cut count: the
    # kernel follows it in a batch, and one segment at a time gives the same answers here
    rng = np.random.default_rng(4)
    zones = _random_zones(rng)
    a, b = _segments(rng, zones, 200)
    batch = segments_intersect_numba(zones, a, b, 0.0)
    one = np.array([segments_intersect(zones, a[k], b[k], 0.0) for k in range(len(a))])
    assert np.array_equal(batch, segments_intersect(zones, a, b, 0.0))
    assert np.array_equal(batch, one)


def test_hand_made_cases() -> None:
    square = make_zones([("sq", [], [[(0, 0), (10, 0), (10, 10), (0, 10)]]),
                         ("c", [(30.0, 5.0, 2.0)], [])])
    cases = [  # (a, b, margin, entered)
        ((-5, -5), (15, 15), 0.0, True),  # the diagonal: in and out through two vertices
        ((-5, 5), (5, -5), 0.0, False),  # grazes vertex (0, 0)
        ((-5, 0), (15, 0), 0.0, False),  # along the bottom edge
        ((0, 0), (10, 0), 0.0, False),  # exactly the bottom edge
        ((5, -5), (5, 0), 0.0, False),  # ends on the boundary
        ((5, -5), (5, 0.5), 0.0, True),  # ends just inside
        ((2, 2), (2, 2), 0.0, True),  # zero length, inside
        ((20, 20), (20, 20), 0.0, False),  # zero length, outside
        ((5, -5), (5, -2), 2.0, False),  # ends on the margin ring (distance 2 = margin)
        ((5, -5), (5, -1.9), 2.0, True),  # ends inside it
        ((-3, 12), (13, 12), 2.0, False),  # parallel to the top edge at the margin
        ((-3, 11.5), (13, 11.5), 2.0, True),
        ((10.5, 12), (12, 10.5), 2.0, True),  # within 2 m of corner (10, 10)
        ((12, 12), (13, 11), 2.0, False),
        ((25, 5), (35, 5), 0.0, True),  # through the circle
        ((25, 7), (35, 7), 0.0, False),  # tangent to it
        ((25, 9), (35, 9), 2.0, False),  # tangent to it inflated by 2 m
    ]
    a = np.array([c[0] for c in cases], dtype=float)
    b = np.array([c[1] for c in cases], dtype=float)
    for margin in (0.0, 2.0):
        rows = [k for k, c in enumerate(cases) if c[2] == margin]
        want = np.array([cases[k][3] for k in rows])
        ref = segments_intersect(square, a[rows], b[rows], margin)
        got = segments_intersect_numba(square, a[rows], b[rows], margin)
        assert np.array_equal(ref, want)
        assert np.array_equal(got, want)
    grid = segments_intersect_numba(square, a[:6].reshape(2, 3, 2), b[0], 0.0)
    assert np.array_equal(grid, segments_intersect(square, a[:6].reshape(2, 3, 2), b[0]))


def _field(seed: int) -> tuple[Scenario, Zones, np.ndarray, np.ndarray]:
    """:func:`polygon_field` with its zones."""
    scn, uavs, ems = polygon_field(seed)
    return scn, scn.zones(), uavs, ems


@pytest.mark.parametrize("variable_last_step", [False, True])
def test_walk_matches_numpy_on_random_fields(variable_last_step: bool) -> None:
    n_leaves = 0
    for seed in (0, 1, 3, 6):
        _, zones, uavs, ems = _field(seed)
        rng = np.random.default_rng(seed)
        starts = np.concatenate([np.repeat(uavs, len(ems), axis=0),
                                 rng.uniform(0, 3e4, (6, 2))])
        targets = np.concatenate([np.tile(ems, (len(uavs), 1)), rng.uniform(0, 3e4, (6, 2))])
        params = PathParams(variable_last_step=variable_last_step,
                            margin=0.0 if seed % 2 else 150.0)
        if seed == 3:
            params = replace(params, heading_step_deg=7.0, max_branches=8)
        ref = heuristic_search(starts, targets, zones, params)
        got = heuristic_search(starts, targets, zones, replace(params, kernels="numba"))
        assert np.array_equal(got.pair, ref.pair)
        assert got.label == ref.label
        assert np.array_equal(got.length, ref.length)
        for leaf in range(len(ref.pair)):
            assert np.array_equal(got.path(leaf), ref.path(leaf))
        n_leaves += len(ref.pair)
    assert n_leaves > 150  # the fields branch: the comparison is not vacuous


def test_rollout_planner_matches_numpy_on_a_polygon_field() -> None:
    scn, zones, uavs, ems = _field(1)  # 2 polygons, 4 circles, 4 UAVs, 2 emitters
    cfg = scn.planner.model_copy(update={"name": "rollout", "time_budget_s": None,
                                         "rollout_max_evaluations": 400})
    plans = [build_planner(cfg, kernels=k)(0.0, uavs, ems, zones) for k in ("numpy", "numba")]
    ref, got = plans
    assert np.array_equal(got.assignment, ref.assignment)
    assert np.array_equal(got.lengths, ref.lengths)
    assert sum(p is not None for p in ref.paths) > 0
    for p, q in zip(got.paths, ref.paths, strict=True):
        assert (p is None and q is None) or np.array_equal(p, q)
