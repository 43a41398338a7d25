"""``hmpc serve`` in geodetic terms (issue 30, item 4): with a scenario that has an origin,
UAV states come as lat_deg/lon_deg/course_deg (course from true north, clockwise),
detections as azimuth_deg, and the commands answer with course_deg."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import hmpc
from hmpc.app.commands.serve import serve
from hmpc.core.geodesy import course_at, to_geodetic
from hmpc.sim.online import OnlineController

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "geodetic" / "scenario.toml"


def _replies(ctrl: OnlineController, lines: list[dict[str, Any]]) -> list[dict[str, Any]]:
    out = io.StringIO()
    serve(ctrl, io.StringIO("\n".join(json.dumps(x) for x in lines) + "\n"), out)
    return [json.loads(x) for x in out.getvalue().splitlines()]


@pytest.fixture(scope="module")
def geo() -> hmpc.Scenario:
    return hmpc.load_scenario(EXAMPLE).with_overrides(duration_s=90.0)


def _origin(scn: hmpc.Scenario) -> tuple[float, float, float]:
    assert scn.origin is not None
    return scn.origin.lat_deg, scn.origin.lon_deg, scn.origin.alt_m


def _geodetic(msg: dict[str, Any], scn: hmpc.Scenario,
              pos: dict[int, tuple[float, float]]) -> dict[str, Any]:
    """A simulation's message in geodetic terms (``pos``: each UAV's last local position)."""
    o = _origin(scn)
    if msg["type"] == "uav":
        lat, lon = to_geodetic(msg["x"], msg["y"], *o)
        pos[msg["id"]] = (msg["x"], msg["y"])
        return {"type": "uav", "t": msg["t"], "id": msg["id"], "lat_deg": float(lat),
                "lon_deg": float(lon),
                "course_deg": float(course_at(msg["heading_rad"], msg["x"], msg["y"], *o)),
                "speed": msg["speed"]}
    if msg["type"] == "detection":
        x, y = pos[msg["uav"]]
        out = {k: v for k, v in msg.items() if k not in ("bearing_deg", "bearing_rad")}
        return {**out, "azimuth_deg": float(course_at(msg["bearing_rad"], x, y, *o))}
    return msg


def test_a_geodetic_client_gets_the_simulations_commands_as_courses(geo: hmpc.Scenario) -> None:
    """The simulation's messages, turned into lat/lon/course and azimuths (to about 1e-9 m
    and 1e-12 deg: the conversions' rounding), give the same decisions: the same speeds,
    assignments and statuses, and each course the simulation's heading seen from north at
    the UAV (within 1e-6 deg)."""
    res = hmpc.simulate(geo, messages=True)
    assert res.messages is not None
    pos: dict[int, tuple[float, float]] = {}
    lines, sim_cmds, at = [], [], {}
    for m in res.messages:
        if m["type"] == "command":
            sim_cmds.append((m, dict(at)))
        else:
            if m["type"] == "uav":
                at[m["id"]] = (m["x"], m["y"])
            lines.append(_geodetic(m, geo, pos))
    got = [m for m in _replies(OnlineController(geo), lines)]
    assert not [m for m in got if m["type"] == "error"]
    assert len(got) == len(sim_cmds) > 20
    o = _origin(geo)
    worst = 0.0
    for g, (s, where) in zip(got, sim_cmds, strict=True):
        assert g["t"] == s["t"]
        for gu, su in zip(g["uavs"], s["uavs"], strict=True):
            assert "heading_deg" not in gu and "heading_rad" not in gu
            for key in ("id", "assigned_emitter", "status", "accel"):
                assert gu[key] == su[key]
            assert math.isclose(gu["speed"], su["speed"], abs_tol=1e-9)
            x, y = where[su["id"]]
            want = float(course_at(su["heading_rad"], x, y, *o))
            worst = max(worst, abs((gu["course_deg"] - want + 180.0) % 360.0 - 180.0))
    assert worst < 1e-6


def test_course_runs_from_true_north_clockwise(geo: hmpc.Scenario) -> None:
    """At the origin, course 0 is north (+y: heading pi/2) and course 90 east (heading 0);
    30 km east of an origin at 51.2 N, true north is turned by the meridian convergence,
    about (lon - lon0) sin(lat) = 0.336 deg."""
    ctrl = OnlineController(geo)
    uid = geo.uavs[0].id
    lat0, lon0, _ = _origin(geo)
    for course, heading in ((0.0, math.pi / 2), (90.0, 0.0), (180.0, -math.pi / 2)):
        ctrl.observe_uav_geodetic(0.0, uid, lat0, lon0, course, 30.0)
        assert math.isclose(float(ctrl.state.heading[0]), heading, abs_tol=1e-12)
        assert np.allclose(ctrl.state.pos[0], 0.0, atol=1e-6)
    lat, lon = to_geodetic(30_000.0, 0.0, lat0, lon0)
    ctrl.observe_uav_geodetic(0.0, uid, float(lat), float(lon), 0.0, 30.0)
    assert np.allclose(ctrl.state.pos[0], (30_000.0, 0.0), atol=1e-6)
    turned = math.degrees(float(ctrl.state.heading[0])) - 90.0  # true north on the plane
    expect = (float(lon) - lon0) * math.sin(math.radians(lat0))
    assert math.isclose(turned, expect, rel_tol=0.02)
    assert 0.3 < turned < 0.4


def test_geodetic_lines_are_checked(geo: hmpc.Scenario) -> None:
    uid = geo.uavs[0].id
    lat0, lon0, _ = _origin(geo)
    ok = {"type": "uav", "t": 0.0, "id": uid, "lat_deg": lat0, "lon_deg": lon0,
          "course_deg": 0.0, "speed": 30.0}
    cases = {
        "latitude beyond 90": ({**ok, "lat_deg": 91.0}, "lat_deg must be"),
        "a string course": ({**ok, "course_deg": "0"}, "course_deg must be"),
        "both forms": ({**ok, "x": 0.0}, "give one form"),
        "a missing course": ({k: v for k, v in ok.items() if k != "course_deg"},
                             "missing field 'course_deg'"),
        "an azimuth beside a bearing": ({"type": "detection", "t": 0.0, "uav": uid,
                                         "azimuth_deg": 10.0, "bearing_deg": 80.0},
                                        "give one form"),
    }
    ctrl = OnlineController(geo)
    for name, (line, match) in cases.items():
        reply = _replies(ctrl, [line])
        assert len(reply) == 1 and reply[0]["type"] == "error", name
        assert match in reply[0]["message"], (name, reply[0]["message"])
    assert not any(ctrl.geodetic)
    assert _replies(ctrl, [ok]) == [] and ctrl.geodetic[0]


def test_a_local_scenario_refuses_geodetic_lines() -> None:
    scn = hmpc.load_scenario("thesis-4.6.1")
    ctrl = OnlineController(scn)
    uid = scn.uavs[0].id
    for line in ({"type": "uav", "t": 0.0, "id": uid, "lat_deg": 51.0, "lon_deg": -1.0,
                  "course_deg": 0.0, "speed": 30.0},
                 {"type": "detection", "t": 0.0, "uav": uid, "azimuth_deg": 10.0}):
        reply = _replies(ctrl, [line])
        assert reply[0]["type"] == "error"
        assert "needs a scenario with an origin" in reply[0]["message"]
