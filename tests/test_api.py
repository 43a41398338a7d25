"""The public API: design.md's "Python API" snippet runs as written, and import is light."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

# design.md, "Python API", verbatim (its comments run past the line length).
SNIPPET = '''
import hmpc
scn = hmpc.load_scenario("thesis-4.6.1")                 # a built-in name or a path
scn = scn.with_overrides(**{"controller.name": "myopic", "duration_s": 600})
res = hmpc.simulate(scn)                                 # a RunResult; importing hmpc never changes the matplotlib backend
res.summary()                                            # dict, the same content as summary.json
res.tables()                                             # {"uavs", "emitters", "tracks", "detections"}: pyarrow Tables
res.write("DIR")                                         # the run directory above (plots too unless plots=False)
fig = hmpc.plots.trajectories(res)                       # plot functions return a matplotlib Figure (ax= optional)
'''


@pytest.mark.slow
def test_design_snippet_runs_as_written(tmp_path: Path) -> None:
    check = SNIPPET + '''
import json, matplotlib
from matplotlib.figure import Figure
assert matplotlib.get_backend().lower() == "template", matplotlib.get_backend()
assert isinstance(fig, Figure)
s = res.summary()
assert s == {**json.load(open("DIR/summary.json")), "wall_time_s": s["wall_time_s"]}
assert s["controller"] == "myopic" and s["sim_time_s"] == 600.0
t = res.tables()
assert sorted(t) == ["detections", "emitters", "tracks", "uavs"]
assert t["uavs"].column_names[:8] == ["t", "uav", "x", "y", "vx", "vy", "heading",
                                      "assigned_emitter"]
import pyarrow.parquet as pq
assert pq.read_table("DIR/uavs.parquet").equals(t["uavs"])
'''
    env = {**os.environ, "MPLBACKEND": "template"}
    done = subprocess.run([sys.executable, "-c", check], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "DIR" / "plots" / "trajectories.png").stat().st_size > 10_000


@pytest.mark.slow
def test_import_is_light_and_names_resolve() -> None:
    code = ("import sys, hmpc; heavy = [m for m in ('matplotlib', 'pydantic', 'shapely', "
            "'scipy', 'pyarrow', 'dask') if m in sys.modules]; print(heavy); "
            "assert hmpc.simulate and hmpc.OnlineController and hmpc.plots.trajectories; "
            "print(sorted(set(hmpc.__all__) - set(dir(hmpc))))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=True)
    first, second = done.stdout.splitlines()
    assert first == "[]"  # importing hmpc alone imports none of them
    assert second == "[]"


@pytest.mark.slow
def test_python_m_hmpc_version() -> None:
    import hmpc

    done = subprocess.run([sys.executable, "-m", "hmpc", "--version"], capture_output=True,
                          text=True, timeout=120, check=True)
    assert done.stdout.strip() == f"hmpc {hmpc.__version__}"
