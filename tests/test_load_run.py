"""hmpc.load_run (issue 32, item 3): a run directory read back is the run: the same summary,
tables and plans, bit for bit."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import hmpc
from hmpc.config.load import load_scenario


def _same_table(a: Any, b: Any, name: str) -> None:
    """Equal schemas (metadata included) and columns, NaN equal to NaN (pyarrow's equals
    says NaN != NaN)."""
    assert a.schema.equals(b.schema, check_metadata=True), name
    for col in b.column_names:
        x, y = a.column(col).combine_chunks(), b.column(col).combine_chunks()
        if pa.types.is_floating(y.type):
            assert np.array_equal(x.to_numpy(zero_copy_only=False),
                                  y.to_numpy(zero_copy_only=False), equal_nan=True), (name, col)
        else:
            assert x.equals(y), (name, col)


@pytest.mark.parametrize(("name", "overrides"), [
    ("thesis-5.5", {"duration_s": 200.0}),
    ("defended-emitter", {"duration_s": 200.0}),
    ("clutter", {"duration_s": 150.0}),
])
def test_a_run_directory_reads_back_into_the_same_run(
        tmp_path: Path, name: str, overrides: dict[str, float]) -> None:
    res = hmpc.simulate(load_scenario(name).with_overrides(**overrides))
    out = res.write(tmp_path / "run", plots=False)
    back = hmpc.load_run(out)
    stored = json.loads((out / "summary.json").read_text())
    assert json.dumps(back.summary(), sort_keys=True) == json.dumps(stored, sort_keys=True)
    for table, tab in back.tables().items():
        _same_table(tab, pq.read_table(out / f"{table}.parquet"), table)
    assert len(back.plans) == len(res.plans) > 0
    for a, b in zip(res.plans, back.plans, strict=True):
        assert a.time == b.time and a.cost == b.cost and a.target_ids == b.target_ids
        assert np.array_equal(a.assignment, b.assignment)
        assert np.array_equal(a.lengths, b.lengths)
        assert np.array_equal(a.legs, b.legs, equal_nan=True)
        assert (a.fallback is None) == (b.fallback is None)
        if a.fallback is not None:
            assert np.array_equal(a.fallback, b.fallback)
        if a.goals is not None:
            assert np.array_equal(a.goals, b.goals, equal_nan=True)
        for p, q in zip(a.paths, b.paths, strict=True):
            assert (p is None and q is None) or np.array_equal(p, q)
        assert a.budget_hits == b.budget_hits and a.assignment_gap == b.assignment_gap


def test_plans_table_names_the_emitters(tmp_path: Path) -> None:
    """plans.parquet's target column holds emitter ids: the UAV's assigned_emitter in the
    uavs table at the plan's own time (the tick samples right after it replans)."""
    res = hmpc.simulate(load_scenario("thesis-4.6.1").with_overrides(duration_s=200.0))
    out = res.write(tmp_path / "run", plots=False)
    plans = pq.read_table(out / "plans.parquet").to_pydict()
    uavs = pq.read_table(out / "uavs.parquet").to_pydict()
    at = {(t, u): e for t, u, e in zip(uavs["t"], uavs["uav"], uavs["assigned_emitter"],
                                       strict=True)}
    checked = 0
    for t, uav, target, targets in zip(plans["t"], plans["uav"], plans["target"],
                                       plans["targets"], strict=True):
        assert target is None or target in targets
        if (t, uav) in at:
            assert at[(t, uav)] == target
            checked += 1
    assert checked >= 4 and set(plans["target"]) - {None} <= {1, 2}


def test_not_a_run_directory(tmp_path: Path) -> None:
    from hmpc.io.export import RunDirError

    with pytest.raises(RunDirError, match="no such directory"):
        hmpc.load_run(tmp_path / "nothing")
