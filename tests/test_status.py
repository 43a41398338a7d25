"""Safety status on the wire (issue 30, item 2): every command says whether the
no-fly-zone guarantee stands behind it (``hmpc.control.status``), in ``hmpc serve`` and in
the simulation's ``uavs`` table."""

from __future__ import annotations

import dataclasses
import io
import json
import math
from typing import Any

import numpy as np
import pytest

import hmpc
from hmpc.app.commands.serve import serve
from hmpc.control import status
from hmpc.core.components import Command
from hmpc.core.geometry import contains
from hmpc.sim.online import OnlineController
from hmpc.world.dynamics import coordinated_turn


def _replies(ctrl: OnlineController, lines: list[dict[str, Any]]) -> list[dict[str, Any]]:
    out = io.StringIO()
    serve(ctrl, io.StringIO("\n".join(json.dumps(x) for x in lines) + "\n"), out)
    return [json.loads(x) for x in out.getvalue().splitlines()]


def _uav(t: float, uid: int, x: float, y: float, heading_deg: float,
         speed: float = 30.0) -> dict[str, Any]:
    return {"type": "uav", "t": t, "id": uid, "x": x, "y": y, "heading_deg": heading_deg,
            "speed": speed}


@pytest.fixture(scope="module")
def fixed_wing() -> hmpc.Scenario:
    return hmpc.load_scenario("thesis-5.5")


@pytest.fixture(scope="module")
def idealized() -> hmpc.Scenario:
    return hmpc.load_scenario("thesis-4.6.1")


def test_a_fixed_wing_uav_100_m_from_a_zone_heading_in_has_no_safe_continuation(
        fixed_wing: hmpc.Scenario) -> None:
    """The issue's case: 100 m south of NFZ1 (centre (18000, 15000), radius 6000 m),
    heading north at 30 m/s.  The tightest turn (5 m/s^2, radius 180 m) needs 180 m of room
    ahead, so no continuation avoids the zone: ``no_safe_continuation``, the reason names
    the acceleration commanded, and the other UAVs (far from every zone) stay ``ok``."""
    ids = [u.id for u in fixed_wing.uavs]
    ctrl = OnlineController(fixed_wing)
    y0 = 15000.0 - 6000.0 - 100.0
    lines = [_uav(0.0, ids[0], 18000.0, y0, 90.0)] + [
        _uav(0.0, u.id, u.x, u.y, u.heading_deg) for u in fixed_wing.uavs[1:]]
    cmd = _replies(ctrl, [*lines, {"type": "tick", "t": 0.0}])[-1]
    by_id = {c["id"]: c for c in cmd["uavs"]}
    first = by_id[ids[0]]
    assert first["status"] == "no_safe_continuation"
    assert f"{first['accel']:+g} m/s^2" in first["reason"]
    assert abs(first["accel"]) == 5.0  # the fallback: the option ending farthest from zones
    assert all(by_id[u]["status"] == "ok" and by_id[u]["reason"] is None for u in ids[1:])
    # By hand: the held turn of the fallback crosses into the zone within 10 s (the
    # guarantee is lost, which the status says).
    pos, vel = np.array([[18000.0, y0]]), np.array([[0.0, 30.0]])
    ts = np.linspace(0.0, 10.0, 101)
    path = np.array([coordinated_turn(pos, vel, first["accel"], t)[0][0] for t in ts])
    assert contains(ctrl.parts.zones, path).any()


@pytest.mark.parametrize("name", ["thesis-5.5", "thesis-4.6.1"])
def test_a_uav_inside_a_zone_is_inside_zone(name: str) -> None:
    scn = hmpc.load_scenario(name)
    ctrl = OnlineController(scn)
    zone = scn.no_fly_zones[0]
    c = zone.circles[0]
    u = scn.uavs[0]
    cmd = _replies(ctrl, [_uav(0.0, u.id, c.x, c.y, 0.0), {"type": "tick", "t": 0.0}])[-1]
    first = cmd["uavs"][0]
    assert first["status"] == "inside_zone"
    assert f"inside {zone.name}" in first["reason"]
    assert all(x["status"] == "ok" for x in cmd["uavs"][1:])
    assert ctrl.status[0] == status.INSIDE_ZONE


def test_an_idealized_uav_inside_the_margin_makes_an_emergency_stop(
        idealized: hmpc.Scenario) -> None:
    """Outside the zone but within ``controller.nfz_margin_m`` of it, every segment meets
    the inflated zone: the UAV stops (``choice = -1``), and the wire says so."""
    scn = idealized
    margin = scn.controller.nfz_margin_m
    assert margin > 0
    c = scn.no_fly_zones[0].circles[0]
    u = scn.uavs[0]
    ctrl = OnlineController(scn)
    y = c.y - c.radius - 0.5 * margin
    cmd = _replies(ctrl, [_uav(0.0, u.id, c.x, y, 90.0), {"type": "tick", "t": 0.0}])[-1]
    first = cmd["uavs"][0]
    assert first["status"] == "emergency_stop"
    assert first["speed"] == 0.0
    assert "stopped" in first["reason"]


def test_a_uav_not_heard_from_is_stale_until_its_next_state(idealized: hmpc.Scenario) -> None:
    """A UAV whose last state is older than ``max_state_age_s`` is dead-reckoned: its
    command is ``stale`` (the others, heard, are ``ok``); its next state clears it."""
    scn = idealized
    ctrl = OnlineController(scn, max_state_age_s=5.0)
    uavs = scn.uavs
    heard = [_uav(6.0, u.id, u.x, u.y, u.heading_deg) for u in uavs[1:]]
    cmd = _replies(ctrl, [*heard, {"type": "tick", "t": 6.0}])[-1]["uavs"]
    assert cmd[0]["status"] == "stale"
    assert cmd[0]["reason"].startswith("no state for 6 s (more than 5 s)")
    assert all(c["status"] == "ok" for c in cmd[1:])
    # At 5 s exactly it is not yet stale (older than the age, not as old).
    ctrl2 = OnlineController(scn, max_state_age_s=5.0)
    assert _replies(ctrl2, [{"type": "tick", "t": 5.0}])[-1]["uavs"][0]["status"] == "ok"
    again = _replies(ctrl, [_uav(7.0, uavs[0].id, uavs[0].x + 210.0, uavs[0].y, 0.0),
                            *[_uav(7.0, u.id, u.x, u.y, u.heading_deg) for u in uavs[1:]],
                            {"type": "tick", "t": 7.0}])[-1]["uavs"]
    assert [c["status"] for c in again] == ["ok"] * len(uavs)


def test_max_state_age_must_be_positive(idealized: hmpc.Scenario) -> None:
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="max_state_age_s"):
            OnlineController(idealized, max_state_age_s=bad)


def test_command_status_codes_and_precedence() -> None:
    """Emergency stop from ``choice = -1``, no safe continuation from ``safe``; stale over
    both, inside a zone over everything."""
    cmd = Command(heading=np.zeros(4), speed=np.zeros(4), accel=None,
                  choice=np.array([0, -1, 2, 3]), safe=np.array([True, True, False, False]))
    codes = status.command_status(cmd)
    assert status.names(codes) == ["ok", "emergency_stop", "no_safe_continuation",
                                   "no_safe_continuation"]
    both = status.combine(codes, inside=np.array([False, True, False, True]),
                          stale=np.array([True, False, True, True]))
    assert status.names(both) == ["stale", "inside_zone", "stale", "inside_zone"]
    # The one-UAV form (serve's ticks) agrees with the arrays' on every combination.
    for choice in (-1, 0, 3):
        for safe in (True, False):
            for ins in (True, False):
                for st in (True, False):
                    one = Command(heading=np.zeros(1), speed=np.zeros(1), accel=None,
                                  choice=np.array([choice]), safe=np.array([safe]))
                    want = status.combine(status.command_status(one), inside=np.array([ins]),
                                          stale=np.array([st]))
                    assert status.code(choice, safe, ins, st) == int(want[0])
    plain = Command(heading=np.zeros(2), speed=np.zeros(2), accel=None,
                    choice=np.array([1, 0]))
    assert status.names(status.command_status(plain)) == ["ok", "ok"]


def test_the_simulation_records_the_status_of_each_tick() -> None:
    """A user controller that stops UAV 0 at every tick: the ``uavs`` table says
    ``emergency_stop`` for it at every sample (a Parquet dictionary column), ``ok`` for the
    others, and ``summary.json`` counts the samples."""
    scn = hmpc.load_scenario("thesis-fig4.1").with_overrides(duration_s=30.0)
    parts = hmpc.assemble(scn)

    @dataclasses.dataclass
    class StopFirst:
        horizon_s: float = 2.5
        schedule: hmpc.TickSchedule = hmpc.TickSchedule(5.0, on_detection=False,
                                                        fixed_grid=True)
        guided: bool = False

        def decide(self, state: Any, context: Any) -> Command:
            choice = np.zeros(len(state.pos), dtype=np.int64)
            choice[0] = -1
            speed = state.speed.copy()
            speed[0] = 0.0
            return Command(heading=state.heading, speed=speed, accel=None, choice=choice)

    res = hmpc.simulate(scn, parts=dataclasses.replace(parts, controller=StopFirst(),
                                                       planner=None))
    u = res.recording.uavs
    first = u["uav"] == scn.uavs[0].id
    assert np.all(u["status"][first] == status.EMERGENCY_STOP)
    assert np.all(u["status"][~first] == status.OK)
    col = res.tables()["uavs"]["status"].to_pylist()
    assert set(np.array(col)[first]) == {"emergency_stop"}
    counts = res.summary()["status_samples"]
    assert counts["emergency_stop"] == int(first.sum())
    assert counts["ok"] == int((~first).sum())
    assert sum(counts.values()) == len(u["t"])


def test_a_thesis_run_is_ok_throughout_and_the_serve_replay_agrees() -> None:
    """thesis-5.5 for 120 s: every sample ``ok`` and every logged command ``ok``; serve fed
    the run's messages answers the same statuses."""
    scn = hmpc.load_scenario("thesis-5.5").with_overrides(duration_s=120.0)
    res = hmpc.simulate(scn, messages=True)
    assert res.summary()["status_samples"]["ok"] == len(res.recording.uavs["t"])
    sim_cmds = [m for m in res.messages if m["type"] == "command"]
    assert sim_cmds and all(c["status"] == "ok" for m in sim_cmds for c in m["uavs"])
    lines = [m for m in res.messages if m["type"] != "command"]
    got = [m for m in _replies(OnlineController(scn), lines) if m["type"] == "command"]
    assert got == sim_cmds


def test_contains_of_a_few_points_is_the_array_answer_bit_for_bit() -> None:
    """``geometry.contains`` loops in plain floats for a few points and circles (serve's
    ticks); its answers are those of the array arithmetic on the same points, boundary
    points and margins included (the same float operations)."""
    rng = np.random.default_rng(7)
    zones = hmpc.load_scenario("thesis-5.5").zones()
    c = zones.circles
    on_edge = c[:, :2] + c[:, 2:3] * np.array([1.0, 0.0])  # exactly on each circle
    pts = np.concatenate([rng.uniform(0.0, 45000.0, (200, 2)), on_edge,
                          on_edge + [1e-9, 0.0], on_edge - [1e-9, 0.0]])
    for margin in (0.0, 10.0):
        whole = contains(zones, pts, margin)  # the array path (800 pairs)
        for k in range(0, len(pts), 4):  # the float loop (16 pairs)
            assert np.array_equal(contains(zones, pts[k:k + 4], margin), whole[k:k + 4])
    poly = hmpc.load_scenario("thesis-4.4.4").zones()
    assert np.array_equal(contains(poly, pts[:4]), contains(poly, pts)[:4])
