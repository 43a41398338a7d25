"""``hmpc sweep SPEC``: run a Monte Carlo campaign on Dask (see :mod:`hmpc.analysis.campaign`
for the spec format and :mod:`hmpc.analysis.montecarlo` for the outputs).

Exit codes: 0 every run done and none failed; 1 some runs failed (recorded with their error);
2 bad spec or arguments; 130 interrupted (what finished is kept: run the command again).
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path
from typing import Any

from hmpc.core.errors import ScenarioError


def register(subparsers: Any) -> None:
    """Add the ``sweep`` subcommand."""
    p = subparsers.add_parser(
        "sweep", help="run a Monte Carlo campaign (scenarios x variants x seeds) on Dask",
        description=("Run every (scenario, variant, seed) of a campaign on Dask; rerunning "
                     "the same command skips the runs already done."),
    )
    p.add_argument("spec", help="a campaign TOML file or a built-in campaign name")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes of the embedded LocalCluster (default: one per core)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="use an existing Dask cluster (e.g. tcp://host:8786) instead")
    p.add_argument("--out", type=Path, default=None,
                   help="campaign directory (default: runs/campaigns/<name>); rerunning the "
                        "same command skips what is done")
    p.add_argument("--retry-failed", action="store_true", help="run failed runs again")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _command(args: argparse.Namespace, out: Path) -> str:
    parts = ["hmpc", "sweep", args.spec]
    if args.scheduler:
        parts += ["--scheduler", args.scheduler]
    elif args.workers:
        parts += ["--workers", str(args.workers)]
    parts += ["--out", str(out)]
    if args.retry_failed:
        parts.append("--retry-failed")
    return shlex.join(parts)


def run(args: argparse.Namespace) -> int:
    """Run the sweep; returns the exit code."""
    from hmpc.analysis.campaign import load_campaign

    if args.workers is not None and args.workers < 1:
        raise ScenarioError(f"--workers: must be at least 1 (got {args.workers})")
    if args.workers is not None and args.scheduler is not None:
        raise ScenarioError("--workers: not with --scheduler (the cluster has its workers)")
    campaign = load_campaign(args.spec)
    out: Path = args.out or Path("runs") / "campaigns" / campaign.name
    from hmpc.analysis.montecarlo import DASK_LOG, SchedulerLost, run_sweep, send_dask_logs

    n_var, n_scn = len(campaign.variant_names), len(campaign.scenario_names)
    n_seed = len(campaign.spec.seed_list())
    if not args.quiet:
        where = args.scheduler or f"LocalCluster, {args.workers or 'one per core'} workers"
        print(f"{campaign.name}: {len(campaign.tasks)} runs ({n_scn} scenario(s) x {n_var} "
              f"variants x {n_seed} seeds) on {where}; results in {out}", file=sys.stderr)
    out.mkdir(parents=True, exist_ok=True)
    send_dask_logs(out / DASK_LOG)  # kept to the end: Dask logs while its loop shuts down
    try:
        res = run_sweep(campaign, out, workers=args.workers, scheduler=args.scheduler,
                        retry_failed=args.retry_failed, progress=not args.quiet,
                        command=_command(args, out))
    except KeyboardInterrupt:
        print(f"hmpc: interrupted; finished runs are in {out}: run the same command again to "
              "continue", file=sys.stderr)
        return 130
    except SchedulerLost as err:  # not a failure of hmpc or of any run: one line
        print(f"hmpc: error: {err}", file=sys.stderr)
        return 1
    if res.ran:
        now = (f"{res.ran} run now in {res.wall_s:.0f} s ({res.ran / res.wall_s * 60:.1f} "
               f"runs/min on {res.workers} workers)")
    else:
        now = "nothing left to run"
    print(f"{campaign.name}: {res.total} runs, {res.skipped} already done, {now}, {res.failed} "
          f"failed. Report: hmpc report {shlex.quote(str(out))}")
    return 1 if res.failed else 0
