"""Planner benchmark over generated fields: quality against the exact planner, failures,
zone cuts and time (issue 10).

Fields (60 km square, 4 UAVs, 2 emitters, all placed outside every zone):

- random: 2-5 zones, each a circle, a union of two circles, a convex polygon or a concave
  star-shaped polygon;
- hard: pockets (a U-shaped polygon or a U of circles around the UAVs, open away from the
  emitters), crescents, narrow gaps (two zones 150-400 m apart across the straight line),
  mazes (staggered walls), combs (teeth toward the UAVs) and concave stars.

For each field and planner the 8 UAV-emitter shortest paths are computed in one call (the
planner step's ``matrix``), timed (wall clock, one run); "(fallback)" rows are the planner
step as configured by default (``planner.fallback = "exact"``: pairs left without a path
get the exact planner's, its time included).  Then:

- excess: length / exact length - 1 over the pairs the algorithm itself found;
- failures: pairs where the algorithm finds no path but the exact planner does (with the
  default ``planner.fallback = "exact"`` these get the exact path in the planner step, so a
  planner step has none; the count is what the thesis's algorithms alone leave);
- zone cuts: every path checked independently of hmpc's segment test, by sampling each
  segment every ``--spacing`` m against shapely (polygons, shrunk by 1 cm so that paths
  along an edge are not counted) and the exact circle equations (1 cm slack): a path with a
  sample inside is a cut.

Planners: heuristic (Algorithm 4.1), rollout (section 4.4.3, variant best, fortified:
the thesis scenarios' rollout), rollout+shortcut (the same paths, string pulled: the
default ``planner.shortcut = true`` since issue 34), exact.  Budgets: the
planner's defaults (``planner.walk_work_budget`` and ``rollout_max_evaluations``,
deterministic, and the ``time_budget_s`` safety net, whose stops are counted as
``clock_stops``), so the plans do not depend on the machine's load; ``--kernels`` (default
numba, the simulation's) changes the times, not the plans.

Each record has ``plans_sha256``, per planner, a digest of every field's paths and lengths:
``--load N`` runs N busy processes beside the benchmark, and the digests must not change
(issue 34: the same plan at any load).  Issue 34's record is ``--random 300 --hard 100
--seed 2027`` (a seed no tuning used), alone and with ``--load 1``
(``results-planner-fields-load1.json``).

Run: ``.venv/bin/python benchmarks/planner_fields.py [--random N] [--hard N] [--seed S]
[--load N] [--json PATH]`` (default record ``benchmarks/results-planner-fields.json``).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry import MultiPoint, Polygon
from shapely.ops import unary_union

from hmpc.core.geometry import Zones, contains, make_zones
from hmpc.planning.algorithms import BudgetLog
from hmpc.planning.heuristic import path_length
from hmpc.planning.params import Kernels, PathParams
from hmpc.planning.planner import (
    ROLLOUT_MAX_EVALUATIONS,
    TIME_BUDGET_S,
    WALK_WORK_BUDGET,
    ExactShortestPath,
    HeuristicShortestPath,
    RolloutShortestPath,
)
from hmpc.planning.shortcut import shortcut_path

SIZE = 60000.0
ZoneSpec = tuple[str, list[tuple[float, float, float]], list[np.ndarray]]


# -- field generators ---------------------------------------------------------------------

def _star(c: np.ndarray, n: int, r_out: float, r_in: float, rot: float) -> np.ndarray:
    k = np.arange(2 * n)
    r = np.where(k % 2 == 0, r_out, r_in)
    ang = rot + math.pi * k / n
    return c + np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1)


def _convex(rng: np.random.Generator, c: np.ndarray, r: float) -> np.ndarray:
    hull = MultiPoint(c + rng.uniform(-r, r, (10, 2))).convex_hull
    return np.asarray(hull.exterior.coords[:-1])


def _rot(p: np.ndarray, c: np.ndarray, ang: float) -> np.ndarray:
    m = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
    return c + (p - c) @ m.T


def _random_field(rng: np.random.Generator) -> list[ZoneSpec]:
    zones: list[ZoneSpec] = []
    for z in range(int(rng.integers(2, 6))):
        c = rng.uniform(12000, 48000, 2)
        kind = rng.choice(["circle", "two", "convex", "star"])
        if kind == "circle":
            zones.append((f"z{z}", [(*c, float(rng.uniform(2000, 6000)))], []))
        elif kind == "two":
            r = float(rng.uniform(2000, 4500))
            d = rng.normal(size=2)
            d *= 1.3 * r / np.hypot(*d)
            zones.append((f"z{z}", [(*c, r), (*(c + d), r * float(rng.uniform(0.6, 1)))], []))
        elif kind == "convex":
            zones.append((f"z{z}", [], [_convex(rng, c, float(rng.uniform(2500, 6000)))]))
        else:
            r = float(rng.uniform(3000, 7000))
            zones.append((f"z{z}", [], [_star(c, int(rng.integers(3, 7)), r,
                                              r * float(rng.uniform(0.3, 0.7)),
                                              float(rng.uniform(0, 6.3)))]))
    return zones


def _hard_field(rng: np.random.Generator, kind: str) -> tuple[list[ZoneSpec], np.ndarray,
                                                                 np.ndarray]:
    """A hard field and where to put the UAVs and emitters (their centres, m)."""
    u0 = np.array([15000.0, 30000.0])
    e0 = np.array([45000.0, 30000.0])
    ang = float(rng.normal(0, 0.3))
    if kind == "pocket":  # U around the UAVs, open away from the emitters (toward -x)
        w, d, t = float(rng.uniform(6000, 10000)), float(rng.uniform(6000, 10000)), 1500.0
        x0, y0 = u0[0] - d / 2, u0[1]
        if rng.random() < 0.5:
            u = np.array([[x0, y0 - w / 2 - t], [x0 + d + t, y0 - w / 2 - t],
                          [x0 + d + t, y0 + w / 2 + t], [x0, y0 + w / 2 + t],
                          [x0, y0 + w / 2], [x0 + d, y0 + w / 2], [x0 + d, y0 - w / 2],
                          [x0, y0 - w / 2]])
            zones: list[ZoneSpec] = [("U", [], [_rot(u, u0, ang)])]
        else:
            r = t * 1.2
            pts = [(x0 + s, y0 + w / 2 + r) for s in np.arange(0, d + r, 1.6 * r)]
            pts += [(x0 + d + r, y0 + s) for s in np.arange(-w / 2, w / 2 + 1, 1.6 * r)]
            pts += [(x0 + s, y0 - w / 2 - r) for s in np.arange(0, d + r, 1.6 * r)]
            zones = [("U", [(*_rot(np.array(p), u0, ang), r) for p in pts], [])]
        return zones, u0, e0 + rng.normal(0, 3000, 2)
    if kind == "crescent":
        c = (u0 + e0) / 2 + rng.normal(0, 1500, 2)
        outer = shapely.Point(*c).buffer(9000, quad_segs=8)
        inner = shapely.Point(c[0] - 5000, c[1]).buffer(8000, quad_segs=8)
        cres = outer.difference(inner)
        poly = max(getattr(cres, "geoms", [cres]), key=lambda g: g.area)
        v = _rot(np.asarray(poly.exterior.coords[:-1]), c, ang)
        return [("C", [], [v])], u0 - [3000, 0], e0
    if kind == "gap":
        gap = float(rng.uniform(150, 400))
        c = (u0 + e0) / 2
        if rng.random() < 0.5:
            r = 6000.0
            zones = [("G", [(c[0], c[1] + r + gap / 2, r), (c[0], c[1] - r - gap / 2, r)], [])]
        else:
            h = 9000.0
            top = np.array([[c[0] - 2000, c[1] + gap / 2], [c[0] + 2000, c[1] + gap / 2],
                            [c[0] + 2000, c[1] + h], [c[0] - 2000, c[1] + h]])
            bot = top * [1, -1] + [0, 2 * c[1]]
            zones = [("G", [], [_rot(top, c, ang), _rot(bot[::-1], c, ang)])]
        return zones, u0, e0
    if kind == "maze":
        walls = []
        n = int(rng.integers(3, 6))
        for k in range(n):
            x = 20000 + k * 20000 / n
            up = k % 2 == 0
            y_lo, y_hi = (24000.0, 46000.0) if up else (14000.0, 36000.0)
            walls.append(np.array([[x, y_lo], [x + 800, y_lo], [x + 800, y_hi], [x, y_hi]]))
        return [("M", [], walls)], u0, e0
    if kind == "comb":  # a bar with teeth pointing toward the UAVs (-x)
        teeth = int(rng.integers(3, 7))
        x0, y0, hgt = 24000.0, 18000.0, float(rng.uniform(4000, 8000))
        tw = 24000.0 / teeth
        parts = [shapely.box(x0, y0, x0 + 2000, y0 + 24000)]
        parts += [shapely.box(x0 - hgt, y0 + i * tw, x0 + 1, y0 + i * tw + tw / 2)
                  for i in range(teeth)]
        comb = unary_union(parts).simplify(0.0)
        v = np.asarray(comb.exterior.coords[:-1])
        return [("K", [], [_rot(v, (u0 + e0) / 2, ang)])], u0 - [2000, 0], e0
    # star
    c = (u0 + e0) / 2 + rng.normal(0, 2000, 2)
    r = float(rng.uniform(7000, 11000))
    return ([("S", [], [_star(c, int(rng.integers(5, 10)), r, r * float(rng.uniform(0.2, 0.5)),
                              float(rng.uniform(0, 6.3)))])], u0 - [3000, 0], e0)


HARD_KINDS = ("pocket", "crescent", "gap", "maze", "comb", "star")


def _place(rng: np.random.Generator, zones: Zones, centre: np.ndarray | None, spread: float,
           n: int) -> np.ndarray | None:
    for _ in range(200):
        if centre is None:
            p = rng.uniform(2000, SIZE - 2000, (n, 2))
        else:
            p = centre + rng.normal(0, spread, (n, 2))
        if not contains(zones, p, 50.0).any():
            return p
    return None


def make_fields(n_random: int, n_hard: int, seed: int) -> list[dict[str, Any]]:
    """The benchmark's fields: ``{"kind", "zones", "uavs", "targets"}``."""
    rng = np.random.default_rng(seed)
    out: list[dict[str, Any]] = []
    while len(out) < n_random:
        spec = _random_field(rng)
        z = make_zones(spec)
        u, t = _place(rng, z, None, 0, 4), _place(rng, z, None, 0, 2)
        if u is not None and t is not None:
            out.append({"kind": "random", "spec": spec, "zones": z, "uavs": u, "targets": t})
    k = 0
    while sum(f["kind"] != "random" for f in out) < n_hard:
        kind = HARD_KINDS[k % len(HARD_KINDS)]
        k += 1
        spec, uc, ec = _hard_field(rng, kind)
        z = make_zones(spec)
        spread_u = 1200.0 if kind == "pocket" else 2500.0
        u, t = _place(rng, z, uc, spread_u, 4), _place(rng, z, ec, 3000.0, 2)
        if u is not None and t is not None:
            out.append({"kind": kind, "spec": spec, "zones": z, "uavs": u, "targets": t})
    return out


# -- the independent zone check -----------------------------------------------------------

class _Checker:
    """Whether a path enters a zone, by dense sampling against shapely and circle equations."""

    def __init__(self, spec: list[ZoneSpec], spacing: float) -> None:
        self.circles = np.array([c for _, cs, _ in spec for c in cs]).reshape(-1, 3)
        polys = [Polygon(p) for _, _, ps in spec for p in ps]
        self.poly = unary_union(polys).buffer(-0.01) if polys else None
        if self.poly is not None:
            shapely.prepare(self.poly)
        self.spacing = spacing

    def cuts(self, path: np.ndarray) -> bool:
        pts = [path[:1]]
        for a, b in zip(path[:-1], path[1:], strict=True):
            n = max(1, int(math.ceil(np.hypot(*(b - a)) / self.spacing)))
            pts.append(a + np.linspace(0, 1, n + 1)[1:, None] * (b - a))
        p = np.concatenate(pts)
        if len(self.circles):
            d = np.hypot(p[:, None, 0] - self.circles[:, 0], p[:, None, 1] - self.circles[:, 1])
            if np.any(d < self.circles[:, 2] - 0.01):
                return True
        if self.poly is not None and not self.poly.is_empty:
            return bool(shapely.contains_xy(self.poly, p[:, 0], p[:, 1]).any())
        return False


# -- the benchmark --------------------------------------------------------------------------

def _run_field(f: dict[str, Any], spacing: float, kernels: Kernels = "numba"
               ) -> dict[str, Any]:
    z, u, t = f["zones"], f["uavs"], f["targets"]
    params = PathParams(max_evaluations=ROLLOUT_MAX_EVALUATIONS, max_walk_work=WALK_WORK_BUDGET,
                        kernels=kernels)
    log = BudgetLog()
    planners: dict[str, Any] = {
        "exact": ExactShortestPath(),
        "heuristic": HeuristicShortestPath(params, time_budget_s=TIME_BUDGET_S, log=log),
        "rollout": RolloutShortestPath(params, time_budget_s=TIME_BUDGET_S, log=log),
    }
    rec: dict[str, Any] = {"kind": f["kind"]}
    check = _Checker(f["spec"], spacing)
    results: dict[str, tuple[list[list[Any]], np.ndarray, float]] = {}
    for name, sp in planners.items():
        t0 = time.perf_counter()
        paths, lengths = sp.matrix(u, t, z)
        results[name] = (paths, lengths, time.perf_counter() - t0)
    paths, lengths, sec = results["rollout"]
    t0 = time.perf_counter()
    sc = [[None if p is None else shortcut_path(p, z) for p in row] for row in paths]
    sc_len = np.array([[math.inf if p is None else path_length(p) for p in row] for row in sc])
    results["rollout+shortcut"] = (sc, sc_len, sec + time.perf_counter() - t0)
    exact_len = results["exact"][1]
    for name in ("heuristic", "rollout", "rollout+shortcut"):  # the planner step's fallback
        paths, lengths, sec = results[name]
        miss = ~np.isfinite(lengths) & np.isfinite(exact_len)
        if miss.any():
            t0 = time.perf_counter()
            rows, cols = np.nonzero(miss)
            ep, el = ExactShortestPath().matrix(u[np.unique(rows)], t[np.unique(cols)], z)
            sec += time.perf_counter() - t0
            ui = {int(i): n for n, i in enumerate(np.unique(rows))}
            ti = {int(k): n for n, k in enumerate(np.unique(cols))}
            paths = [list(row) for row in paths]
            lengths = lengths.copy()
            for i, k in zip(rows.tolist(), cols.tolist(), strict=True):
                paths[i][k], lengths[i, k] = ep[ui[i]][ti[k]], el[ui[i], ti[k]]
        results[name + " (fallback)"] = (paths, lengths, sec)
    for name, (paths, lengths, sec) in results.items():
        # The exact planner's polylines draw arcs by circumscribed chords: compare lengths
        # with its polyline lengths for all planners alike.
        found = np.isfinite(lengths) & np.isfinite(exact_len)
        excess = (lengths[found] / exact_len[found] - 1.0).tolist()
        fail = int(np.count_nonzero(~np.isfinite(lengths) & np.isfinite(exact_len)))
        cuts = sum(check.cuts(p) for row in paths for p in row if p is not None)
        rec[name] = {"seconds": sec, "excess": excess, "failures": fail, "cuts": int(cuts),
                     "pairs": int(np.isfinite(exact_len).sum()),
                     "plan": _plan_digest(paths, lengths)}
    rec["clock_stops"], rec["work_stops"] = log.hits.clock, log.hits.work
    return rec


def _plan_digest(paths: list[list[Any]], lengths: np.ndarray) -> str:
    """SHA-256 of a field's paths and lengths, bit for bit (the same plan, the same digest)."""
    h = hashlib.sha256(np.ascontiguousarray(lengths, dtype=float).tobytes())
    for row in paths:
        for p in row:
            h.update(b"-" if p is None else np.ascontiguousarray(p, dtype=float).tobytes())
    return h.hexdigest()


def _busy(stop: Any) -> None:
    """Load one CPU until ``stop`` is set (``--load``)."""
    x = 0
    while not stop.is_set():
        for _ in range(100_000):
            x += 1


def _summary(records: list[dict[str, Any]], name: str, kinds: set[str]) -> dict[str, Any]:
    rows = [r[name] for r in records if r["kind"] in kinds]
    ex = np.array([e for r in rows for e in r["excess"]])
    sec = np.array([r["seconds"] for r in rows])
    pct = (lambda q: float(np.percentile(ex, q)) * 100) if len(ex) else (lambda q: math.nan)
    return {
        "fields": len(rows),
        "pairs_with_path": int(sum(r["pairs"] for r in rows)),
        "mean_excess_pct": float(ex.mean()) * 100 if len(ex) else math.nan,
        "p95_excess_pct": pct(95),
        "max_excess_pct": pct(100),
        "failures_where_path_exists": int(sum(r["failures"] for r in rows)),
        "fields_with_failures": int(sum(r["failures"] > 0 for r in rows)),
        "zone_cuts": int(sum(r["cuts"] for r in rows)),
        "median_s": float(np.median(sec)),
        "p95_s": float(np.percentile(sec, 95)),
        "p99_s": float(np.percentile(sec, 99)),
        "max_s": float(sec.max()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--random", type=int, default=300)
    ap.add_argument("--hard", type=int, default=102)
    ap.add_argument("--seed", type=int, default=10)
    ap.add_argument("--spacing", type=float, default=5.0, help="sampling of the cut check, m")
    ap.add_argument("--kernels", choices=("numba", "numpy"), default="numba",
                    help="the planners' kernels (PathParams.kernels): the times, not the plans")
    ap.add_argument("--json", type=Path,
                    default=Path(__file__).with_name("results-planner-fields.json"))
    ap.add_argument("--load", type=int, default=0,
                    help="busy processes beside the benchmark (the plans must not change)")
    args = ap.parse_args()
    import multiprocessing as mp

    stop = mp.Event()
    busy = [mp.Process(target=_busy, args=(stop,), daemon=True) for _ in range(args.load)]
    for b in busy:
        b.start()
    fields = make_fields(args.random, args.hard, args.seed)
    ExactShortestPath().matrix(fields[0]["uavs"], fields[0]["targets"], fields[0]["zones"])
    t0 = time.perf_counter()
    records = []
    for i, f in enumerate(fields):
        records.append(_run_field(f, args.spacing, args.kernels))
        if (i + 1) % 25 == 0:
            print(f"{i + 1}/{len(fields)} fields, {time.perf_counter() - t0:.0f} s", flush=True)
    stop.set()
    for b in busy:
        b.join()
    names = ("heuristic", "heuristic (fallback)", "rollout", "rollout (fallback)",
             "rollout+shortcut", "rollout+shortcut (fallback)", "exact")
    groups = {"all": {"random", *HARD_KINDS}, "random": {"random"}, "hard": set(HARD_KINDS)}
    summary = {g: {n: _summary(records, n, k) for n in names} for g, k in groups.items()}
    out = {
        "machine": platform.platform(), "python": platform.python_version(),
        "fields": {"random": args.random, "hard": args.hard, "seed": args.seed},
        "time_budget_s": TIME_BUDGET_S, "walk_work_budget": WALK_WORK_BUDGET,
        "rollout_max_evaluations": ROLLOUT_MAX_EVALUATIONS, "kernels": args.kernels,
        "clock_stops": sum(r["clock_stops"] for r in records),
        "work_stops": sum(r["work_stops"] for r in records), "summary": summary,
        "load": args.load,
        "plans_sha256": {n: hashlib.sha256("".join(r[n]["plan"] for r in records).encode())
                         .hexdigest() for n in names},
    }
    args.json.write_text(json.dumps(out, indent=2) + "\n")
    hdr = (f"{'planner':28s} {'mean %':>7s} {'p95 %':>7s} {'max %':>7s} {'fail':>5s} "
           f"{'cuts':>5s} {'med s':>7s} {'p99 s':>7s} {'max s':>7s}")
    for g, by in summary.items():
        print(f"\n{g} ({by['exact']['fields']} fields, {by['exact']['pairs_with_path']} pairs)")
        print(hdr)
        for n, s in by.items():
            print(f"{n:28s} {s['mean_excess_pct']:7.2f} {s['p95_excess_pct']:7.2f} "
                  f"{s['max_excess_pct']:7.1f} {s['failures_where_path_exists']:5d} "
                  f"{s['zone_cuts']:5d} {s['median_s']:7.3f} {s['p99_s']:7.3f} "
                  f"{s['max_s']:7.2f}")


if __name__ == "__main__":
    main()
