"""The thesis's controller against a random policy in hmpc's PettingZoo environment.

    python examples/rl_baseline.py [--scenario thesis-4.6.1] [--duration 600] [--seeds 2]
                                   [--out rl_baseline.png]

Both policies fly the same scenario and seeds (hmpc.env.HmpcParallelEnv): the baseline
takes ``infos[agent]["baseline_action"]`` (the scenario's own hierarchical controller), the
random one a uniform option per UAV per tick.  It prints each run's total team reward
(information gained, nats, less the zone penalties), the steps spent inside a zone and the
final position errors, and plots the cumulative reward over time.
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import hmpc  # noqa: E402
from hmpc.env import HmpcParallelEnv  # noqa: E402

p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("--scenario", default="thesis-4.6.1")
p.add_argument("--duration", type=float, default=600.0, help="simulated time, s")
p.add_argument("--seeds", type=int, default=2, help="seeds 1001, 1002, ...")
p.add_argument("--out", default="rl_baseline.png")
args = p.parse_args()

env = HmpcParallelEnv(hmpc.load_scenario(args.scenario), duration_s=args.duration)
fig, ax = plt.subplots(figsize=(7, 4))
print(f"{'policy':>9} {'seed':>5} {'reward':>8} {'zone steps':>11} {'final errors (m)':>20}")
for policy, colour in (("baseline", "tab:blue"), ("random", "tab:red")):
    for seed in range(1001, 1001 + args.seeds):
        rng = np.random.default_rng(seed)
        _, infos = env.reset(seed=seed)
        t, total, zone = [0.0], [0.0], 0
        while env.agents:
            acts = ({a: infos[a]["baseline_action"] for a in env.agents} if policy == "baseline"
                    else {a: int(rng.integers(env.n_actions)) for a in env.agents})
            errors = env.errors()  # the last step's (the episode ends at the scenario's end)
            _, rewards, _, _, infos = env.step(acts)
            if env.agents:
                zone += sum(env.inside().values())
                errors = env.errors()
            total.append(total[-1] + sum(rewards.values()))
            t.append(t[-1] if not env.agents else float(infos[env.agents[0]]["t_s"]))
        print(f"{policy:>9} {seed:>5} {total[-1]:>8.1f} {zone:>11d} "
              f"{', '.join('-' if np.isnan(e) else f'{e:.0f}' for e in errors.values()):>20}")
        ax.plot(t, total, color=colour, lw=1.2,
                label=policy if seed == 1001 else None)
ax.set_xlabel("time (s)")
ax.set_ylabel("cumulative team reward (nats)")
ax.set_title(f"{args.scenario}: the thesis's controller against random options")
ax.legend()
fig.tight_layout()
fig.savefig(args.out, dpi=120)
print(f"figure: {args.out}")
