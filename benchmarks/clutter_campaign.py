"""The campaign of docs/sensors-clutter.md: the built-in ``clutter`` against perfect
association, seeds 1-12, one process.

    PYTHONPATH=src python benchmarks/clutter_campaign.py [--seeds 12] [--out clutter.json]

Variants (same geometry, thesis-4.6.1's): ``clutter`` as built in (P_d 0.8, 0.05 false
alarms/s/UAV, GNN); ``pd0.8-perfect`` (P_d 0.8, no false alarm, true labels); ``es``
(P_d 1, no false alarm, true labels: thesis-4.6.1 itself).  OSPA of the labelled variants
is computed the same way (:func:`hmpc.metrics.ospa.clutter_summary`, every track counted).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from hmpc.config.load import load_scenario
from hmpc.metrics.ospa import clutter_summary
from hmpc.sim.simulation import simulate

VARIANTS = {
    "clutter": {},
    "pd0.8-perfect": {"sensor.false_alarm_rate_hz": 0.0, "tracker.association": "perfect"},
    "es": {"sensor.false_alarm_rate_hz": 0.0, "sensor.p_detection": 1.0,
           "tracker.association": "perfect"},
}


def one(variant: str, seed: int) -> dict:
    scn = load_scenario("clutter").with_overrides(seed=seed, **VARIANTS[variant])
    t0 = time.perf_counter()
    res = simulate(scn)
    s = res.summary()
    a = s.get("association") or clutter_summary(
        res.recording, c=scn.ospa_cutoff_m, p=scn.ospa_order,
        record_interval_s=scn.record_interval_s, end=res.sim_time_s).summary
    return {
        "variant": variant, "seed": seed, "wall_s": time.perf_counter() - t0,
        "intrusions": s["nfz_intrusions"],
        "ttl": [e["time_to_localize_s"] for e in s["emitters"]],
        "rms": [e["rms_error_last_300s_m"] for e in s["emitters"]],
        "pcrlb": [e.get("pcrlb_rms_last_300s_m") for e in s["emitters"]],
        "ospa_mean_m": a["ospa_mean_m"], "ospa_last_m": a["ospa_mean_last_300s_m"],
        "false_tracks": a["false_tracks"], "missed_end": a["missed_emitters_end"],
        "false_alarms": a.get("false_alarms", 0),
    }


def table(rows: list[dict]) -> str:
    out = ["| variant | runs | all localized | intrusions | time to localize both, s "
           "(median [min, max]) | RMS last 300 s, m (mean) | PCRLB, m (mean) | OSPA mean, m "
           "| OSPA last 300 s, m | false tracks (total [max]) | missed at end |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    for v in VARIANTS:
        r = [x for x in rows if x["variant"] == v]
        if not r:
            continue
        ok = [x for x in r if all(t is not None for t in x["ttl"])]
        both = [max(x["ttl"]) for x in ok]
        rms = [e for x in r for e in x["rms"] if e is not None]
        pc = [e for x in r for e in x["pcrlb"] if e is not None]
        ft = [x["false_tracks"] for x in r]
        out.append(
            f"| {v} | {len(r)} | {len(ok)} | {sum(x['intrusions'] for x in r)} | "
            f"{np.median(both):.0f} [{min(both):.0f}, {max(both):.0f}] | {np.mean(rms):.0f} | "
            f"{np.mean(pc):.0f} | {np.mean([x['ospa_mean_m'] for x in r]):.0f} | "
            f"{np.mean([x['ospa_last_m'] for x in r]):.0f} | {sum(ft)} [{max(ft)}] | "
            f"{sum(x['missed_end'] for x in r)} |")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=12)
    ap.add_argument("--out", default="clutter-campaign.json")
    a = ap.parse_args()
    rows = []
    for seed in range(1, a.seeds + 1):
        for v in VARIANTS:
            rows.append(one(v, seed))
            print(json.dumps(rows[-1]), flush=True)
    with open(a.out, "w") as f:
        json.dump(rows, f, indent=1)
    print(table(rows))


if __name__ == "__main__":
    main()
