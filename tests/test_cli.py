"""`hmpc run` writes the design.md contract, and `scenario.json` reproduces the run."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest

from hmpc.app.cli import main

COLUMNS = {
    "uavs": {"t", "uav", "x", "y", "vx", "vy", "heading", "assigned_emitter"},
    "emitters": {"t", "emitter", "x", "y"},
    "tracks": {"t", "emitter", "x", "y", "vx", "vy", "pxx", "pxy", "pyy"},
    "detections": {"t", "uav", "emitter", "bearing", "range", "zx", "zy"},
}


def _run(args: list[str]) -> int:
    return main(["run", *args, "--quiet"])


@pytest.mark.slow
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
    assert sorted(p.name for p in (out / "plots").iterdir()) == [
        "errors.png", "pair_geometry.png", "terminal.png", "trajectories.png"]
    summary = json.loads((out / "summary.json").read_text())
    import hmpc
    from hmpc.version import git_commit

    assert summary["hmpc_version"] == hmpc.__version__
    assert summary["git_commit"] == git_commit()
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


@pytest.mark.slow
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
        [sys.executable, "-m", "hmpc.app.cli", "run", str(src), "--out", str(there), "--duration",
         "60", "--no-plots", "--quiet"], check=True, env=env,
    )
    for name in COLUMNS:
        assert pq.read_table(here / f"{name}.parquet").equals(
            pq.read_table(there / f"{name}.parquet")
        )


# ---------------------------------------------------------------- output directories


def _siblings(out: Path) -> list[str]:
    """Names beside ``out`` other than the scenario file (leftover temporary folders)."""
    return sorted(p.name for p in out.parent.iterdir() if p.name != "scn.json")


def test_existing_non_empty_out_refused_without_force(
    tmp_path: Path, write_json: Any, minimal: dict[str, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "o"
    (out / "plots").mkdir(parents=True)
    (out / "plots" / "terminal.png").write_bytes(b"old")
    assert _run([str(write_json(minimal)), "--out", str(out), "--duration", "10"]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "not empty" in err and "--force" in err
    assert (out / "plots" / "terminal.png").read_bytes() == b"old"  # untouched
    assert _siblings(out) == ["o"]


def test_force_replaces_out_whole(tmp_path: Path, write_json: Any,
                                  minimal: dict[str, Any]) -> None:
    out = tmp_path / "o"
    (out / "plots").mkdir(parents=True)
    (out / "plots" / "terminal.png").write_bytes(b"old")  # from an older run
    (out / "notes.txt").write_text("stale")
    assert _run([str(write_json(minimal)), "--out", str(out), "--duration", "10", "--no-plots",
                 "--force"]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "commands.parquet", "detections.parquet", "emitters.parquet", "plans.parquet",
        "plots", "scenario.json",
        "summary.json", "tracks.parquet", "uavs.parquet",
    ]
    assert list((out / "plots").iterdir()) == []
    assert _siblings(out) == ["o"]


def test_empty_out_accepted_and_file_refused(
    tmp_path: Path, write_json: Any, minimal: dict[str, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    src = str(write_json(minimal))
    empty = tmp_path / "empty"
    empty.mkdir()
    assert _run([src, "--out", str(empty), "--duration", "10", "--no-plots"]) == 0
    assert (empty / "summary.json").exists()
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert _run([src, "--out", str(afile), "--duration", "10", "--no-plots", "--force"]) == 2
    assert "exists and is not a directory" in capsys.readouterr().err
    assert afile.read_text() == "x"


def test_failure_while_writing_leaves_no_directory(
    tmp_path: Path, write_json: Any, minimal: dict[str, Any], monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """An error after scenario.json was written: no DIR and no temporary folder remain."""
    import hmpc.io.outputs

    def broken(out: Path, tables: Any) -> None:
        (out / "uavs.parquet").write_bytes(b"half")
        raise OSError("disk full")

    monkeypatch.setattr(hmpc.io.outputs, "write_tables", broken)
    out = tmp_path / "o"
    assert _run([str(write_json(minimal)), "--out", str(out), "--duration", "10"]) == 1
    err = capsys.readouterr().err
    assert err.strip().splitlines()[-1] == ("hmpc: error: unexpected OSError: disk full "
                                            "(--debug shows the traceback)")
    assert "Traceback" not in err
    assert _siblings(out) == []
    # The same failure over an existing DIR with --force leaves the old DIR as it was.
    out.mkdir()
    (out / "keep.txt").write_text("old")
    assert _run([str(write_json(minimal)), "--out", str(out), "--duration", "10",
                 "--force"]) == 1
    assert [p.name for p in out.iterdir()] == ["keep.txt"] and _siblings(out) == ["o"]


# ---------------------------------------------------------------- unexpected errors


def test_unexpected_error_is_one_line_exit_1(monkeypatch: pytest.MonkeyPatch,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    import hmpc.app.cli

    def boom() -> int:
        raise RuntimeError("boom\nsecond line")

    monkeypatch.setattr(hmpc.app.cli, "_cmd_scenarios", boom)
    assert main(["scenarios"]) == 1
    err = capsys.readouterr().err
    assert err == "hmpc: error: unexpected RuntimeError: boom (--debug shows the traceback)\n"
    assert main(["--debug", "scenarios"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "RuntimeError: boom" in err


def test_unexpected_error_in_a_subcommand_module(monkeypatch: pytest.MonkeyPatch,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    import hmpc.app.commands.plan

    def boom(args: Any) -> int:
        raise IndexError("index 0 is out of bounds")

    monkeypatch.setattr(hmpc.app.commands.plan, "run", boom)
    assert main(["plan", "thesis-4.4.4"]) == 1
    err = capsys.readouterr().err
    assert "unexpected IndexError: index 0 is out of bounds" in err and "Traceback" not in err


def test_current_directory_never_replaced(
    tmp_path: Path, write_json: Any, minimal: dict[str, Any], monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    src = str(write_json(minimal))
    monkeypatch.chdir(tmp_path)
    for out in (".", str(tmp_path.parent)):
        assert _run([src, "--out", out, "--duration", "10", "--no-plots", "--force"]) == 2
        assert "current directory or one of its parents" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scn.json"]


def test_stability_refuses_a_non_empty_out_before_working(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "st"
    out.mkdir()
    (out / "figure_6_1.png").write_bytes(b"old")
    assert main(["stability", "--out", str(out)]) == 2
    assert "not empty; use --force" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["figure_6_1.png"]


def test_run_warns_about_narrow_passages(
    tmp_path: Path, write_json: Any, minimal: dict[str, Any], capsys: Any
) -> None:
    minimal["dynamics"] = {"model": "fixed-wing"}
    minimal["no_fly_zones"] = [{"name": "twin", "circles": [
        {"x": 5000.0, "y": 15000.0, "radius": 2000.0},
        {"x": 8000.0, "y": 15000.0, "radius": 2000.0}]}]
    out = tmp_path / "w"
    assert _run([str(write_json(minimal)), "--out", str(out), "--duration", "30",
                 "--no-plots"]) == 0
    err = capsys.readouterr().err
    assert "hmpc: warning: no_fly_zones: 2 concavities of no-fly zone 'twin'" in err
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["warnings"]) == 1 and "'twin'" in summary["warnings"][0]


# ---------------------------------------------------------------- --version


def test_version_flag(capsys: pytest.CaptureFixture[str]) -> None:
    import hmpc

    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out == f"hmpc {hmpc.__version__}\n"


@pytest.mark.slow
def test_version_flag_in_a_subprocess() -> None:
    import os
    import subprocess
    import sys

    import hmpc

    src = str(Path(__file__).resolve().parents[1] / "src")
    done = subprocess.run([sys.executable, "-m", "hmpc", "--version"], capture_output=True,
                          text=True, check=True, env={**os.environ, "PYTHONPATH": src})
    assert done.stdout == f"hmpc {hmpc.__version__}\n"


def test_version_info_never_fails(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import hmpc
    import hmpc.version as v

    v.git_commit.cache_clear()
    try:
        info = v.version_info()
        assert info["hmpc_version"] == hmpc.__version__
        sha = info["git_commit"]
        assert sha is None or (isinstance(sha, str) and 4 <= len(sha) <= 40)
        v.git_commit.cache_clear()
        monkeypatch.setattr(v, "_SOURCE", tmp_path)  # not inside a git checkout
        assert v.version_info()["git_commit"] is None
        v.git_commit.cache_clear()
        monkeypatch.setattr(v, "_SOURCE", Path(v.__file__).resolve().parent)
        monkeypatch.setenv("PATH", str(tmp_path))  # no git program
        assert v.git_commit() is None
        v.git_commit.cache_clear()
        monkeypatch.setattr(v, "_SOURCE", tmp_path / "site-packages" / "hmpc")
        assert v.git_commit() is None
    finally:
        v.git_commit.cache_clear()


# ---------------------------------------------------------------- --set


def test_set_overrides_the_resolved_scenario(
    tmp_path: Path, write_json: Any, minimal: dict[str, Any]
) -> None:
    out = tmp_path / "s"
    assert _run([str(write_json(minimal)), "--out", str(out), "--no-plots",
                 "--set", "controller.k_d=0.002", "--set", "planner.name=rollout",
                 "--set", "duration_s=20", "--set", "dynamics.allow_stop=false",
                 "--set", "controller={k_v = 2.5}", "--set", "localize_threshold_m=300",
                 "--set", "seed=9", "--set", "planner.name=exact", "--seed", "4"]) == 0
    resolved = json.loads((out / "scenario.json").read_text())
    assert resolved["controller"]["k_d"] == 0.002
    assert resolved["controller"]["k_v"] == 2.5  # a table sets only its fields
    assert resolved["planner"]["name"] == "exact"  # later --set wins
    assert resolved["duration_s"] == 20.0
    assert resolved["dynamics"]["allow_stop"] is False
    assert resolved["localize_threshold_m"] == 300.0
    assert resolved["seed"] == 4  # the explicit flag wins over --set
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seed"] == 4 and summary["sim_time_s"] == 20.0


def test_set_values_are_toml() -> None:
    from hmpc.app.overrides import parse_set_value

    assert parse_set_value("600") == 600 and parse_set_value("1e-3") == 1e-3
    assert parse_set_value("false") is False and parse_set_value("rollout") == "rollout"
    assert parse_set_value('"123"') == "123" and parse_set_value("[1, 2]") == [1, 2]
    assert parse_set_value("{k_d = 1.0}") == {"k_d": 1.0}
    assert parse_set_value("a\nb = 1") == "a\nb = 1"
    with pytest.raises(ValueError, match="not a valid TOML value"):
        parse_set_value("[1, 2")


def test_set_reaches_fields_a_dump_leaves_out_at_their_default(
    tmp_path: Path, write_json: Any, minimal: dict[str, Any]
) -> None:
    """The backend's parts (``numerics.uav_positions``, ``numerics.kernels``) are not in a
    default dump (None: the backend's), but ``--set`` must still reach them, and a part set
    is kept, even at its backend's value."""
    out = tmp_path / "s"
    assert _run([str(write_json(minimal)), "--out", str(out), "--no-plots",
                 "--set", "duration_s=20", "--set", "numerics.uav_positions=closed-form",
                 "--set", "numerics.kernels=numpy"]) == 0
    numerics = json.loads((out / "scenario.json").read_text())["numerics"]
    assert numerics["uav_positions"] == "closed-form"
    assert numerics["kernels"] == "numpy"
    assert "crossings" not in numerics and "lookahead_table" not in numerics


@pytest.mark.parametrize("args, message", [
    (["--set", "controller.k_dd=1"],
     "hmpc: error: --set controller.k_dd=1: controller.k_dd: unknown field (did you mean "
     "controller.k_d?)"),
    (["--set", "contrl.k_d=1"], "--set contrl.k_d=1: contrl.k_d: unknown section"),
    (["--set", "controller.k_d=-1"],
     "hmpc: error: --set controller.k_d=-1: minimal: controller.k_d: Input should be "
     "greater than 0"),
    (["--set", "duration_s=100", "--set", "dynamics.allow_stop=maybe"],
     "hmpc: error: --set dynamics.allow_stop=maybe: minimal: dynamics.allow_stop: Input "
     "should be a valid boolean"),
    (["--set", "controller={k_v = 0}"], "--set controller={k_v = 0}: minimal: controller.k_v:"),
    (["--set", "uavs.0.x=100"], "--set uavs.0.x=100: uavs.0.x: 'uavs' is a list"),
    (["--set", "duration_s.x=1"], "--set duration_s.x=1: duration_s.x: 'duration_s' is not a "
                                  "section"),
    (["--set", "name=123"], "--set name=123: minimal: name: Input should be a valid string "
                            "(quote it"),
    (["--set", "x=[1"], "--set x=[1: not a valid TOML value"),
    (["--set", "duration_s"], "hmpc: error: argument --set: expected KEY=VALUE"),
    (["--set", "=1"], "hmpc: error: argument --set: expected KEY=VALUE"),
])
def test_set_errors_name_the_flag(
    tmp_path: Path, write_json: Any, minimal: dict[str, Any],
    capsys: pytest.CaptureFixture[str], args: list[str], message: str,
) -> None:
    out = tmp_path / "bad"
    try:
        rc = _run([str(write_json(minimal)), "--out", str(out), "--no-plots", *args])
    except SystemExit as stop:  # argparse's own errors
        rc = int(stop.code or 0)
    assert rc == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()


def test_set_error_of_a_flag_is_not_blamed_on_set(
    tmp_path: Path, write_json: Any, minimal: dict[str, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    assert _run([str(write_json(minimal)), "--out", str(tmp_path / "o"), "--no-plots",
                 "--set", "controller.k_d=0.002", "--duration", "-5"]) == 2
    err = capsys.readouterr().err
    assert "hmpc: error: minimal: duration_s: Input should be greater than 0" in err
    assert "--set" not in err


def test_quiet_run_still_says_where_the_outputs_are(
    tmp_path: Path, write_json: Any, minimal: dict[str, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "o"
    assert _run([str(write_json(minimal)), "--out", str(out), "--duration", "10",
                 "--no-plots"]) == 0
    captured = capsys.readouterr()
    assert captured.out == f"outputs in {out}\n"  # that line only: no table
    assert captured.err == ""  # no progress bar
    assert (out / "summary.json").exists()


@pytest.mark.slow
def test_reused_out_keeps_no_plot_of_the_older_run(
    tmp_path: Path, write_json: Any, minimal: dict[str, Any]
) -> None:
    out = tmp_path / "o"
    # 120 s of the minimal scenario: a pair forms around emitter 1 (all four plots) ...
    assert _run([str(write_json(minimal)), "--out", str(out), "--duration", "120"]) == 0
    names = ["errors.png", "pair_geometry.png", "terminal.png", "trajectories.png"]
    assert sorted(p.name for p in (out / "plots").iterdir()) == names
    # ... an emitter out of every UAV's range: no track, no pair, no assignment
    far = {**minimal, "emitters": [{"id": 1, "x": 0.0, "y": 900_000.0}]}
    assert _run([str(write_json(far, "far.json")), "--out", str(out), "--duration", "30",
                 "--force"]) == 0
    assert sorted(p.name for p in (out / "plots").iterdir()) == ["errors.png", "trajectories.png"]
    assert json.loads((out / "summary.json").read_text())["emitters"][0]["first_detection_s"] \
        is None


@pytest.mark.parametrize(("name", "folder"), [("../../escape", "escape"), ("/abs/x", "abs_x"),
                                              ("..", "scenario")])
def test_a_scenario_name_is_a_label_never_a_path(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, write_json: Any, minimal: dict[str, Any],
    name: str, folder: str,
) -> None:
    """Issue 30: the default output folder came from the name unchecked, so a scenario file
    named "../../x" or "/abs/x" wrote outside runs/."""
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    src = write_json({**minimal, "name": name, "duration_s": 10.0})
    assert _run([str(src), "--no-plots"]) == 0
    made = sorted(p.name for p in (work / "runs").iterdir())
    assert len(made) == 1 and made[0].startswith(f"{folder}-"), made
    # every summary.json written is the one under runs/ (before: ../../escape-<stamp>
    # landed in tmp_path/a, and /abs/x-<stamp> at the root)
    written = [p.parent for p in tmp_path.rglob("summary.json")]
    assert written == [work / "runs" / made[0]]
    assert not Path("/abs").exists()


def test_force_refuses_an_out_that_holds_the_input(
    tmp_path: Path, write_json: Any, minimal: dict[str, Any],
    capsys: pytest.CaptureFixture[str],
) -> None:
    """Issue 30: `--force --out DIR`, where DIR held the input scenario, deleted the input."""
    out = tmp_path / "o"
    out.mkdir()
    src = out / "scenario.json"
    src.write_text(json.dumps({**minimal, "duration_s": 10.0}))
    assert _run([str(src), "--out", str(out), "--force", "--no-plots"]) == 2
    assert "an input of this run" in capsys.readouterr().err
    assert src.exists()
    # the same file beside --out is fine
    assert _run([str(src), "--out", str(tmp_path / "p"), "--force", "--no-plots"]) == 0


def test_a_run_removes_the_partial_folders_of_dead_processes(
    tmp_path: Path, write_json: Any, minimal: dict[str, Any],
) -> None:
    """Issue 30: SIGKILL left .NAME.PID-HEX.partial folders that nothing cleaned up."""
    import os
    import subprocess
    import sys

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    pid = int(dead.stdout)  # a process that has exited
    stale = [tmp_path / f".o.{pid}-0123abcd.partial", tmp_path / f".o.{pid}-89abcdef.old"]
    live = tmp_path / f".o.{os.getpid()}-00000000.partial"  # this process: alive
    other = tmp_path / f".p.{pid}-0123abcd.partial"  # another output's
    for d in (*stale, live, other):
        d.mkdir()
        (d / "summary.json").write_text("{}")
    src = write_json({**minimal, "duration_s": 10.0})
    assert _run([str(src), "--out", str(tmp_path / "o"), "--no-plots"]) == 0
    assert not any(d.exists() for d in stale)
    assert live.exists() and other.exists()
    assert (tmp_path / "o" / "summary.json").exists()


def test_a_second_run_into_the_same_out_is_refused_while_the_first_writes(
    tmp_path: Path, write_json: Any, minimal: dict[str, Any],
    capsys: pytest.CaptureFixture[str],
) -> None:
    """Issue 30: two simultaneous --force runs to one --out both exited 0, the last one
    winning.  The first holds a lock beside DIR while it writes."""
    from hmpc.io.outputs import out_lock

    out = tmp_path / "o"
    src = write_json({**minimal, "duration_s": 10.0})
    with out_lock(out.resolve()):  # as a run that is writing o holds it
        assert _run([str(src), "--out", str(out), "--force", "--no-plots"]) == 2
        assert "being written by another hmpc run" in capsys.readouterr().err
        assert not out.exists()
    assert _run([str(src), "--out", str(out), "--force", "--no-plots"]) == 0
    assert not (tmp_path / ".o.lock").exists()  # removed at the end
    assert (out / "summary.json").exists()


def test_a_closed_pipe_is_not_an_error() -> None:
    """``hmpc plan --json | head -1``: the reader closes the pipe; hmpc exits 141 (as a
    shell's SIGPIPE) without a message (it said "unexpected BrokenPipeError", exit 1)."""
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "hmpc.app.cli", "plan", "thesis-4.4.4",
                             "--no-plot", "--json"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # before hmpc writes anything (it plans first, for ~1 s)
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141, err
    assert err == ""
