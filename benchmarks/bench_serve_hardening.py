"""What the hardening of ``hmpc serve`` (issue 30) costs per line: this code against a
baseline, back to back.

    git worktree add /tmp/base e825a89        # the commit before issue 30
    python benchmarks/bench_serve_hardening.py --baseline-src /tmp/base/src [--rounds 5]

The input lines of a simulated run (thesis-4.6.1 and thesis-5.5, 120 s: UAV states,
detections and ticks, as ``simulate(..., messages=True)`` logs them) are written once.
Each round then replays them, in a fresh interpreter for each code in turn (baseline, this
code, alternating, so that drifts of the machine's load fall on both), through that code's
own line handler (``hmpc.app.commands.serve.handle``), timing every line.  Reported: the
least over rounds and replays of each replay's median latency, for ticks and for the other
lines, and their ratio (this code / baseline).  The least, not the median: this machine
shares its cores (a virtual machine), and a neighbour's load slowed whole replays by up to
1.8x (seen back to back, both codes), which the least of several replays leaves out.  The
issue's target: at most 1.10.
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

SRC = Path(__file__).resolve().parents[1] / "src"

#: Runs in a fresh interpreter with PYTHONPATH set to the code measured.
CHILD = r"""
import json, sys, time
import numpy as np
import hmpc
from hmpc.app.commands.serve import handle
scn = hmpc.load_scenario(sys.argv[1]).with_overrides(duration_s=float(sys.argv[2]))
lines = open(sys.argv[3]).read().splitlines()
out = {}
for rep in range(int(sys.argv[4]) + 1):  # the first pass warms (kernels loaded, caches)
    ctrl = hmpc.OnlineController(scn)
    ticks, other = [], []
    for line in lines:
        t0 = time.perf_counter()
        reply = handle(ctrl, line)
        dt = time.perf_counter() - t0
        (ticks if reply is not None else other).append(dt)
    if rep:
        out.setdefault("tick", []).append(float(np.median(ticks)))
        out.setdefault("other", []).append(float(np.median(other)))
print(json.dumps({k: float(np.min(v)) for k, v in out.items()}))
"""

CASES = {"thesis-4.6.1": 120.0, "thesis-5.5": 120.0}


def lines_of(name: str, duration: float, path: Path) -> int:
    """Write the input lines of a simulated run of ``name`` to ``path``; their number."""
    import hmpc

    scn = hmpc.load_scenario(name).with_overrides(duration_s=duration)
    log = hmpc.simulate(scn, messages=True).messages or []
    lines = [json.dumps(m) for m in log if m["type"] != "command"]
    path.write_text("\n".join(lines) + "\n")
    return len(lines)


def measure(src: Path, name: str, duration: float, path: Path, reps: int) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(src)}
    done = subprocess.run([sys.executable, "-c", CHILD, name, str(duration), str(path),
                           str(reps)], env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline-src", type=Path, required=True)
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--reps", type=int, default=5, help="replays per interpreter")
    ap.add_argument("--json", type=Path,
                    default=Path(__file__).with_name("results-serve-hardening.json"))
    a = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="bench-serve-hardening-"))
    results: dict[str, dict[str, float]] = {}
    for name, duration in CASES.items():
        path = tmp / f"{name}.jsonl"
        n = lines_of(name, duration, path)
        runs: dict[str, dict[str, list[float]]] = {"baseline": {}, "this": {}}
        for _ in range(a.rounds):
            for label, src in (("baseline", a.baseline_src), ("this", SRC)):
                for k, v in measure(src, name, duration, path, a.reps).items():
                    runs[label].setdefault(k, []).append(v)
        row: dict[str, float] = {"lines": n}
        for kind in ("tick", "other"):
            base, this = min(runs["baseline"][kind]), min(runs["this"][kind])
            row[f"{kind}_baseline_us"] = base * 1e6
            row[f"{kind}_this_us"] = this * 1e6
            row[f"{kind}_ratio"] = this / base
        results[name] = row
        print(f"{name:14s} ticks {row['tick_baseline_us']:8.1f} -> {row['tick_this_us']:8.1f} us"
              f" ({row['tick_ratio']:.3f}x) | states and detections "
              f"{row['other_baseline_us']:6.1f} -> {row['other_this_us']:6.1f} us "
              f"({row['other_ratio']:.3f}x)", flush=True)
    record = {"machine": f"{platform.node()} {platform.machine()}, {os.cpu_count()} cores, "
                         f"load {os.getloadavg()[0]:.2f}",
              "date": time.strftime("%Y-%m-%d"), "baseline_src": str(a.baseline_src),
              "rounds": a.rounds, "reps": a.reps, "results": results}
    a.json.write_text(json.dumps(record, indent=1) + "\n")
    print(f"saved {a.json}")


if __name__ == "__main__":
    main()
