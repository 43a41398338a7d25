"""Where a tracker's error exceeds the PCRLB on `manoeuvring-emitters`, per emitter and
per manoeuvre phase (issue 12).

Usage::

    python benchmarks/imm_diagnosis.py [--cache DIR] [--first-seed K] [--seeds N]
        [--variant NAME=JSON ...] [--json PATH]

Re-filters the cached closed-loop runs of :mod:`refilter` (``refilter.simulate_runs``; the
same detections for every variant) and samples the track every 5 s over the *whole* run.
The truth comes from the scenario's seed (:func:`hmpc.sim.truth.build_truth`), the bound from
:func:`hmpc.bounds.pcrlb.pcrlb` on the detections of the run.  For each emitter and each phase of
its manoeuvre plan (:data:`PHASES`) it prints, pooled over seeds, the RMS error over the RMS
bound, the same over the manoeuvre-aware bound (``q_windows``) and the mean NEES.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import hmpc
from hmpc.bounds.pcrlb import pcrlb, position_nees
from hmpc.sim.assembly import build_sensor, build_tracker
from hmpc.sim.truth import build_truth
from hmpc.world.manoeuvres import white_noise_equivalents

sys.path.insert(0, str(Path(__file__).parent))
import refilter  # noqa: E402

#: Phases (label, start s, end s) of each emitter of `manoeuvring-emitters`.
PHASES: dict[int, list[tuple[str, float, float]]] = {
    1: [("cv north (start+60 .. turn)", 60.0, 400.0), ("turn", 400.0, 460.0),
        ("after turn, 0-100 s", 460.0, 560.0), ("cv east, steady", 560.0, 800.0),
        ("stop (decelerating)", 800.0, 820.0), ("after stop, 0-100 s", 820.0, 920.0),
        ("stopped, steady", 920.0, 1000.0), ("go (accelerating)", 1000.0, 1030.0),
        ("after go, 0-100 s", 1030.0, 1130.0), ("after go, 100-170 s", 1130.0, 1200.0),
        ("last 300 s (after go, 170-470 s)", 1200.0, 1500.0)],
    2: [("on, stopped (start+60 .. off)", 60.0, 450.0), ("off, moving (coasting)", 450.0, 650.0),
        ("on again elsewhere, 0-60 s", 650.0, 710.0), ("on, 60-300 s", 710.0, 950.0),
        ("off, moving (coasting)", 950.0, 1100.0),
        ("on again elsewhere, 0-60 s", 1100.0, 1160.0), ("on, 60-100 s", 1160.0, 1200.0),
        ("last 300 s (on, 100-400 s)", 1200.0, 1500.0)],
}

STEP_S = 5.0


def run_series(run: dict, overrides: dict[str, Any],
               make_tracker: Callable[[Any], Any] | None = None
               ) -> dict[int, dict[str, np.ndarray]]:
    """Per emitter id: sample times, squared error, bound trace, manoeuvre-aware bound
    trace and NEES over the whole run (samples every :data:`STEP_S` s).  ``make_tracker``:
    scenario -> tracker (default :func:`hmpc.sim.assembly.build_tracker`)."""
    scn = hmpc.parse_scenario(run["scenario"]).with_overrides(**overrides)
    sensor = build_sensor(scn)
    tracker = (make_tracker or build_tracker)(scn)
    det = run["det"]
    samples = np.arange(0.0, scn.duration_s + 1e-9, STEP_S)
    ids = run["emitter_ids"]
    est, cov = refilter.track_at(run, tracker, sensor, samples)
    traj = build_truth(scn).trajectories
    truth = traj.state(np.broadcast_to(samples, (len(ids), len(samples))))[0]
    out = {}
    for e_idx, eid in enumerate(ids):
        sel = det["emitter"] == eid
        dts = det["t"][sel]
        o = np.argsort(dts, kind="stable")
        delta = run["truth_det"][e_idx][sel][o] - np.stack([det["uav_x"][sel][o],
                                                            det["uav_y"][sel][o]], -1)
        em = next(e for e in scn.emitters if e.id == eid)
        q = em.accel_sigma**2 * scn.truth_accel_interval_s
        b = pcrlb(dts[o], sensor.covariance(delta), samples, q, scn.tracker.init_velocity_sigma)
        b_m = pcrlb(dts[o], sensor.covariance(delta), samples, q,
                    scn.tracker.init_velocity_sigma,
                    q_windows=white_noise_equivalents([em.vx, em.vy], em.manoeuvres))
        err = est[e_idx] - truth[e_idx]
        c = cov[e_idx]
        out[eid] = {"t": samples, "se": np.sum(err**2, 1), "b": b[:, 0, 0] + b[:, 2, 2],
                    "bm": b_m[:, 0, 0] + b_m[:, 2, 2],
                    "nees": position_nees(err, c[:, 0, 0], c[:, 0, 1], c[:, 1, 1])}
    return out


def phase_table(series: list[dict[int, dict[str, np.ndarray]]]) -> list[dict[str, Any]]:
    """Pooled over runs, per emitter and phase: RMSE, RMS bound, their ratio, the ratio to
    the manoeuvre-aware bound and the mean NEES."""
    rows = []
    for eid, phases in PHASES.items():
        for label, t0, t1 in phases:
            se, b, bm, nees = [], [], [], []
            for s in series:
                d = s[eid]
                w = (d["t"] >= t0) & (d["t"] < t1) & np.isfinite(d["se"]) & np.isfinite(d["b"])
                se.append(d["se"][w])
                b.append(d["b"][w])
                bm.append(d["bm"][w])
                nees.append(d["nees"][w])
            se_a, b_a, bm_a, n_a = (np.concatenate(v) for v in (se, b, bm, nees))
            rows.append({"emitter": eid, "phase": label, "t0": t0, "t1": t1,
                         "rmse_m": float(np.sqrt(se_a.mean())),
                         "pcrlb_m": float(np.sqrt(b_a.mean())),
                         "ratio": float(np.sqrt(se_a.mean() / b_a.mean())),
                         "ratio_manoeuvre_aware": float(np.sqrt(se_a.mean() / bm_a.mean())),
                         "nees_mean": float(np.mean(n_a))})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", type=Path, default=Path("runs/refilter"))
    ap.add_argument("--first-seed", type=int, default=1)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--variant", action="append", default=[], metavar="NAME=JSON")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    runs = refilter.simulate_runs("manoeuvring-emitters", args.seeds, args.cache, {},
                                  args.first_seed)
    variants = {"scenario's": {}}
    for item in args.variant:
        name, js = item.split("=", 1)
        variants[name] = json.loads(js)
    result = {}
    for name, ov in variants.items():
        rows = phase_table([run_series(run, ov) for run in runs])
        result[name] = rows
        print(f"\n== {name}")
        print(f"{'em':>2} {'phase':36s} {'RMSE':>7} {'PCRLB':>7} {'ratio':>6} {'m-aware':>7} "
              f"{'NEES':>6}")
        for r in rows:
            print(f"{r['emitter']:>2} {r['phase']:36s} {r['rmse_m']:7.1f} {r['pcrlb_m']:7.1f} "
                  f"{r['ratio']:6.2f} {r['ratio_manoeuvre_aware']:7.2f} {r['nees_mean']:6.2f}",
                  flush=True)
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
