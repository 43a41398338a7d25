"""Where a run's time goes: a cProfile summary of one whole run, by part of the loop.

Usage::

    python benchmarks/profile_run.py SCENARIO [--set KEY=VALUE ...] [--top N] [--out FILE]

Prints the CPU time of the run, each part's share (planner, beam crossings, controller,
detection and tracking, recorder), and the top ``N`` functions by own time.  The summaries
of issue 13's work are kept in ``benchmarks/profiles/``.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import sys
import time
from pathlib import Path

import hmpc

#: A part of the loop: the functions whose cumulative time it is (file suffix, name).
PARTS = {
    "planner": ("mission.py", "replan"),
    "beam crossings": ("simulation.py", "next_detection"),
    "controller": ("mission.py", "tick"),
    "detection, measurement, tracker": ("simulation.py", "detect"),
    "recorder samples": ("simulation.py", "sample"),
    "summary": ("result.py", "summary"),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenario")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--top", type=int, default=20)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    scn = hmpc.load_scenario(a.scenario).with_overrides(
        **dict(kv.split("=", 1) for kv in a.overrides))
    c0 = time.process_time()
    hmpc.simulate(scn).summary()
    cpu = time.process_time() - c0
    prof = cProfile.Profile()
    prof.enable()
    hmpc.simulate(scn).summary()
    prof.disable()
    st = pstats.Stats(prof)
    stats = st.stats  # type: ignore[attr-defined]
    total = max(ct for (_, _, _, ct, _) in stats.values())
    out = io.StringIO()
    out.write(f"{a.scenario} {' '.join(a.overrides)}: {cpu:.2f} s CPU without the profiler\n")
    out.write("part shares of the profiled run (cumulative; the controller's includes the "
              "planner):\n")
    for part, (file, name) in PARTS.items():
        cum = sum(ct for (f, _, n), (_, _, _, ct, _) in stats.items()
                  if f.endswith(file) and n == name)
        out.write(f"  {part:34s} {100 * cum / total:5.1f} %\n")
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(a.top)
    lines = [ln for ln in buf.getvalue().splitlines() if ln.strip()]
    out.write("\n".join(ln.replace(str(Path.cwd()) + "/", "") for ln in lines[2:]) + "\n")
    text = out.getvalue()
    sys.stdout.write(text)
    if a.out:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(text)


if __name__ == "__main__":
    main()
