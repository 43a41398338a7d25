"""Regression digests of every built-in scenario: store them, or check a build against them.

    python benchmarks/digests.py --check           # the short cases (what the tests run)
    python benchmarks/digests.py --check --full    # also every built-in, full length, 2 seeds
    python benchmarks/digests.py --write [--full]  # store the current outputs as the reference
    python benchmarks/digests.py --check --compiled  # the short cases on the compiled path

The reference lives in ``tests/data/digests.json`` (``--compiled``: every ``[numerics]``
option on, numba kernels included, in ``tests/data/digests-compiled.json``).  Rewriting it
is a deliberate act: an intentional change of behaviour is a commit of its own, with its
reason.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

REFERENCE = Path(__file__).resolve().parents[1] / "tests" / "data" / "digests.json"
REFERENCE_COMPILED = REFERENCE.with_name("digests-compiled.json")
#: The compiled path: every [numerics] speed option (issue 13's fast configuration).
COMPILED = {"numerics.backend": "compiled"}
BUILTINS = ("thesis-fig4.1", "thesis-4.4.4", "thesis-4.6.1", "thesis-4.6.2", "thesis-5.5",
            "manoeuvring-emitters", "comms-emitters", "received-power", "clutter", "scan-based",
            "tdoa", "delays")
SHORT_S = 300.0


def cases(full: bool) -> dict[str, tuple[str, dict[str, Any]]]:
    """Case name -> (built-in scenario, overrides); the seed offset is in the name."""
    from hmpc.config.load import load_scenario

    out: dict[str, tuple[str, dict[str, Any]]] = {}
    for name in BUILTINS:
        seed = load_scenario(name).seed
        for s in (seed, seed + 1):
            out[f"{name}/seed{s}/{SHORT_S:.0f}s"] = (name, {"seed": s, "duration_s": SHORT_S})
    for name in ("thesis-4.6.1", "thesis-5.5"):
        out[f"{name}/myopic/{SHORT_S:.0f}s"] = (
            name, {"controller.name": "myopic", "duration_s": SHORT_S})
        for planner in ("rollout", "exact"):
            out[f"{name}/{planner}/{SHORT_S:.0f}s"] = (
                name, {"planner.name": planner, "duration_s": SHORT_S})
    if full:
        for name in BUILTINS:
            seed = load_scenario(name).seed
            for s in (seed, seed + 1):
                out[f"{name}/seed{s}/full"] = (name, {"seed": s})
    return out


def summary_of(scn: Any, result: Any) -> dict[str, Any]:
    """The summary.json contents of a run."""
    return dict(result.summary())


def digest_case(case: tuple[str, dict[str, Any]],
                keys: list[str] | None = None) -> tuple[dict[str, str], list[str]]:
    """Run one case; its digests and the summary keys they cover."""
    from hmpc.config.load import load_scenario
    from hmpc.metrics.digests import run_digests
    from hmpc.sim.simulation import simulate

    name, overrides = case
    scn = load_scenario(name).with_overrides(**overrides)
    result = simulate(scn)
    summary = summary_of(scn, result)
    tables = {t: getattr(result.recording, t) for t in ("uavs", "emitters", "tracks",
                                                       "detections")}
    used = sorted(summary) if keys is None else keys
    return run_digests(tables, summary, used), used


def _one(args: tuple[str, tuple[str, dict[str, Any]], list[str] | None]) -> tuple[
        str, dict[str, str], list[str]]:
    key, case, keys = args
    d, used = digest_case(case, keys)
    return key, d, used


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--check", action="store_true")
    g.add_argument("--write", action="store_true")
    p.add_argument("--full", action="store_true", help="also the full-length runs")
    p.add_argument("--compiled", action="store_true",
                   help="the compiled path (every [numerics] option), its own reference")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--missing", action="store_true",
                   help="with --write: only the cases not stored yet (a new built-in scenario)")
    a = p.parse_args(argv)
    reference = REFERENCE_COMPILED if a.compiled else REFERENCE
    ref = json.loads(reference.read_text()) if reference.exists() else {"cases": {}}
    todo = cases(a.full)
    if a.compiled:
        todo = {k: (name, {**ov, **COMPILED}) for k, (name, ov) in todo.items()}
    if a.write and a.missing:
        todo = {k: v for k, v in todo.items() if k not in ref["cases"]}
    jobs = [(k, c, None if a.write else ref["cases"].get(k, {}).get("summary_keys"))
            for k, c in todo.items()]
    bad = 0
    with ProcessPoolExecutor(a.workers) as pool:
        for key, d, used in pool.map(_one, jobs):
            if a.write:
                ref["cases"][key] = {"scenario": todo[key][0], "overrides": todo[key][1],
                                     "digests": d, "summary_keys": used}
                print(f"stored  {key}")
                continue
            want = ref["cases"].get(key, {}).get("digests")
            diff = [t for t in d if want is None or want.get(t) != d[t]]
            bad += bool(diff)
            print(f"{'ok     ' if not diff else 'DIFFERS'} {key}"
                  + (f"  ({', '.join(diff)})" if diff else ""))
    if a.write:
        reference.parent.mkdir(parents=True, exist_ok=True)
        reference.write_text(json.dumps(ref, indent=1, sort_keys=True) + "\n")
        return 0
    print(f"{len(jobs) - bad} of {len(jobs)} cases match")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
