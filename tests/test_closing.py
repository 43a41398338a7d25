"""The zones closed by a fixed-wing turn radius (issue 34, item 4): the pockets a turning UAV
cannot enter, the planner's zones with them, and the narrow-gap case flown."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from shapely.geometry import Polygon

import hmpc
from hmpc.config.load import load_scenario, parse_scenario
from hmpc.core.closing import POCKET_PAD_M, planning_pockets, turn_pockets, with_pockets
from hmpc.core.geometry import contains, make_zones
from hmpc.planning.closing import pockets_of

#: Two 6 km circles 200 m apart at x = 26,500 m, y = 15,000 m.
GAP = make_zones([("A", [(20400.0, 15000.0, 6000.0)], []),
                  ("B", [(32600.0, 15000.0, 6000.0)], [])])
#: The thesis's fixed-wing turn radius: 30 m/s at 5 m/s^2.
TURN_R = 30.0**2 / 5.0


def test_a_gap_narrower_than_the_turn_diameter_is_one_pocket_between_both_zones() -> None:
    """With a 10 m margin the gap is 180 m, below the 360 m turn diameter: one pocket,
    touching both zones, spanning the gap (x within the gap, y on both sides of the line of
    centres, over the length where the circles are closer than 2 R).  A radius whose
    diameter fits the gap (2 x 80 < 180 m) closes nothing."""
    (p,) = turn_pockets(GAP, TURN_R, 10.0)
    assert p.touching == (0, 1)
    x, y = p.vertices.T
    # within the gap (the inflated circles, to the 0.6 m of their polygons) and where it is
    # narrower than the turn diameter: at most R from its middle line x = 26,500 m
    assert not contains(GAP, p.vertices, 10.0 - 1.0).any()
    assert np.all(np.abs(x - 26500.0) <= TURN_R)
    # Where the inflated circles are 2 R apart: 2 (6010 - sqrt(6010^2 - h^2)) + 180 = 360
    # has h = 1030 m; the closing (a circle of radius R rolling on both) ends about there.
    h = np.sqrt(6010.0**2 - (6010.0 - 90.0) ** 2)
    assert y.min() < 15000.0 - 0.9 * h and y.max() > 15000.0 + 0.9 * h
    assert y.min() > 15000.0 - 1.1 * h and y.max() < 15000.0 + 1.1 * h
    assert turn_pockets(GAP, 80.0, 10.0) == []


def test_planning_pockets_cover_the_pockets_and_drop_one_that_holds_a_uav() -> None:
    pockets = turn_pockets(GAP, TURN_R, 10.0)
    (v,) = planning_pockets(pockets)
    assert Polygon(v).buffer(1e-6).contains(Polygon(pockets[0].vertices))
    # grown by the pad, simplified by half of it: within 1.5 pads of the pocket
    assert Polygon(pockets[0].vertices).buffer(1.5 * POCKET_PAD_M + 1e-6).contains(Polygon(v))
    far = np.array([[26500.0, 0.0]])
    zones = with_pockets(GAP, (v,), far)
    assert zones.names == ("A", "B", "closing 1")
    assert contains(zones, np.array([[26500.0, 15000.0]]), 0.0).all()
    inside = np.array([[26500.0, 15000.0]])
    assert with_pockets(GAP, (v,), inside) is GAP


def test_pockets_of_follow_the_dynamics_and_planner_closing() -> None:
    """thesis-5.5 keeps the thesis's zones (closing "none"); with "turn" its three-circle
    zone's four notches are closed; an idealized team never gets pockets."""
    scn = load_scenario("thesis-5.5")
    assert scn.planner.closing == "none" and pockets_of(scn) == ()
    closed = scn.with_overrides(**{"planner.closing": "turn"})
    assert len(pockets_of(closed)) == 4
    ideal = load_scenario("thesis-4.6.1")
    assert ideal.planner.closing == "turn" and pockets_of(ideal) == ()


def _narrow_gap(closing: str, bridge: bool = False, planner: str = "heuristic") -> Any:
    """thesis-5.5's team and emitters (held still) north of the two zones of :data:`GAP`;
    ``bridge`` fills the gap with a zone (the way around, as a reference)."""
    d = load_scenario("thesis-5.5").model_dump(mode="json")
    d.pop("reconstructed", None)
    d["name"] = "narrow-gap"
    d["no_fly_zones"] = [
        {"name": "A", "circles": [{"x": 20400.0, "y": 15000.0, "radius": 6000.0}]},
        {"name": "B", "circles": [{"x": 32600.0, "y": 15000.0, "radius": 6000.0}]},
    ]
    if bridge:
        d["no_fly_zones"].append({"name": "bridge", "polygons": [
            [[26300.0, 14000.0], [26700.0, 14000.0], [26700.0, 16000.0], [26300.0, 16000.0]]]})
    d["emitters"][0].update(x=24500.0, y=30000.0, vx=0.0, vy=0.0)
    d["emitters"][1].update(x=28500.0, y=30000.0, vx=0.0, vy=0.0)
    d["planner"].update(closing=closing, name=planner)
    d["duration_s"] = 1200.0  # both emitters localize by 955 s when planned around
    return parse_scenario(d)


@pytest.mark.slow
def test_narrow_gap_is_planned_around_no_uav_trapped_and_localized_as_the_way_around() -> None:
    """The issue's case: a 200 m gap (180 m with the margins) under the 360 m turn diameter,
    the emitters beyond it.  Planned through the gap (closing "none") the pair circles at
    its mouth: a trapped UAV and an emitter not localized in 1,800 s.  Planned around it
    (the default "turn") no UAV is trapped, 0 intrusions, both emitters are localized, and
    no later than with the gap filled by a zone (the way around: 955 s and 842 s).  1,200 s
    runs: through the gap no emitter is localized by then, and two UAVs are trapped."""
    through = hmpc.simulate(_narrow_gap("none")).summary()
    assert through["trapped_uavs"] != []
    assert any(e["time_to_localize_s"] is None for e in through["emitters"])
    around = hmpc.simulate(_narrow_gap("turn")).summary()
    ref = hmpc.simulate(_narrow_gap("none", bridge=True)).summary()
    assert around["nfz_intrusions"] == 0 and around["trapped_uavs"] == []
    for e, r in zip(around["emitters"], ref["emitters"], strict=True):
        assert e["time_to_localize_s"] is not None
        assert e["time_to_localize_s"] <= r["time_to_localize_s"]
    assert "planner.closing = 'turn'" in around["warnings"][0]
