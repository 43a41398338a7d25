"""``hmpc view DIR``: an interactive replay of a run directory in one HTML file.

The page (:mod:`hmpc.io.view`) has its script, styles and the run's data inline and loads
nothing from the network: open it in any browser, mail it, put it beside the run.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from hmpc.core.errors import ScenarioError


def register(subparsers: Any) -> None:
    """Add the ``view`` subcommand."""
    p = subparsers.add_parser(
        "view", help="write an interactive replay of a run (one self-contained HTML file)",
        description=("Write one HTML file that replays a run directory: time slider and "
                     "play button, UAV trails and headings, no-fly zones, emitter truth and "
                     "estimates with 95 % error ellipses, assignments, and the error "
                     "curves. Scripts and data are inline; it loads nothing from the "
                     "network."),
    )
    p.add_argument("dir", type=Path, metavar="DIR", help="a run directory (hmpc run --out)")
    p.add_argument("--out", type=Path, default=None, metavar="FILE",
                   help="the HTML file to write (default: DIR/replay.html); written to a "
                        "temporary name beside it and renamed")
    p.add_argument("--max-steps", type=int, default=None, metavar="N",
                   help="largest number of time steps embedded (default: 3000, fewer for "
                        "teams over 16 UAVs, at least 500); longer runs are thinned evenly "
                        "in time")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the page; returns the exit code."""
    from hmpc.io.view import write_replay

    if args.max_steps is not None and args.max_steps < 2:
        raise ScenarioError(f"--max-steps: must be at least 2 (got {args.max_steps})")
    path = write_replay(args.dir, args.out, args.max_steps)
    print(f"replay: {path} ({path.stat().st_size / 1e6:.2f} MB)")
    return 0
