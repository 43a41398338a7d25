"""Provenance (issue 30, item 6): a run with parts of the user's own records them and says
it is not reproducible; ``hmpc run DIR/scenario.json`` refuses to pretend otherwise."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import hmpc
from hmpc.app.cli import main
from hmpc.sim.assembly import user_parts


@dataclasses.dataclass
class Straight:
    """Holds every UAV's heading and speed (a user's controller)."""

    horizon_s: float = 2.5
    schedule: hmpc.TickSchedule = hmpc.TickSchedule(5.0, on_detection=False, fixed_grid=True)
    guided: bool = False

    def decide(self, state: Any, context: Any) -> hmpc.Command:
        return hmpc.Command(heading=state.heading, speed=state.speed, accel=None,
                            choice=np.zeros(len(state.pos), dtype=np.int64))


@pytest.fixture(scope="module")
def scn() -> hmpc.Scenario:
    return hmpc.load_scenario("thesis-fig4.1").with_overrides(duration_s=20.0)


def test_assembled_parts_are_the_scenarios_own(scn: hmpc.Scenario) -> None:
    parts = hmpc.assemble(scn)
    assert user_parts(parts, scn) == {}
    assert user_parts(parts, scn.model_copy(deep=True)) == {}  # an equal scenario
    res = hmpc.simulate(scn, parts=parts)
    s = res.summary()
    assert s["reproducible"] is True and s["user_parts"] == {}
    assert "provenance" not in res.scenario_record()


def test_replaced_parts_are_named_by_their_qualified_class(scn: hmpc.Scenario) -> None:
    parts = hmpc.assemble(scn)
    mine = dataclasses.replace(parts, controller=Straight(), planner=None)
    assert user_parts(mine, scn) == {"controller": f"{__name__}.Straight", "planner": "None"}
    # The same class with other settings is a user's part too (identity, not class).
    tracker = dataclasses.replace(parts, tracker=hmpc.assemble(scn).tracker)
    assert list(user_parts(tracker, scn)) == ["tracker"]
    # Parts assembled for another scenario: every part is foreign to this one.
    other = hmpc.assemble(scn.with_overrides(seed=scn.seed + 1, **{"planner.step_m": 1000.0}))
    assert set(user_parts(other, scn)) >= {"controller", "tracker", "sensor", "planner"}


def test_a_run_with_user_parts_says_so_and_is_refused_by_hmpc_run(
        scn: hmpc.Scenario, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    parts = dataclasses.replace(hmpc.assemble(scn), controller=Straight(), planner=None)
    res = hmpc.simulate(scn, parts=parts)
    out = res.write(tmp_path / "run", plots=False)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reproducible"] is False
    assert summary["controller"] == f"{__name__}.Straight"  # not "hierarchical"
    assert summary["user_parts"] == {"controller": f"{__name__}.Straight", "planner": "None"}
    record = json.loads((out / "scenario.json").read_text())
    assert record["provenance"] == {"reproducible": False,
                                    "user_parts": summary["user_parts"]}
    assert main(["run", str(out / "scenario.json"), "--out", str(tmp_path / "again"),
                 "--no-plots"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "not reproducible" in err and f"{__name__}.Straight" in err
    # Without the provenance table it is the scenario's own run again.
    del record["provenance"]
    (tmp_path / "plain.json").write_text(json.dumps(record))
    assert hmpc.load_scenario(tmp_path / "plain.json") == scn
