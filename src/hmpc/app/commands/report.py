"""``hmpc report DIR``: Markdown and HTML report of a campaign directory.

The directory is one written by ``hmpc sweep``; the statistics are those of
:mod:`hmpc.analysis.report`.
"""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path
from typing import Any

from hmpc.core.errors import ScenarioError


def register(subparsers: Any) -> None:
    """Add the ``report`` subcommand."""
    p = subparsers.add_parser(
        "report", help="report a campaign: means, bootstrap intervals, paired differences, plots",
        description=("Markdown and HTML report of a campaign directory written by "
                     "hmpc sweep."),
    )
    p.add_argument("dir", type=Path, help="a campaign directory written by hmpc sweep")
    p.add_argument("--out", type=Path, default=None,
                   help="where report.md, report.html and the PNGs go (default: DIR/report)")
    p.add_argument("--baseline", default=None,
                   help="variant the paired differences are taken against (default: the "
                        "spec's report.baseline, else its first variant)")
    p.add_argument("--resamples", type=int, default=None,
                   help="bootstrap resamples (default: the spec's, 10000)")
    p.add_argument("--seed", type=int, default=None,
                   help="seed of the bootstrap Generator (default: the spec's, 0)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the report; returns the exit code."""
    from hmpc.analysis.report import build_report

    if args.resamples is not None and args.resamples < 100:
        raise ScenarioError(f"--resamples: must be at least 100 (got {args.resamples})")
    if args.seed is not None and args.seed < 0:
        raise ScenarioError(f"--seed: must be non-negative (got {args.seed})")
    out: Path = args.out or args.dir / "report"
    parts = ["hmpc", "report", str(args.dir)]
    if args.out is not None:
        parts += ["--out", str(args.out)]
    for flag, value in (("--baseline", args.baseline), ("--resamples", args.resamples),
                        ("--seed", args.seed)):
        if value is not None:
            parts += [flag, str(value)]
    md = build_report(args.dir, out, baseline=args.baseline, n_resamples=args.resamples,
                      seed=args.seed, command=shlex.join(parts))
    print(f"report: {md} and {md.with_suffix('.html')}")
    return 0
