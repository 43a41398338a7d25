"""The tdoa campaign of docs/sensors-tdoa.md: seeds x two variants on the same field.

    PYTHONPATH=src python benchmarks/tdoa_campaign.py --seeds 1-10 --duration 600 [--out f.json]

Variants, on common random numbers (same seed: same emitter motion and burst schedules):

- ``tdoa``: the built-in ``tdoa`` (ES bearing + time of arrival, tdoa-ekf);
- ``es``: the ES baseline, the built-in ``comms-emitters`` (bearing + coarse range, the
  thesis's Kalman filter): the same UAVs, emitters, zone, bursts and tracker noise.

Prints one line per run and a table: means over the seeds with 95 % t-intervals.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

import numpy as np
from scipy import stats


def variants(duration: float) -> dict[str, Any]:
    """Variant name -> scenario of seed 1, ``duration`` s long."""
    from hmpc.config.load import load_scenario

    return {name: load_scenario(b).with_overrides(duration_s=duration)
            for name, b in (("tdoa", "tdoa"), ("es", "comms-emitters"))}


def run_one(scn: Any, seed: int) -> dict[str, Any]:
    """Summary numbers of one run."""
    from hmpc.sim.simulation import simulate

    s = simulate(scn.with_overrides(seed=seed)).summary()
    em = s["emitters"]
    ttl = [e["time_to_localize_s"] for e in em]
    return {
        "seed": seed,
        "intrusions": s["nfz_intrusions"],
        "localized": sum(t is not None for t in ttl),
        "all_localized_s": None if None in ttl else max(ttl),
        "rms_m": float(np.mean([e["rms_error_last_300s_m"] for e in em])),
        "pcrlb_m": float(np.mean([e["pcrlb_rms_last_300s_m"] for e in em])),
        "ratio": float(np.mean([e["rms_error_last_300s_m"] / e["pcrlb_rms_last_300s_m"]
                                for e in em])),
        "nees": float(np.mean([e["nees_mean"] for e in em])),
    }


def ci95(x: list[float]) -> str:
    """``mean [lo, hi]``: the mean and its two-sided 95 % Student-t interval."""
    a = np.asarray(x, float)
    if len(a) < 2:
        return f"{a.mean():.3g}" if len(a) else "-"
    h = stats.t.ppf(0.975, len(a) - 1) * a.std(ddof=1) / math.sqrt(len(a))
    return f"{a.mean():.3g} [{a.mean() - h:.3g}, {a.mean() + h:.3g}]"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="1-10", help="first-last, inclusive")
    p.add_argument("--duration", type=float, default=600.0, help="run length, s")
    p.add_argument("--out", help="write every run's numbers here (JSON)")
    a = p.parse_args(argv)
    lo, hi = (int(x) for x in a.seeds.split("-"))
    rows: dict[str, list[dict[str, Any]]] = {}
    for name, scn in variants(a.duration).items():
        for seed in range(lo, hi + 1):
            r = run_one(scn, seed)
            rows.setdefault(name, []).append(r)
            print(name, json.dumps(r), flush=True)
    print("\n| variant | runs | all localized | intrusions | time to localize all (s) | "
          "RMS last 300 s (m) | PCRLB (m) | RMS / PCRLB | NEES |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, rs in rows.items():
        t = [r["all_localized_s"] for r in rs if r["all_localized_s"] is not None]
        print(f"| {name} | {len(rs)} | {len(t)} | {sum(r['intrusions'] for r in rs)} | "
              f"{ci95(t)} | {ci95([r['rms_m'] for r in rs])} | "
              f"{ci95([r['pcrlb_m'] for r in rs])} | {ci95([r['ratio'] for r in rs])} | "
              f"{ci95([r['nees'] for r in rs])} |")
    if a.out:
        with open(a.out, "w", encoding="utf-8") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
