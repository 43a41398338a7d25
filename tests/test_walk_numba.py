"""``numerics.kernels = "numba"``: the compiled lock-step walk of Algorithm 4.1
(:mod:`hmpc.kernels.numba.walk`) against the numpy walk (:mod:`hmpc.planning.walk`).

Oracle.  The compiled rounds make the numpy rounds' arithmetic operation for operation, test
the same batches of steps with the same step test and add the path lengths with a
transcription of CPython's ``math.hypot`` (the numpy walk's ``Tree.add``), so the whole
output must be equal, bit for bit: the tree (vertices, parents, lengths, in the same order)
and the found branches (pair, leaf, label, in arrival order).  The cases make every branch
of the rounds run: polygons and circles, margins, the variable last step, the end-point
test, both caps reached, starts and targets inside zones, deadlines.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np
import pytest

from hmpc.analysis.fields import apply_overrides, valid_field
from hmpc.config.scenario import parse_scenario
from hmpc.core.geometry import Zones, contains
from hmpc.kernels.numba.scalar import _py_hypot  # noqa: E402
from hmpc.planning import clock as budget
from hmpc.planning.clock import budget_clock
from hmpc.planning.heuristic import heuristic_search
from hmpc.planning.params import PathParams
from hmpc.planning.planner import build_planner
from hmpc.planning.walk import Tree, walk
from polygon_fields import polygon_field
from reference.backend import load_reference


def _field(seed: int) -> tuple[Zones, np.ndarray, np.ndarray]:
    """:func:`polygon_field` with its zones."""
    scn, uavs, ems = polygon_field(seed)
    return scn.zones(), uavs, ems


def _pairs(seed: int, n_extra: int = 6) -> tuple[Zones, np.ndarray, np.ndarray]:
    """Every UAV-emitter pair of field ``seed`` and a few random pairs over it, m."""
    zones, uavs, ems = _field(seed)
    rng = np.random.default_rng(seed)
    starts = np.concatenate([np.repeat(uavs, len(ems), axis=0),
                             rng.uniform(0, 3e4, (n_extra, 2))])
    targets = np.concatenate([np.tile(ems, (len(uavs), 1)), rng.uniform(0, 3e4, (n_extra, 2))])
    return zones, starts, targets


def _same_walk(starts: np.ndarray, targets: np.ndarray, zones: Zones, params: PathParams,
               deadline: float | None = None) -> tuple[Tree, list]:
    """Both walks; asserts their trees and found lists are equal; the numpy one's."""
    _, _, ref, ref_found = walk(starts, targets, zones, params, deadline)
    _, _, got, got_found = walk(starts, targets, zones, replace(params, kernels="numba"),
                                deadline)
    assert got_found == ref_found
    assert got.parent == ref.parent
    assert got.length == ref.length  # bit for bit
    assert got.points is not None and np.array_equal(got.points, np.array(ref.xy).reshape(-1, 2))
    for _, leaf, _ in ref_found:
        assert np.array_equal(got.path(leaf), ref.path(leaf))
    return ref, ref_found


def test_py_hypot_is_cpythons() -> None:
    rng = np.random.default_rng(5)
    n = 20000
    x = rng.normal(size=n) * 10.0 ** rng.uniform(-300, 280, n)
    y = x * rng.normal(size=n) * 10.0 ** rng.integers(-20, 20, n)
    x[:2000] = np.round(rng.uniform(-1e5, 1e5, 2000))  # walk-like: metres, integer corners
    y[:2000] = np.round(rng.uniform(-1e5, 1e5, 2000))
    special = [0.0, -0.0, math.inf, -math.inf, math.nan, 3.0, 4.0, 1e300]
    pts = [*zip(x.tolist(), y.tolist(), strict=True),
           *((a, b) for a in special for b in special)]
    n_libm = 0
    for a, b in pts:
        want, got = math.hypot(a, b), _py_hypot(a, b)
        assert got == want or (math.isnan(want) and math.isnan(got)), (a, b)
        n_libm += float(np.hypot(a, b)) != want
    assert n_libm > 10  # the C library's hypot is not it: the transcription is needed


@pytest.mark.parametrize("variable_last_step", [False, True])
def test_random_fields(variable_last_step: bool) -> None:
    n_found = 0
    for seed in (0, 1, 2, 6):
        zones, starts, targets = _pairs(seed)
        params = PathParams(variable_last_step=variable_last_step,
                            margin=0.0 if seed % 2 else 150.0)
        if seed == 2:
            params = replace(params, heading_step_deg=7.0, step=700.0)
        n_found += len(_same_walk(starts, targets, zones, params)[1])
    assert n_found > 150  # the fields branch: the comparison is not vacuous


def test_endpoint_step_test() -> None:
    n_found = 0
    for seed in (0, 3):
        zones, starts, targets = _pairs(seed)
        params = PathParams(step_test="endpoint", margin=100.0 * seed)
        assert params.endpoint
        n_found += len(_same_walk(starts, targets, zones, params)[1])
    assert n_found > 40


def test_caps_reached() -> None:
    zones, starts, targets = _pairs(1, n_extra=10)
    free = _same_walk(starts, targets, zones, PathParams())[1]
    for cap in (dict(max_branches=4), dict(max_steps=12), dict(max_branches=2, max_steps=30)):
        capped = _same_walk(starts, targets, zones, PathParams(**cap))[1]
        assert len(capped) < len(free)  # the cap dropped branches
        per_pair = np.bincount([p for p, _, _ in capped], minlength=len(starts))
        assert per_pair.max() <= cap.get("max_branches", 64)  # a leaf per branch at most


def test_start_or_target_inside_a_zone() -> None:
    zones, starts, targets = _pairs(6)
    lo, hi = zones.polygons[0].min(axis=0), zones.polygons[0].max(axis=0)
    grid = np.random.default_rng(0).uniform(lo, hi, (200, 2))
    inner = grid[np.flatnonzero(contains(zones, grid))[0]]
    starts, targets = starts.copy(), targets.copy()
    starts[0] = inner
    targets[1] = inner
    _, found = _same_walk(starts, targets, zones, PathParams())
    pairs = {p for p, _, _ in found}
    assert 0 not in pairs and 1 not in pairs
    assert len(pairs) > 2


def test_deadlines(monkeypatch: pytest.MonkeyPatch) -> None:
    zones, starts, targets = _pairs(0)
    params = PathParams()
    # a deadline in the past: no round, only the starts
    tree, found = _same_walk(starts, targets, zones, params, deadline=budget_clock() - 1)
    assert found == [] and len(tree.parent) == len(starts)
    # a clock that ticks once per round: both stop after the same rounds
    full = _same_walk(starts, targets, zones, params)[1]
    monkeypatch.setattr(budget, "_compiling_s", 0.0)  # the budget's clock is perf_counter
    found = []
    for kernels in ("numpy", "numba"):
        clock = iter(range(10**6))
        monkeypatch.setattr(time, "perf_counter", lambda c=clock: float(next(c)))
        found.append(walk(starts, targets, zones, replace(params, kernels=kernels),
                          deadline=6.5)[3])  # 7 rounds: checks at 0, ..., 6 pass
    assert found[1] == found[0]
    assert 0 < len(found[0]) < len(full)


def test_thesis_4_6_1_planner_step() -> None:
    scn = load_reference("thesis-4.6.1")
    uavs = np.array([[u.x, u.y] for u in scn.uavs])
    ems = np.array([[e.x, e.y] for e in scn.emitters])
    ref, got = (build_planner(scn.planner, kernels=k)(0.0, uavs, ems, scn.zones())
                for k in ("numpy", "numba"))
    assert np.array_equal(got.assignment, ref.assignment)
    assert np.array_equal(got.lengths, ref.lengths)
    assert sum(p is not None for p in ref.paths) == len(uavs)
    for p, q in zip(got.paths, ref.paths, strict=True):
        assert np.array_equal(p, q)


def _field_64_pairs(n_uavs: int) -> tuple[Zones, np.ndarray, np.ndarray, PathParams]:
    """The 64-UAV, 32-emitter field of benchmarks/bench_targets.py (``field_64``): the
    first ``n_uavs`` UAVs to every emitter, and its planner's step and heading step.
    """
    ov = {"dynamics.model": "fixed-wing", "controller.name": "myopic"}
    field, _ = valid_field(64, [ov], n_uavs=64, n_emitters=32, n_zones=3, notch=False,
                           size_m=80000.0, duration_s=600.0, name="field-64-fixed-wing")
    scn = parse_scenario(apply_overrides(field, ov | {"seed": 64}))
    uavs = np.array([[u.x, u.y] for u in scn.uavs])[:n_uavs]
    ems = np.array([[e.x, e.y] for e in scn.emitters])
    params = PathParams(step=scn.planner.step_m, heading_step_deg=scn.planner.heading_step_deg)
    return scn.zones(), np.repeat(uavs, len(ems), axis=0), np.tile(ems, (len(uavs), 1)), params


def _same_search(zones: Zones, starts: np.ndarray, targets: np.ndarray,
                 params: PathParams) -> int:
    ref = heuristic_search(starts, targets, zones, params)
    got = heuristic_search(starts, targets, zones, replace(params, kernels="numba"))
    assert np.array_equal(got.pair, ref.pair)
    assert np.array_equal(got.length, ref.length)
    assert got.label == ref.label
    for leaf in range(0, len(ref.pair), 7):
        assert np.array_equal(got.path(leaf), ref.path(leaf))
    return len(ref.pair)


def test_field_64_heuristic_search_some_uavs() -> None:
    zones, starts, targets, params = _field_64_pairs(6)
    assert zones.polygons
    assert _same_search(zones, starts, targets, params) > 100


@pytest.mark.slow
def test_field_64_heuristic_search() -> None:
    zones, starts, targets, params = _field_64_pairs(64)
    assert len(starts) == 2048
    assert _same_search(zones, starts, targets, params) > 5000
