"""``hmpc warm`` (hmpc.sim.warm): after its workload, no built-in needs a kernel it did not
compile.

In a fresh interpreter, the workload runs first; numba then holds every kernel it called,
each for the argument types it was called with (compiled, or loaded from the cache that
the workload wrote).  Every built-in, and the planner and controller variants of the
digests, then run in the same interpreter: any kernel, or argument types, that the
workload missed would be compiled or loaded anew and show as a new signature of a
dispatcher of :mod:`hmpc.kernels.numba`.  None may (a kernel called only from inside
another is compiled into its caller's code, so covering the callers covers it).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

CHECK = '''
import gc, json, sys
from numba.core.registry import CPUDispatcher

def signatures():
    return sorted({f"{d.py_func.__module__}.{d.py_func.__qualname__}{s}"
                   for d in gc.get_objects() if isinstance(d, CPUDispatcher)
                   for s in d.signatures})

from hmpc.sim.warm import warm
warm()
after_warm = signatures()
sys.path.insert(0, "benchmarks")
import digests
from hmpc.config.load import load_scenario
from hmpc.sim.simulation import simulate
for key, (name, ov) in digests.cases(False).items():
    simulate(load_scenario(name).with_overrides(**{**ov, "duration_s": 120.0})).summary()
print(json.dumps({"warm": after_warm, "new": sorted(set(signatures()) - set(after_warm))}))
'''


@pytest.mark.slow
def test_after_warm_no_builtin_needs_another_kernel() -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "MPLBACKEND": "template"}
    done = subprocess.run([sys.executable, "-c", CHECK], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=900, check=True)
    got = json.loads(done.stdout.splitlines()[-1])
    names = {s.split("(")[0] for s in got["warm"]}
    # the entry kernels of every part: planners, crossings, both controllers, detections,
    # the bound
    for kernel in ("circle_walk._walk", "rollout_step._step", "walk._apply", "crossings._newton",
                   "one_step._decide_idealized", "lookahead._admissible",
                   "sequential.sequential_nb", "detection.fuse_nb", "detection.update_nb",
                   "bound._posteriors"):
        assert f"hmpc.kernels.numba.{kernel}" in names, kernel
    assert got["new"] == []
