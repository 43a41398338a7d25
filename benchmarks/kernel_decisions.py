"""Decisions of the compiled controllers against the numpy reference (issue 13).

    PYTHONPATH=src python benchmarks/kernel_decisions.py [--fields 4] [--duration 600]

Each case is simulated once with the numpy controller, recording every tick's inputs
(``bench_controller.record``); then at every recorded tick the fixed-wing admissibility
(:func:`hmpc.control.fixed_wing.admissible_options`, at the margin and at half of it, as
``decide_fixed_wing`` asks) and the whole decision are computed with
``numerics.kernels = "numpy"`` and ``"numba"``, and the differences are counted; "cost
choices" compares the compiled decision with the compiled look-ahead and numpy costs
(:mod:`hmpc.kernels.numba.sequential` off), with the largest relative difference of the
finite costs ("cost rel").  Cases:
thesis-5.5 and ``--fields`` random fixed-wing fields of
:func:`hmpc.analysis.fields.valid_field` (seeds 1..N: circles, notches, convex and concave
polygons, U pockets).  "admits more" must be 0: the compiled look-ahead is conservative.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

import hmpc
import hmpc.control.fixed_wing as fw
from hmpc.analysis.fields import apply_overrides, valid_field
from hmpc.config.scenario import parse_scenario
from hmpc.control.fixed_wing import FixedWingController, admissible_options

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_controller import record  # noqa: E402

FW = {"dynamics.model": "fixed-wing"}


def cases(n_fields: int, duration: float) -> dict[str, Any]:
    """Label -> fixed-wing scenario."""
    out = {"thesis-5.5": hmpc.load_scenario("thesis-5.5").with_overrides(duration_s=duration)}
    for seed in range(1, n_fields + 1):
        fld, _ = valid_field(seed, [FW], duration_s=duration)
        out[f"field {seed}"] = parse_scenario(apply_overrides(fld, FW | {"seed": seed}))
    return out


def compare(scn: Any, max_ticks: int) -> dict[str, int]:
    """Counts of admissibility decisions and choices that differ."""
    ctl, ticks = record(scn, max_ticks)
    assert isinstance(ctl, FixedWingController)
    fast = replace(ctl, lookahead=replace(ctl.lookahead, kernels="numba"))
    n = differ = more = choices = choice_differ = cost_differ = inf_differ = 0
    cost_rel = 0.0
    for state, ctx in ticks:
        for m in (ctl.params.nfz_margin, 0.5 * ctl.params.nfz_margin):
            a = admissible_options(state, ctl.dynamics, ctl.zones, m, ctl.lookahead)[2]
            b = admissible_options(state, ctl.dynamics, ctl.zones, m, fast.lookahead)[2]
            n += a.size
            differ += int(np.count_nonzero(a != b))
            more += int(np.count_nonzero(b & ~a))
        ca, cb = ctl.decide(state, ctx).choice, fast.decide(state, ctx).choice
        assert ca is not None and cb is not None
        choices += len(ca)
        choice_differ += int(np.count_nonzero(ca != cb))
        args = (state, fast.dynamics, ctx.targets, ctx.assignment, ctx.legs, fast.zones,
                fast.sensor, fast.params, fast.lookahead, fast.extrapolate)
        compiled = fw._compiled_costs
        fw._compiled_costs = lambda sensor: False  # type: ignore[assignment]
        try:
            da = fw.decide_fixed_wing(*args)
        finally:
            fw._compiled_costs = compiled  # type: ignore[assignment]
        db = fw.decide_fixed_wing(*args)
        cost_differ += int(np.count_nonzero(da.choice != db.choice))
        fin = np.isfinite(da.cost) & np.isfinite(db.cost)
        inf_differ += int(np.count_nonzero(np.isfinite(da.cost) != np.isfinite(db.cost)))
        if fin.any():
            rel = np.abs(da.cost[fin] - db.cost[fin]) / np.maximum(np.abs(da.cost[fin]),
                                                                   1e-300)
            cost_rel = max(cost_rel, float(rel.max()))
    return {"ticks": len(ticks), "decisions": n, "differ": differ, "admits_more": more,
            "choices": choices, "choices_differ": choice_differ, "cost_differ": cost_differ,
            "inf_differ": inf_differ, "cost_rel": cost_rel}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--fields", type=int, default=4)
    p.add_argument("--duration", type=float, default=600.0, help="simulated time, s")
    p.add_argument("--max-ticks", type=int, default=400)
    a = p.parse_args()
    print(f"{'case':12s} {'ticks':>6s} {'admissibility':>14s} {'differ':>7s} "
          f"{'admits more':>12s} {'choices':>8s} {'differ':>7s} {'cost choices':>12s} "
          f"{'inf':>4s} {'cost rel':>9s}")
    total = dict.fromkeys(("decisions", "differ", "admits_more", "choices", "choices_differ",
                           "cost_differ", "inf_differ"), 0)
    worst = 0.0
    for label, scn in cases(a.fields, a.duration).items():
        r = compare(scn, a.max_ticks)
        for k in total:
            total[k] += r[k]
        worst = max(worst, r["cost_rel"])
        print(f"{label:12s} {r['ticks']:6d} {r['decisions']:14d} {r['differ']:7d} "
              f"{r['admits_more']:12d} {r['choices']:8d} {r['choices_differ']:7d} "
              f"{r['cost_differ']:12d} {r['inf_differ']:4d} {r['cost_rel']:9.1e}", flush=True)
    print(f"{'total':12s} {'':6s} {total['decisions']:14d} {total['differ']:7d} "
          f"{total['admits_more']:12d} {total['choices']:8d} {total['choices_differ']:7d} "
          f"{total['cost_differ']:12d} {total['inf_differ']:4d} {worst:9.1e}")


if __name__ == "__main__":
    main()
