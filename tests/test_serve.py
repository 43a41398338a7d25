"""hmpc serve and OnlineController: a simulated run's inputs in, that run's commands out."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from typing import Any

import numpy as np
import pytest

import hmpc
from hmpc.sim.online import OnlineController


def _messages(name: str, duration: float) -> list[dict[str, Any]]:
    scn = hmpc.load_scenario(name).with_overrides(duration_s=duration)
    res = hmpc.simulate(scn, messages=True)
    assert res.messages is not None
    return res.messages


def _serve(name: str, lines: list[str]) -> list[dict[str, Any]]:
    done = subprocess.run([sys.executable, "-m", "hmpc", "serve", name],
                          input="\n".join(lines) + "\n", capture_output=True, text=True,
                          timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    return [json.loads(line) for line in done.stdout.splitlines()]


@pytest.mark.slow
@pytest.mark.parametrize(("name", "duration"), [("thesis-4.6.1", 400.0), ("thesis-5.5", 450.0)])
def test_serve_reproduces_the_simulated_commands_bit_for_bit(name: str, duration: float) -> None:
    msgs = _messages(name, duration)
    inputs = [json.dumps(m) for m in msgs if m["type"] != "command"]
    want = [m for m in msgs if m["type"] == "command"]
    got = _serve(name, inputs)
    assert len(want) > 100
    assert got == json.loads(json.dumps(want))  # every float, id and null equal
    # The run did something worth reproducing: plans assigned emitters, UAVs turned.
    assigned = {u["assigned_emitter"] for c in want for u in c["uavs"]}
    assert {1, 2} <= assigned
    headings = {round(u["heading_deg"], 6) for c in want for u in c["uavs"]}
    assert len(headings) > 10


def test_bad_lines_get_errors_and_change_nothing() -> None:
    msgs = _messages("thesis-fig4.1", 120.0)
    clean = [json.dumps(m) for m in msgs if m["type"] != "command"]
    bad = ["not json", "[1, 2]", '{"type": "radar"}', '{"type": "uav", "t": 1.0}',
           '{"type": "tick", "t": -5}', '{"type": "uav", "t": 1e9, "id": 99, "x": 0, '
           '"y": 0, "heading_deg": 0, "speed": 30}',
           '{"type": "detection", "t": 1e9, "uav": 1, "bearing_deg": "north"}',
           '{"type": "uav", "t": 1e9, "id": 1, "x": NaN, "y": 0, "heading_deg": 0, '
           '"speed": 30}']
    mixed: list[str] = []
    for k, line in enumerate(clean):
        mixed.append(line)
        if k % 50 == 10:
            mixed.extend(bad)
    ctrl_clean = OnlineController(hmpc.load_scenario("thesis-fig4.1"))
    ctrl_mixed = OnlineController(hmpc.load_scenario("thesis-fig4.1"))
    from hmpc.app.commands.serve import serve

    class Out:
        def __init__(self) -> None:
            self.lines: list[dict[str, Any]] = []

        def write(self, s: str) -> None:
            self.lines.extend(json.loads(x) for x in s.splitlines())

        def flush(self) -> None:
            pass

    a, b = Out(), Out()
    serve(ctrl_clean, iter(clean), a)  # type: ignore[arg-type]
    serve(ctrl_mixed, iter(mixed), b)  # type: ignore[arg-type]
    errors = [x for x in b.lines if x["type"] == "error"]
    assert len(errors) == len(bad) * sum(1 for k in range(len(clean)) if k % 50 == 10)
    assert all(isinstance(e["line"], int) and e["message"] for e in errors)
    assert [x for x in b.lines if x["type"] == "command"] == a.lines
    assert a.lines == [m for m in msgs if m["type"] == "command"]


@pytest.mark.slow
def test_degree_fields_alone_give_the_same_decisions() -> None:
    """With only design.md's degree fields the options chosen are the same; headings agree
    to rounding (a degree value need not convert back to the same radian float)."""
    msgs = _messages("thesis-4.6.1", 200.0)
    ctrl = OnlineController(hmpc.load_scenario("thesis-4.6.1"))
    want = [m for m in msgs if m["type"] == "command"]
    got = []
    for m in msgs:
        if m["type"] == "uav":
            ctrl.observe_uav(m["t"], m["id"], m["x"], m["y"], math.radians(m["heading_deg"]),
                             m["speed"])
        elif m["type"] == "detection":
            ctrl.observe_detection(m["t"], m["uav"], math.radians(m["bearing_deg"]),
                                   m["range_m"], m["emitter"])
        elif m["type"] == "tick":
            got.append(ctrl.command(m["t"]))
    assert len(got) == len(want) > 50
    for g, w in zip(got, want, strict=True):
        for gu, wu in zip(g, w["uavs"], strict=True):
            assert gu["speed"] == wu["speed"]
            assert gu["assigned_emitter"] == wu["assigned_emitter"]
            assert abs(gu["heading_deg"] - wu["heading_deg"]) < 1e-9


def test_detection_without_emitter_or_range_is_gated_to_the_nearest_track() -> None:
    scn = hmpc.load_scenario("thesis-4.6.1")
    ctrl = OnlineController(scn)
    u = scn.uavs[0]
    e1 = scn.emitters[0]
    d = np.array([e1.x - u.x, e1.y - u.y])
    b, r = math.atan2(d[1], d[0]), float(np.hypot(*d))
    assert ctrl.observe_detection(0.5, u.id, b, r, None) == max(e.id for e in scn.emitters) + 1
    # Same direction, no range: the range of the new track is used, and it is gated to it.
    k = ctrl.observe_detection(3.0, u.id, b + 0.01, None, None)
    assert k == max(e.id for e in scn.emitters) + 1
    # The opposite direction is outside the gate: a new track.
    assert ctrl.observe_detection(4.0, u.id, b + math.pi, r, None) == k + 1
    pos, cov = ctrl.mission.tracker.position(k, 4.0)
    assert np.all(np.linalg.eigvalsh(cov) > 0)
    assert np.linalg.norm(pos - (np.array([u.x, u.y]) + d)) < 0.2 * r
    with pytest.raises(ValueError, match="backwards"):
        ctrl.command(3.9)
    with pytest.raises(ValueError, match="unknown UAV"):
        ctrl.observe_uav(5.0, 999, 0.0, 0.0, 0.0, 30.0)
