"""docs/delays.md's numbers and picture: one run of `delays` against the same seed without
delays, and chapter 6's convergence test with a command delay (naive vs predictive).

    PYTHONPATH=src python benchmarks/delays_figures.py [--out docs/delays.png]
"""

from __future__ import annotations

import argparse
import json
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hmpc.analysis.delay_stability import (  # noqa: E402
    converged_fraction,
    follow_delayed,
    start_grid,
)
from hmpc.analysis.stability import (  # noqa: E402
    StabilityParams,
    brute_force_accelerations,
    turn_table,
)
from hmpc.config.load import load_scenario  # noqa: E402
from hmpc.metrics.metrics import error_curves  # noqa: E402
from hmpc.sim.assembly import assemble  # noqa: E402
from hmpc.sim.result import RunResult  # noqa: E402
from hmpc.sim.simulation import _Run  # noqa: E402
from hmpc.sim.truth import build_truth  # noqa: E402
from hmpc.world.dynamics import FIXED_WING_ACCELERATIONS  # noqa: E402

DELAYS_S = [0.0, 0.25, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.5, 2.0, 3.0, 6.0, 9.0]


def one_run(scn):  # type: ignore[no-untyped-def]
    run = _Run(scn, assemble(scn), build_truth(scn))
    run.run()
    res = RunResult(scenario=scn, recording=run.rec.finish(), plans=run.mission.plans,
                    wall_time_s=0.0, trajectories=run.truth.trajectories,
                    sim_time_s=run.t, interrupted=False)
    return res, run


def stability_table() -> dict[str, list[tuple[float, float, float, float]]]:
    p = StabilityParams()
    th, y = start_grid(20, 21)
    out: dict[str, list[tuple[float, float, float, float]]] = {}
    for name, acc in (("11 options", np.asarray(FIXED_WING_ACCELERATIONS)),
                      ("brute force", brute_force_accelerations())):
        tab = turn_table(acc, p)
        rows = []
        for d in DELAYS_S:
            naive = follow_delayed(th, y, tab, p, 300, d, predictive=False)
            pred = follow_delayed(th, y, tab, p, 300, d, predictive=True)
            rows.append((d, converged_fraction(naive), converged_fraction(pred),
                         float(np.nanmax(np.abs(naive.y[-50:])))))
            print(name, rows[-1], flush=True)
        out[name] = rows
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="docs/delays.png")
    a = ap.parse_args()
    t0 = time.time()
    scn = load_scenario("delays")
    res, run = one_run(scn)
    base, _ = one_run(scn.with_overrides(**{"delays.measurement_s": 0.0,
                                            "delays.measurement_jitter_s": 0.0,
                                            "delays.command_s": 0.0}))
    det = res.recording.detections
    print(json.dumps({
        "detections": len(det["t"]), "refiltered": run.mission.tracker.n_refiltered,
        "summary": res.summary()["emitters"], "baseline": base.summary()["emitters"],
        "intrusions": res.summary()["nfz_intrusions"]}, indent=1, default=str))
    table = stability_table()
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for res_, style, label in ((base, "-", "no delay"), (res, "--", "delays")):
        err = error_curves(res_.recording)
        for k, (eid, c) in enumerate(sorted(err.items())):
            ax[0].plot(c.t, c.error, style, color=f"C{k}", lw=1, label=f"emitter {eid}, {label}")
    ax[0].axhline(500, color="k", ls=":", lw=1)
    ax[0].set_yscale("log")
    ax[0].set_xlabel("t, s")
    ax[0].set_ylabel("position error, m")
    ax[0].set_title("delays (seed 1) vs the same run without delays")
    ax[0].legend(fontsize=7)
    for name, mk in (("11 options", "o"), ("brute force", "s")):
        rows = np.array(table[name])
        ax[1].plot(rows[:, 0], rows[:, 1], mk + "-", label=f"naive, {name}")
        ax[1].plot(rows[:, 0], rows[:, 2], mk + ":", label=f"predictive, {name}")
    ax[1].set_xscale("symlog", linthresh=1.0)
    ax[1].set_xlabel("command delay d, s")
    ax[1].set_ylabel("fraction of 420 starts converged")
    ax[1].set_title("chapter 6, fixed-wing, T = 3 s")
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)
    print(f"wrote {a.out} in {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
