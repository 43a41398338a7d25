"""Campaign throughput: runs per minute of the thesis-4.6.1 campaign, and worker scaling.

Usage: ``python benchmarks/bench_sweep.py [--seeds N] [--json PATH]``.

The first ``2 N`` runs of the built-in ``thesis-4.6.1`` campaign (hierarchical and myopic,
seeds 1..N, full 25-minute runs) are run three ways, each into a fresh directory:
in-process and serially (no Dask: the cost of the runs alone), then by ``run_sweep`` on a
``LocalCluster`` of 1 and of 2 worker processes.  Cluster start-up is timed apart from the
runs.  The machine's load average is recorded, since other work on a shared machine slows
everything.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import tempfile
import time
from pathlib import Path

from hmpc.analysis.campaign import load_campaign
from hmpc.analysis.montecarlo import run_one, run_sweep


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    from distributed import Client, LocalCluster

    full = load_campaign("thesis-4.6.1")
    camp = dataclasses.replace(full, tasks=full.tasks[: 2 * args.seeds])
    n = len(camp.tasks)
    load0 = os.getloadavg()
    res: dict[str, dict[str, float]] = {}
    t0 = time.perf_counter()
    for t in camp.tasks:
        assert run_one(t).status == "ok"
    dt = time.perf_counter() - t0
    res["serial, no Dask"] = {"runs": n, "seconds": dt, "runs_per_min": n / dt * 60}
    for w in (1, 2):
        t0 = time.perf_counter()
        with LocalCluster(n_workers=w, threads_per_worker=1, processes=True,
                          dashboard_address=":0") as cluster, Client(cluster) as client:
            startup = time.perf_counter() - t0
            with tempfile.TemporaryDirectory() as d:
                t1 = time.perf_counter()
                r = run_sweep(camp, Path(d), client=client, progress=False)
                dt = time.perf_counter() - t1
        assert r.failed == 0 and r.ran == n
        res[f"LocalCluster, {w} worker{'s' * (w > 1)}"] = {
            "runs": n, "seconds": dt, "runs_per_min": n / dt * 60, "startup_s": startup}
    one, two = (res[f"LocalCluster, {k}"]["runs_per_min"] for k in ("1 worker", "2 workers"))
    print(f"{'case':24s} {'runs':>5} {'seconds':>8} {'runs/min':>9} {'start-up s':>11}")
    for k, v in res.items():
        print(f"{k:24s} {v['runs']:5.0f} {v['seconds']:8.1f} {v['runs_per_min']:9.1f} "
              f"{v.get('startup_s', float('nan')):11.1f}")
    print(f"scaling 1 -> 2 workers: x{two / one:.2f}; load average before: {load0}")
    if args.json:
        args.json.write_text(json.dumps({
            "machine": platform.platform(), "python": platform.python_version(),
            "cpus": os.cpu_count(), "campaign": "thesis-4.6.1", "seeds": args.seeds,
            "load_average_before": load0, "load_average_after": os.getloadavg(),
            "results": res, "scaling_1_to_2": two / one,
        }, indent=2) + "\n")


if __name__ == "__main__":
    main()
