"""CPU time of one controller decision, median over the ticks of a real run (issue 13).

    PYTHONPATH=src python benchmarks/bench_controller.py [--repeat 3] [--duration-64 60]

Each case is simulated once with a recording controller that keeps every tick's inputs
(UAV states and context); then ``controller.decide`` is timed (``time.process_time``) on
each recorded tick, ``--repeat`` times, and the median per decision is reported.  Cases:
thesis-5.5 (4 fixed-wing UAVs, Algorithm 5.1 look-ahead, Algorithm 5.2), thesis-4.6.1
(4 idealized UAVs) and a random 64-UAV, 32-emitter fixed-wing field (myopic, as in
bench_serve.py: the planner does not finish at that size).  ``--set KEY=VALUE`` applies
scenario overrides to every case (e.g. ``numerics.lookahead_table=true``).
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import dataclass, field, replace
from typing import Any

import hmpc
from hmpc.analysis.fields import apply_overrides, valid_field
from hmpc.config.scenario import parse_scenario
from hmpc.core.components import Command, Context, TickSchedule
from hmpc.sim.assembly import assemble
from hmpc.sim.simulation import simulate
from hmpc.world.dynamics import UavState


@dataclass
class Recorder:
    """A controller that delegates to ``inner`` and keeps every tick's inputs."""

    inner: Any
    ticks: list[tuple[UavState, Context]] = field(default_factory=list)

    @property
    def horizon_s(self) -> float:
        return float(self.inner.horizon_s)

    @property
    def guided(self) -> bool:
        return bool(self.inner.guided)

    @property
    def schedule(self) -> TickSchedule:
        return self.inner.schedule  # type: ignore[no-any-return]

    def __deepcopy__(self, memo: dict[int, Any]) -> Recorder:
        return self  # the loop copies its parts; the recording must be shared

    def decide(self, state: UavState, context: Context) -> Command:
        self.ticks.append((state, context))
        return self.inner.decide(state, context)  # type: ignore[no-any-return]


def cases(duration_64: float) -> dict[str, Any]:
    """Label -> scenario."""
    ov = {"dynamics.model": "fixed-wing", "controller.name": "myopic"}
    fld, _ = valid_field(64, [ov], n_uavs=64, n_emitters=32, n_zones=3, notch=False,
                         size_m=80000.0, duration_s=duration_64, name="field-64-fixed-wing")
    return {
        "fixed-wing, 4 UAVs, look-ahead (thesis-5.5)": hmpc.load_scenario("thesis-5.5"),
        "idealized, 4 UAVs (thesis-4.6.1)": hmpc.load_scenario("thesis-4.6.1"),
        "fixed-wing, 64 UAVs x 32 emitters (field)": parse_scenario(
            apply_overrides(fld, ov | {"seed": 64})),
    }


def record(scn: Any, max_ticks: int) -> tuple[Any, list[tuple[UavState, Context]]]:
    """The scenario's controller and up to ``max_ticks`` recorded ticks of its run."""
    parts = assemble(scn)
    rec = Recorder(parts.controller)
    simulate(scn, parts=replace(parts, controller=rec))
    step = max(1, len(rec.ticks) // max_ticks)
    return parts.controller, rec.ticks[::step][:max_ticks]


def time_decisions(controller: Any, ticks: list[tuple[UavState, Context]],
                   repeat: int) -> list[float]:
    """CPU seconds of each decision (the best of ``repeat`` per tick)."""
    out = []
    for state, ctx in ticks:
        best = float("inf")
        for _ in range(repeat):
            t0 = time.process_time()
            controller.decide(state, ctx)
            best = min(best, time.process_time() - t0)
        out.append(best)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--max-ticks", type=int, default=300)
    p.add_argument("--duration", type=float, default=600.0,
                   help="simulated time of the 4-UAV runs, s")
    p.add_argument("--duration-64", type=float, default=60.0,
                   help="simulated time of the 64-UAV run, s")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    a = p.parse_args()
    extra = dict(kv.split("=", 1) for kv in a.set)
    print(f"{'case':46s} {'ticks':>6s} {'median ms':>10s} {'mean ms':>9s}")
    for label, scn in cases(a.duration_64).items():
        dur = a.duration if len(scn.uavs) <= 4 else a.duration_64
        scn = scn.with_overrides(duration_s=dur, **extra)
        controller, ticks = record(scn, a.max_ticks)
        times = time_decisions(controller, ticks, a.repeat)
        print(f"{label:46s} {len(ticks):6d} {1e3 * statistics.median(times):10.3f} "
              f"{1e3 * statistics.mean(times):9.3f}", flush=True)


if __name__ == "__main__":
    main()
