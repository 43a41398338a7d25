"""How much lower the exact PCRLB is than the mean-term one (issue 31, item 1), per built-in.

    python benchmarks/bound_exact.py [--seeds 501 506] [--json benchmarks/results-bound-exact.json]

Each built-in whose sensor is the ES fix (R depending on the range) runs on the given seeds
(evaluation seeds, never used for tuning anything); the same run's bound is computed both
ways (``scenario.pcrlb`` "mean" and "exact": the run itself does not depend on it), and the
pooled last-300-s RMS of each (sqrt of the mean of trace P over the samples) is compared.
A ratio "RMSE / PCRLB" quoted against the mean bound becomes that times mean/exact.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path

import hmpc

CASES = ("thesis-4.6.1", "thesis-5.5", "manoeuvring-emitters", "comms-emitters", "delays",
         "defended-emitter")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs=2, default=[501, 506], metavar=("FIRST", "END"))
    ap.add_argument("--json", type=Path,
                    default=Path(__file__).with_name("results-bound-exact.json"))
    a = ap.parse_args()
    out = {}
    for name in CASES:
        sums = {"mean": 0.0, "exact": 0.0, "err": 0.0}
        n = 0
        for seed in range(*a.seeds):
            scn = hmpc.load_scenario(name).with_overrides(seed=seed)
            res = hmpc.simulate(scn)
            for mode in ("mean", "exact"):
                other = dataclasses.replace(res, scenario=scn.with_overrides(pcrlb=mode))
                for e in other.summary()["emitters"]:
                    b = e["pcrlb_rms_last_300s_m"]
                    if b is not None:
                        sums[mode] += b * b
                        if mode == "exact":
                            sums["err"] += e["rms_error_last_300s_m"] ** 2
                            n += 1
        row = {k: math.sqrt(v / max(n, 1)) for k, v in sums.items()}
        row["exact_over_mean"] = row["exact"] / row["mean"]
        row["rmse_over_exact"] = row["err"] / row["exact"]
        row["rmse_over_mean"] = row["err"] / row["mean"]
        row["emitter_runs"] = n
        out[name] = row
        print(f"{name:22s} exact/mean {row['exact_over_mean']:.3f}  RMSE/mean "
              f"{row['rmse_over_mean']:.3f}  RMSE/exact {row['rmse_over_exact']:.3f}  "
              f"({n} emitter-runs)", flush=True)
    a.json.write_text(json.dumps({"seeds": a.seeds, "results": out}, indent=1) + "\n")


if __name__ == "__main__":
    main()
