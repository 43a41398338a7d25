"""Property: over random no-fly-zone fields no UAV enters a zone (issue 9).

Fields come from :func:`hmpc.analysis.fields.valid_field` (the generator of
``benchmarks/safety.py``, kept small here: 2 UAVs, 1 emitter, 1 zone, 200 s); intrusions are
recomputed with the shapely oracle along every segment between recorded samples.  Each
dynamics/controller pair flies one drawn field and one notch case (two overlapping circles,
UAV 1 started in the mouth of a notch heading into it).  The benchmark covers the planners
and the numbers.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from hmpc.analysis.fields import (
    apply_overrides,
    clearance,
    random_field,
    segment_intrusions,
    valid_field,
)
from hmpc.config.scenario import parse_scenario
from hmpc.sim.simulation import simulate

SMALL = {"n_uavs": 2, "n_emitters": 1, "n_zones": 1, "duration_s": 200.0}


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["hierarchical", "myopic"])
@pytest.mark.parametrize("dynamics", ["idealized", "fixed-wing"])
@settings(max_examples=1, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), notch=st.booleans())
@example(seed=6, notch=True)  # HEAD before issue 9: the myopic fixed-wing UAV crosses
def test_no_intrusion_over_random_fields(
    dynamics: str, controller: str, seed: int, notch: bool
) -> None:
    ov = {"dynamics.model": dynamics, "controller.name": controller}
    data, _ = valid_field(seed, [ov], notch=notch, **SMALL)
    res = simulate(parse_scenario(apply_overrides(data, ov | {"seed": seed})))
    hits = segment_intrusions(data["no_fly_zones"], res.recording.uavs)
    assert hits == [], f"seed {seed} notch {notch} {dynamics} {controller}: {hits[:3]}"


def test_field_generator_is_seeded_and_starts_clear() -> None:
    a = random_field(np.random.default_rng([3, 0]), notch=True)
    assert a == random_field(np.random.default_rng([3, 0]), notch=True)
    assert len(a["no_fly_zones"][0]["circles"]) == 2
    for seed in range(30):
        d = random_field(np.random.default_rng(seed))
        assert 2 <= len(d["uavs"]) <= 6 and 1 <= len(d["emitters"]) <= 3
        assert 1 <= len(d["no_fly_zones"]) <= 3
        parse_scenario(d)  # polygons are simple
        for u in d["uavs"]:
            assert clearance(d["no_fly_zones"], np.array([u["x"], u["y"]])) >= 500.0


def test_oracle_finds_segments_crossing_circles_and_polygons() -> None:
    """Samples outside, the straight flight between them through a zone: found, with depth;
    grazing a boundary and flying beside a zone: not."""
    zones = [{"name": "C", "circles": [{"x": 0.0, "y": 0.0, "radius": 1000.0}], "polygons": []},
             {"name": "U", "circles": [], "polygons": [
                 [[5000, 0], [9000, 0], [9000, 4000], [8000, 4000], [8000, 1000], [6000, 1000],
                  [6000, 4000], [5000, 4000]]]}]
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    # UAV 1: straight through C (depth 1000 - 400), then beside it (tangent at y = 1000).
    # UAV 2: across the U's open pocket (free), then across its arm (depth 500).
    x1, y1 = [-2000, 2000, 2000, -2000, -2000, -2000], [-400, -400, 1000, 1000, 3000, 3000]
    x2, y2 = [7000, 7000, 7000, 7000, 4000, 10000], [3500, 2000, 1500, 5000, 3500, 3500]
    uavs = {"t": np.concatenate([t, t]), "uav": np.repeat([1, 2], 6),
            "x": np.array(x1 + x2, dtype=float), "y": np.array(y1 + y2, dtype=float)}
    hits = segment_intrusions(zones, uavs)
    got = {(h["uav"], h["t0"], h["zone"]): h["depth_m"] for h in hits}
    assert set(got) == {(1, 0.0, "C"), (2, 4.0, "U")}
    assert got[(1, 0.0, "C")] == pytest.approx(600.0)
    assert got[(2, 4.0, "U")] == pytest.approx(500.0, abs=1.0)
    # A sample inside: both its segments count, even without moving.
    inside = {"t": np.array([0.0, 1.0, 2.0]), "uav": np.ones(3, dtype=int),
              "x": np.array([-2000.0, 0.0, 0.0]), "y": np.array([0.0, 0.0, 0.0])}
    assert len(segment_intrusions(zones, inside)) == 2
