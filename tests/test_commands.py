"""commands.parquet: each tick's command, option, status and the chosen option's cost terms.

The terms (hmpc.control.breakdown) are evaluated after the run, apart; their sum must be
the controller's own cost of the option it chose, from the reference cost tables
(hmpc.control.evaluation), to rounding: the same products summed in another order, a few
ulp of the cost.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest

import hmpc
from hmpc.control import fixed_wing, one_step
from hmpc.control.breakdown import sequential_sensor_positions
from hmpc.control.status import STATUSES
from hmpc.sim.assembly import assemble
from hmpc.sim.simulation import _Run
from hmpc.sim.truth import build_truth

#: |sum of terms - cost| / cost: the terms are the cost's own products, added in another
#: order (C_R, C_E, C_P) against (C_E, C_d, C_v, C_R): at most a few ulp (2.2e-16 each).
RTOL = 1e-15


def _run_with_ticks(name: str, **overrides: Any) -> tuple[Any, list[Any], dict[str, Any]]:
    """A run of built-in ``name`` that keeps every tick's (state, context, command)."""
    scn = hmpc.load_scenario(name).with_overrides(**overrides)
    run = _Run(scn, assemble(scn), build_truth(scn))
    ticks: list[Any] = []
    decide = run.mission.tick

    def tick(t: float, state: Any) -> Any:
        command, context = decide(t, state)
        ticks.append((state, context, command))
        return command, context

    run.mission.tick = tick  # type: ignore[method-assign]
    run.run()
    rec = run.rec.finish()
    assert rec.commands is not None
    return run.mission.controller, ticks, rec.commands


def _reference_cost(ctrl: Any, state: Any, ctx: Any) -> np.ndarray:
    """The controller's (U, P) cost table by the reference functions."""
    if isinstance(ctrl, one_step.OneStepController):
        return one_step.decide(state, ctrl.dynamics.options(state), ctx.targets,
                               ctx.assignment, ctx.legs, ctrl.dynamics.cruise_speed,
                               ctrl.zones, ctrl.sensor, ctrl.params, fused=False).cost
    return fixed_wing.decide_fixed_wing(state, ctrl.dynamics, ctx.targets, ctx.assignment,
                                        ctx.legs, ctrl.zones, ctrl.sensor, ctrl.params,
                                        ctrl.lookahead, ctrl.extrapolate, shared=False).cost


@pytest.mark.parametrize(("name", "overrides"), [
    ("thesis-4.6.1", {}),                              # idealized, hierarchical
    ("thesis-4.6.1", {"controller.name": "myopic"}),   # no C_P, S = all in range
    ("thesis-5.5", {}),                                # fixed-wing, Algorithm 5.2, C_R
    ("tdoa", {}),                                      # a joint emission term in C_E
])
def test_terms_sum_to_the_controllers_own_cost(name: str, overrides: dict[str, Any]) -> None:
    ctrl, ticks, cmd = _run_with_ticks(name, duration_s=150.0, **overrides)
    n_u = len(ticks[0][2].choice)
    assert len(cmd["t"]) == len(ticks) * n_u
    total = cmd["cost"].reshape(-1, n_u)
    idle = cmd["idle"].reshape(-1, n_u)
    terms = {k: cmd[k].reshape(-1, n_u) for k in ("C_E", "C_d", "C_v", "C_R")}
    checked = 0
    for k, (state, ctx, command) in enumerate(ticks):
        cost = _reference_cost(ctrl, state, ctx)
        ref = cost[np.arange(n_u), np.maximum(command.choice, 0)]
        ok = (command.choice >= 0) & ~idle[k] & np.isfinite(ref)
        np.testing.assert_allclose(total[k][ok], ref[ok], rtol=RTOL, atol=0)
        assert np.array_equal(cmd["choice"].reshape(-1, n_u)[k], command.choice)
        checked += int(ok.sum())
        for v in terms.values():  # idle: every term 0
            assert np.all(v[k][idle[k]] == 0.0)
    assert checked > 0.9 * len(ticks) * n_u
    assert np.all(terms["C_E"] >= 0) and np.all(terms["C_d"] >= 0)
    assert np.all(terms["C_v"] >= 0) and np.all(terms["C_R"] >= 0)
    if overrides.get("controller.name") == "myopic":
        assert np.all(terms["C_d"] == 0) and np.all(terms["C_v"] == 0)
    else:
        assert np.any(terms["C_d"] > 0) and np.any(terms["C_v"] > 0)


def test_sequential_positions_are_algorithm_5_2s_order() -> None:
    ref = np.arange(8.0).reshape(4, 2)
    chosen = -ref - 100.0
    got = sequential_sensor_positions(ref, chosen)
    for n in range(4):
        for u in range(4):
            assert np.array_equal(got[n, u], chosen[u] if u < n else ref[u])


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Any]:
    res = hmpc.simulate(hmpc.load_scenario("thesis-5.5").with_overrides(duration_s=300.0))
    out = tmp_path_factory.mktemp("commands") / "run"
    res.write(out, plots=False)
    return out, res


def test_the_table_agrees_with_the_uav_samples(run_dir: tuple[Path, Any]) -> None:
    folder, res = run_dir
    tab = pq.read_table(folder / "commands.parquet")
    assert tab.schema.names == ["t", "uav", "heading", "speed", "accel", "choice", "status",
                                "cost", "C_E", "C_d", "C_v", "C_R", "idle"]
    assert tab.schema.field("accel").metadata[b"unit"] == b"m/s^2"
    cmd = tab.to_pydict()
    t = np.array(cmd["t"])
    assert np.all(np.diff(t) >= 0)
    np.testing.assert_allclose(np.unique(t) % 3.0, 0.0, atol=1e-9)  # chapter 5: every T
    assert set(cmd["status"]) <= set(STATUSES) - {"inside_zone", "stale"}
    u = pq.read_table(folder / "uavs.parquet").to_pydict()
    rows = {(round(tt, 9), uid): k for k, (tt, uid) in enumerate(zip(u["t"], u["uav"],
                                                                       strict=True))}
    accel = np.array(cmd["accel"])
    options = assemble(res.scenario).dynamics.accelerations  # type: ignore[attr-defined]
    assert np.all(np.isin(accel, options))
    assert len(np.unique(accel)) > 2
    for k in range(0, len(t), 17):
        row = rows[(round(t[k], 9), cmd["uav"][k])]
        # the sample at a tick holds the newly applied command: heading and speed held
        assert u["heading"][row] == pytest.approx(cmd["heading"][k], abs=1e-12)
        assert u["speed"][row] == pytest.approx(cmd["speed"][k], rel=1e-12)
        if u["status"][row] != "inside_zone":
            assert u["status"][row] == cmd["status"][k]


def test_load_run_reads_commands_back(run_dir: tuple[Path, Any]) -> None:
    folder, res = run_dir
    back = hmpc.load_run(folder)
    assert back.recording.commands is not None and res.recording.commands is not None
    for name, col in res.recording.commands.items():
        np.testing.assert_array_equal(back.recording.commands[name], col, err_msg=name)


def test_record_commands_false_writes_no_table(tmp_path: Path) -> None:
    scn = hmpc.load_scenario("thesis-4.6.1").with_overrides(duration_s=30.0,
                                                             record_commands=False)
    res = hmpc.simulate(scn)
    assert res.recording.commands is None
    res.write(tmp_path / "run", plots=False)
    assert not (tmp_path / "run" / "commands.parquet").exists()
    assert hmpc.load_run(tmp_path / "run").recording.commands is None


def test_a_controller_that_cannot_explain_still_has_its_commands(tmp_path: Path) -> None:
    """A plug-in controller without ``chosen``/``explain`` (hmpc.ExplainedController): its
    commands are recorded, their cost terms NaN."""
    import dataclasses

    scn = hmpc.load_scenario("thesis-4.6.1").with_overrides(duration_s=60.0)
    parts = hmpc.assemble(scn)

    @dataclasses.dataclass(frozen=True)
    class Straight:
        horizon_s: float = 2.5
        schedule: Any = hmpc.TickSchedule(5.0, on_detection=False, fixed_grid=True)
        guided: bool = False

        def decide(self, state: Any, context: Any) -> Any:
            n = len(state.pos)
            return hmpc.Command(heading=state.heading, speed=np.full(n, 30.0), accel=None,
                                choice=np.zeros(n, dtype=np.int64))

    res = hmpc.simulate(scn, parts=dataclasses.replace(parts, controller=Straight(),
                                                       planner=None))
    cmd = res.recording.commands
    assert cmd is not None
    assert len(cmd["t"]) == 4 * 13  # ticks at 0, 5, ..., 60 s; 4 UAVs
    assert np.all(np.isnan(cmd["C_E"])) and np.all(np.isnan(cmd["cost"]))
    assert np.all(cmd["speed"] == 30.0) and np.all(cmd["choice"] == 0)
    res.write(tmp_path / "run", plots=False)
    assert (tmp_path / "run" / "commands.parquet").is_file()
