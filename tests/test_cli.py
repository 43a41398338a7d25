"""`hmpc run` writes the design.md contract, and `scenario.json` reproduces the run."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest

from hmpc.cli import main

COLUMNS = {
    "uavs": {"t", "uav", "x", "y", "vx", "vy", "heading", "assigned_emitter"},
    "emitters": {"t", "emitter", "x", "y"},
    "tracks": {"t", "emitter", "x", "y", "vx", "vy", "pxx", "pxy", "pyy"},
    "detections": {"t", "uav", "emitter", "bearing", "range", "zx", "zy"},
}


def _run(args: list[str]) -> int:
    return main(["run", *args, "--quiet"])


def test_run_writes_contract_and_reproduces(
    tmp_path: Path, write_json: Any, minimal: dict[str, Any]
) -> None:
    src = write_json(minimal)
    out = tmp_path / "a"
    assert _run([str(src), "--out", str(out), "--duration", "120", "--seed", "5"]) == 0
    for name, cols in COLUMNS.items():
        table = pq.read_table(out / f"{name}.parquet")
        assert cols <= set(table.column_names), name
        assert table.num_rows > 0, name
    assert (out / "plots" / "trajectories.png").stat().st_size > 10_000
    assert (out / "plots" / "errors.png").stat().st_size > 10_000
    summary = json.loads((out / "summary.json").read_text())
    for key in ("scenario", "seed", "planner", "controller", "dynamics", "sim_time_s",
                "wall_time_s", "nfz_intrusions", "emitters", "uavs"):
        assert key in summary
    assert summary["seed"] == 5 and summary["sim_time_s"] == 120.0
    for key in ("id", "first_detection_s", "time_to_localize_s", "final_error_m",
                "rms_error_last_300s_m"):
        assert key in summary["emitters"][0]
    for key in ("id", "path_length_m", "min_emitter_range_m", "final_assignment"):
        assert key in summary["uavs"][0]
    resolved = json.loads((out / "scenario.json").read_text())
    assert resolved["controller"]["k_d"] == 0.001 and resolved["duration_s"] == 120.0
    # Re-running the resolved scenario reproduces the run exactly.
    out2 = tmp_path / "b"
    assert _run([str(out / "scenario.json"), "--out", str(out2), "--no-plots"]) == 0
    again = json.loads((out2 / "summary.json").read_text())
    summary.pop("wall_time_s")
    again.pop("wall_time_s")
    assert again == summary
    for name in COLUMNS:
        assert pq.read_table(out / f"{name}.parquet").equals(
            pq.read_table(out2 / f"{name}.parquet")
        )


def test_assigned_emitter_is_nullable(tmp_path: Path, write_json: Any,
                                      minimal: dict[str, Any]) -> None:
    out = tmp_path / "m"
    assert _run([str(write_json(minimal)), "--out", str(out), "--controller", "myopic",
                 "--duration", "30", "--no-plots"]) == 0
    col = pq.read_table(out / "uavs.parquet").column("assigned_emitter")
    assert col.null_count == col.length()  # the myopic controller assigns nothing
    assert json.loads((out / "summary.json").read_text())["planner"] == "none"


def test_schema_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["schema"]) == 0
    assert "no_fly_zones" in json.loads(capsys.readouterr().out)["properties"]


def test_another_process_gives_identical_tables(
    tmp_path: Path, write_json: Any, minimal: dict[str, Any]
) -> None:
    import os
    import subprocess
    import sys

    src = write_json(minimal)
    here, there = tmp_path / "here", tmp_path / "there"
    assert _run([str(src), "--out", str(here), "--duration", "60", "--no-plots"]) == 0
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    subprocess.run(
        [sys.executable, "-m", "hmpc.cli", "run", str(src), "--out", str(there), "--duration",
         "60", "--no-plots", "--quiet"], check=True, env=env,
    )
    for name in COLUMNS:
        assert pq.read_table(here / f"{name}.parquet").equals(
            pq.read_table(there / f"{name}.parquet")
        )
