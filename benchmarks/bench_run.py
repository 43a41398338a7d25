"""Wall time of full closed-loop runs and of one planner run.

Cases: thesis-4.6.1 with both controllers (25 min, idealized UAVs), thesis-5.5 with the
heuristic and rollout planners (30 min, fixed-wing UAVs), and the heuristic planner on 4.4.4.

Usage: ``python benchmarks/bench_run.py [--repeats N] [--json PATH]``.  The thesis reports,
in Matlab on a 2.4 GHz Core Duo: 313 s (hierarchical) and 273 s (myopic) for 4.6.1,
240 s (heuristic) and 291 s (rollout) for 5.5, and 0.21 s for the heuristic planner on 4.4.4.
Numbers are the best of N runs (wall time; run it on a quiet machine).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

from hmpc.config.load import load_scenario
from hmpc.planning.params import PathParams
from hmpc.planning.planner import get_shortest_path, make_plan
from hmpc.sim.simulation import simulate

THESIS = {
    "4.6.1 hierarchical": 313.0,
    "4.6.1 myopic": 273.0,
    "5.5 heuristic": 240.0,
    "5.5 rollout": 291.0,
    "4.4.4 heuristic plan": 0.21,
}


CPU: dict[str, float] = {}


def _best(fn, repeats: int, label: str = "") -> float:
    """Best wall time of ``repeats`` calls; the best CPU time goes to ``CPU[label]``."""
    best = cpu = float("inf")
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        best = min(best, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    CPU[label] = cpu
    return best


def bench_runs(repeats: int) -> dict[str, float]:
    out = {}
    for ctrl in ("hierarchical", "myopic"):
        scn = load_scenario("thesis-4.6.1").with_overrides(**{"controller.name": ctrl})
        out[f"4.6.1 {ctrl}"] = _best(lambda scn=scn: simulate(scn), repeats, f"4.6.1 {ctrl}")
    for planner in ("heuristic", "rollout"):
        scn = load_scenario("thesis-5.5").with_overrides(**{"planner.name": planner})
        out[f"5.5 {planner}"] = _best(lambda scn=scn: simulate(scn), repeats, f"5.5 {planner}")
    return out


def bench_planner(repeats: int) -> dict[str, float]:
    import numpy as np

    scn = load_scenario("thesis-4.4.4")
    zones = scn.zones()
    sp = get_shortest_path("heuristic", PathParams(step=scn.planner.step_m,
                                                   heading_step_deg=scn.planner.heading_step_deg))
    uavs = np.array([[u.x, u.y] for u in scn.uavs])
    targets = np.array([[e.x, e.y] for e in scn.emitters])
    return {"4.4.4 heuristic plan": _best(lambda: make_plan(0.0, uavs, targets, zones, sp),
                                         max(repeats, 20), "4.4.4 heuristic plan")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    res = {**bench_runs(args.repeats), **bench_planner(args.repeats)}
    print(f"{'case':28s} {'wall (s)':>10} {'cpu (s)':>10} {'thesis Matlab (s)':>18}")
    for k, v in res.items():
        print(f"{k:28s} {v:10.4f} {CPU[k]:10.4f} {THESIS[k]:18.2f}")
    if args.json:
        args.json.write_text(json.dumps({"machine": platform.platform(),
                                         "python": platform.python_version(),
                                         "load_average": os.getloadavg(),
                                         "best_of": args.repeats, "wall_seconds": res,
                                         "cpu_seconds": CPU}, indent=2))


if __name__ == "__main__":
    main()
