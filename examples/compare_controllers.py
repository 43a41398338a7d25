"""Hierarchical against myopic control on the same emitters (common random numbers).

    python examples/compare_controllers.py [--scenario thesis-4.6.1] [--duration 900]

The seed fixes the emitters' motion and beams whatever the controller, so the difference
in time to localize is the controllers' own.
"""

from __future__ import annotations

import argparse

import hmpc

p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("--scenario", default="thesis-4.6.1")
p.add_argument("--duration", type=float, default=900.0, help="simulated time, s")
args = p.parse_args()

base = hmpc.load_scenario(args.scenario).with_overrides(duration_s=args.duration)
print(f"{'controller':>12} {'emitter':>8} {'localized (s)':>14} {'final error (m)':>16}")
for name in ("hierarchical", "myopic"):
    res = hmpc.simulate(base.with_overrides(**{"controller.name": name}))
    for e in res.summary()["emitters"]:
        ttl = e["time_to_localize_s"]
        print(f"{name:>12} {e['id']:>8} {'-' if ttl is None else f'{ttl:.0f}':>14} "
              f"{e['final_error_m']:>16.0f}")
