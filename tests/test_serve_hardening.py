"""``hmpc serve`` never dies on input (issue 30, item 1): every case of the issue's list is
an error line that changes no state, and a fuzz test (hypothesis) mixes adversarial lines
into a simulation's own inputs without changing a single command."""

from __future__ import annotations

import functools
import io
import json
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hmpc
from hmpc.app.commands.serve import MAX_LINE_CHARS, handle, serve
from hmpc.sim.online import OnlineController

TICK = '{"type": "tick", "t": 0.0}'


def _replies(ctrl: OnlineController, lines: list[str]) -> list[dict[str, Any]]:
    out = io.StringIO()
    serve(ctrl, io.StringIO("\n".join(lines) + "\n"), out)
    return [json.loads(x) for x in out.getvalue().splitlines()]


def _uav(scn: hmpc.Scenario, **change: Any) -> str:
    u = scn.uavs[0]
    msg = {"type": "uav", "t": 1.0, "id": u.id, "x": u.x, "y": u.y, "heading_deg": 0.0,
           "speed": u.speed, **change}
    return json.dumps(msg)


def _detection(scn: hmpc.Scenario, **change: Any) -> str:
    msg = {"type": "detection", "t": 1.0, "uav": scn.uavs[0].id, "bearing_deg": 10.0,
           "range_m": 20000.0, **change}
    return json.dumps(msg)


def _cases(scn: hmpc.Scenario) -> dict[str, str]:
    """The issue's lines, each of which ended or quietly broke the service on main."""
    return {
        "deep nesting (RecursionError in json.loads)": "[" * 1000,
        "range 1e300 (OverflowError in the fix)": _detection(scn, range_m=1e300),
        "emitter 2^64 (stored, then OverflowError at the tick)": _detection(scn, emitter=2**64),
        "emitter -1": _detection(scn, emitter=-1),
        "emitter true": _detection(scn, emitter=True),
        "tick at 1e300 (every later line 'backwards')": '{"type": "tick", "t": 1e300}',
        "speed 1e9 (echoed as the command)": _uav(scn, speed=1e9),
        "id true (taken as 1)": _uav(scn, id=True),
        "x 1e300": _uav(scn, x=1e300),
        "heading 1e300 deg": _uav(scn, heading_deg=1e300),
        "misspelt rang_m (dropped)": _detection(scn, rang_m=1.0),
        "misspelt emiter (dropped)": _detection(scn, emiter=1),
        "an unknown field on a tick": '{"type": "tick", "t": 1.0, "extra": 1}',
        "power_dbm to an ES sensor": _detection(scn, power_dbm=-60.0),
        "a duplicate key (the last won)": '{"type": "tick", "t": 1.0, "t": 2.0}',
        "a 10 MB line": '{"type": "tick", "t": 1.0, "pad": "' + "x" * (MAX_LINE_CHARS + 1)
                        + '"}',
    }


@pytest.mark.parametrize("case", list(_cases(hmpc.load_scenario("thesis-fig4.1"))))
def test_each_bad_line_is_an_error_and_the_service_goes_on(case: str) -> None:
    scn = hmpc.load_scenario("thesis-fig4.1")
    line = _cases(scn)[case]
    ctrl = OnlineController(scn)
    got = _replies(ctrl, [line, TICK])
    assert [r["type"] for r in got] == ["error", "command"], (case, got)
    assert got[0]["line"] == 1 and got[0]["message"]
    assert not got[0]["message"].startswith("unexpected"), got[0]  # named, not a crash
    # nothing changed: the same command as a controller that never saw the line
    assert got[1] == _replies(OnlineController(scn), [TICK])[0]


def test_fixed_wing_speed_zero_is_an_error() -> None:
    scn = hmpc.load_scenario("thesis-5.5")
    ctrl = OnlineController(scn)
    with pytest.raises(ValueError, match="speed must be in"):
        handle(ctrl, _uav(scn, speed=0.0))
    assert handle(ctrl, _uav(scn, speed=scn.uavs[0].speed)) is None


def test_time_jump_limit_is_configurable() -> None:
    scn = hmpc.load_scenario("thesis-fig4.1")
    ctrl = OnlineController(scn, max_time_jump_s=10.0)
    with pytest.raises(ValueError, match="time jumps 11 s"):
        ctrl.command(11.0)
    ctrl.command(10.0)
    ctrl.command(20.0)  # each step within the limit
    with pytest.raises(ValueError, match="max_time_jump_s"):
        OnlineController(scn, max_time_jump_s=float("inf"))
    from hmpc.app.cli import build_parser
    from hmpc.sim.online import MAX_STATE_AGE_S, MAX_TIME_JUMP_S

    args = build_parser().parse_args(["serve"])
    assert args.max_time_jump == MAX_TIME_JUMP_S == 3600.0
    assert args.max_state_age == MAX_STATE_AGE_S == 10.0


def test_an_unexpected_exception_is_an_error_line_too() -> None:
    class Broken:
        report_fields = ()

        def command(self, t: float) -> list[dict[str, Any]]:
            raise KeyError("inside")

    got = _replies(Broken(), [TICK, TICK])  # type: ignore[arg-type]
    assert [r["type"] for r in got] == ["error", "error"]
    assert got[0]["message"].startswith("unexpected KeyError")


# -- fuzz -------------------------------------------------------------------------------------

#: Values no field accepts (finite-number, id, range and limit checks).
BAD = [1e300, -1e300, 2**64, -(2**64), True, False, "x", [], {}, [1.0], {"a": 1}]


def _bad_lines(template: list[dict[str, Any]]) -> st.SearchStrategy[str]:
    """Lines that no controller may act on: not an object, an adversarial value in one
    field of a real message, an unknown field, deep nesting."""
    not_object = st.text(max_size=60).filter(
        lambda s: s.strip() != "" and not s.strip().startswith("{") and "\n" not in s
        and "\r" not in s)
    real = st.sampled_from(template)

    @st.composite
    def bad_value(draw: st.DrawFn) -> str:
        msg = dict(draw(real))
        key = draw(st.sampled_from(sorted(k for k in msg if k != "type")))
        msg[key] = draw(st.sampled_from(BAD))
        return json.dumps(msg)

    @st.composite
    def extra_field(draw: st.DrawFn) -> str:
        msg = dict(draw(real))
        msg[draw(st.sampled_from(["zzz", "rang_m", "emiter", "ID", "T"]))] = 1.0
        return json.dumps(msg)

    nested = st.integers(20, 3000).map(lambda n: "[" * n + "]" * (n // 2))
    bad_type = real.map(lambda m: json.dumps({**m, "type": "radar"}))
    return st.one_of(not_object, bad_value(), extra_field(), nested, bad_type)


@functools.cache
def _clean_run() -> tuple[hmpc.Scenario, list[dict[str, Any]], list[dict[str, Any]]]:
    """A short simulation's inputs and the commands serve answers them with (once)."""
    scn = hmpc.load_scenario("thesis-fig4.1").with_overrides(duration_s=60.0)
    msgs = hmpc.simulate(scn, messages=True).messages
    assert msgs is not None
    inputs = [m for m in msgs if m["type"] != "command"]
    return scn, inputs, _replies(OnlineController(scn), [json.dumps(m) for m in inputs])


@pytest.mark.slow
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_fuzz_garbage_changes_no_command(data: st.DataObject) -> None:
    scn, inputs, want = _clean_run()
    clean = [json.dumps(m) for m in inputs]
    garbage = data.draw(st.lists(_bad_lines(inputs), min_size=1, max_size=12))
    where = data.draw(st.lists(st.integers(0, len(clean)), min_size=len(garbage),
                               max_size=len(garbage)))
    mixed = list(clean)
    for pos, line in sorted(zip(where, garbage, strict=True), key=lambda x: -x[0]):
        mixed.insert(pos, line)
    got = _replies(OnlineController(scn), mixed)
    errors = [r for r in got if r["type"] == "error"]
    assert len(errors) == len(garbage)
    assert [r for r in got if r["type"] != "error"] == want
