"""``hmpc stability [--out DIR]``: the chapter 6 stability analysis, reproducibly.

Writes figures 6.1 and 6.3-6.7 (plus the idealized-dynamics check and the dense
convergence map) and ``stability.json``; prints a summary table.  The analysis is
:mod:`hmpc.analysis.stability_report`, imported when the command runs.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any


def register(subparsers: Any) -> None:
    """Add ``hmpc stability`` to the CLI."""
    p = subparsers.add_parser("stability", help="chapter 6 stability analysis (figures 6.1-6.7)")
    p.add_argument("--out", type=Path, default=Path("stability"),
                   help="output directory (default: stability/); written in a temporary folder "
                        "beside it and renamed at the end; an existing non-empty DIR is refused "
                        "(exit 2) unless --force")
    p.add_argument("--force", action="store_true",
                   help="replace an existing --out directory whole")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the analysis with the thesis's parameters; returns the exit code."""
    from hmpc.analysis.stability_report import (
        StabilityConfig,
        analyse,
        format_table,
        write_figures,
    )
    from hmpc.io.outputs import check_out_dir, staged_dir

    out: Path = args.out
    check_out_dir(out, args.force)  # before the analysis, so the error answers at once
    cfg = StabilityConfig()
    t0 = time.perf_counter()

    def say(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:5.1f} s] {msg}", file=sys.stderr, flush=True)

    def bar(label: str, total: int) -> Callable[[int], None]:
        def cb(k: int) -> None:
            if k % 50 == 0 or k == total:
                say(f"  {label}: step {k}/{total}")
        return cb

    summary, data = analyse(cfg, say, bar)
    say("figures")
    with staged_dir(out, args.force) as tmp:
        write_figures(tmp, data, cfg.params.dt_fixed_wing, cfg.idealized_increment_deg)
        summary["wall_time_s"] = round(time.perf_counter() - t0, 2)
        (tmp / "stability.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(format_table(summary))
    print(f"outputs in {out} ({summary['wall_time_s']:.1f} s)")
    return 0
