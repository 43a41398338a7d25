"""The comms-emitters campaign of docs/sensors-comms-emitters.md: seeds x three variants.

    PYTHONPATH=src python benchmarks/comms_campaign.py --seeds 1-10 [--out results.json]

Variants, on common random numbers (same seed: same emitter motion, noise streams):

- ``comms``: the built-in ``comms-emitters`` (hierarchical MPC, heuristic planner);
- ``comms-myopic``: the same with ``controller.name = "myopic"``;
- ``radar``: the ES baseline, the same emitters as 72 deg/s scanning radars (kind =
  "radar"), everything else equal.

Prints one line per run and a table of means over the seeds.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import numpy as np


def variants() -> dict[str, Any]:
    """Variant name -> scenario of seed 1."""
    from hmpc.config.load import load_scenario
    from hmpc.config.scenario import parse_scenario

    base = load_scenario("comms-emitters")
    data = base.model_dump(mode="json")
    for e in data["emitters"]:
        e["kind"] = "radar"
    return {"comms": base,
            "comms-myopic": base.with_overrides(**{"controller.name": "myopic"}),
            "radar": parse_scenario(data, "comms-emitters (radars)")}


def run_one(scn: Any, seed: int) -> dict[str, Any]:
    """Summary numbers of one run."""
    from hmpc.sim.simulation import simulate

    res = simulate(scn.with_overrides(seed=seed))
    s = res.summary()
    em = s["emitters"]
    ttl = [e["time_to_localize_s"] for e in em]
    det = res.recording.detections
    return {
        "seed": seed,
        "intrusions": s["nfz_intrusions"],
        "localized": sum(t is not None for t in ttl),
        "all_localized_s": None if None in ttl else max(ttl),
        "rms_m": float(np.mean([e["rms_error_last_300s_m"] for e in em])),
        "pcrlb_m": float(np.mean([e["pcrlb_rms_last_300s_m"] for e in em])),
        "nees": float(np.mean([e["nees_mean"] for e in em])),
        "detections_per_emitter": len(det["t"]) / len(em),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="1-10", help="first-last, inclusive")
    p.add_argument("--out", help="write every run's numbers here (JSON)")
    a = p.parse_args(argv)
    lo, hi = (int(x) for x in a.seeds.split("-"))
    rows: dict[str, list[dict[str, Any]]] = {}
    for name, scn in variants().items():
        for seed in range(lo, hi + 1):
            r = run_one(scn, seed)
            rows.setdefault(name, []).append(r)
            print(name, json.dumps(r), flush=True)
    print("\n| variant | runs | all localized | intrusions | time to localize all (s), "
          "mean [min, max] | RMS last 300 s (m) | PCRLB (m) | RMS / PCRLB | NEES | "
          "detections per emitter |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, rs in rows.items():
        t = [r["all_localized_s"] for r in rs if r["all_localized_s"] is not None]
        rms = np.mean([r["rms_m"] for r in rs])
        bound = np.mean([r["pcrlb_m"] for r in rs])
        t_txt = f"{np.mean(t):.0f} [{min(t):.0f}, {max(t):.0f}]" if t else "-"
        print(f"| {name} | {len(rs)} | {len(t)} | {sum(r['intrusions'] for r in rs)} | "
              f"{t_txt} | {rms:.0f} | {bound:.0f} | {rms / bound:.2f} | "
              f"{np.mean([r['nees'] for r in rs]):.2f} | "
              f"{np.mean([r['detections_per_emitter'] for r in rs]):.0f} |")
    if a.out:
        with open(a.out, "w", encoding="utf-8") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
