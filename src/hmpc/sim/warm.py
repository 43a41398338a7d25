"""Compile the compiled backend's kernels into numba's on-disk cache, before a user's first
run needs them (``hmpc warm``; ``make run`` and ``make test`` call it at set-up, issue 29).

numba compiles a kernel for the argument types of its first call and caches the machine
code beside its module (``__pycache__``; numba's user cache where that cannot be written).
The surest way to compile what runs use is to run them: :data:`WORKLOAD` is a handful of
short runs that together call every kernel of :data:`hmpc.core.backend.TWINS` and the
kernels they call, with the types a run passes (the idealized and fixed-wing UAVs, the
heuristic and rollout planners on circle zones and on a polygon zone, the ES summary's
bound).  A second ``warm`` loads from the cache and compiles nothing.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

#: (built-in scenario, overrides, extra no-fly zones): runs that reach every kernel, as
#: ``tests/test_warm.py`` checks (every built-in, after them, compiles nothing).
WORKLOAD: tuple[tuple[str, dict[str, Any], list[dict[str, Any]]], ...] = (
    ("thesis-5.5", {"planner.name": "rollout"}, []),  # full length: the exact look-ahead
    ("thesis-4.6.1", {"duration_s": 70.0}, []),
    ("clutter", {"duration_s": 60.0}, []),  # the association's Kalman update
    # a polygon zone far from everything: the planners' segment test and lock-step walk
    # for fields with polygons
    ("thesis-4.6.1", {"duration_s": 5.0, "planner.name": "rollout"},
     [{"name": "warm-polygon", "polygons": [[[-90000.0, -90000.0], [-89000.0, -90000.0],
                                              [-89500.0, -89000.0]]]}]),
)


def warm(say: Callable[[str], None] | None = None) -> dict[str, float]:
    """Run :data:`WORKLOAD` on the compiled backend; returns CPU seconds per run.

    A kernel not yet in the cache is compiled on its first call and written to it.
    """
    from hmpc.config.load import load_scenario
    from hmpc.config.scenario import parse_scenario
    from hmpc.sim.simulation import simulate

    out: dict[str, float] = {}
    for name, overrides, zones in WORKLOAD:
        t0 = time.process_time()
        scn = load_scenario(name).with_overrides(**overrides,
                                                 **{"numerics.backend": "compiled"})
        if zones:
            data = scn.model_dump(mode="json")
            data["no_fly_zones"] = [*data["no_fly_zones"], *zones]
            scn = parse_scenario(data, source=f"{name}+polygon")
        simulate(scn).summary()  # the summary's bound is a kernel too
        key = f"{name}{'+polygon' if zones else ''}/{scn.planner.name}"
        out[key] = time.process_time() - t0
        if say is not None:
            say(f"{key}: {out[key]:.1f} s")
    return out
