"""Run a built-in scenario, print its summary, write its run directory and a figure.

    python examples/run_scenario.py [--scenario thesis-4.6.1] [--duration 600] [--out DIR]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import hmpc

p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("--scenario", default="thesis-4.6.1")
p.add_argument("--duration", type=float, default=600.0, help="simulated time, s")
p.add_argument("--out", type=Path, default=None, help="run directory (default: a temp dir)")
args = p.parse_args()

scn = hmpc.load_scenario(args.scenario).with_overrides(duration_s=args.duration)
res = hmpc.simulate(scn)
s = res.summary()
print(f"{s['scenario']}: {s['sim_time_s']:.0f} s simulated in {s['wall_time_s']:.1f} s, "
      f"{s['nfz_intrusions']} no-fly-zone intrusions")
for e in s["emitters"]:
    print(f"  emitter {e['id']}: first detected at {e['first_detection_s']} s, "
          f"final error {e['final_error_m']:.0f} m")
tables = res.tables()  # pyarrow Tables
print("detections:", tables["detections"].num_rows)

out = args.out or Path(tempfile.mkdtemp()) / "run"
res.write(out, plots=False)
fig = hmpc.plots.trajectories(res)
fig.savefig(out / "trajectories.png", dpi=80)
print(f"outputs in {out}")
