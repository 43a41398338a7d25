"""``hmpc warm`` (hmpc.sim.warm): after its workload, no built-in compiles a kernel.

In a fresh interpreter with an empty numba cache of its own, the workload compiles (every
kernel it reaches, for the argument types runs pass); then every built-in, and the planner
and controller variants of the digests, run with a listener on numba's compile event,
which must not fire: a user's first run after ``make run`` loads every kernel it needs.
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
import json, sys
from numba.core import event as ev
compiled = []
class Listener(ev.Listener):
    def on_start(self, event):
        d = event.data.get("dispatcher")
        compiled.append([phase, d.py_func.__module__ + "." + d.py_func.__name__])
    def on_end(self, event):
        pass
ev.register("numba:compile", Listener())
phase = "warm"
from hmpc.sim.warm import warm
warm()
n_warm = len(compiled)
sys.path.insert(0, "benchmarks")
import digests
from hmpc.config.load import load_scenario
from hmpc.sim.simulation import simulate
for key, (name, ov) in digests.cases(False).items():
    phase = key
    simulate(load_scenario(name).with_overrides(**{**ov, "duration_s": 120.0})).summary()
print(json.dumps({"warm": n_warm, "after": compiled[n_warm:]}))
'''


@pytest.mark.slow
def test_after_warm_no_builtin_compiles(tmp_path: Path) -> None:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"),
           "PYTHONPATH": str(ROOT / "src"), "MPLBACKEND": "template"}
    done = subprocess.run([sys.executable, "-c", CHECK], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=900, check=True)
    got = json.loads(done.stdout.splitlines()[-1])
    assert got["warm"] > 50  # it compiled, in its own cache
    assert got["after"] == []
