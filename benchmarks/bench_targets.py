"""Issue 13's table: every speed target, measured in one script, with the machine's load.

Usage::

    python benchmarks/bench_targets.py [--rows KEY ...] [--repeats N] [--json PATH]
                                       [--mc-runs N] [--stonesoup]

Rows (``--rows`` picks by key; default all but ``make-test``):

==============  ==========================================================================
key             what is timed
==============  ==========================================================================
run-5.5         thesis-5.5 (30 min, fixed-wing), whole run, rollout and heuristic planner
run-4.6.1       thesis-4.6.1 (25 min, idealized), whole run
decide-fw       fixed-wing decision, 4 UAVs, look-ahead on (median over thesis-5.5's ticks)
decide-id       idealized decision, 4 UAVs (median over thesis-4.6.1's ticks)
plan-4.4.4      rollout planner step on thesis-4.4.4 (4 UAVs x 2 emitters)
tick-64         controller tick, 64 UAVs / 32 emitters, fixed-wing (myopic: no planner)
rollout-64      rollout planner step, 64 / 32
milp-64         integer-program assignment, 64 / 32 (UAVs and targets in a 60 km square)
exact-64        exact planner step, 64 / 32
run-64          600 s of simulated time, 64 / 32, fixed-wing (myopic)
mc-4.6.1        Monte Carlo runs of thesis-4.6.1 on 2 Dask workers, extrapolated to 1,000
stonesoup       the decisions against Stone Soup's greedy sensor manager (optional extra)
make-test       ``make test`` wall time (slow: runs the whole suite)
startup         issue 29's rows: whole ``hmpc`` processes (thesis-5.5 rollout, thesis-4.6.1,
                the first run after ``make run``, the cold compile, ``hmpc --help``, peak
                memory), against ``--baseline-src`` back to back
                (``benchmarks/bench_startup.py``, ``benchmarks/results-startup.json``)
==============  ==========================================================================

All timings are CPU seconds of this process (``time.process_time``), best of ``--repeats``
where a row repeats, except the Monte Carlo and ``make test`` rows (wall time: they use
other processes).  The 64 / 32 field is :func:`hmpc.analysis.fields.valid_field` with seed 64
(3 zones in an 80 km square), as in ``bench_serve.py``.  Nothing here is a test: these
machines are shared, so the load average is recorded beside the numbers.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import os
import platform
import statistics
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import hmpc
from hmpc.analysis.fields import apply_overrides, valid_field
from hmpc.config.load import load_scenario
from hmpc.config.scenario import Scenario, parse_scenario
from hmpc.planning.assignment_milp import assign_teams_milp
from hmpc.planning.planner import build_planner

#: Issue 13's "now" column (CPU s on one core, before the work) and its targets.
TABLE: dict[str, tuple[str, float, float]] = {
    "run-5.5 rollout": ("thesis-5.5, 30 min, rollout, whole run", 5.3, 0.5),
    "run-5.5 heuristic": ("thesis-5.5, 30 min, heuristic, whole run", 3.9, float("nan")),
    "run-4.6.1": ("thesis-4.6.1, 25 min, whole run", 2.5, 0.3),
    "decide-fw": ("fixed-wing decision, 4 UAVs, look-ahead (median)", 1.9e-3, 0.3e-3),
    "decide-id": ("idealized decision, 4 UAVs (median)", 0.45e-3, 0.1e-3),
    "plan-4.4.4": ("planner, thesis-4.4.4, rollout, 4x2", 73e-3, 20e-3),
    "tick-64": ("64/32 fixed-wing controller tick (median)", 35e-3, 5e-3),
    "rollout-64": ("64/32 rollout planner step", 75.0, 1.0),
    "milp-64": ("64/32 integer-program assignment", 16.0, 1.0),
    "exact-64": ("64/32 exact planner step", 3.0, 0.3),
    "run-64": ("64/32, 600 s simulated, fixed-wing", 130.0, 10.0),
    "mc-4.6.1": ("1,000 Monte Carlo runs of thesis-4.6.1, 2 cores (wall)", 1200.0, 300.0),
    "make-test": ("make test (wall)", 280.0, 90.0),
}

ROWS = ("run-5.5", "run-4.6.1", "decide-fw", "decide-id", "plan-4.4.4", "tick-64",
        "rollout-64", "milp-64", "exact-64", "run-64", "mc-4.6.1", "stonesoup", "make-test",
        "startup")


def _cpu(fn: Callable[[], Any], repeats: int) -> float:
    """Best CPU time of ``repeats`` calls of ``fn``, s."""
    best = float("inf")
    for _ in range(repeats):
        c0 = time.process_time()
        fn()
        best = min(best, time.process_time() - c0)
    return best


class TimedController:
    """A controller that records the CPU time of every ``decide`` in a shared list.

    The simulation deep-copies its controller; the copy keeps the same list.
    """

    def __init__(self, inner: Any, times: list[float]) -> None:
        self.inner = inner
        self.times = times

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def __deepcopy__(self, memo: dict[int, Any]) -> TimedController:
        return TimedController(copy.deepcopy(self.inner, memo), self.times)

    def decide(self, state: Any, context: Any) -> Any:
        c0 = time.process_time()
        out = self.inner.decide(state, context)
        self.times.append(time.process_time() - c0)
        return out


def decision_times(scn: Scenario) -> list[float]:
    """CPU time of every controller decision of one run of ``scn``, s."""
    times: list[float] = []
    parts = hmpc.assemble(scn)
    parts = dataclasses.replace(parts, controller=TimedController(parts.controller, times))
    hmpc.simulate(scn, parts=parts)
    return times


def field_64(model: str = "fixed-wing", duration_s: float = 600.0) -> Scenario:
    """The 64-UAV, 32-emitter random field (myopic controller: no planner), seed 64."""
    ov = {"dynamics.model": model, "controller.name": "myopic"}
    field, _ = valid_field(64, [ov], n_uavs=64, n_emitters=32, n_zones=3, notch=False,
                           size_m=80000.0, duration_s=duration_s, name=f"field-64-{model}")
    return parse_scenario(apply_overrides(field, ov | {"seed": 64}))


def planner_step(scn: Scenario, **planner: Any) -> Callable[[], Any]:
    """One planner step on ``scn``'s start positions, with ``[planner]`` overrides."""
    cfg = scn.planner.model_copy(update=planner)
    kernels = getattr(scn.numerics, "kernels", None)  # None: older code (the baseline)
    step = build_planner(cfg) if kernels is None else build_planner(cfg, kernels=kernels)
    uavs = np.array([[u.x, u.y] for u in scn.uavs])
    targets = np.array([[e.x, e.y] for e in scn.emitters])
    zones = scn.zones()
    return lambda: step(0.0, uavs, targets, zones)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rows", nargs="*", choices=ROWS, default=None)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--mc-runs", type=int, default=20,
                    help="Monte Carlo runs actually made (then extrapolated to 1,000)")
    ap.add_argument("--duration-64", type=float, default=600.0,
                    help="simulated time of the run-64 row, s (the target is for 600 s)")
    ap.add_argument("--set", dest="overrides", action="append", default=[],
                    metavar="KEY=VALUE", help="scenario overrides for every row (numerics.*)")
    ap.add_argument("--json", type=Path, default=None,
                    help="results file: rows measured now are added under --label")
    ap.add_argument("--markdown", action="store_true",
                    help="print the stored results (--json, default "
                         "benchmarks/results-targets.json) as a Markdown table and exit")
    ap.add_argument("--baseline-src", default=None,
                    help="startup row: the src folder of the code to compare with")
    ap.add_argument("--label", default="now",
                    help="column name (e.g. 'baseline' when PYTHONPATH points at the old code)")
    args = ap.parse_args()
    if args.markdown:
        path = args.json or Path(__file__).resolve().parent / "results-targets.json"
        print(markdown(json.loads(path.read_text())))
        return
    rows = args.rows if args.rows is not None else [r for r in ROWS if r != "make-test"]
    ov = dict(kv.split("=", 1) for kv in args.overrides)

    def scenario(name: str, **more: Any) -> Scenario:
        return load_scenario(name).with_overrides(**ov, **more)

    load0 = os.getloadavg()
    res: dict[str, float] = {}
    notes: dict[str, str] = {}
    rep = args.repeats
    if "run-5.5" in rows:
        for planner in ("rollout", "heuristic"):
            scn = scenario("thesis-5.5", **{"planner.name": planner})
            res[f"run-5.5 {planner}"] = _cpu(lambda scn=scn: hmpc.simulate(scn), rep)
    if "run-4.6.1" in rows:
        scn = scenario("thesis-4.6.1")
        res["run-4.6.1"] = _cpu(lambda: hmpc.simulate(scn), rep)
    if "decide-fw" in rows:
        res["decide-fw"] = statistics.median(decision_times(scenario("thesis-5.5")))
    if "decide-id" in rows:
        res["decide-id"] = statistics.median(decision_times(scenario("thesis-4.6.1")))
    if "plan-4.4.4" in rows:
        res["plan-4.4.4"] = _cpu(planner_step(scenario("thesis-4.4.4"), name="rollout"),
                                 max(rep, 5))
    big = field_64().with_overrides(**ov) if any(r.endswith("-64") for r in rows) else None
    if "tick-64" in rows and big is not None:
        times = decision_times(big.with_overrides(duration_s=30.0))
        res["tick-64"] = statistics.median(times)
        notes["tick-64"] = f"median of {len(times)} ticks over 30 s simulated"
    if "rollout-64" in rows and big is not None:
        res["rollout-64"] = _cpu(planner_step(big, name="rollout", assignment="milp"), 1)
    if "milp-64" in rows:
        rng = np.random.default_rng(64)
        d = np.linalg.norm(rng.uniform(0, 60e3, (64, 1, 2)) - rng.uniform(0, 60e3, (1, 32, 2)),
                           axis=-1)
        gap = float(ov.get("planner.assignment_gap", 0.0))  # --set applies it here too
        res["milp-64"] = _cpu(lambda: assign_teams_milp(d, 2, gap=gap) if gap
                              else assign_teams_milp(d, 2), rep)
    if "exact-64" in rows and big is not None:
        res["exact-64"] = _cpu(planner_step(big, name="exact", assignment="milp"), rep)
    if "run-64" in rows and big is not None:
        dur = args.duration_64
        res["run-64"] = _cpu(lambda: hmpc.simulate(big.with_overrides(duration_s=dur)), 1)
        if dur != 600.0:
            res["run-64"] *= 600.0 / dur
            notes["run-64"] = f"{dur:.0f} s simulated, scaled to 600 s"
    if "mc-4.6.1" in rows:
        res["mc-4.6.1"], notes["mc-4.6.1"] = monte_carlo(args.mc_runs, ov)
    if "startup" in rows:
        import importlib.util

        spec = importlib.util.spec_from_file_location(
            "bench_startup", Path(__file__).with_name("bench_startup.py"))
        assert spec is not None and spec.loader is not None
        startup = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(startup)
        startup.main(["--json", str(Path(__file__).with_name("results-startup.json"))]
                     + (["--baseline-src", args.baseline_src] if args.baseline_src else []))
        rows = [r for r in rows if r != "startup"]
    if "make-test" in rows:
        t0 = time.perf_counter()
        subprocess.run(["make", "test"], check=True, capture_output=True)
        res["make-test"] = time.perf_counter() - t0
    if "stonesoup" in rows:
        notes["stonesoup"] = stonesoup_note()

    load1 = os.getloadavg()
    table = json.loads(args.json.read_text()) if args.json and args.json.exists() else {}
    table.setdefault("rows", {})
    for key, val in res.items():
        label, before, target = TABLE[key]
        row = table["rows"].setdefault(key, {"work": label, "issue_before": before,
                                             "target": target})
        row[args.label] = {"cpu_s": val, "note": notes.get(key, ""), "overrides": ov,
                           "load_average": [load0, load1],
                           "date": time.strftime("%Y-%m-%d %H:%M")}
    table.update(machine=platform.platform(), python=platform.python_version(),
                 cpus=os.cpu_count())
    print_table(table, [k for k in TABLE if k in res])
    for key, text in notes.items():
        if key not in res:
            print(f"{key}: {text}")
    print(f"load average before {load0}, after {load1}; {os.cpu_count()} CPUs")
    if args.json:
        args.json.write_text(json.dumps(table, indent=2) + "\n")


def print_table(table: dict[str, Any], keys: list[str]) -> None:
    """The rows ``keys`` of a results table: the issue's numbers, every measured label, and
    the speed-up of ``now`` over ``baseline`` where both were measured."""
    labels = sorted({lab for k in keys for lab in table["rows"][k]
                     if isinstance(table["rows"][k][lab], dict)},
                    key=lambda lab: (lab != "baseline", lab != "now", lab))
    print(f"{'work':52s} {'issue':>9} " + " ".join(f"{lab:>10}" for lab in labels)
          + f" {'target':>9} {'speed-up':>8}  met")
    for key in keys:
        row = table["rows"][key]
        vals = [row[lab]["cpu_s"] if lab in row else float("nan") for lab in labels]
        now = row["now"]["cpu_s"] if "now" in row else float("nan")
        base = row["baseline"]["cpu_s"] if "baseline" in row else float("nan")
        met = "-" if now != now or row["target"] != row["target"] else (
            "yes" if now <= row["target"] else "no")
        print(f"{row['work']:52s} {_fmt(row['issue_before']):>9} "
              + " ".join(f"{_fmt(v):>10}" for v in vals)
              + f" {_fmt(row['target']):>9} {base / now:8.1f}x  {met}")


def markdown(table: dict[str, Any]) -> str:
    """The stored rows as a Markdown table: the issue's number, baseline, now, fast, the two
    speed-ups over the baseline, the target, and whether the better of ``now`` and ``fast``
    meets it.  Met is judged by speed-up, not by absolute time: the issue asks for
    ``issue / target`` times faster, measured against the baseline on the same machine (the
    absolute numbers depend on the machine's load)."""
    out = ["| work | issue | baseline | now | fast | speed-up now / fast | target | met |",
           "|---|---|---|---|---|---|---|---|"]
    for key in TABLE:
        row = table["rows"].get(key)
        if row is None:
            continue
        v = {lab: row[lab]["cpu_s"] if lab in row else float("nan")
             for lab in ("baseline", "now", "fast")}
        measured = [x for x in (v["now"], v["fast"]) if x == x]
        best = min(measured) if measured else float("nan")
        target = row["target"]
        need = row["issue_before"] / target
        got = v["baseline"] / best
        met = "-" if need != need or got != got else (
            "yes" if got >= need else f"no: {got:.1f}x of {need:.0f}x")
        ratios = " / ".join(f"{v['baseline'] / v[lab]:.1f}x" if v[lab] == v[lab] else "-"
                            for lab in ("now", "fast"))
        notes = "; ".join(dict.fromkeys(row[lab]["note"] for lab in ("baseline", "now", "fast")
                                        if lab in row and row[lab]["note"]))
        out.append(f"| {row['work']}{' (' + notes + ')' if notes else ''} | "
                   f"{_fmt(row['issue_before'])} | {_fmt(v['baseline'])} | {_fmt(v['now'])} | "
                   f"{_fmt(v['fast'])} | {ratios} | {_fmt(target)} | {met} |")
    return "\n".join(out)


def _fmt(v: float) -> str:
    if v != v:
        return "-"
    return f"{v * 1e3:.2f} ms" if v < 1.0 else f"{v:.2f} s"


def _warm_worker(task: Any) -> None:
    """One short run of ``task`` in a Dask worker: its imports and kernel loads."""
    from hmpc.analysis.montecarlo import run_one

    run_one(task)


def monte_carlo(n_runs: int, ov: dict[str, str] | None = None) -> tuple[float, str]:
    """Wall time of ``n_runs`` runs of the thesis-4.6.1 campaign on a 2-worker Dask cluster,
    scaled to 1,000 runs (cluster start-up counted once); ``ov``: the ``--set`` overrides,
    applied to every run's scenario."""
    from distributed import Client, LocalCluster

    from hmpc.analysis.campaign import load_campaign
    from hmpc.analysis.montecarlo import run_sweep

    full = load_campaign("thesis-4.6.1")
    tasks = full.tasks[:n_runs]
    if ov:
        tasks = [dataclasses.replace(t, run_id=f"{t.run_id}-fast",
                                     scenario_json=apply_overrides(t.scenario_json, ov))
                 for t in tasks]
    camp = dataclasses.replace(full, tasks=tasks)
    # every worker's first run imports hmpc (and numba, and loads the compiled kernels
    # from numba's cache): once per worker in a sweep of any size, so it is start-up,
    # measured and counted once, not scaled with the runs
    warm = dataclasses.replace(tasks[0], run_id=f"{tasks[0].run_id}-warm",
                               scenario_json=apply_overrides(tasks[0].scenario_json,
                                                             {"duration_s": 30.0}))
    t0 = time.perf_counter()
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster, Client(cluster) as client:
        client.run(_warm_worker, warm)
        startup = time.perf_counter() - t0
        with tempfile.TemporaryDirectory() as d:
            t1 = time.perf_counter()
            r = run_sweep(camp, Path(d), client=client, progress=False)
            runs = time.perf_counter() - t1
    if r.failed:
        raise RuntimeError(f"{r.failed} Monte Carlo runs failed")
    n = len(camp.tasks)
    return startup + runs * 1000 / n, (f"{n} runs in {runs:.1f} s + {startup:.1f} s start-up "
                                       "(cluster and each worker's first imports), "
                                       "scaled to 1,000")


def stonesoup_note() -> str:
    try:
        import stonesoup  # type: ignore[import-not-found]  # noqa: F401
    except ImportError:
        return ("Stone Soup is not installed (optional: pip install stonesoup==1.9.1); "
                "the side-by-side rows are not measured")
    return ("Stone Soup is installed: the side-by-side rows are measured by "
            "benchmarks/bench_stonesoup.py")


if __name__ == "__main__":
    main()
