"""`hmpc plan`: the planner report, its JSON and its figure."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from hmpc.app.cli import main


def _plan(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    rc = main(["plan", *args])
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.mark.parametrize("planner", ["heuristic", pytest.param("rollout", marks=pytest.mark.slow),
                                     pytest.param("exact", marks=pytest.mark.slow)])
def test_plan_json_and_figure(planner: str, tmp_path: Path, capsys: Any) -> None:
    rc, out, _ = _plan(capsys, "thesis-4.4.4", "--planner", planner, "--json",
                       "--out", str(tmp_path))
    assert rc == 0
    rep = json.loads(out)
    assert rep["scenario"] == "thesis-4.4.4" and rep["planner"] == planner
    assert [u["assigned_emitter"] for u in rep["uavs"]] == [1, 1, 2, 2]
    lengths = [u["path_length_m"] for u in rep["uavs"]]
    bound = {"heuristic": [46616, 47999, 44316, 43503], "rollout": [44300, 45331, 43835, 43327],
             "exact": [43804, 44444, 43735, 43212]}[planner]
    assert all(abs(a - b) < 1.0 for a, b in zip(lengths, bound, strict=True))
    assert all(u["planning_time_s"] > 0 and len(u["path"]) >= 2 for u in rep["uavs"])
    assert rep["cost_m"] == pytest.approx(max(lengths[:2]) + max(lengths[2:]))
    assert rep["unreachable_emitters"] == []
    fig = Path(rep["figure"])
    assert fig.parent == tmp_path and fig.stat().st_size > 10_000


def test_plan_table_and_overrides(tmp_path: Path, capsys: Any) -> None:
    rc, out, _ = _plan(capsys, "thesis-4.4.4", "--planner", "rollout", "--variant", "assigned",
                       "--assignment", "milp", "--no-plot")
    assert rc == 0
    assert "planner=rollout (assigned)" in out and "assignment=milp" in out
    assert "figure" not in out
    rows = [ln.split() for ln in out.splitlines()]
    assert [r[:2] for r in rows if r and r[0] in "1234"] == [["1", "1"], ["2", "1"], ["3", "2"],
                                                              ["4", "2"]]


def test_plan_unreachable_emitter_is_reported(write_json: Any, minimal: dict[str, Any],
                                              capsys: Any) -> None:
    """An emitter inside a zone is unreachable to the thesis's planner (standoff "none");
    the default plans it through observation points (issue 34), so it is reachable."""
    minimal["emitters"].append({"id": 2, "x": 5000.0, "y": 15000.0})  # inside the zone
    thesis = {**minimal, "planner": {**minimal.get("planner", {}), "standoff": "none"}}
    rc, out, _ = _plan(capsys, str(write_json(thesis)), "--no-plot", "--json")
    assert rc == 0
    assert json.loads(out)["unreachable_emitters"] == [2]
    rc, out, _ = _plan(capsys, str(write_json(minimal)), "--no-plot", "--json")
    assert rc == 0 and json.loads(out)["unreachable_emitters"] == []


def test_plan_bad_input_exits_2(capsys: Any) -> None:
    rc, _, err = _plan(capsys, "thesis-4.4.4", "--planner", "dijkstra", "--no-plot")
    assert rc == 2 and "planner.name" in err
    rc, _, err = _plan(capsys, "no-such-scenario", "--no-plot")
    assert rc == 2 and "error" in err


def test_plan_uses_stand_off_goals(capsys: Any) -> None:
    """``hmpc plan defended-emitter``: the radar inside its zone keeps its pair, each UAV
    with an observation point outside the zone (issue 34); the budget stops are reported."""
    import math

    assert main(["plan", "defended-emitter", "--no-plot", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["budget_hits"] == {"work": 0, "clock": 0}
    assert [u["assigned_emitter"] for u in out["uavs"]] == [1, 1]
    for u in out["uavs"]:
        x, y = u["standoff_point"]
        assert math.hypot(x - 22000.0, y - 28000.0) > 6000.0
        assert u["path"][-1] == pytest.approx([x, y])
