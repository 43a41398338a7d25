"""numerics.planner_warm_start (hmpc.planning.warm_start): the invariants, on random fields
(hmpc.analysis.fields) and on thesis-5.5: no returned path cuts a zone, no pair without a
path where the planner from scratch finds one, and the default is the reference."""

from __future__ import annotations

import numpy as np
import pytest

import hmpc
from hmpc.analysis.fields import random_field
from hmpc.config.scenario import parse_scenario
from hmpc.core.geometry import contains, segments_intersect
from hmpc.planning.algorithms import HeuristicShortestPath, RolloutShortestPath
from hmpc.planning.params import PathParams
from hmpc.planning.planner import build_planner
from hmpc.planning.warm_start import WarmStartPaths, shift_path, straight_path
from hmpc.sim.assembly import assemble


def _clear(zones, path, margin=0.0):
    return not segments_intersect(zones, path[:-1], path[1:], margin).any()


def test_straight_and_shifted_paths():
    p = straight_path(np.array([0.0, 0.0]), np.array([5000.0, 0.0]), 2000.0)
    assert p.tolist() == [[0, 0], [2000, 0], [4000, 0], [5000, 0]]
    prev = np.array([[0.0, 0.0], [2000.0, 0.0], [2000.0, 2000.0], [4000.0, 2000.0]])
    s = shift_path(prev, np.array([1900.0, 100.0]), np.array([4100.0, 2000.0]), 500.0, 500.0)
    assert s is not None
    assert s.tolist() == [[1900, 100], [2000, 2000], [4100, 2000]]  # (2000, 0) < 500 m
    assert shift_path(prev, np.array([1000.0, 900.0]), prev[-1], 500.0, 500.0) is None


@pytest.mark.parametrize("seed", [0, 1, pytest.param(2, marks=pytest.mark.slow),
                                  pytest.param(3, marks=pytest.mark.slow)])
def test_random_field_invariants(seed):
    """Planner steps with UAVs moving along (and off) their paths and moving targets: every
    warm path clears the zones, and a pair has a path wherever the cold planner has one."""
    rng = np.random.default_rng([seed, 13])
    data = random_field(rng, n_uavs=3, n_emitters=2)
    scn = parse_scenario(data)
    zones = assemble(scn).zones
    params = PathParams(max_evaluations=20000)
    inner = (RolloutShortestPath(params) if seed % 2 else HeuristicShortestPath(params))
    warm = WarmStartPaths(inner, step=params.step, margin=0.0, target_tol=1000.0,
                          deviation_tol=1000.0, min_leg=1000.0)
    u = np.array([[x.x, x.y] for x in scn.uavs])
    t = np.array([[e.x, e.y] for e in scn.emitters])
    reused = 0
    for _ in range(5):
        before = warm.reused
        paths, lengths = warm.matrix(u, t, zones)
        reused += warm.reused - before
        _, ref = inner.matrix(u, t, zones)
        assert (np.isfinite(lengths) >= np.isfinite(ref)).all()
        for i in range(len(u)):
            for k in range(len(t)):
                p = paths[i][k]
                if p is None:
                    continue
                assert _clear(zones, p)
                assert np.array_equal(p[0], u[i]) and np.array_equal(p[-1], t[k])
        # Fly each UAV 3 km along its path to target 0, off it by up to 700 m.
        new_u = u.copy()
        for i in range(len(u)):
            p = paths[i][0]
            if p is not None and len(p) > 2:
                new_u[i] = p[2] + rng.uniform(-700, 700, 2) * 0.5
        ok = ~np.asarray(contains(zones, new_u, 1.0), dtype=bool)
        u = np.where(ok[:, None], new_u, u)
        new_t = t + rng.uniform(-400, 400, t.shape)
        t = np.where(np.asarray(contains(zones, new_t, 1.0), dtype=bool)[:, None], t, new_t)
    assert warm.reused + warm.computed == 5 * len(u) * len(t)


def test_default_is_reference():
    scn = hmpc.load_scenario("thesis-4.4.4")
    assert scn.numerics.planner_warm_start is False
    def cells(fn):
        return [c.cell_contents for c in fn.__closure__ or ()]
    assert not any(isinstance(c, WarmStartPaths) for c in cells(build_planner(scn.planner)))
    warm = build_planner(scn.planner.model_copy(update={"name": "rollout"}), warm_start=True)
    assert any(isinstance(c, WarmStartPaths) for c in cells(warm))


@pytest.mark.slow
def test_thesis_5_5_no_zone_cut():
    scn = hmpc.load_scenario("thesis-5.5").with_overrides(
        **{"planner.name": "rollout", "numerics.planner_warm_start": True,
           # 15 warm-started replans while the paths still go round the zones (the
           # targets are reached at about 18 min; the terminal phase replans straight lines)
           "duration_s": 900.0})
    res = hmpc.simulate(scn)
    zones = assemble(scn).zones
    for plan in res.plans:
        for p in plan.paths:
            if p is not None and len(p) > 1:
                assert _clear(zones, p)
        assert np.isfinite(plan.lengths).any(axis=0).all()
    assert res.summary()["nfz_intrusions"] == 0
