"""Time one planner step (make_plan) on the thesis section 4.4.4 scenario.

The thesis reports 0.21 s in Matlab (2.4 GHz Core Duo) for the heuristic planner on this
scenario: 4 UAVs, 2 targets, 2 no-fly zones, step 2000 m, heading increment 5 deg.

Run: ``.venv/bin/python benchmarks/bench_planner.py [repeats]``.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from hmpc.geometry import make_zones
from hmpc.planning.heuristic import path_length
from hmpc.planning.planner import get_shortest_path, make_plan

UAVS = np.array([(16000, 5000), (17000, 5000), (18000, 5000), (19000, 5000)], dtype=float)
TARGETS = np.array([(10000, 45000), (35000, 45000)], dtype=float)
ZONES = make_zones(
    [
        ("NFZ1", [(13000, 17000, 5000), (20000, 17000, 5000)], []),
        ("NFZ2", [(8500, 28000, 4000)], []),
    ]
)
THESIS_LENGTHS = [46288, 47772, 44115, 43445]


def main(repeats: int = 200) -> None:
    planner = get_shortest_path("heuristic", step=2000.0, heading_step_deg=5.0)
    plan = make_plan(0.0, UAVS, TARGETS, ZONES, planner)  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        plan = make_plan(0.0, UAVS, TARGETS, ZONES, planner)
        times.append(time.perf_counter() - t0)
    best, median = min(times) * 1e3, float(np.median(times)) * 1e3
    print(
        f"make_plan, section 4.4.4 (4 UAVs x 2 targets): best {best:.2f} ms, "
        f"median {median:.2f} ms over {repeats} repeats (thesis, Matlab: 210 ms)"
    )
    for i, path in enumerate(plan.paths):
        k = int(plan.assignment[i])
        length = path_length(path) if path is not None else float("inf")
        print(f"  UAV {i + 1} -> T{k + 1}: {length:8.0f} m (thesis {THESIS_LENGTHS[i]} m)")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200)
