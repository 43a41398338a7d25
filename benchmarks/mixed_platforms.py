"""The mixed team against the ES-only team on the same seeds (issue 33, "Done when").

    python benchmarks/mixed_platforms.py [--seeds 6001 6011] [--workers 2] [--duration S]
                                         [--json benchmarks/results-mixed-platforms.json]

The built-in ``mixed-platforms`` runs on each seed twice: ``mixed.team = "mixed"`` (ES UAVs,
the optical UAV, the jammer, the aircraft with its radar) and ``"es-only"`` (the same
scenario with the ES UAVs alone informing the track, the aircraft passive, no optical UAV
and no jammer).  Per team, over the seeds, each with a 95 % percentile bootstrap interval
of the mean (2,000 resamples, seed 0):

- time to strike accuracy (the threat's track's 95 % semi-major axis first within
  ``mixed.strike_accuracy_m``), and how many runs reach it before the end (a run that does
  not is censored at the duration: its time is at least that);
- the true error at that time, and how many runs have it within the strike accuracy;
- the crew's exposure (hazard integral) and the probability of having been detected;
- intrusions (every platform of every kind) and lethal-range rule breaches, summed;
- the jammer's effectiveness: the mean J/S over the ingress (mixed);
- the release time (mixed), the threat track's 95 % semi-major axis at the end, and its
  RMSE / PCRLB over the last 300 s with its NEES in the 95 % band.

The paired differences (mixed minus ES-only, seed by seed) of the time to strike accuracy
(with ES-only's censored times as the duration: a lower bound on the gain) and of the
exposure come with their own intervals.

Seeds: evaluation 6001-6010, which no tuning used.  Tuning (declared, never run here):
seed 1, the built-in's, on which the scenario's numbers were chosen (the tracker's
``accel_sigma``, the aircraft's ``max_accel``, the jammer's ``k_align``).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

TUNING = "1 (the built-in's seed: tracker.accel_sigma, the aircraft's max_accel, k_align)"
TEAMS = ("mixed", "es-only")


def run_one(case: tuple[str, int, float | None]) -> dict[str, Any]:
    """One run's figures."""
    import hmpc

    team, seed, duration = case
    scn = hmpc.load_scenario("mixed-platforms")
    assert scn.mixed is not None
    over: dict[str, Any] = {"seed": seed,
                            "mixed": scn.mixed.model_copy(update={"team": team})}
    if duration is not None:
        over["duration_s"] = duration
    scn = scn.model_copy(update=over)
    res = hmpc.simulate(scn)
    s = res.summary()
    m = s["mixed"]
    e = next(x for x in s["emitters"] if x["id"] == scn.mixed.threat_emitter)
    return {"team": team, "seed": seed, "duration_s": scn.duration_s,
            "strike_accuracy_m": m["strike_accuracy_m"],
            "t_strike": m["time_to_strike_accuracy_s"],
            "err_strike": m["error_at_strike_accuracy_m"], "exposure": m["exposure"],
            "p_detected": m["p_detected"], "intrusions": m["intrusions"],
            "breaches": m["lethal_rule"]["breaches"],
            "rows_inside": m["lethal_rule"]["rows_inside"],
            "js_ingress_db": m["mean_js_ingress_db"], "t_release": m["t_release_s"],
            "rms": e.get("rms_error_last_300s_m"), "pcrlb": e.get("pcrlb_rms_last_300s_m"),
            "in_band": e.get("nees_in_band_frac"), "wall_s": s["wall_time_s"],
            "final_semi_major_95_m": final_semi_major(res.recording.tracks,
                                                      scn.mixed.threat_emitter)}


def final_semi_major(tracks: dict[str, Any], threat: int) -> float | None:
    """The threat track's last 95 % semi-major axis, m (None: no track)."""
    from hmpc.metrics.mixed import semi_major_95

    sel = np.flatnonzero(tracks["emitter"] == threat)
    if not len(sel):
        return None
    k = sel[np.argmax(tracks["t"][sel])]
    return float(semi_major_95(tracks["pxx"][k], tracks["pyy"][k], tracks["pxy"][k]))


def mean_ci(x: list[float]) -> dict[str, Any]:
    """Mean and its 95 % percentile bootstrap interval (2,000 resamples, seed 0)."""
    a = np.array([v for v in x if v is not None and math.isfinite(v)], dtype=float)
    if not len(a):
        return {"mean": None, "interval": None, "n": 0}
    idx = np.random.default_rng(0).integers(0, len(a), (2000, len(a)))
    boot = a[idx].mean(axis=1)
    return {"mean": float(a.mean()), "interval": [float(np.percentile(boot, 2.5)),
                                                  float(np.percentile(boot, 97.5))],
            "n": int(len(a))}


def team_stats(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The figures of one team over its seeds (module docstring)."""
    reached = [r for r in rows if r["t_strike"] is not None]
    ratio = [(r["rms"] / r["pcrlb"]) for r in rows
             if r["rms"] is not None and r["pcrlb"] and math.isfinite(r["rms"])]
    return {
        "runs": len(rows),
        "reached_strike_accuracy": len(reached),
        "time_to_strike_accuracy_s": mean_ci([r["t_strike"] for r in reached]),
        "error_within_accuracy": sum(r["err_strike"] <= r["strike_accuracy_m"]
                                     for r in reached),
        "error_at_strike_accuracy_m": mean_ci([r["err_strike"] for r in reached]),
        "exposure": mean_ci([r["exposure"] for r in rows]),
        "p_detected": mean_ci([r["p_detected"] for r in rows]),
        "intrusions": int(sum(r["intrusions"] for r in rows)),
        "lethal_rule_breaches": int(sum(r["breaches"] for r in rows)),
        "aircraft_rows_inside_lethal_range": int(sum(r["rows_inside"] for r in rows)),
        "released": sum(r["t_release"] is not None for r in rows),
        "t_release_s": mean_ci([r["t_release"] for r in rows]),
        "mean_js_ingress_db": mean_ci([r["js_ingress_db"] for r in rows]),
        "rmse_over_pcrlb_last_300s": mean_ci(ratio),
        "final_semi_major_95_m": mean_ci([r["final_semi_major_95_m"] for r in rows]),
        "nees_in_band": mean_ci([r["in_band"] for r in rows]),
        "wall_s": mean_ci([r["wall_s"] for r in rows]),
    }


def paired(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Mixed minus ES-only, seed by seed (ES-only's censored times at the duration)."""
    by = {(r["team"], r["seed"]): r for r in rows}
    seeds = sorted({r["seed"] for r in rows})
    dt, de = [], []
    for s in seeds:
        a, b = by[("mixed", s)], by[("es-only", s)]
        ta = a["t_strike"] if a["t_strike"] is not None else a["duration_s"]
        tb = b["t_strike"] if b["t_strike"] is not None else b["duration_s"]
        dt.append(ta - tb)
        de.append(a["exposure"] - b["exposure"])
    censored = sum(by[("es-only", s)]["t_strike"] is None for s in seeds)
    return {"time_to_strike_accuracy_s": mean_ci(dt), "es_only_censored": censored,
            "exposure": mean_ci(de)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, nargs=2, default=(6001, 6011),
                    help="evaluation seeds [start, stop) (default 6001 6011)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--duration", type=float, default=None,
                    help="override duration_s (default: the built-in's 1800 s)")
    ap.add_argument("--json", type=Path, default=None, help="write the record here")
    args = ap.parse_args()
    seeds = list(range(*args.seeds))
    cases = [(team, s, args.duration) for s in seeds for team in TEAMS]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(run_one, cases))
    record = {
        "scenario": "mixed-platforms", "evaluation_seeds": seeds, "tuning_seeds": TUNING,
        "teams": {team: team_stats([r for r in rows if r["team"] == team]) for team in TEAMS},
        "mixed_minus_es_only": paired(rows), "runs": rows,
        "machine": platform.platform(), "python": platform.python_version(),
    }
    for team in TEAMS:
        st = record["teams"][team]
        t = st["time_to_strike_accuracy_s"]
        print(f"{team:8s} strike accuracy reached {st['reached_strike_accuracy']}/{st['runs']}"
              f"  t {t['mean']} {t['interval']}  exposure {st['exposure']['mean']:.3g} "
              f"{st['exposure']['interval']}  intrusions {st['intrusions']}  breaches "
              f"{st['lethal_rule_breaches']}  J/S {st['mean_js_ingress_db']['mean']}  "
              f"released {st['released']}")
    print("mixed - es-only:", json.dumps(record["mixed_minus_es_only"]))
    if args.json is not None:
        args.json.write_text(json.dumps(record, indent=1) + "\n")


if __name__ == "__main__":
    main()
