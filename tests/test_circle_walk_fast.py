"""The fast closed-form base policy (:func:`hmpc.planning.circle_walk.circle_walk`) gives
the reference's leaves bit for bit (``tests/reference/circle_walk.py``): on the
calls a thesis planner step makes and on random circle fields, with and without branch
labels and the variable last step.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import hmpc.planning.rollout_step as rollout_step
from hmpc.planning.circle_walk import Leaves, circle_walk
from hmpc.planning.params import PathParams
from hmpc.planning.planner import build_planner
from reference.backend import load_reference
from reference.circle_walk import circle_walk_reference


def _same(a: Leaves, b: Leaves) -> None:
    for name in ("pair", "length", "lab_n", "lab_bits"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert x.tobytes() == y.tobytes(), name


@pytest.mark.parametrize(("scenario", "variant"), [
    ("thesis-4.4.4", "best"),
    ("thesis-5.5", "best"),
    pytest.param("thesis-4.4.4", "all", marks=pytest.mark.slow),
    pytest.param("thesis-5.5", "all", marks=pytest.mark.slow),
])
def test_planner_calls_match_reference(monkeypatch, scenario, variant):
    calls = []

    def record(*args):
        calls.append(args)
        return circle_walk(*args)

    monkeypatch.setattr(rollout_step, "circle_walk", record)
    scn = load_reference(scenario)
    cfg = scn.with_overrides(**{"planner.name": "rollout",
                                "planner.rollout_variant": variant}).planner
    uavs = np.array([[u.x, u.y] for u in scn.uavs])
    targets = np.array([[e.x, e.y] for e in scn.emitters])
    build_planner(cfg)(0.0, uavs, targets, scn.zones())
    assert calls
    for args in calls[:: max(1, len(calls) // 12)]:
        _same(circle_walk(*args), circle_walk_reference(*args))


@pytest.mark.parametrize("variable_last_step", [False, True])
def test_random_fields_match_reference(variable_last_step):
    rng = np.random.default_rng(5)
    params = PathParams(variable_last_step=variable_last_step)
    for trial in range(10):
        n = int(rng.integers(0, 8))
        c = np.column_stack([rng.uniform(0, 4e4, n), rng.uniform(5e3, 35e3, n),
                             rng.uniform(1e3, 6e3, n)])
        s = np.column_stack([rng.uniform(0, 4e4, 40), rng.uniform(-5e3, 3e3, 40)])
        t = np.column_stack([rng.uniform(0, 4e4, 40), rng.uniform(38e3, 45e3, 40)])
        limit = (4 * np.hypot(*(t - s).T) / 2000).astype(np.int64) + 50
        p = params if trial % 3 else replace(params, max_branches=6, heading_step_deg=7.0)
        _same(circle_walk(s, t, c, p, limit), circle_walk_reference(s, t, c, p, limit))
        want_n = rng.integers(-1, 4, len(s))
        want_bits = rng.integers(0, 8, len(s))
        _same(circle_walk(s, t, c, p, limit, want_n, want_bits),
              circle_walk_reference(s, t, c, p, limit, want_n, want_bits))



@pytest.mark.slow
def test_ring_fields_match_reference():
    """Starts inside rings of circles, where a bypass finds every heading on its side
    blocked: the branch is dead (no leaf), as in the reference.  Before the fix the fast
    kernel kept the last blocked heading when the only change in a round was a jump past
    the last heading, and walked through a circle (3 such fields among these 620)."""
    rng = np.random.default_rng(0)
    dead_in_reference = 0
    for _ in range(620):
        n = int(rng.integers(2, 9))
        ring, ang = rng.uniform(1500, 5000), np.sort(rng.uniform(0, 2 * np.pi, n))
        c = np.column_stack([ring * np.cos(ang), ring * np.sin(ang),
                             rng.uniform(300, 2500, n)])
        s = rng.uniform(-300, 300, (1, 2))
        t = rng.uniform(-3e4, 3e4, (1, 2))
        p = PathParams(step=float(rng.choice([1000.0, 2000.0])),
                       heading_step_deg=float(rng.choice([5.0, 10.0, 30.0])))
        ref = circle_walk_reference(s, t, c, p, np.array([60]))
        _same(circle_walk(s, t, c, p, np.array([60])), ref)
        dead_in_reference += len(ref.length) == 0
    assert dead_in_reference >= 3
