"""The controller's fast paths against their references (issue 13).

Bit identity where claimed (Algorithm 5.2 with shared terms, the look-ahead's prefix tree,
the hand-written sinc); for ``numerics.lookahead_table`` the invariant that it never admits
an option the reference rejects, on states crowded around the thesis-5.5 zones.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hmpc.control.fixed_wing import admissible_options, decide_fixed_wing
from hmpc.control.one_step import TargetPrediction
from hmpc.core.geometry import distance_to_zones
from hmpc.sim.assembly import assemble
from hmpc.world.dynamics import UavState, _sinc
from reference.backend import load_reference


def _near_zone_states(n: int, seed: int) -> tuple[object, UavState]:
    """The thesis-5.5 controller and ``n`` UAV states within ~1.5 km of its zones."""
    scn = load_reference("thesis-5.5").with_overrides(
        uavs=[{"id": i + 1, "x": 0.0, "y": 0.0, "heading_deg": 0.0} for i in range(n)])
    c = assemble(scn).controller
    rng = np.random.default_rng(seed)
    zones = c.zones  # type: ignore[attr-defined]
    pos, heading = [], []
    while len(pos) < n:
        k = rng.integers(len(zones.circles))
        cx, cy, r = zones.circles[k]
        ang = rng.uniform(0, 2 * np.pi)
        p = np.array([cx, cy]) + (r + rng.uniform(15.0, 600.0)) * np.array(
            [np.cos(ang), np.sin(ang)])
        if distance_to_zones(zones, p[None])[0] > 15.0:
            pos.append(p)
            heading.append(ang + np.pi + rng.uniform(-1.2, 1.2))  # towards the zone
    # speeds off the nominal by rounding, as after many turns
    speed = 30.0 * (1 + rng.integers(-3, 4, n) * np.finfo(float).eps)
    return c, UavState(pos=np.array(pos), heading=np.array(heading), speed=speed, accel=np.zeros(n))


def _targets(rng: np.random.Generator, j: int) -> TargetPrediction:
    pos = rng.uniform([10000, 20000], [40000, 50000], (j, 2))
    a = rng.uniform(100, 3000, (j, 2, 2))
    cov = a @ np.swapaxes(a, -1, -2) + np.eye(2) * 1e4
    return TargetPrediction(pos=pos, pos_cov=cov)


def test_sinc_is_numpy_sinc_bit_for_bit() -> None:
    rng = np.random.default_rng(1)
    x = np.concatenate([rng.normal(size=5000) * 3, [0.0, -0.0, 5e-324, 1.0, -0.5],
                        rng.normal(size=500) * 1e-9])
    assert _sinc(x).tobytes() == np.sinc(x).tobytes()
    assert _sinc(x[2:3]).tobytes() == np.sinc(x[2:3]).tobytes()


def test_shared_decision_is_the_reference_bit_for_bit() -> None:
    rng = np.random.default_rng(2)
    for seed in range(3):
        c, state = _near_zone_states(6, seed)
        targets = _targets(rng, 3)
        assignment = np.array([0, 1, -1, 2, -1, 0])
        legs = np.where(assignment[:, None, None] >= 0,
                        np.stack([state.pos, targets.pos[np.maximum(assignment, 0)]], 1),
                        np.nan)
        for guided in (True, False):
            params = replace(c.params, guided=guided)  # type: ignore[attr-defined]
            args = (state, c.dynamics, targets, assignment, legs, c.zones,  # type: ignore[attr-defined]
                    c.sensor, params, c.lookahead)  # type: ignore[attr-defined]
            fast = decide_fixed_wing(*args, shared=True)
            ref = decide_fixed_wing(*args, shared=False)
            assert fast.cost.tobytes() == ref.cost.tobytes()
            assert np.array_equal(fast.choice, ref.choice)
            assert np.array_equal(fast.admissible, ref.admissible)


def test_lookahead_table_never_admits_what_the_reference_rejects() -> None:
    differ = total = 0
    for seed in range(4):
        c, state = _near_zone_states(24, 10 + seed)
        look = c.lookahead  # type: ignore[attr-defined]
        args = (state, c.dynamics, c.zones, c.params.nfz_margin)  # type: ignore[attr-defined]
        ref = admissible_options(*args, look, shared=False)[2]
        tab = admissible_options(*args, replace(look, table=True))[2]
        assert not np.any(tab & ~ref)
        differ += int(np.sum(tab != ref))
        total += ref.size
        assert 0 < ref.sum() < ref.size  # the states do exercise the look-ahead
    # The exact search decides every root the table does not prove: no difference here.
    assert differ == 0, (differ, total)
