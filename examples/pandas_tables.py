"""Read a run's tables with pandas (the optional ``pandas`` extra).

    pip install '.[pandas]'
    python examples/pandas_tables.py [--scenario thesis-4.6.1] [--duration 300] [--out DIR]

A run directory's four Parquet tables (``uavs``, ``emitters``, ``tracks``,
``detections``; SI units, see design.md) read straight into DataFrames with
``pandas.read_parquet``; ``RunResult.to_pandas()`` gives the same frames without
writing anything.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import pandas as pd

import hmpc

p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("--scenario", default="thesis-4.6.1")
p.add_argument("--duration", type=float, default=300.0, help="simulated time, s")
p.add_argument("--out", type=Path, default=None, help="run directory (default: a temp dir)")
args = p.parse_args()

scn = hmpc.load_scenario(args.scenario).with_overrides(duration_s=args.duration)
res = hmpc.simulate(scn)
out = args.out or Path(tempfile.mkdtemp()) / "run"
res.write(out, plots=False)

# From the run directory, as any later script would read it.
uavs = pd.read_parquet(out / "uavs.parquet")
detections = pd.read_parquet(out / "detections.parquet")
print(f"uavs: {len(uavs)} rows, columns {', '.join(uavs.columns)}")

# Per UAV: the distance flown (m, from the recorded positions) and its detections.
counts = detections.groupby("uav").size()
for uav_id, g in uavs.groupby("uav"):
    flown = ((g["x"].diff() ** 2 + g["y"].diff() ** 2) ** 0.5).sum()
    print(f"  UAV {uav_id}: {flown:.0f} m flown, {counts.get(uav_id, 0)} detections")

# The same frames, in memory.
frames = res.to_pandas()
print("same uavs table in memory:", frames["uavs"].equals(uavs))
