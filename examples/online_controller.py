"""The controller online: feed it what a real system delivers, get commands back.

    python examples/online_controller.py [--duration 120]

Here the "real system" is a simulated run's message log; with the exact radian fields the
online commands equal the simulation's bit for bit.  ``hmpc serve`` is the same over JSON
lines on stdin/stdout.
"""

from __future__ import annotations

import argparse

import hmpc

p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("--duration", type=float, default=120.0, help="simulated time, s")
args = p.parse_args()

scn = hmpc.load_scenario("thesis-4.6.1").with_overrides(duration_s=args.duration)
log = hmpc.simulate(scn, messages=True).messages or []
ctrl = hmpc.OnlineController(scn)
same = total = 0
commands = []
for m in log:
    if m["type"] == "uav":
        ctrl.observe_uav(m["t"], m["id"], m["x"], m["y"], m["heading_rad"], m["speed"])
    elif m["type"] == "detection":
        ctrl.observe_detection(m["t"], m["uav"], m["bearing_rad"], m["range_m"], m["emitter"])
    elif m["type"] == "tick":
        commands.append(ctrl.command(m["t"]))
    else:  # the simulation's own command at that tick
        total += 1
        same += commands[-1] == m["uavs"]
print(f"{same} of {total} commands identical; the last: {commands[-1][0]}")
