"""Planner benchmark: shortest paths on thesis section 4.4.4, assignment at scale, and the
closed-loop thesis-4.6.2 with the heuristic and the rollout planner.

- 4.4.4 (4 UAVs, 2 targets, 2 zones, 2000 m steps, 5 deg): one whole planner step
  (``make_plan``: all 8 UAV-target paths and the assignment) with the heuristic, rollout
  (each variant, with and without the thesis's kink remedy, and with string pulling) and
  exact planners; path
  lengths against the thesis's (heuristic 46288, 47772, 44115, 43445; rollout 44975, 44844,
  43789, 43304 m; 0.21 s and 4.55 s in Matlab on a 2.4 GHz Core Duo), and the end-point
  step test that reproduces the thesis's numbers.
- Assignment of pairs at 8 UAVs / 4 targets, 32 / 16 and 64 / 32 (UAVs and targets at
  random in a 60 km square, Euclidean distances): the exhaustive search where it finishes,
  the integer program always, and the integer program with ``gap`` = ASSIGNMENT_GAP
  (rounded LP relaxation, certified within 1 + gap).
- thesis-4.6.2 closed loop with the heuristic and the rollout planner (and the exact one):
  the summaries.
- Large teams (``--large``, issue 13): N_U UAVs and N_T emitters at random (seeded) around
  thesis-5.5's four zones (:func:`large_instance`): one planner step (CPU time) with the
  rollout and the exact planner, and the integer-program assignment of its lengths.

Run: ``.venv/bin/python benchmarks/bench_planner.py [--repeats N] [--json PATH]`` (default
record ``benchmarks/results-planner.json``).  Times are the best of N (wall clock).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from hmpc.config.load import load_scenario
from hmpc.planning.assignment import assign_teams
from hmpc.planning.assignment_milp import assign_teams_milp
from hmpc.planning.planner import build_planner

#: ``assignment_gap`` of the rounded-LP rows (planner.assignment_gap).
ASSIGNMENT_GAP = 0.02
THESIS_HEURISTIC = [46288, 47772, 44115, 43445]
THESIS_ROLLOUT = [44975, 44844, 43789, 43304]
THESIS_SECONDS = {"heuristic": 0.21, "rollout": 4.55}
PLANNERS = {
    "heuristic": {"name": "heuristic"},
    "heuristic+vls": {"name": "heuristic", "variable_last_step": True},
    "rollout": {"name": "rollout"},
    "rollout+vls": {"name": "rollout", "variable_last_step": True},
    "rollout-all": {"name": "rollout", "rollout_variant": "all"},
    "rollout-all+vls": {"name": "rollout", "rollout_variant": "all", "variable_last_step": True},
    "rollout-assigned": {"name": "rollout", "rollout_variant": "assigned"},
    "rollout+shortcut": {"name": "rollout", "shortcut": True},
    "exact": {"name": "exact"},
}


def _best(fn: Any, repeats: int) -> tuple[float, Any]:
    best, out = math.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def bench_4_4_4(repeats: int) -> dict[str, Any]:
    scn = load_scenario("thesis-4.4.4")
    zones = scn.zones()
    uavs = np.array([[u.x, u.y] for u in scn.uavs])
    targets = np.array([[e.x, e.y] for e in scn.emitters])
    out: dict[str, Any] = {}
    for label, over in PLANNERS.items():
        fields = {f"planner.{k}": v for k, v in over.items() if k != "shortcut"}
        cfg = scn.with_overrides(**fields).planner
        step = build_planner(cfg, shortcut=bool(over.get("shortcut", False)))
        step(0.0, uavs, targets, zones)  # warm-up (imports, the zones' graph cache)
        seconds, plan = _best(lambda step=step: step(0.0, uavs, targets, zones), repeats)
        lengths = [float(plan.lengths[i, plan.assignment[i]]) for i in range(len(uavs))]
        out[label] = {"seconds": seconds, "assignment": plan.assignment.tolist(),
                      "lengths_m": [round(x, 1) for x in lengths], "cost_m": round(plan.cost, 1)}
    # The thesis's own step test (end points only): reproduces its published lengths.
    from hmpc.planning.heuristic import shortest_heuristic_path_matrix
    from hmpc.planning.params import PathParams
    from hmpc.planning.rollout import rollout_paths

    goals = targets[[0, 0, 1, 1]]
    thesis = PathParams(step_test="endpoint", fortified=False)
    thesis_vls = PathParams(step_test="endpoint", fortified=False, variable_last_step=True)
    _, h = shortest_heuristic_path_matrix(uavs, targets, zones, thesis)
    r = rollout_paths(uavs, goals, zones, thesis)
    _, hv = shortest_heuristic_path_matrix(uavs, targets, zones, thesis_vls)
    rv = rollout_paths(uavs, goals, zones, thesis_vls)
    out["thesis step test (end points)"] = {
        "heuristic_m": [round(float(h[i, [0, 0, 1, 1][i]]), 1) for i in range(4)],
        "rollout_m": [round(x.length, 1) for x in r],
        "heuristic+vls_m": [round(float(hv[i, [0, 0, 1, 1][i]]), 1) for i in range(4)],
        "rollout+vls_m": [round(x.length, 1) for x in rv],
    }
    return out


def _instance(rng: np.random.Generator, n_u: int, n_t: int) -> np.ndarray:
    u, e = rng.uniform(0, 6e4, (n_u, 2)), rng.uniform(0, 6e4, (n_t, 2))
    return np.asarray(np.hypot(*(u[:, None, :] - e[None, :, :]).transpose(2, 0, 1)))


def bench_assignment(instances: int) -> dict[str, Any]:
    rng = np.random.default_rng(2024)
    out: dict[str, Any] = {}
    for n_u, n_t in ((8, 4), (32, 16), (64, 32)):
        milp_s, exh_s, gap_s, gap_ratio = [], [], [], []
        for _ in range(instances):
            d = _instance(rng, n_u, n_t)
            t0 = time.perf_counter()
            m = assign_teams_milp(d, 2, time_limit_s=300.0)
            milp_s.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            g = assign_teams_milp(d, 2, time_limit_s=300.0, gap=ASSIGNMENT_GAP)
            gap_s.append(time.perf_counter() - t0)
            gap_ratio.append(g.cost / m.cost if m.cost else 1.0)
            if n_u <= 8:  # the exhaustive search does not finish at 32 / 16 in minutes
                t0 = time.perf_counter()
                a = assign_teams(d, 2)
                exh_s.append(time.perf_counter() - t0)
                assert abs(a.cost - m.cost) <= 1e-6 * a.cost
        out[f"{n_u}/{n_t}"] = {
            "milp_seconds": {"median": float(np.median(milp_s)), "max": float(np.max(milp_s)),
                             "min": float(np.min(milp_s))},
            "exhaustive_seconds": ({"median": float(np.median(exh_s)),
                                    "max": float(np.max(exh_s))} if exh_s else None),
            "gap": ASSIGNMENT_GAP,
            "gap_seconds": {"median": float(np.median(gap_s)), "max": float(np.max(gap_s))},
            "gap_cost_ratio_max": float(np.max(gap_ratio)),
            "instances": instances,
        }
    return out


def large_instance(n_u: int, n_t: int, seed: int = 13
                   ) -> tuple[np.ndarray, np.ndarray, Any]:
    """UAVs (n_u, 2) south of thesis-5.5's zones and emitters (n_t, 2) north of them (m,
    uniform, outside every zone), and the zones: a scenario for N_U x N_T planner steps.
    """
    from hmpc.core.geometry import contains

    zones = load_scenario("thesis-5.5").zones()
    rng = np.random.default_rng(seed)

    def place(n: int, lo: tuple[float, float], hi: tuple[float, float]) -> np.ndarray:
        out = np.zeros((0, 2))
        while len(out) < n:
            p = rng.uniform(lo, hi, (n, 2))
            out = np.vstack([out, p[~np.asarray(contains(zones, p, 0.0), dtype=bool)]])
        return out[:n]

    return place(n_u, (2e3, 0.0), (48e3, 9e3)), place(n_t, (2e3, 22e3), (48e3, 38e3)), zones


def bench_large(sizes: list[tuple[int, int]], planners: tuple[str, ...],
                milp_max_uavs: int = 64) -> dict[str, Any]:
    """CPU seconds (``time.process_time``) of one planner step per planner, with the
    default assignment (exhaustive, beyond its limit the Lagrangian), and of the assignment
    alone on the exact planner's lengths: the Lagrangian (its certified gap) and, up to
    ``milp_max_uavs`` UAVs, the exact integer program (the Lagrangian's true excess).
    """
    from hmpc.planning.assignment_lagrange import assign_teams_lagrange
    from hmpc.planning.assignment_milp import assign_teams_milp

    out: dict[str, Any] = {}
    base = load_scenario("thesis-5.5")
    for n_u, n_t in sizes:
        uavs, targets, zones = large_instance(n_u, n_t)
        rec: dict[str, Any] = {}
        lengths = None
        for name in planners:
            cfg = base.with_overrides(**{"planner.name": name}).planner
            build_planner(cfg, kernels="numba")(0.0, uavs[:4], targets[:2], zones)  # JIT
            step = build_planner(cfg, kernels="numba")
            t0 = time.process_time()
            plan = step(0.0, uavs, targets, zones)
            rec[f"{name}_step_cpu_s"] = time.process_time() - t0
            rec[f"{name}_cost_m"] = plan.cost
            rec[f"{name}_assignment_gap"] = plan.assignment_gap
            rec[f"{name}_budget_hits"] = {"work": plan.budget_hits.work,
                                          "clock": plan.budget_hits.clock}
            print(f"{n_u}/{n_t} {name}: {rec[f'{name}_step_cpu_s']:.2f} s CPU, "
                  f"gap {plan.assignment_gap:.2%}", flush=True)
            lengths = plan.lengths if name == "exact" or lengths is None else lengths
        if lengths is not None:
            t0 = time.process_time()
            a = assign_teams_lagrange(lengths, 2)
            rec["lagrangian_cpu_s"] = time.process_time() - t0
            rec["lagrangian_cost_m"] = a.cost
            rec["lagrangian_certified_gap"] = a.gap
            if n_u <= milp_max_uavs:
                t0 = time.process_time()
                m = assign_teams_milp(lengths, 2, time_limit_s=600.0)
                rec["milp_cpu_s"] = time.process_time() - t0
                rec["milp_cost_m"] = m.cost
                rec["lagrangian_true_excess"] = a.cost / m.cost - 1.0
        out[f"{n_u}/{n_t}"] = rec
    return out


def bench_closed_loop() -> dict[str, Any]:
    from hmpc.sim.simulation import simulate

    out: dict[str, Any] = {}
    for planner in ("heuristic", "rollout", "exact"):
        scn = load_scenario("thesis-4.6.2").with_overrides(**{"planner.name": planner})
        out[planner] = simulate(scn).summary()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--instances", type=int, default=3, help="assignment instances per size")
    ap.add_argument("--json", type=Path, default=Path(__file__).with_name("results-planner.json"))
    ap.add_argument("--no-closed-loop", action="store_true")
    ap.add_argument("--large", default="", help="only the large-team steps, sizes as "
                    "NU/NT[,NU/NT...] (e.g. 64/32)")
    ap.add_argument("--planners", default="exact,rollout", help="with --large")
    ap.add_argument("--scaling", action="store_true", help="only the scaling curve (issue 34): "
                    "16/8 to 256/128, exact planner and assignment at every size, heuristic "
                    "and rollout up to 64/32, the integer program up to 64/32; into "
                    "results-planner-scaling.json")
    args = ap.parse_args()
    if args.scaling:
        rec_s: dict[str, Any] = {"machine": platform.platform(),
                                 "python": platform.python_version(), "sizes": {}}
        path = Path(__file__).with_name("results-planner-scaling.json")
        for n_u, n_t in ((16, 8), (32, 16), (64, 32), (128, 64), (256, 128)):
            names = ("exact", "heuristic", "rollout") if n_u <= 64 else ("exact",)
            rec_s["sizes"].update(bench_large([(n_u, n_t)], names))
            path.write_text(json.dumps(rec_s, indent=1) + "\n")  # kept after each size
        print(json.dumps(rec_s, indent=1))
        return
    if args.large:
        sizes = [tuple(int(v) for v in x.split("/")) for x in args.large.split(",")]
        large = bench_large([(a, b) for a, b in sizes], tuple(args.planners.split(",")))
        print(json.dumps(large, indent=1))
        return
    rec: dict[str, Any] = {"machine": platform.platform(), "python": platform.python_version(),
                           "best_of": args.repeats}
    rec["thesis_4_4_4"] = bench_4_4_4(args.repeats)
    print(f"section 4.4.4, whole problem (4 UAVs x 2 targets), best of {args.repeats}")
    print(f"{'planner':22s} {'ms':>8}   lengths UAV 1-4 (m)")
    for k, v in rec["thesis_4_4_4"].items():
        if "seconds" in v:
            print(f"{k:22s} {v['seconds'] * 1e3:8.1f}   {[round(x) for x in v['lengths_m']]}")
    print(f"{'thesis heuristic':22s} {210.0:8.1f}   {THESIS_HEURISTIC}")
    print(f"{'thesis rollout':22s} {4550.0:8.1f}   {THESIS_ROLLOUT}")
    print("end-point step test:", rec["thesis_4_4_4"]["thesis step test (end points)"])
    rec["assignment"] = bench_assignment(args.instances)
    for k, v in rec["assignment"].items():
        ex = v["exhaustive_seconds"]
        print(f"assignment {k:6s} milp median {v['milp_seconds']['median']:.3f} s "
              f"(max {v['milp_seconds']['max']:.3f}), gap {v['gap']} median "
              f"{v['gap_seconds']['median']:.3f} s (cost ratio <= {v['gap_cost_ratio_max']:.5f})"
              + (f", exhaustive {ex['median']:.4f} s" if ex else ", exhaustive: not run"))
    if not args.no_closed_loop:
        rec["thesis_4_6_2"] = bench_closed_loop()
        for k, s in rec["thesis_4_6_2"].items():
            em = [(e["id"], e["time_to_localize_s"], round(e["final_error_m"] or 0))
                  for e in s["emitters"]]
            paths = [round(u["path_length_m"]) for u in s["uavs"]]
            print(f"4.6.2 {k:9s} wall {s['wall_time_s']:.1f} s  (emitter, localized s, final "
                  f"err m) {em}  paths {paths}  intrusions {s['nfz_intrusions']}")
    args.json.write_text(json.dumps(rec, indent=2, default=float))
    print(f"record: {args.json}")


if __name__ == "__main__":
    main()
