"""Every built-in against its bound, on evaluation seeds (issue 31, "Done when").

    python benchmarks/estimation.py [--seeds 2001 2011] [--workers 2]
                                    [--json benchmarks/results-estimation.json]

Each built-in scenario runs at full length on the given seeds, closed loop with its own
tracker and controller.  Per scenario, pooled over its emitter-runs (an emitter in one
run), over the last 300 s:

- RMSE / PCRLB: sqrt(mean RMS error^2) / sqrt(mean PCRLB^2), the exact bound
  (``scenario.pcrlb = "exact"``), with a 95 % percentile bootstrap over emitter-runs
  (2,000 resamples, seed 0);
- the NEES mean and the share of samples in the 95 % band (over the whole track, after
  its first update; averaged over emitter-runs);
- the longest stretch above the band of any emitter-run (``nees_above_band_max_s``) and
  how many emitter-runs stay above it for more than 60 s (issue 31, item 3).

Seeds: the evaluation seeds default to 2001-2010, which no tuning used.  The tuning and
diagnostic seeds so far (declared, never run here): each scenario's own seed and the next
(the digests, development), 21-40 (the IMM's re-filtered judgement), 301-355 (issue 31 and
34 diagnostics), 401-403 and 501-505 (bound checks), 3001-3010 (the filters' process noise,
issue 31: comms-emitters' and tdoa's white noise was chosen on 3001-3004) and 5001-5006
(a fixed-wing TDOA comparison).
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

BUILTINS = ("thesis-fig4.1", "thesis-4.4.4", "thesis-4.6.1", "thesis-4.6.2", "thesis-5.5",
            "manoeuvring-emitters", "comms-emitters", "received-power", "clutter",
            "scan-based", "tdoa", "delays", "defended-emitter", "mixed-platforms")
TUNING = "own seed and next; 21-40; 301-355; 401-403; 501-505; 3001-3010; 5001-5006"


def run_one(case: tuple[str, int, dict[str, Any]]) -> list[dict[str, Any]]:
    """The emitter rows of one run: error, bound and NEES figures."""
    import hmpc

    name, seed, overrides = case
    scn = hmpc.load_scenario(name).with_overrides(seed=seed, **overrides)
    s = hmpc.simulate(scn).summary()
    return [{"scenario": name, "seed": seed, "emitter": e["id"],
             "rms": e.get("rms_error_last_300s_m"), "pcrlb": e.get("pcrlb_rms_last_300s_m"),
             "nees_mean": e.get("nees_mean"), "in_band": e.get("nees_in_band_frac"),
             "above_max_s": e.get("nees_above_band_max_s"),
             "intrusions": s["nfz_intrusions"]} for e in s["emitters"]]


def pooled(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Pooled ratio with its bootstrap interval, and the consistency figures."""
    ok = [r for r in rows if r["rms"] is not None and r["pcrlb"] is not None
          and math.isfinite(r["rms"]) and math.isfinite(r["pcrlb"])]
    a = np.array([r["rms"] for r in ok]) ** 2
    b = np.array([r["pcrlb"] for r in ok]) ** 2
    out: dict[str, Any] = {"emitter_runs": len(rows), "with_bound": len(ok)}
    if ok:
        idx = np.random.default_rng(0).integers(0, len(ok), (2000, len(ok)))
        boot = np.sqrt(a[idx].mean(axis=1) / b[idx].mean(axis=1))
        out["rmse_over_pcrlb"] = float(np.sqrt(a.mean() / b.mean()))
        out["interval"] = [float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))]
    nees = [r["nees_mean"] for r in rows if r["nees_mean"] is not None]
    band = [r["in_band"] for r in rows if r["in_band"] is not None]
    above = [r["above_max_s"] for r in rows if r["above_max_s"] is not None]
    out["nees_mean"] = float(np.mean(nees)) if nees else None
    out["nees_in_band"] = float(np.mean(band)) if band else None
    out["longest_above_band_s"] = float(max(above)) if above else None
    out["runs_above_band_over_60s"] = int(sum(x > 60.0 for x in above))
    out["intrusions"] = int(sum({(r["seed"]): r["intrusions"] for r in rows}.values()))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs=2, default=[2001, 2011], metavar=("FIRST", "END"))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scenarios", default=",".join(BUILTINS))
    ap.add_argument("--set", action="append", default=[], metavar="KEY=JSON",
                    help="a scenario field for every run (e.g. tracker.accel_sigma=0.01)")
    ap.add_argument("--json", type=Path,
                    default=Path(__file__).with_name("results-estimation.json"))
    a = ap.parse_args()
    names = a.scenarios.split(",")
    overrides = {k: json.loads(v) for k, v in (x.split("=", 1) for x in a.set)}
    cases = [(n, s, overrides) for n in names for s in range(*a.seeds)]
    with ProcessPoolExecutor(a.workers) as ex:
        rows = [r for got in ex.map(run_one, cases) for r in got]
    out = {"machine": platform.platform(), "evaluation_seeds": list(range(*a.seeds)),
           "tuning_seeds": TUNING, "overrides": overrides, "scenarios": {}}
    print(f"{'scenario':22s} {'RMSE/PCRLB':>10s} {'95 % interval':>15s} {'NEES':>6s} "
          f"{'in band':>8s} {'longest above':>14s} {'>60 s':>6s} {'runs':>5s}")
    for n in names:
        p = pooled([r for r in rows if r["scenario"] == n])
        out["scenarios"][n] = p
        ratio = f"{p['rmse_over_pcrlb']:.3f}" if "rmse_over_pcrlb" in p else "-"
        iv = (f"[{p['interval'][0]:.2f}, {p['interval'][1]:.2f}]" if "interval" in p else "-")
        fmt = (lambda v, f: "-" if v is None else format(v, f))  # noqa: E731
        print(f"{n:22s} {ratio:>10s} {iv:>15s} {fmt(p['nees_mean'], '.2f'):>6s} "
              f"{fmt(p['nees_in_band'], '.3f'):>8s} {fmt(p['longest_above_band_s'], '.0f'):>13s}s "
              f"{p['runs_above_band_over_60s']:>6d} {p['emitter_runs']:>5d}", flush=True)
    a.json.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
