"""``hmpc plan SCENARIO``: one planner step at t = 0, as in thesis section 4.4.4.

Prints, per UAV, the assigned emitter, the path length and the planning time, and draws the
paths (thesis figures 4.2 and 4.3 for ``thesis-4.4.4`` with ``--planner rollout`` and
``heuristic``).  The targets are the emitters' true positions, as in section 4.4.4.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hmpc.core.errors import ScenarioError

if TYPE_CHECKING:
    from hmpc.config.scenario import Scenario


def register(subparsers: Any) -> None:
    """Add the ``plan`` subcommand."""
    p = subparsers.add_parser("plan", help="run the planner once (t = 0) and draw its paths")
    p.add_argument("scenario", help="a scenario file or built-in name")
    p.add_argument("--planner", default=None, help="override planner.name (heuristic, rollout, "
                   "exact)")
    p.add_argument("--variant", default=None,
                   help="override planner.rollout_variant (best, all, assigned)")
    p.add_argument("--assignment", default=None,
                   help="override planner.assignment (exhaustive, milp)")
    p.add_argument("--variable-last-step", action="store_true", default=None,
                   help="set planner.variable_last_step (the thesis's kink remedy)")
    p.add_argument("--shortcut", action="store_true", default=None,
                   help="rollout: set planner.shortcut (string pulling, not in the thesis; "
                   "the default except in the thesis scenarios)")
    p.add_argument("--out", type=Path, default=Path("plans"),
                   help="directory for the figure (default: plans)")
    p.add_argument("--no-plot", action="store_true", help="skip the figure")
    p.add_argument("--json", action="store_true", help="machine-readable output on stdout")
    p.set_defaults(func=run)


def _resolve(args: argparse.Namespace) -> Scenario:
    from hmpc.config.load import load_scenario

    scn = load_scenario(args.scenario)
    return scn.with_overrides(**{
        "planner.name": args.planner,
        "planner.rollout_variant": args.variant,
        "planner.assignment": args.assignment,
        "planner.variable_last_step": args.variable_last_step,
    })


def run(args: argparse.Namespace) -> int:
    """Plan, print and draw; returns the exit code."""
    import numpy as np

    from hmpc.planning.closing import pockets_of
    from hmpc.planning.planner import build_planner
    from hmpc.planning.standoff import standoff_of

    scn = _resolve(args)
    cfg = scn.planner
    try:
        planner = build_planner(cfg, shortcut=bool(args.shortcut),
                                kernels=scn.numerics.parts.kernels,
                                standoff=standoff_of(scn), pockets=pockets_of(scn))
    except ValueError as err:
        raise ScenarioError(f"{scn.name}: planner: {err}") from None
    zones = scn.zones()
    uavs = np.array([[u.x, u.y] for u in scn.uavs], dtype=float)
    targets = np.array([[e.x, e.y] for e in scn.emitters], dtype=float)
    planner(0.0, uavs, targets, zones)  # warm-up: caches and imports out of the timings
    t0 = time.perf_counter()
    plan = planner(0.0, uavs, targets, zones)
    total = time.perf_counter() - t0
    per_uav = []
    for i in range(len(uavs)):  # each UAV's paths to every emitter, planned alone
        t1 = time.perf_counter()
        planner(0.0, uavs[i : i + 1], targets, zones)
        per_uav.append(time.perf_counter() - t1)
    emitter_ids = [e.id for e in scn.emitters]
    rows = []
    for i, u in enumerate(scn.uavs):
        k = int(plan.assignment[i])
        length = float(plan.lengths[i, k]) if k >= 0 else None
        path = plan.paths[i]
        goal = None if plan.goals is None or k < 0 else plan.goals[i].tolist()
        rows.append({
            "id": u.id,
            "assigned_emitter": emitter_ids[k] if k >= 0 else None,
            "standoff_point": goal,  # the observation point of an emitter inside a zone
            "path_length_m": length if length is None or math.isfinite(length) else None,
            "planning_time_s": per_uav[i],
            "path": path.tolist() if path is not None else None,
        })
    label = cfg.name + (f"-{cfg.rollout_variant}" if cfg.name == "rollout" else "")
    label += "-vls" if cfg.variable_last_step and cfg.name != "exact" else ""
    shortcut = bool(args.shortcut or cfg.shortcut) and cfg.name == "rollout"
    label += "-shortcut" if shortcut else ""
    figure = None
    if not args.no_plot:
        from hmpc.plots.planning import plot_plan

        figure = args.out / f"{scn.name}-{label}.png"
        try:
            plot_plan(figure, plan.paths, uavs, targets, zones,
                      f"{scn.name}: {label} planner, {cfg.assignment} assignment",
                      [f"UAV {u.id}" for u in scn.uavs], [f"E{e}" for e in emitter_ids])
        except OSError as err:
            raise ScenarioError(f"--out: cannot write {figure} ({err})") from None
    out = {
        "scenario": scn.name,
        "planner": cfg.name,
        "rollout_variant": cfg.rollout_variant if cfg.name == "rollout" else None,
        "assignment": cfg.assignment,
        "team_size": cfg.team_size,
        "variable_last_step": cfg.variable_last_step,
        "shortcut": shortcut,
        "plan_time_s": total,
        "cost_m": plan.cost,
        "assignment_gap": plan.assignment_gap,
        "unreachable_emitters": [emitter_ids[k] for k in plan.unreachable],
        "budget_hits": None if plan.budget_hits is None else {
            "work": plan.budget_hits.work, "clock": plan.budget_hits.clock},
        "figure": str(figure) if figure is not None else None,
        "uavs": rows,
    }
    if args.json:
        json.dump(out, sys.stdout, indent=2)
        print()
    else:
        print(format_plan(out))
    return 0


def format_plan(out: dict[str, Any]) -> str:
    """The human-readable table of ``hmpc plan``."""
    variant = f" ({out['rollout_variant']})" if out["rollout_variant"] else ""
    lines = [
        f"{out['scenario']}  planner={out['planner']}{variant}  assignment={out['assignment']}"
        f"  team={out['team_size']}  plan {out['plan_time_s'] * 1e3:.1f} ms  "
        f"cost {out['cost_m']:,.0f} m",
        "",
        f"{'uav':>6} {'emitter':>8} {'path (m)':>10} {'time (ms)':>10}",
    ]
    for r in out["uavs"]:
        em = "-" if r["assigned_emitter"] is None else str(r["assigned_emitter"])
        length = "-" if r["path_length_m"] is None else f"{r['path_length_m']:,.0f}"
        lines.append(f"{r['id']:>6} {em:>8} {length:>10} {r['planning_time_s'] * 1e3:>10.1f}")
    if out["unreachable_emitters"]:
        lines.append(f"unreachable emitters: {out['unreachable_emitters']}")
    if out.get("assignment_gap", 0.0) > 0.0:
        lines.append(f"assignment within {out['assignment_gap']:.2%} of the least cost "
                     "(certified bound)")
    if out["figure"]:
        lines.append(f"figure: {out['figure']}")
    return "\n".join(lines)
