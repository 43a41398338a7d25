"""``hmpc warm``: compile the compiled backend's kernels into numba's cache now, so that no
later run waits for them (``make run`` does this once at set-up).  A second call loads
them from the cache and compiles nothing (:mod:`hmpc.sim.warm`).
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any


def register(subparsers: Any) -> None:
    """Add the ``warm`` subcommand."""
    p = subparsers.add_parser(
        "warm", help="compile the compiled backend's kernels into numba's on-disk cache",
        description=("Run a few short simulations that call every compiled kernel, so that "
                     "numba compiles each into its cache (__pycache__ beside the kernels, or "
                     "numba's user cache); later runs load them. Takes about half a minute "
                     "the first time, seconds after."))
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Warm the cache; returns the exit code."""
    from hmpc.sim.warm import warm

    t0 = time.process_time()

    def say(msg: str) -> None:
        if not args.quiet:
            print(f"hmpc warm: {msg}", file=sys.stderr, flush=True)

    warm(say)
    say(f"done, {time.process_time() - t0:.1f} s of CPU")
    return 0
