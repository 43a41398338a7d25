"""Monte Carlo campaigns: spec validation, run ids, common random numbers, the Dask path,
1 vs 2 workers, SIGKILL and resume, failures recorded."""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hmpc.analysis.campaign import load_campaign, run_id
from hmpc.analysis.montecarlo import (
    NONDETERMINISTIC_COLUMNS,
    flatten_summary,
    resample_curve,
    run_one,
    run_sweep,
)
from hmpc.analysis.store import load_curves, load_summary
from hmpc.app.cli import main
from hmpc.core.schema import ScenarioError

SPEC = """
[campaign]
name = "test"
scenarios = ["thesis-4.6.1"]
seeds = { start = 3, count = 3 }
tuning_seeds = [1, 2]
overrides = { duration_s = 100.0 }
curve_interval_s = 10.0

[[variants]]
name = "hierarchical"
overrides = { "controller.name" = "hierarchical" }

[[variants]]
name = "myopic"
overrides = { controller = { name = "myopic" } }
"""


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("spec") / "test.toml"
    p.write_text(SPEC)
    return p


def _spec(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "c.toml"
    p.write_text(text)
    return p


# -- the spec ------------------------------------------------------------------------------

@pytest.mark.parametrize(
    ("change", "match"),
    [
        (("seeds = { start = 3, count = 3 }", "seeds = { start = 3, count = 0 }"),
         r"campaign.seeds.SeedRange.count: Input should be greater than or equal to 1"),
        (('name = "test"', 'name = "test"\ncolour = 1'), r"campaign.colour: unknown field"),
        (('"controller.name" = "hierarchical"', '"controller.name" = "greedy"'),
         r"variants\[0\] \(hierarchical\).overrides: .*controller.name: Input should be"),
        (('"controller.name" = "hierarchical"', '"control.name" = "myopic"'),
         r"variants\[0\] \(hierarchical\).overrides: control.name: 'control' is not a "),
        (("duration_s = 100.0", "seed = 4"), r"campaign.overrides: seed: the seed is set by"),
        (('name = "myopic"', 'name = "hierarchical"'), r"variants: duplicate name"),
        (('"thesis-4.6.1"', '"no-such"'), r"campaign.scenarios\[0\]: no-such: no such file"),
        (("tuning_seeds = [1, 2]", "tuning_seeds = [1, 4]"),
         r"campaign.tuning_seeds: 1 seed\(s\) \(4\) are also evaluation seeds"),
        (("tuning_seeds = [1, 2]", "tuning_seeds = [{ start = 0, count = 10 }]"),
         r"campaign.tuning_seeds: 3 seed\(s\) \(3, 4, 5\) are also evaluation seeds"),
        (("tuning_seeds = [1, 2]\n", ""), r"campaign.tuning_seeds: Field required"),
        (('name = "test"', 'name = "a b"'), r"campaign.name: String should match pattern"),
    ],
)
def test_bad_spec_names_the_field(tmp_path: Path, change: tuple[str, str], match: str) -> None:
    p = _spec(tmp_path, SPEC.replace(*change, 1))
    with pytest.raises(ScenarioError, match=match):
        load_campaign(p)


def test_builtin_campaigns_evaluate_on_seeds_tuning_never_saw() -> None:
    """Issue 31, item 5: every built-in declares its tuning seeds, with what was tuned on
    them, and none of them is an evaluation seed (the spec's check); each built-in
    scenario's own seed and the next (the digests' and development's) are tuning seeds."""
    from hmpc.analysis.campaign import builtin_campaigns
    from hmpc.config.load import load_scenario

    for name in builtin_campaigns():
        c = load_campaign(name)
        tuning, evaluation = set(c.spec.tuning_seed_list()), set(c.spec.seed_list())
        assert tuning and not tuning & evaluation and c.spec.campaign.tuning_note, name
        for scenario in c.scenario_names:
            own = load_scenario(scenario).seed
            assert {own, own + 1} <= tuning, (name, scenario)


def test_bad_spec_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = _spec(tmp_path, SPEC + '\n[report]\nbaseline = "greedy"\n')
    assert main(["sweep", str(p), "--out", str(tmp_path / "o")]) == 2
    assert "report.baseline: 'greedy' is not a variant" in capsys.readouterr().err
    assert main(["sweep", "nonexistent.toml"]) == 2
    assert main(["sweep", str(_spec(tmp_path, SPEC)), "--workers", "0"]) == 2


def test_variants_reach_fields_a_dump_leaves_out(tmp_path: Path) -> None:
    """A variant may set an option left out of a default dump (``numerics.uav_positions``)."""
    text = SPEC.replace('overrides = { controller = { name = "myopic" } }',
                        'overrides = { "numerics.uav_positions" = "advance" }', 1)
    c = load_campaign(_spec(tmp_path, text))
    assert c.configs[("thesis-4.6.1", "myopic")].numerics.parts.uav_positions == "advance"
    assert c.configs[("thesis-4.6.1", "hierarchical")].numerics.parts.uav_positions == \
        "closed-form"


def test_tasks_and_run_ids(spec_file: Path) -> None:
    c = load_campaign(spec_file)
    assert [(t.seed, t.variant) for t in c.tasks[:4]] == [
        (3, "hierarchical"), (3, "myopic"), (4, "hierarchical"), (4, "myopic")]
    assert len({t.run_id for t in c.tasks}) == 6
    assert [t.run_id for t in load_campaign(spec_file).tasks] == [t.run_id for t in c.tasks]
    t = c.tasks[1]
    assert t.scenario_json["controller"]["name"] == "myopic"
    assert t.scenario_json["seed"] == 3 and t.scenario_json["duration_s"] == 100.0
    changed = {**t.scenario_json, "duration_s": 101.0}
    assert run_id(t.scenario, t.variant, t.seed, changed) != t.run_id
    assert run_id(t.scenario, t.variant, t.seed, t.scenario_json) == t.run_id


def test_builtin_campaigns_load() -> None:
    c = load_campaign("thesis-4.6.1")
    assert len(c.tasks) == 200 and c.variant_names == ["hierarchical", "myopic"]
    assert {t.scenario_json["controller"]["name"] for t in c.tasks} == {"hierarchical", "myopic"}


# -- one run -------------------------------------------------------------------------------

def test_resample_curve() -> None:
    t = np.array([3.0, 4.0, 10.0, 20.5])
    e = np.array([1.0, 2.0, 3.0, 4.0])
    got = resample_curve(t, e, np.array([0.0, 5.0, 10.0, 20.0, 30.0]))
    np.testing.assert_array_equal(got, [np.nan, 2.0, 3.0, 3.0, 4.0])


def test_flatten_summary() -> None:
    s = {"scenario": "x", "seed": 1, "nfz_intrusions": 2, "trapped_uavs": [3],
         "emitters": [{"id": 1, "time_to_localize_s": 100.0, "final_error_m": 10.0,
                       "rms_error_last_300s_m": 20.0},
                      {"id": 2, "time_to_localize_s": None, "final_error_m": 30.0,
                       "rms_error_last_300s_m": None}],
         "uavs": [{"id": 1, "path_length_m": 5.0}, {"id": 3, "path_length_m": 7.0}]}
    row = flatten_summary(s)
    assert row["emitter_2.time_to_localize_s"] is None and row["uav_3.path_length_m"] == 7.0
    assert row["localized_all"] is False and row["time_to_localize_all_s"] is None
    assert row["final_error_mean_m"] == 20.0 and row["rms_error_last_300s_mean_m"] == 20.0
    assert row["path_length_total_m"] == 12.0 and row["n_trapped_uavs"] == 1
    s["emitters"][1]["time_to_localize_s"] = 50.0
    assert flatten_summary(s)["time_to_localize_all_s"] == 100.0


@pytest.mark.slow
def test_common_random_numbers_across_variants(spec_file: Path) -> None:
    """Same seed: the variants share the emitters' truth (and so the digest in the row);
    another seed: different truth."""
    c = load_campaign(spec_file)
    h, m, h_next = c.tasks[0], c.tasks[1], c.tasks[2]
    assert (h.seed, m.seed, h_next.seed) == (3, 3, 4) and h.variant != m.variant
    # The row's digest is the SHA-256 of the emitters' true trajectories.
    rows = [run_one(t).row for t in (h, m, h_next)]
    assert rows[0]["status"] == rows[1]["status"] == "ok"
    assert rows[0]["emitter_truth_digest"] == rows[1]["emitter_truth_digest"]
    assert rows[0]["emitter_truth_digest"] != rows[2]["emitter_truth_digest"]
    # The UAVs fly differently, so the runs are different runs.
    assert rows[0]["path_length_total_m"] != rows[1]["path_length_total_m"]


def test_run_one_records_a_failure(spec_file: Path) -> None:
    task = load_campaign(spec_file).tasks[0]
    bad = dataclasses.replace(task, scenario_json={**task.scenario_json, "duration_s": -1.0})
    out = run_one(bad)
    assert out.status == "error" and out.curves == {}
    assert "duration_s: Input should be greater than 0" in out.row["error"]
    assert "Traceback" in out.row["traceback"]


# -- sweeps on a real Dask cluster ---------------------------------------------------------

def _by_key(root: Path) -> dict[tuple[str, int], dict[str, Any]]:
    rows = load_summary(root).to_pylist()
    keyed = {(r["variant"], r["seed"]): r for r in rows}
    assert len(keyed) == len(rows), "a (variant, seed) appears more than once"
    return keyed


def _assert_same(a: Path, b: Path) -> None:
    ra, rb = _by_key(a), _by_key(b)
    assert ra.keys() == rb.keys()
    for k in ra:
        x = {c: v for c, v in ra[k].items() if c not in NONDETERMINISTIC_COLUMNS}
        y = {c: v for c, v in rb[k].items() if c not in NONDETERMINISTIC_COLUMNS}
        assert x.keys() == y.keys()
        for c in x:
            same = x[c] == y[c] or (isinstance(x[c], float) and math.isnan(x[c])
                                    and math.isnan(y[c]))
            assert same, (k, c, x[c], y[c])
    ids = sorted(r["run_id"] for r in ra.values())
    ca, cb = load_curves(a, ids), load_curves(b, ids)
    assert ca.num_rows == cb.num_rows > 0
    for col in ("emitter", "t", "error_m"):
        np.testing.assert_array_equal(ca.column(col).to_numpy(), cb.column(col).to_numpy())


@pytest.fixture(scope="module")
def client() -> Any:
    """A real LocalCluster: two worker processes."""
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster, Client(cluster) as c:
        yield c


@pytest.fixture(scope="module")
def reference(spec_file: Path, client: Any, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An uninterrupted sweep on the two-process cluster."""
    out = tmp_path_factory.mktemp("ref")
    res = run_sweep(load_campaign(spec_file), out, client=client, progress=False)
    assert (res.total, res.ran, res.failed, res.workers) == (6, 6, 0, 2)
    return out


@pytest.mark.slow
def test_dask_path_is_real(reference: Path, client: Any) -> None:
    rows = load_summary(reference).to_pylist()
    workers = {r["worker"] for r in rows}
    assert workers <= set(client.scheduler_info()["workers"]) and len(workers) == 2
    assert os.getpid() not in {r["worker_pid"] for r in rows}
    assert {r["status"] for r in rows} == {"ok"}


@pytest.mark.slow
def test_one_worker_equals_two_workers(spec_file: Path, reference: Path, tmp_path: Path) -> None:
    out = tmp_path / "one"
    assert main(["sweep", str(spec_file), "--workers", "1", "--out", str(out), "--quiet"]) == 0
    assert len({r["worker"] for r in load_summary(out).to_pylist()}) == 1
    _assert_same(out, reference)


@pytest.mark.slow
def test_sigkill_then_resume(spec_file: Path, reference: Path, client: Any,
                             tmp_path: Path) -> None:
    """Kill a sweep (driver and its workers) after its first finished run; the rerun skips
    what was written, and every (variant, seed) appears once with the reference's numbers."""
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "hmpc.app.cli", "sweep", str(spec_file), "--workers", "1",
           "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not list((out / "summary").glob("*.parquet")):
            assert proc.poll() is None and time.monotonic() < deadline, "sweep did not start"
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    n_before = len(list((out / "summary").glob("*.parquet")))
    assert 1 <= n_before < 6
    # Debris of a write cut short is never counted and is cleaned up.
    (out / "summary" / ".deadbeef.parquet.1.tmp").write_bytes(b"PAR1 half a file")
    assert main(["sweep", str(spec_file), "--scheduler", client.scheduler.address,
                 "--out", str(out), "--quiet"]) == 0
    assert not list((out / "summary").glob(".*"))
    rows = load_summary(out).to_pylist()
    assert len(rows) == 6
    assert {r["run_id"] for r in rows} == {t.run_id for t in load_campaign(spec_file).tasks}
    _assert_same(out, reference)


@pytest.mark.slow
def test_failing_run_is_recorded_and_does_not_stop(spec_file: Path, client: Any,
                                                   tmp_path: Path) -> None:
    c = load_campaign(spec_file)
    bad = dataclasses.replace(c.tasks[2], scenario_json={**c.tasks[2].scenario_json,
                                                         "record_interval_s": 0.0})
    c = dataclasses.replace(c, tasks=[c.tasks[0], bad, c.tasks[1]])
    res = run_sweep(c, tmp_path, client=client, progress=False)
    assert (res.ran, res.failed) == (3, 1)
    rows = {r["run_id"]: r for r in load_summary(tmp_path).to_pylist()}
    assert rows[bad.run_id]["status"] == "error"
    assert "record_interval_s" in rows[bad.run_id]["error"]
    assert rows[c.tasks[0].run_id]["status"] == "ok"
    assert run_sweep(c, tmp_path, client=client, progress=False).ran == 0
    again = run_sweep(c, tmp_path, client=client, progress=False, retry_failed=True)
    assert (again.ran, again.failed) == (1, 1)


@pytest.mark.slow
def test_a_small_window_runs_everything_once(spec_file: Path, reference: Path, client: Any,
                                             tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    """One run in flight per worker (2 of 6 at a time): every run is submitted as an
    earlier one finishes, once, with the reference's numbers."""
    import hmpc.analysis.montecarlo as mc

    monkeypatch.setattr(mc, "IN_FLIGHT_PER_WORKER", 1)
    res = run_sweep(load_campaign(spec_file), tmp_path, client=client, progress=False)
    assert (res.total, res.ran, res.failed) == (6, 6, 0)
    _assert_same(tmp_path, reference)


def test_a_cancelled_future_is_not_a_failed_run(spec_file: Path, tmp_path: Path) -> None:
    """A lost scheduler cancels every pending future: that must stop the sweep, not record
    thousands of error rows that a resumed sweep would then skip.  A future that fails
    otherwise (a dead worker) is recorded as the run's error."""
    from distributed.client import FutureCancelledError

    from hmpc.analysis.montecarlo import SchedulerLost, outcome_of

    task = load_campaign(spec_file).tasks[0]

    class Cancelled:
        def result(self) -> None:
            raise FutureCancelledError("hmpc-run-x", reason="scheduler-connection-lost")

    class Died:
        def result(self) -> None:
            raise RuntimeError("KilledWorker: worker died three times")

    with pytest.raises(SchedulerLost, match="same command resumes"):
        outcome_of(Cancelled(), task, tmp_path)
    out = outcome_of(Died(), task, tmp_path)
    assert (out.run_id, out.status) == (task.run_id, "error")
    assert "KilledWorker" in out.row["error"]


@pytest.mark.slow
def test_a_lost_scheduler_is_one_line_and_dask_logs_go_to_a_file(tmp_path: Path) -> None:
    """Kill the scheduler of a ``--scheduler`` sweep after its first run: stderr is hmpc's
    one line (issue 30: 36 lines of Dask tracebacks under an "unexpected" message before),
    exit 1, and Dask's own records are in ``OUT/dask.log``."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    addr = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    scheduler = subprocess.Popen(
        [sys.executable, "-c", "import asyncio\nfrom distributed import Scheduler\n"
         f"async def m():\n    async with Scheduler(port={port}, dashboard=False) as s:\n"
         "        await s.finished()\nasyncio.run(m())"], **quiet)
    worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", addr,
                               "--nthreads", "1", "--no-dashboard"], **quiet)
    out = tmp_path / "lost"
    # 40 runs: far more than run before the kill, which follows the first by ~20 ms
    spec_file = _spec(tmp_path, SPEC.replace("count = 3", "count = 20"))
    sweep = subprocess.Popen([sys.executable, "-m", "hmpc.app.cli", "sweep", str(spec_file),
                              "--scheduler", addr, "--out", str(out), "--quiet"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 90
        while not list((out / "summary").glob("*.parquet")):
            assert sweep.poll() is None and time.monotonic() < deadline, "sweep did not start"
            time.sleep(0.02)
        scheduler.kill()
        _, err = sweep.communicate(timeout=90)
    finally:
        for p in (scheduler, worker, sweep):
            p.kill()
            p.wait()
    assert sweep.returncode == 1
    assert err.splitlines() == [err.strip()], err
    assert err.startswith("hmpc: error: the Dask scheduler was lost")
    assert "unexpected" not in err and "same command resumes" in err
    assert (out / "dask.log").stat().st_size > 0
