"""Profile of the rollout-64 row (issue 13): one rollout planner step on bench_targets.py's
64-UAV / 32-emitter field with every fast option, after one warm step (1 s budget) that
compiles or loads the kernels.

Usage::

    PYTHONPATH=src python benchmarks/profile_rollout64.py > benchmarks/profiles/rollout-64-fast.txt
"""

from __future__ import annotations

import cProfile
import io
import os
import pstats
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_targets as bt  # noqa: E402

ov = {"numerics.crossings": "incremental", "numerics.lookahead_table": True,
      "numerics.kernels": "numba", "numerics.uav_positions": "closed-form",
      "planner.assignment_gap": 0.01}
big = bt.field_64().with_overrides(**ov)
bt.planner_step(big, name="rollout", assignment="milp", time_budget_s=1.0)()  # warm kernels
fn = bt.planner_step(big, name="rollout", assignment="milp")
la = os.getloadavg()
c0, w0 = time.process_time(), time.perf_counter()
pr = cProfile.Profile()
pr.enable()
plan = fn()
pr.disable()
c1, w1 = time.process_time(), time.perf_counter()
s = io.StringIO()
st = pstats.Stats(pr, stream=s)
st.sort_stats("tottime").print_stats(20)
st.sort_stats("cumulative").print_stats(25)
print(f"rollout-64, one rollout planner step, assignment milp, fast options; cProfile; "
      f"load average {la}\n  cpu {c1 - c0:.2f} s wall {w1 - w0:.2f} s; "
      f"fallbacks {getattr(plan, 'n_fallbacks', None)}")
print(s.getvalue())
