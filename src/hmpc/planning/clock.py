"""The clock of the planner's wall-clock budget (``planner.time_budget_s``; not in the thesis).

:func:`budget_clock` is :func:`time.perf_counter` less the time this process has spent in
numba's compiler (compiling a kernel, or loading it from numba's cache).  Under
``numerics.kernels = "numba"`` a process's first planner step compiles the walk kernels
inside its budget: on a slow or busy machine that took most of a 20 s budget, so the first
step's pairs ran out of time and fell back to the exact planner (3 fallbacks in 200 s of
thesis-4.6.1 with a 3 s budget on a cold cache, 0 on a warm one), and the plan depended on
whether the cache was warm.  On this clock compilation is free, so a budget binds on
planning work only, the same in a process's first step as in its last.

The compilation time is counted from numba's ``"numba:compiler_lock"`` events (the
outermost acquisition of its reentrant compiler lock, which covers cache loads and
compilation, nested kernels included), registered by :func:`count_numba_compilation`, which
the planner's kernel modules call when they are imported.  Without numba (the defaults) the
clock is :func:`time.perf_counter` exactly.
"""

from __future__ import annotations

import time
from typing import Any

from hmpc.core.backend import load

_compiling_s = 0.0
_registered = False


def budget_clock() -> float:
    """Seconds on the budget's clock: :func:`time.perf_counter` less numba's compilation."""
    return time.perf_counter() - _compiling_s


def compiling_seconds() -> float:
    """Seconds this process has spent in numba's compiler since it was counted."""
    return _compiling_s


def count_numba_compilation() -> None:
    """Start counting numba's compilation time (idempotent; imports numba)."""
    global _registered
    if _registered:
        return
    from numba.core import event

    class _Lock(event.Listener):
        """Times the outermost hold of numba's (reentrant) compiler lock."""

        def __init__(self) -> None:
            self.depth = 0
            self.t0 = 0.0

        def on_start(self, ev: Any) -> None:
            if self.depth == 0:
                self.t0 = time.perf_counter()
            self.depth += 1

        def on_end(self, ev: Any) -> None:
            global _compiling_s
            self.depth -= 1
            if self.depth == 0:
                _compiling_s += time.perf_counter() - self.t0

    event.register("numba:compiler_lock", _Lock())
    _registered = True


def load_planner_kernels() -> None:
    """Import numba and the planner's kernel modules (each calls
    :func:`count_numba_compilation` when imported), before a budget's deadline is set:
    their import is not planning work either.
    """
    load("circle_walk_numba", "CompiledQ", "segments_intersect_numba", "walk_numba")
