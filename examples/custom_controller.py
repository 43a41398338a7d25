"""Plug a controller of one's own into hmpc without editing it.

    python examples/custom_controller.py [--duration 600]

``Pursuit`` heads every idealized UAV at the nearest estimated target, choosing among the
UAV's own options (heading increments) and never one whose segment enters a no-fly zone.
It satisfies :class:`hmpc.Controller`: ``horizon_s``, ``schedule``, ``guided`` and
``decide(state, context) -> Command``.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

import hmpc
from hmpc.core.geometry import segments_intersect


@dataclasses.dataclass(frozen=True)
class Pursuit:
    """Head at the nearest target; hold course while nothing is tracked."""

    parts: hmpc.Components
    horizon_s: float = 2.5
    schedule: hmpc.TickSchedule = hmpc.TickSchedule(10.0, on_detection=True, fixed_grid=False)
    guided: bool = False  # no planner

    def decide(self, state, context) -> hmpc.Command:
        opts = self.parts.dynamics.options(state)  # (U, P) headings and speeds
        ends = state.pos[:, None, :] + opts.vel * self.schedule.interval_s
        blocked = segments_intersect(self.parts.zones, state.pos[:, None, :], ends, 10.0)
        blocked |= opts.speed == 0
        targets = context.targets.pos  # (J, 2), m
        if len(targets):
            d = np.linalg.norm(targets[None, None] - ends[:, :, None], axis=-1).min(axis=-1)
        else:  # keep the current heading
            d = np.abs(np.angle(np.exp(1j * (opts.heading - state.heading[:, None]))))
        choice = np.argmin(np.where(blocked, np.inf, d), axis=1)
        rows = np.arange(len(choice))
        return hmpc.Command(heading=opts.heading[rows, choice], speed=opts.speed[rows, choice],
                            accel=None, choice=choice)


p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("--duration", type=float, default=600.0, help="simulated time, s")
args = p.parse_args()

scn = hmpc.load_scenario("thesis-4.6.1").with_overrides(duration_s=args.duration)
parts = hmpc.assemble(scn)
mine = dataclasses.replace(parts, controller=Pursuit(parts), planner=None)
for label, use in (("built-in hierarchical", parts), ("custom pursuit", mine)):
    s = hmpc.simulate(scn, parts=use).summary()
    errs = ", ".join(f"{e['final_error_m']:.0f}" for e in s["emitters"])
    print(f"{label:>22}: final errors {errs} m, {s['nfz_intrusions']} zone intrusions")
