"""Issue 29's table: whole ``hmpc`` processes as a user runs them, on CPU time and peak
memory, the baseline code and this code back to back.

Usage::

    python benchmarks/bench_startup.py [--baseline-src DIR] [--repeats N] [--json PATH]
                                       [--rows KEY ...]

``--baseline-src`` is the ``src`` folder of the code to compare with (for example a
``git worktree add /tmp/base 2f96c3a``, the commit before issue 29); without it only this
code is measured.  Each row runs a fresh interpreter (``python -m hmpc.app.cli``), the
baseline and this code in turn, ``--repeats`` times each, and takes the median; CPU is user
plus system time of that process alone (``os.wait4``), peak memory its maximum resident set.

==============  ==========================================================================
key             what is timed (``--no-plots``, a warm numba cache unless said)
==============  ==========================================================================
run-5.5         ``hmpc run thesis-5.5 --planner rollout``; baseline: its defaults
run-4.6.1       ``hmpc run thesis-4.6.1``; baseline: its defaults
first-run       thesis-5.5 rollout in a fresh numba cache filled by ``hmpc warm`` (what
                ``make run`` leaves); baseline: the fast switches in an empty cache (it
                had no warm-up)
cold-compile    thesis-5.5 rollout in an empty cache, minus the same run warm: the compile
                a run still pays where no warm-up ran; baseline: the fast switches
help            ``hmpc --help``
rss-5.5         peak resident memory of the run-5.5 row; baseline: the fast switches
==============  ==========================================================================

Targets are the issue's, as ratios of its "today" column where they are times (this
machine's speed varies between sessions; the ratio is measured back to back), and in MiB
for memory.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

SRC = Path(__file__).resolve().parents[1] / "src"
#: The fast configuration of the code before issue 29 (four switches).
OLD_FAST = ["--set", "numerics.kernels=numba", "--set", "numerics.crossings=incremental",
            "--set", "numerics.lookahead_table=true", "--set",
            "numerics.uav_positions=closed-form"]
#: key -> (what, the issue's today, the issue's target, unit, target as "ratio" or "abs").
TARGETS: dict[str, tuple[str, float, float, str, str]] = {
    "run-5.5": ("thesis-5.5 --planner rollout, whole process", 3.31, 0.6, "s", "ratio"),
    "run-4.6.1": ("thesis-4.6.1, whole process", 1.48, 0.4, "s", "ratio"),
    "first-run": ("first run after make run (thesis-5.5 rollout)", 14.0, 1.5, "s", "ratio"),
    "cold-compile": ("cold compile, where it still happens", 13.0, 4.0, "s", "ratio"),
    "help": ("hmpc --help", 0.19, 0.1, "s", "ratio"),
    "rss-5.5": ("peak RSS, thesis-5.5 rollout", 249.0, 150.0, "MiB", "abs"),
}
ROWS = tuple(TARGETS)


def measure(src: Path, argv: list[str], cache: Path | None = None) -> tuple[float, float]:
    """CPU seconds (user + system) and peak RSS (MiB) of one ``python -m hmpc.app.cli``
    process on the code in ``src``, with numba's cache in ``cache`` (None: beside the
    kernels)."""
    env = {**os.environ, "PYTHONPATH": str(src), "MPLBACKEND": "template"}
    env.pop("NUMBA_CACHE_DIR", None)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    proc = subprocess.Popen([sys.executable, "-m", "hmpc.app.cli", *argv], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, ru = os.wait4(proc.pid, 0)
    err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise RuntimeError(f"{argv}: exit {proc.returncode}: {err[-500:]}")
    return ru.ru_utime + ru.ru_stime, ru.ru_maxrss / 1024.0


def _run(scenario: str, out: Path, *extra: str) -> list[str]:
    return ["run", scenario, "--no-plots", "--quiet", "--force", "--out", str(out), *extra]


def row(key: str, src: Path, baseline: bool, tmp: Path) -> tuple[float, float]:
    """One measurement of row ``key`` on ``src`` (``baseline``: the old code's form)."""
    out = tmp / "out"
    fast = OLD_FAST if baseline else []
    if key == "help":
        return measure(src, ["--help"])
    if key in ("run-5.5", "rss-5.5"):
        extra = fast if key == "rss-5.5" else []
        return measure(src, _run("thesis-5.5", out, "--planner", "rollout", *extra))
    if key == "run-4.6.1":
        return measure(src, _run("thesis-4.6.1", out))
    cache = Path(tempfile.mkdtemp(dir=tmp))
    try:
        argv = _run("thesis-5.5", out, "--planner", "rollout", *fast)
        if key == "first-run":
            if not baseline:
                measure(src, ["warm", "--quiet"], cache)
            return measure(src, argv, cache)
        if key == "cold-compile":
            cold = measure(src, argv, cache)
            warm = measure(src, argv, cache)
            return cold[0] - warm[0], cold[1]
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    raise KeyError(key)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline-src", type=Path, default=None)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cold-repeats", type=int, default=1,
                    help="repeats of the first-run and cold-compile rows (each compiles)")
    ap.add_argument("--rows", nargs="*", choices=ROWS, default=list(ROWS))
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args(argv)
    # warm both codes' own caches first (beside their kernels), so that warm rows are warm
    measure(SRC, ["warm", "--quiet"])
    tmp = Path(tempfile.mkdtemp(prefix="bench-startup-"))
    if a.baseline_src is not None:
        measure(a.baseline_src, _run("thesis-5.5", tmp / "o", "--planner", "rollout", *OLD_FAST))
        measure(a.baseline_src, _run("thesis-4.6.1", tmp / "o", *OLD_FAST))
    results: dict[str, Any] = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                               "machine": f"{platform.machine()} {os.cpu_count()} cores",
                               "load_average": [os.getloadavg()], "rows": {}}
    for key in a.rows:
        what, today, target, unit, kind = TARGETS[key]
        now_s: list[tuple[float, float]] = []
        base_s: list[tuple[float, float]] = []
        n = a.cold_repeats if key in ("first-run", "cold-compile") else a.repeats
        for _ in range(n):  # in turn, so that a drift of the machine hits both
            if a.baseline_src is not None:
                base_s.append(row(key, a.baseline_src, True, tmp))
            now_s.append(row(key, SRC, False, tmp))
        pick = 1 if key == "rss-5.5" else 0
        now = statistics.median(m[pick] for m in now_s)
        base = statistics.median(m[pick] for m in base_s) if base_s else float("nan")
        goal = target / today * base if kind == "ratio" else target
        met = now <= goal if goal == goal else None
        results["rows"][key] = {"what": what, "unit": unit, "baseline": base, "now": now,
                                "issue_today": today, "issue_target": target,
                                "target_here": goal, "met": met,
                                "now_rss_mib": statistics.median(m[1] for m in now_s),
                                "runs": {"now": now_s, "baseline": base_s}}
        ratio = f"{now / base:5.2f}x of baseline" if base == base and base else ""
        print(f"{key:13s} baseline {base:8.3f} {unit}  now {now:8.3f} {unit}  {ratio}  "
              f"target {goal:8.3f} {unit}  {'met' if met else 'NOT met'}", flush=True)
    results["load_average"].append(os.getloadavg())
    shutil.rmtree(tmp, ignore_errors=True)
    if a.json is not None:
        a.json.write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
