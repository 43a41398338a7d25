"""``numerics.kernels = "numba"``: the compiled circle walk
(:mod:`hmpc.kernels.numba.circle_walk`) against the numpy kernel, the option's wiring, and
its absence at the default.

Tolerance.  Both kernels make the same operations in the same order; only the C library's
``atan2``, ``hypot``, ``asin``, ``acos``, ``sin`` and ``cos`` (numba) may differ from numpy's
own in the last bit (0.5 to 1 ulp each).  A step end ``x + s cos(turn)`` then moves by at
most a few ulp of the coordinates; a leaf's length is a sum of at most ``max_steps`` terms
each of which carries such an error, so the relative difference is at most about
``n_steps * 4 eps`` (eps = 2.2e-16): for the at most ~150 steps of these fields, 1.3e-13.
We assert 1e-12 relative.  Decisions (blocked arcs, the first blocked step, the bound) can
flip only where a comparison is tied to within that rounding, which random real inputs do
not produce; so the labels, pairs and their order must be equal.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import hmpc
import hmpc.planning.rollout_step as rollout_step
from hmpc.core.schema import ScenarioError
from hmpc.kernels.numba.circle_walk import circle_walk_numba  # noqa: E402
from hmpc.planning.circle_walk import Leaves, circle_walk
from hmpc.planning.params import PathParams
from hmpc.planning.planner import build_planner
from hmpc.sim.assembly import assemble
from reference.backend import load_reference

REL_TOL = 1e-12
SRC = str(Path(__file__).resolve().parents[1] / "src")


def _close(a: Leaves, b: Leaves) -> None:
    for name in ("pair", "lab_n", "lab_bits"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert np.array_equal(x, y), name
    assert a.length.shape == b.length.shape
    assert np.all(np.abs(a.length - b.length) <= REL_TOL * np.maximum(a.length, 1.0))


def _field(rng: np.random.Generator, n_circles: int, n_pairs: int = 40
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    c = np.column_stack([rng.uniform(0, 4e4, n_circles), rng.uniform(5e3, 35e3, n_circles),
                         rng.uniform(1e3, 6e3, n_circles)])
    s = np.column_stack([rng.uniform(0, 4e4, n_pairs), rng.uniform(-5e3, 3e3, n_pairs)])
    t = np.column_stack([rng.uniform(0, 4e4, n_pairs), rng.uniform(38e3, 45e3, n_pairs)])
    limit = (4 * np.hypot(*(t - s).T) / 2000).astype(np.int64) + 50
    return s, t, c, limit


@pytest.mark.parametrize("variable_last_step", [False, True])
def test_random_fields_match_numpy(variable_last_step: bool) -> None:
    rng = np.random.default_rng(5)
    params = PathParams(variable_last_step=variable_last_step)
    n_leaves = 0
    for trial in range(12):
        s, t, c, limit = _field(rng, int(rng.integers(0, 10)))
        p = params if trial % 3 else replace(params, max_branches=6, heading_step_deg=7.0)
        ref = circle_walk(s, t, c, p, limit)
        _close(circle_walk_numba(s, t, c, p, limit), ref)
        want_n, want_bits = rng.integers(-1, 4, len(s)), rng.integers(0, 8, len(s))
        _close(circle_walk_numba(s, t, c, p, limit, want_n, want_bits),
               circle_walk(s, t, c, p, limit, want_n, want_bits))
        n_leaves += len(ref.pair)
    assert n_leaves > 100  # the fields branch: the comparison is not vacuous


def test_edge_cases_match_numpy() -> None:
    p = PathParams()
    rng = np.random.default_rng(11)
    s, t, c, limit = _field(rng, 5, 20)
    # no zones at all: every pair one straight leaf of its Euclidean length
    lv = circle_walk_numba(s, t, c[:0], p, limit)
    assert np.array_equal(lv.pair, np.arange(len(s)))
    assert np.allclose(lv.length, np.hypot(*(t - s).T), rtol=1e-15, atol=0)
    _close(lv, circle_walk(s, t, c[:0], p, limit))
    # no pairs
    _close(circle_walk_numba(s[:0], t[:0], c, p, limit[:0]),
           circle_walk(s[:0], t[:0], c, p, limit[:0]))
    # a start and a target inside a zone, a start on its target, a zero step budget,
    # a single branch allowed
    s2, t2 = s.copy(), t.copy()
    s2[0], t2[1], t2[2] = c[0, :2], c[1, :2], s2[2]
    lim2 = limit.copy()
    lim2[3] = 0
    for q in (p, replace(p, max_branches=1), replace(p, heading_step_deg=180.0)):
        ref = circle_walk(s2, t2, c, q, lim2)
        assert 0 not in ref.pair and 1 not in ref.pair
        _close(circle_walk_numba(s2, t2, c, q, lim2), ref)


def test_surrounded_start_gets_no_leaf() -> None:
    # a start in the gap of a ring of overlapping circles: every bypass heading is blocked
    ang = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    ring = np.column_stack([3000 * np.cos(ang), 3000 * np.sin(ang), np.full(12, 1500.0)])
    s, t = np.array([[0.0, 0.0]]), np.array([[0.0, 40000.0]])
    lim = np.array([100])
    ref = circle_walk(s, t, ring, PathParams(), lim)
    assert len(ref.pair) == 0
    _close(circle_walk_numba(s, t, ring, PathParams(), lim), ref)


def test_remainder_shortcut_is_numpys_bit_for_bit() -> None:
    # circle_walk_numba._rem skips fmod within one turn of 0: the same bits as np.remainder
    from hmpc.kernels.numba.circle_walk import _rem

    two_pi = 2 * np.pi
    rng = np.random.default_rng(3)
    edges = [0.0, -0.0, two_pi, -two_pi, np.nextafter(two_pi, 0), np.nextafter(-two_pi, 0),
             np.nextafter(two_pi, 7), np.nextafter(-two_pi, -7), 5e-324, -5e-324, -1e-17,
             np.pi, -np.pi, 3 * two_pi, np.inf, np.nan]
    vals = np.concatenate([rng.uniform(-3 * two_pi, 3 * two_pi, 3000), edges])
    got = np.array([_rem(float(v)) for v in vals])
    with np.errstate(invalid="ignore"):  # inf: NaN, as the kernel's general path gives
        ref = np.remainder(vals, two_pi)
    assert np.array_equal(got.view(np.int64)[~np.isnan(ref)], ref.view(np.int64)[~np.isnan(ref)])
    assert np.array_equal(np.isnan(got), np.isnan(ref))


def test_segment_kernel_matches_geometry_bit_for_bit() -> None:
    # hmpc.kernels.numba.segments against geometry.segments_intersect (both of its paths:
    # all circles at once below 4096 segment-circle pairs, one circle at a time above),
    # with segments grazing a circle at r + margin, zero-length ones and ones ending inside
    from hmpc.core.geometry import Zones, segments_intersect
    from hmpc.kernels.numba.segments import segments_hit_circles_numba

    rng = np.random.default_rng(17)
    for n_seg, n_c in ((40, 3), (300, 7), (2000, 5)):
        c = np.column_stack([rng.uniform(0, 2e4, n_c), rng.uniform(0, 2e4, n_c),
                             rng.uniform(5e2, 4e3, n_c)])
        zones = Zones(circles=c)
        a = rng.uniform(-2e3, 2.2e4, (n_seg, 2))
        b = a + rng.normal(0, 4e3, (n_seg, 2))
        b[:5] = a[:5]  # zero length
        a[5:10] = c[0, :2] + np.array([0.0, 1.0]) * (c[0, 2] + 100.0)  # tangent lines
        b[5:10] = a[5:10] + np.array([1.0, 0.0]) * rng.uniform(1e3, 5e3, (5, 1))
        for margin in (0.0, 100.0):
            ref = segments_intersect(zones, a, b, margin)
            got = segments_hit_circles_numba(zones, a, b, margin)
            assert got.dtype == ref.dtype and np.array_equal(got, ref)
            assert 0 < ref.sum() < n_seg  # both answers occur
        grid = segments_hit_circles_numba(zones, a[:12].reshape(3, 4, 2), b[:1], 100.0)
        assert np.array_equal(grid, segments_intersect(zones, a[:12].reshape(3, 4, 2),
                                                       b[:1], 100.0))


def test_planner_calls_match_numpy(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []

    def record(*args: object) -> Leaves:
        calls.append(args)
        return circle_walk(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(rollout_step, "circle_walk", record)
    scn = load_reference("thesis-5.5")
    cfg = scn.planner.model_copy(update={"name": "rollout"})
    uavs = np.array([[u.x, u.y] for u in scn.uavs])
    targets = np.array([[e.x, e.y] for e in scn.emitters])
    build_planner(cfg)(0.0, uavs, targets, scn.zones())
    assert len(calls) > 10
    for args in calls[:: max(1, len(calls) // 12)]:
        _close(circle_walk_numba(*args), circle_walk(*args))  # type: ignore[arg-type]


@pytest.mark.parametrize("name", ["thesis-4.4.4", "thesis-5.5"])
def test_planner_step_same_plan(name: str) -> None:
    scn = load_reference(name)
    # No wall-clock budget: a first compilation of the kernels (cold cache, busy machine)
    # must not cut the compiled step short; the evaluation budget keeps it bounded.
    cfg = scn.planner.model_copy(update={"name": "rollout", "time_budget_s": None})
    uavs = np.array([[u.x, u.y] for u in scn.uavs])
    targets = np.array([[e.x, e.y] for e in scn.emitters])
    ref = build_planner(cfg)(0.0, uavs, targets, scn.zones())
    new = build_planner(cfg, kernels="numba")(0.0, uavs, targets, scn.zones())
    assert np.array_equal(np.isfinite(ref.lengths), np.isfinite(new.lengths))
    fin = np.isfinite(ref.lengths)
    assert np.all(np.abs(new.lengths[fin] - ref.lengths[fin]) <= REL_TOL * ref.lengths[fin])
    for a, b in zip(ref.paths, new.paths, strict=True):
        assert (a is None) == (b is None)
        if a is not None and b is not None:
            assert a.shape == b.shape and np.allclose(a, b, rtol=0, atol=1e-6)


def test_option_parsed_wired_and_left_out_of_dumps() -> None:
    scn = load_reference("thesis-4.4.4")
    assert scn.numerics.parts.kernels == "numpy"
    assert "kernels" not in scn.model_dump(mode="json")["numerics"]
    on = scn.with_overrides(**{"numerics.kernels": "numba", "planner.name": "rollout"})
    assert on.model_dump(mode="json")["numerics"]["kernels"] == "numba"
    assert rollout_step.RolloutContext.of(scn.zones(), PathParams(kernels="numba")).walk \
        is circle_walk_numba
    assert rollout_step.RolloutContext.of(scn.zones(), PathParams()).walk is None
    with pytest.raises(ScenarioError, match="numerics.kernels"):
        scn.with_overrides(**{"numerics.kernels": "cuda"})
    with pytest.raises(ValueError, match="kernels"):
        PathParams(kernels="cuda")  # type: ignore[arg-type]
    assemble(on)


def test_missing_numba_names_the_field(monkeypatch: pytest.MonkeyPatch) -> None:
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "numba" else real(name, *a))
    scn = load_reference("thesis-4.4.4").with_overrides(**{"numerics.kernels": "numba"})
    with pytest.raises(ScenarioError,
                       match=r"numerics\.kernels: 'numba' needs numba.*pip install numba"):
        assemble(scn)
    compiled = load_reference("thesis-4.4.4").with_overrides(**{"numerics.backend": "compiled"})
    with pytest.raises(ScenarioError, match=r"numerics\.backend: 'compiled' needs numba"):
        assemble(compiled)
    assemble(compiled.with_overrides(**{"numerics.backend": "reference"}))  # needs no numba



@pytest.mark.slow
def test_closed_loop_thesis_5_5_rollout() -> None:
    base = load_reference("thesis-5.5").with_overrides(
        **{"planner.name": "rollout", "duration_s": 300.0})
    ref = hmpc.simulate(base)
    new = hmpc.simulate(base.with_overrides(**{"numerics.kernels": "numba"}))
    a, b = ref.summary(), new.summary()
    assert b["nfz_intrusions"] == 0
    # the same plans (lengths within rounding) over the first replans, so the same flight
    n = min(len(ref.plans), len(new.plans))
    assert n >= 3
    for pa, pb in zip(ref.plans[:n], new.plans[:n], strict=True):
        fin = np.isfinite(pa.lengths)
        assert np.array_equal(fin, np.isfinite(pb.lengths))
        assert np.all(np.abs(pb.lengths[fin] - pa.lengths[fin]) <= 1e-6 * pa.lengths[fin])
    n_a = len(ref.recording.detections["emitter"])
    n_b = len(new.recording.detections["emitter"])
    assert abs(n_a - n_b) <= max(2, 0.01 * n_a)
    for ua, ub in zip(a["uavs"], b["uavs"], strict=True):
        assert ub["path_length_m"] == pytest.approx(ua["path_length_m"], rel=1e-6)
