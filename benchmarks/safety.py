"""Safety benchmark: no-fly-zone intrusions and crashes over random fields (issue 9).

Usage::

    python benchmarks/safety.py [--runs N] [--workers W] [--out DIR] [--duration S]
                                [--json PATH] [--first-seed K] [--set KEY=VALUE ...]
                                [--quiet] [--report-only]

Run ``k`` (0-based) flies field ``first_seed + k // 8`` (:func:`hmpc.analysis.fields.
valid_field`: 1-3 zones of overlapping circles, convex and concave polygons, U pockets and
mixtures; 2-6 UAVs, some started in a notch's mouth, in a pocket or just outside a zone
heading at it; 1-3 emitters, some inside a zone) in configuration ``k % 8``: both dynamics
models x (the hierarchical controller with each planner, and the myopic controller, for
which the planner plays no part).  ``--set KEY=VALUE`` (as in ``hmpc run``)
adds a dotted override to every configuration, e.g. ``--set numerics.kernels=numba`` to fly
the compiled kernels; it is part of each run's resolved scenario, so such runs have their own
ids and belong in their own DIR and record.  A field that validation rejects for any
configuration is redrawn from the next sub-seed and counted as a *rejected start*.

The runs go through the project's sweep machinery (:func:`hmpc.analysis.montecarlo.
run_sweep`, a Dask LocalCluster of ``--workers`` processes) into DIR, one atomic summary row
per run, so a killed benchmark run again with the same arguments resumes where it stopped
(a larger ``--runs`` extends it; ``--report-only`` writes the record of what is done).
A run's id hashes its fully resolved scenario, so a change of a scenario default reruns
everything; the record still counts rows of the same (seed, configuration) made before
such a change (``stale_rows``).  On each worker, after the run, the hook
:func:`hmpc.analysis.fields.oracle_row` recomputes intrusions from the recorded UAV samples
(``uavs.parquet``'s rows) with shapely, along the straight segment between consecutive
samples as well as at them.  A run that raises is a *crash* (its traceback is kept).

The record (``--json``, default ``benchmarks/results-safety.json``): runs, intrusions (runs,
segments, deepest, per configuration, each intruding run with its seed, configuration and
the scenario file that repeats it, ``DIR/flagged/<run_id>.json``: ``hmpc run FILE``),
crashes with tracebacks, rejected starts, wall time per run and the slowest runs.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

import hmpc
from hmpc.analysis.campaign import (
    Campaign,
    CampaignSection,
    CampaignSpec,
    RunTask,
    Variant,
    run_id,
)
from hmpc.analysis.fields import apply_overrides, oracle_row, valid_field
from hmpc.analysis.montecarlo import SchedulerLost, SweepResult, run_sweep
from hmpc.analysis.store import load_summary
from hmpc.app.overrides import key_value, set_overrides
from hmpc.config.load import load_scenario
from hmpc.config.scenario import parse_scenario
from hmpc.core.schema import ScenarioError

DYNAMICS = ("idealized", "fixed-wing")
PLANNERS = ("heuristic", "rollout", "exact")
ROOT = Path(__file__).resolve().parent.parent


def configurations(extra: dict[str, Any] | None = None) -> list[tuple[str, dict[str, Any]]]:
    """The 8 (name, dotted overrides) configurations: dynamics x (hierarchical x planner,
    myopic), each with the dotted overrides ``extra`` (``--set``) added."""
    out = []
    for dyn in DYNAMICS:
        for planner in PLANNERS:
            out.append((f"{dyn}.hierarchical.{planner}", {
                "dynamics.model": dyn, "controller.name": "hierarchical",
                "planner.name": planner}))
        out.append((f"{dyn}.myopic", {"dynamics.model": dyn, "controller.name": "myopic"}))
    return [(name, ov | (extra or {})) for name, ov in out]


def build_tasks(n_runs: int, first_seed: int, duration: float,
                extra: dict[str, Any] | None = None) -> tuple[
        list[RunTask], list[str], list[int]]:
    """The first ``n_runs`` runs, the rejected starts met on the way, the field seeds
    (``extra``: dotted overrides added to every configuration)."""
    configs = configurations(extra)
    n_fields = math.ceil(n_runs / len(configs))
    tasks: list[RunTask] = []
    rejected: list[str] = []
    seeds = list(range(first_seed, first_seed + n_fields))
    for seed in seeds:
        field, rej = valid_field(seed, [ov for _, ov in configs], duration_s=duration,
                                 name=f"random-field-{seed}")
        rejected += rej
        for name, ov in configs:
            scn = parse_scenario(apply_overrides(field, ov | {"seed": seed}), source=name)
            resolved = scn.model_dump(mode="json")
            tasks.append(RunTask(
                run_id=run_id(field["name"], name, seed, resolved), campaign="safety",
                scenario=field["name"], variant=name, seed=seed, overrides=ov,
                scenario_json=resolved, curve_interval_s=60.0, extra=oracle_row))
    return tasks[:n_runs], rejected, seeds


def campaign_of(tasks: list[RunTask], seeds: list[int],
                extra: dict[str, Any] | None = None) -> Campaign:
    """A :class:`Campaign` whose scenarios are generated per seed (no shared base)."""
    spec = CampaignSpec(
        campaign=CampaignSection(
            name="safety", description="benchmarks/safety.py: random no-fly-zone fields",
            scenarios=["hmpc.analysis.fields.valid_field(seed)"], seeds=seeds,
            tuning_seeds=[]),
        variants=[Variant(name=n, overrides=ov) for n, ov in configurations(extra)],
    )
    return Campaign(spec=spec, source="benchmarks/safety.py", text="", configs={},
                    tasks=tasks)


def _stats(v: list[float]) -> dict[str, float | None]:
    if not v:
        return {"n": 0, "mean": None, "median": None, "p95": None, "max": None}
    a = np.asarray(v, dtype=float)
    return {"n": len(a), "mean": float(a.mean()), "median": float(np.median(a)),
            "p95": float(np.percentile(a, 95)), "max": float(a.max())}


def summarize(out: Path, tasks: list[RunTask], rejected: list[str]) -> dict[str, Any]:
    """The benchmark record from DIR's rows (only the runs of ``tasks``)."""
    by_key = {(t.seed, t.variant): t for t in tasks}
    current = {t.run_id for t in tasks}
    chosen: dict[tuple[int, str], dict[str, Any]] = {}
    for r in load_summary(out).to_pylist():
        key = (r["seed"], r["variant"])
        if key not in by_key or r.get("campaign") != "safety":
            continue
        old = chosen.get(key)
        # The current resolution's row first, else the newest.
        if old is None or (r["run_id"] in current) > (old["run_id"] in current) or (
                (r["run_id"] in current) == (old["run_id"] in current)
                and r["finished_utc"] > old["finished_utc"]):
            chosen[key] = r
    rows = list(chosen.values())
    stale = sum(r["run_id"] not in current for r in rows)
    by_id = {r["run_id"]: by_key[(r["seed"], r["variant"])] for r in rows}
    ok = [r for r in rows if r["status"] == "ok"]
    crashes = [r for r in rows if r["status"] != "ok"]
    flagged_dir = out / "flagged"
    intr = [r for r in ok if (r.get("oracle_intrusions") or 0) > 0]
    for r in intr + crashes:
        flagged_dir.mkdir(exist_ok=True)
        (flagged_dir / f"{r['run_id']}.json").write_text(
            json.dumps(by_id[r["run_id"]].scenario_json, indent=1) + "\n")
    per_config: dict[str, dict[str, Any]] = {}
    for name, _ in configurations():
        mine = [r for r in ok if r["variant"] == name]
        per_config[name] = {
            "runs": len(mine),
            "crashes": sum(r["variant"] == name for r in crashes),
            "runs_with_intrusions": sum((r.get("oracle_intrusions") or 0) > 0 for r in mine),
            "intruding_segments": int(sum(r.get("oracle_intrusions") or 0 for r in mine)),
            "max_depth_m": max((r.get("oracle_max_depth_m") or 0.0 for r in mine), default=0.0),
            "wall_time_s": _stats([r["wall_time_s"] for r in mine]),
        }
    walls = [r["wall_time_s"] for r in ok]
    slow = sorted(ok, key=lambda r: -r["wall_time_s"])[:10]
    return {
        "runs": len(rows), "runs_ok": len(ok), "runs_planned": len(tasks),
        "stale_rows": stale,
        "fields": len({t.seed for t in tasks}),
        "intrusions": {
            "runs_with_intrusions": len(intr),
            "intruding_segments": int(sum(r["oracle_intrusions"] for r in intr)),
            "max_depth_m": max((r["oracle_max_depth_m"] for r in intr), default=0.0),
            "hmpc_in_zone_samples": int(sum(r.get("nfz_intrusions") or 0 for r in ok)),
            "runs": [{
                "run_id": r["run_id"], "seed": r["seed"], "config": r["variant"],
                "segments": r["oracle_intrusions"], "max_depth_m": r["oracle_max_depth_m"],
                "uavs": json.loads(r["oracle_intruding_uavs"]),
                "deepest": json.loads(r["oracle_intrusions_json"])[:3],
                "hmpc_in_zone_samples": r.get("nfz_intrusions"),
                "scenario_file": str(flagged_dir / f"{r['run_id']}.json"),
            } for r in sorted(intr, key=lambda r: -r["oracle_max_depth_m"])],
        },
        "crashes": {
            "count": len(crashes),
            "runs": [{"run_id": r["run_id"], "seed": r["seed"], "config": r["variant"],
                      "error": r["error"], "traceback": r["traceback"],
                      "scenario_file": str(flagged_dir / f"{r['run_id']}.json")}
                     for r in crashes],
        },
        "rejected_starts": {"count": len(rejected), "messages": rejected[:50]},
        "trapped_uavs_total": int(sum(r.get("n_trapped_uavs") or 0 for r in ok)),
        "wall_time_per_run_s": _stats(walls),
        "oracle_time_per_run_s": _stats([r.get("oracle_wall_s") or 0.0 for r in ok]),
        "per_config": per_config,
        "slowest": [{"run_id": r["run_id"], "seed": r["seed"], "config": r["variant"],
                     "wall_time_s": r["wall_time_s"],
                     "uavs": len(by_id[r["run_id"]].scenario_json["uavs"]),
                     "emitters": len(by_id[r["run_id"]].scenario_json["emitters"])}
                    for r in slow],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=40, help="number of runs (8 per field)")
    ap.add_argument("--workers", type=int, default=2, help="Dask worker processes")
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "benchmarks" / "safety",
                    help="sweep directory (resumable)")
    ap.add_argument("--duration", type=float, default=600.0, help="simulated time per run, s")
    ap.add_argument("--first-seed", type=int, default=1, help="seed of the first field")
    ap.add_argument("--json", type=Path, default=ROOT / "benchmarks" / "results-safety.json")
    ap.add_argument("--set", action="append", default=[], type=key_value,
                    metavar="KEY=VALUE", dest="set_",
                    help="dotted override added to every configuration (repeatable), e.g. "
                         "--set numerics.kernels=numba; VALUE as in hmpc run --set")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    ap.add_argument("--report-only", action="store_true",
                    help="run nothing: write the record of the runs DIR already holds")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    try:  # the paths and values checked as hmpc run --set checks them
        extra = {k: v for ov in set_overrides(load_scenario(), args.set_).values()
                 for k, v in ov.items()}
    except ScenarioError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    tasks, rejected, seeds = build_tasks(args.runs, args.first_seed, args.duration, extra)
    t_gen = time.perf_counter() - t0
    load0 = os.getloadavg()
    if args.report_only:
        sweep = SweepResult(total=len(tasks), skipped=0, ran=0, failed=0, wall_s=0.0,
                            workers=0)
    else:
        try:
            sweep = run_sweep(campaign_of(tasks, seeds, extra), args.out, workers=args.workers,
                              progress=not args.quiet, command=" ".join(sys.argv))
        except SchedulerLost as err:
            print(f"stopped: {err}", file=sys.stderr)
            return 1
        except KeyboardInterrupt:
            print(f"interrupted: what is done stays in {args.out}; the same command resumes, "
                  "--report-only writes its record", file=sys.stderr)
            return 130
    record = {
        "benchmark": "safety", "hmpc_version": hmpc.__version__,
        "machine": platform.platform(), "python": platform.python_version(),
        "cpus": os.cpu_count(), "command": " ".join(sys.argv), "out": str(args.out),
        "duration_s": args.duration, "first_seed": args.first_seed, "set": extra,
        "generation_s": t_gen,
        "sweep": {"total": sweep.total, "skipped": sweep.skipped, "ran": sweep.ran,
                  "failed": sweep.failed, "wall_s": sweep.wall_s, "workers": sweep.workers,
                  "runs_per_min": sweep.ran / sweep.wall_s * 60 if sweep.ran else None},
        "load_average_before": load0, "load_average_after": os.getloadavg(),
        **summarize(args.out, tasks, rejected),
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(record, indent=1) + "\n")
    i, c, w = record["intrusions"], record["crashes"], record["wall_time_per_run_s"]
    print(f"runs {record['runs']} (ran now {sweep.ran}, {sweep.skipped} done before, "
          f"{record['stale_rows']} from an older scenario resolution), "
          f"fields {record['fields']}, rejected starts {record['rejected_starts']['count']}")
    print(f"intrusions: {i['runs_with_intrusions']} runs, {i['intruding_segments']} segments, "
          f"deepest {i['max_depth_m']:.1f} m; crashes {c['count']}")
    if w["n"]:
        print(f"wall time per run: mean {w['mean']:.2f} s, median {w['median']:.2f} s, "
              f"max {w['max']:.2f} s; sweep {sweep.wall_s:.0f} s on {sweep.workers} workers")
    for name, pc in record["per_config"].items():
        print(f"  {name:32s} runs {pc['runs']:4d}  intruding runs "
              f"{pc['runs_with_intrusions']:3d}  deepest {pc['max_depth_m']:8.1f} m  "
              f"crashes {pc['crashes']}")
    for r in i["runs"][:10]:
        print(f"  intrusion: seed {r['seed']} {r['config']} uavs {r['uavs']} "
              f"depth {r['max_depth_m']:.1f} m  {r['scenario_file']}")
    for r in c["runs"][:10]:
        print(f"  crash: seed {r['seed']} {r['config']}: {r['error']}")
    print(f"record: {args.json}")
    return 0 if not i["runs_with_intrusions"] and not c["count"] else 1


if __name__ == "__main__":
    sys.exit(main())
