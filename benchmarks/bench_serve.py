"""Per-message latency of the online controller (``hmpc serve``), for 4 and 64 UAVs.

    python benchmarks/bench_serve.py [--duration 120] [--out benchmarks/results-serve.json]

A simulation's message log (``simulate(..., messages=True)``) is replayed through the
service's own line handler (:func:`hmpc.app.commands.serve.handle`: JSON parsing, validation,
tracker, planner, controller), timing every line; ticks (which answer with a command) and
the other lines (UAV states, detections) are reported apart.  Then the same lines go
through a ``hmpc serve`` subprocess, end to end, for the throughput including start-up and
the pipes.  Configurations: thesis-4.6.1 (4 idealized UAVs), thesis-5.5 (4 fixed-wing),
and a random 64-UAV, 32-emitter field (hmpc.analysis.fields) for each dynamics model.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

import hmpc
from hmpc.analysis.fields import apply_overrides, valid_field
from hmpc.app.commands.serve import handle
from hmpc.config.scenario import parse_scenario


def scenarios(duration: float, duration_64: list[float]) -> dict[str, Any]:
    out = {
        "thesis-4.6.1 (4 UAVs, idealized)": hmpc.load_scenario("thesis-4.6.1"),
        "thesis-5.5 (4 UAVs, fixed-wing)": hmpc.load_scenario("thesis-5.5"),
    }
    for model in ("idealized", "fixed-wing"):
        # Myopic: at 64 x 32 the planner's exhaustive assignment does not finish and the
        # integer program takes ~16 s a replan (issue 13); this measures the controller.
        ov = {"dynamics.model": model, "controller.name": "myopic"}
        field, _ = valid_field(64, [ov], n_uavs=64, n_emitters=32, n_zones=3, notch=False,
                               size_m=80000.0, duration_s=duration, name=f"field-64-{model}")
        out[f"random field (64 UAVs, 32 emitters, {model}, myopic)"] = parse_scenario(
            apply_overrides(field, ov | {"seed": 64}))
    def length(v: Any) -> float:
        if len(v.uavs) <= 4:
            return duration
        return duration_64[0] if v.dynamics.model == "idealized" else duration_64[1]

    return {k: v.with_overrides(duration_s=length(v)) for k, v in out.items()}


def _stats(x: list[float]) -> dict[str, float]:
    a = np.asarray(x) * 1e3
    return {"n": len(a), "median_ms": float(np.median(a)), "p99_ms": float(np.percentile(a, 99)),
            "max_ms": float(a.max())}


def bench(scn: Any, log: list[dict[str, Any]]) -> dict[str, Any]:
    lines = [json.dumps(m) for m in log if m["type"] != "command"]
    want = [m for m in log if m["type"] == "command"]
    ctrl = hmpc.OnlineController(scn)
    ticks: list[float] = []
    other: list[float] = []
    got = []
    for line in lines:
        t0 = time.perf_counter()
        reply = handle(ctrl, line)
        dt = time.perf_counter() - t0
        (ticks if reply is not None else other).append(dt)
        if reply is not None:
            got.append(reply)
    assert got == json.loads(json.dumps(want)), "replay differs from the simulation"
    return {"uavs": len(scn.uavs), "emitters": len(scn.emitters), "lines": len(lines),
            "tick": _stats(ticks), "state_or_detection": _stats(other),
            "commands_identical": True}


def bench_subprocess(scn: Any, log: list[dict[str, Any]], tmp: Path) -> dict[str, float]:
    path = tmp / f"{scn.name}.json"
    path.write_text(json.dumps(scn.model_dump(mode="json")))
    data = "\n".join(json.dumps(m) for m in log if m["type"] != "command") + "\n"
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "hmpc", "serve", str(path)], input=data,
                          capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    n_out = len(done.stdout.splitlines())
    return {"wall_s": wall, "lines_in": data.count("\n"), "lines_out": n_out}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=120.0, help="simulated time per run, s")
    p.add_argument("--duration-64", type=float, nargs=2, default=[3.0, 60.0],
                   metavar=("IDEALIZED", "FIXED_WING"),
                   help="simulated time of the 64-UAV runs, s (idealized UAVs tick at every "
                        "detection: ~250 ticks per simulated second at 64 x 32)")
    p.add_argument("--out", type=Path, default=Path(__file__).with_name("results-serve.json"))
    a = p.parse_args()
    results: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, scn in scenarios(a.duration, a.duration_64).items():
            t0 = time.perf_counter()
            log = hmpc.simulate(scn, messages=True).messages or []
            print(f"{label}: simulated {scn.duration_s:.0f} s in {time.perf_counter() - t0:.1f} s",
                  flush=True)
            r = bench(scn, log)
            r["subprocess"] = bench_subprocess(scn, log, Path(tmp))
            results[label] = r
            t, o = r["tick"], r["state_or_detection"]
            print(f"{label:48s} tick median {t['median_ms']:7.2f} ms  p99 {t['p99_ms']:7.2f} ms"
                  f" | state/detection median {o['median_ms']:.3f} ms  p99 {o['p99_ms']:.3f} ms"
                  f" | hmpc serve {r['subprocess']['lines_in']} lines in "
                  f"{r['subprocess']['wall_s']:.1f} s", flush=True)
    record = {"machine": f"{platform.node()} {platform.processor() or platform.machine()}, "
                         f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}",
              "date": time.strftime("%Y-%m-%d"), "hmpc": hmpc.version_info(),
              "duration_s": a.duration, "results": results}
    a.out.write_text(json.dumps(record, indent=1) + "\n")
    print(f"saved {a.out}")


if __name__ == "__main__":
    main()
