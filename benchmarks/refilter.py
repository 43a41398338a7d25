"""Re-filter the detections of simulated runs with other trackers (issue 12).

Usage::

    python benchmarks/refilter.py [--scenario NAME] [--seeds N] [--first-seed K]
        [--cache DIR] [--json PATH] [--variants REGEX] [--variant NAME=JSON ...]

Simulates ``--seeds`` runs of a scenario once (closed loop, with the scenario's own tracker,
or ``--set`` overrides), caches their detections and truth, then feeds the *same*
detections to each tracker variant in :data:`VARIANTS` (open loop: the UAV paths do not
change with the tracker) and reports, pooled over emitter-runs, the RMS position error
over the last 300 s against the PCRLB on the same samples, the mean NEES and the share of
samples inside its 95 % band.  For emitters with manoeuvres it also gives the ratio to the
manoeuvre-aware bound (``pcrlb(q_windows=...)``, :mod:`hmpc.bounds.pcrlb`; equal to the PCRLB
without manoeuvres).  Open-loop re-filtering isolates the tracker; the closed
loop (a campaign) confirms a choice.  The pooled ratio's sampling error is printed too (a
bootstrap over emitter-runs).
"""

from __future__ import annotations

import argparse
import json
import pickle
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

import hmpc
from hmpc.bounds.pcrlb import NEES_BAND_95, pcrlb, position_nees
from hmpc.core.measurement import Measurement
from hmpc.sensors.es.model import fix
from hmpc.sim.assembly import build_sensor, build_tracker
from hmpc.world.manoeuvres import white_noise_equivalents

VARIANTS: dict[str, dict[str, Any]] = {
    "kalman-1.0 (thesis)": {"tracker.model": "kalman", "tracker.accel_sigma": 1.0},
    "kalman-0.01 (matched)": {"tracker.model": "kalman", "tracker.accel_sigma": 0.01},
    "imm default": {"tracker.model": "imm"},
    "imm k2": {"tracker.model": "imm", "tracker.init_range_sigmas": 2.0},
    "imm k2 sojourn 7200": {"tracker.model": "imm", "tracker.init_range_sigmas": 2.0,
                            "tracker.imm_sojourn_s": 7200.0},
    "imm k2 0.01/0.1": {"tracker.model": "imm", "tracker.init_range_sigmas": 2.0,
                        "tracker.imm_sigmas": [0.01, 0.1]},
    "imm k2 0.01/1.0": {"tracker.model": "imm", "tracker.init_range_sigmas": 2.0,
                        "tracker.imm_sigmas": [0.01, 1.0]},
    "imm k2 0.003/0.03/1.0": {"tracker.model": "imm", "tracker.init_range_sigmas": 2.0,
                              "tracker.imm_sigmas": [0.003, 0.03, 1.0]},
    "imm k2 sojourn 20000": {"tracker.model": "imm", "tracker.init_range_sigmas": 2.0,
                             "tracker.imm_sojourn_s": 20000.0},
    "imm k2 sojourn 100000": {"tracker.model": "imm", "tracker.init_range_sigmas": 2.0,
                              "tracker.imm_sojourn_s": 100000.0},
    "imm k2 sojourn 20000 0.01/0.1": {"tracker.model": "imm", "tracker.init_range_sigmas": 2.0,
                                      "tracker.imm_sojourn_s": 20000.0,
                                      "tracker.imm_sigmas": [0.01, 0.1]},
}


def simulate_runs(name: str, seeds: int, cache: Path, sets: dict[str, Any],
                  first_seed: int = 1) -> list[dict]:
    cache.mkdir(parents=True, exist_ok=True)
    runs = []
    for seed in range(first_seed, first_seed + seeds):
        f = cache / f"{name}-{seed}.pkl"
        if f.exists():
            runs.append(pickle.loads(f.read_bytes()))
            continue
        scn = hmpc.load_scenario(name).with_overrides(seed=seed, **sets)
        res = hmpc.simulate(scn)
        det = {k: np.asarray(v) for k, v in res.recording.detections.items()}
        t_end = scn.duration_s
        samples = np.arange(max(0.0, t_end - 300.0), t_end + 1e-9, scn.record_interval_s)
        traj = res.trajectories
        tt = np.broadcast_to(samples, (traj.n_emitters, len(samples)))
        truth = traj.state(tt)[0]  # (E, S, 2)
        # Truth at every detection time (the bound's geometry).
        td = np.broadcast_to(det["t"], (traj.n_emitters, len(det["t"])))
        truth_det = traj.state(td)[0]
        run = {"seed": seed, "scenario": scn.model_dump(mode="json"), "det": det,
               "samples": samples, "truth": truth, "truth_det": truth_det,
               "emitter_ids": [e.id for e in scn.emitters]}
        f.write_bytes(pickle.dumps(run))
        runs.append(run)
        print(f"simulated {name} seed {seed}", file=sys.stderr, flush=True)
    return runs


def track_at(run: dict, tracker: Any, sensor: Any, samples: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
    """Fuse a cached run's detections into ``tracker`` in time order and return each
    emitter's position estimate (E, S, 2), m, and covariance (E, S, 2, 2), m², predicted to
    every sample time ``samples`` (S,), s (NaN before its track exists)."""
    det = run["det"]
    order = np.argsort(det["t"], kind="stable")
    ids = run["emitter_ids"]
    est = np.full((len(ids), len(samples), 2), np.nan)
    cov = np.full((len(ids), len(samples), 2, 2), np.nan)
    j = 0
    for s_i, ts in enumerate(samples):
        while j < len(order) and det["t"][order[j]] <= ts:
            d = order[j]
            k = int(det["emitter"][d])
            uav_pos = np.array([det["uav_x"][d], det["uav_y"][d]])
            z, r = fix(uav_pos, float(det["bearing"][d]), float(det["range"][d]), sensor)
            m = Measurement(t=float(det["t"][d]), uav=int(det["uav"][d]), emitter=k, z=z,
                            R=r, bearing=float(det["bearing"][d]), range=float(det["range"][d]))
            tracker.fuse(k, m, uav_pos, sensor)
            j += 1
        for e_idx, eid in enumerate(ids):
            if eid in tracker:
                est[e_idx, s_i], cov[e_idx, s_i] = tracker.position(eid, float(ts))
    return est, cov


def refilter(run: dict, overrides: dict[str, Any]
             ) -> list[tuple[float, float, float, float, float]]:
    """Per emitter: (mean square error, mean bound trace, mean NEES, in-band share, mean
    manoeuvre-aware bound trace)."""
    scn = hmpc.parse_scenario(run["scenario"]).with_overrides(**overrides)
    sensor = build_sensor(scn)
    tracker = build_tracker(scn)
    det = run["det"]
    out = []
    samples = run["samples"]
    est, cov = track_at(run, tracker, sensor, samples)
    lo, hi = NEES_BAND_95
    for e_idx, eid in enumerate(run["emitter_ids"]):
        if eid not in tracker:
            continue
        truth = run["truth"][e_idx]
        err = est[e_idx] - truth
        sel = det["emitter"] == eid
        dts = det["t"][sel]
        o = np.argsort(dts, kind="stable")
        delta = run["truth_det"][e_idx][sel][o] - np.stack([det["uav_x"][sel][o],
                                                            det["uav_y"][sel][o]], -1)
        em = next(e for e in scn.emitters if e.id == eid)
        b = pcrlb(dts[o], sensor.covariance(delta), samples,
                  em.accel_sigma**2 * scn.truth_accel_interval_s, scn.tracker.init_velocity_sigma)
        b_m = pcrlb(dts[o], sensor.covariance(delta), samples,
                    em.accel_sigma**2 * scn.truth_accel_interval_s,
                    scn.tracker.init_velocity_sigma,
                    q_windows=white_noise_equivalents([em.vx, em.vy], em.manoeuvres))
        c = cov[e_idx]
        nees = position_nees(err, c[:, 0, 0], c[:, 0, 1], c[:, 1, 1])
        out.append((float(np.mean(np.sum(err**2, 1))), float(np.mean(b[:, 0, 0] + b[:, 2, 2])),
                    float(np.mean(nees)), float(np.mean((nees >= lo) & (nees <= hi))),
                    float(np.mean(b_m[:, 0, 0] + b_m[:, 2, 2]))))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="thesis-4.6.1")
    ap.add_argument("--seeds", type=int, default=40)
    ap.add_argument("--first-seed", type=int, default=1,
                    help="seeds first-seed .. first-seed + seeds - 1 (a held-out set)")
    ap.add_argument("--cache", type=Path, default=Path("runs/refilter"))
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=JSON")
    ap.add_argument("--variants", default=None, metavar="REGEX",
                    help="only the variants whose name matches")
    ap.add_argument("--variant", action="append", default=[], metavar="NAME=JSON",
                    help="an extra variant: a name and a JSON object of overrides")
    args = ap.parse_args(argv)
    sets = {k: json.loads(v) for k, v in (s.split("=", 1) for s in args.set)}
    runs = simulate_runs(args.scenario, args.seeds, args.cache, sets, args.first_seed)
    rng = np.random.default_rng(0)
    table = {}
    import re

    variants = dict(VARIANTS)
    for item in args.variant:
        vname, vjson = item.split("=", 1)
        variants[vname] = json.loads(vjson)
    for name, ov in variants.items():
        if args.variants and not re.search(args.variants, name):
            continue
        t0 = time.process_time()
        per = [(run["seed"], r) for run in runs for r in refilter(run, ov)]
        rows = np.array([r for _, r in per])
        mse, bnd = rows[:, 0], rows[:, 1]
        ratio = float(np.sqrt(mse.mean() / bnd.mean()))
        boot, boot_m = [], []
        for _ in range(2000):
            i = rng.integers(0, len(rows), len(rows))
            boot.append(np.sqrt(mse[i].mean() / bnd[i].mean()))
            boot_m.append(np.sqrt(mse[i].mean() / rows[i, 4].mean()))
        lo, hi = np.percentile(boot, [2.5, 97.5])
        lo_m, hi_m = np.percentile(boot_m, [2.5, 97.5])
        ratio_m = float(np.sqrt(mse.mean() / rows[:, 4].mean()))
        table[name] = {"overrides": ov, "emitter_runs": len(rows), "rmse_over_pcrlb": ratio,
                       "ci95": [float(lo), float(hi)],
                       "rmse_over_manoeuvre_aware_bound": ratio_m,
                       "manoeuvre_aware_ci95": [float(lo_m), float(hi_m)],
                       "nees_mean": float(rows[:, 2].mean()),
                       "nees_in_band_frac": float(rows[:, 3].mean()),
                       # Per emitter-run (seed, mean square error, mean bound trace), m^2:
                       # for paired comparisons of variants on the same detections.
                       "per_emitter_run": [[sd, r[0], r[1]] for sd, r in per]}
        print(f"{name:28s} n={len(rows):3d}  RMSE/PCRLB {ratio:.3f} [{lo:.3f}, {hi:.3f}]  "
              f"(manoeuvre-aware {ratio_m:.3f} [{lo_m:.3f}, {hi_m:.3f}])  "
              f"NEES {rows[:, 2].mean():.2f}  "
              f"in band {rows[:, 3].mean():.2f}  "
              f"({time.process_time() - t0:.1f} s)", flush=True)
    if args.json:
        args.json.write_text(json.dumps({"scenario": args.scenario, "seeds": args.seeds,
                                         "first_seed": args.first_seed,
                                         "sets": sets, "variants": table}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
