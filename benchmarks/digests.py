"""Regression digests of every built-in scenario: store them, or check a build against them.

    python benchmarks/digests.py --check           # the short cases (what the tests run)
    python benchmarks/digests.py --check --full    # also every built-in, full length, 2 seeds
    python benchmarks/digests.py --write [--full]  # store the current outputs as the reference
    python benchmarks/digests.py --write --only tdoa  # re-base one built-in's cases alone
    python benchmarks/digests.py --check --reference  # numerics.backend = "reference"
    python benchmarks/digests.py --differences [--full]  # compiled against reference

The digests of the default (``numerics.backend = "compiled"``) live in
``tests/data/digests.json``; ``--reference`` runs every case with ``numerics.backend =
"reference"`` against ``tests/data/digests-reference.json``.  Rewriting either is a
deliberate act: an intentional change of behaviour is a commit of its own, with its reason.

``--differences`` runs every case on both backends and writes, per case and over all cases,
the largest difference of each table column and summary figure
(``tests/data/digests-differences.json``, :func:`hmpc.metrics.digests.table_differences`).
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

REFERENCE = Path(__file__).resolve().parents[1] / "tests" / "data" / "digests.json"
REFERENCE_BACKEND = REFERENCE.with_name("digests-reference.json")
DIFFERENCES = REFERENCE.with_name("digests-differences.json")
#: The reference backend (the first implementation, the tests' oracle).
REFERENCE_OVERRIDES = {"numerics.backend": "reference"}
BUILTINS = ("thesis-fig4.1", "thesis-4.4.4", "thesis-4.6.1", "thesis-4.6.2", "thesis-5.5",
            "manoeuvring-emitters", "comms-emitters", "received-power", "clutter", "scan-based",
            "tdoa", "delays", "defended-emitter", "mixed-platforms")
SHORT_S = 300.0


def load_seed(name: str) -> int:
    """The built-in ``name``'s own seed (the first of its two cases)."""
    from hmpc.config.load import load_scenario

    return int(load_scenario(name).seed)


def cases(full: bool) -> dict[str, tuple[str, dict[str, Any]]]:
    """Case name -> (built-in scenario, overrides); the seed offset is in the name."""
    out: dict[str, tuple[str, dict[str, Any]]] = {}
    for name in BUILTINS:
        seed = load_seed(name)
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
            seed = load_seed(name)
            for s in (seed, seed + 1):
                out[f"{name}/seed{s}/full"] = (name, {"seed": s})
    return out


def summary_of(scn: Any, result: Any) -> dict[str, Any]:
    """The summary.json contents of a run."""
    return dict(result.summary())


def run_case(case: tuple[str, dict[str, Any]]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run one case: its four tables (column arrays) and its summary."""
    from hmpc.config.load import load_scenario
    from hmpc.metrics.digests import TABLES
    from hmpc.sim.simulation import simulate

    name, overrides = case
    scn = load_scenario(name).with_overrides(**overrides)
    result = simulate(scn)
    tables = {t: getattr(result.recording, t) for t in TABLES}
    if result.platforms is not None:  # a mixed team (issue 33): its platforms too
        tables["platforms"] = result.platforms.table
    return tables, summary_of(scn, result)


def digest_case(case: tuple[str, dict[str, Any]],
                keys: list[str] | None = None) -> tuple[dict[str, str], list[str]]:
    """Run one case; its digests and the summary keys they cover."""
    from hmpc.metrics.digests import run_digests

    tables, summary = run_case(case)
    used = sorted(summary) if keys is None else keys
    return run_digests(tables, summary, used), used


def differences_case(case: tuple[str, dict[str, Any]]) -> dict[str, Any]:
    """One case on both backends: :func:`hmpc.metrics.digests.table_differences` of each
    table (compiled against reference) and the summary's."""
    from hmpc.metrics.digests import (
        DIGEST_COLUMNS,
        TABLES,
        summary_differences,
        table_differences,
    )

    name, overrides = case
    ct, cs = run_case((name, {**overrides, "numerics.backend": "compiled"}))
    rt, rs = run_case((name, {**overrides, **REFERENCE_OVERRIDES}))
    return {"tables": {t: table_differences(ct[t], rt[t], DIGEST_COLUMNS[t]) for t in TABLES},
            "summary": summary_differences(cs, rs)}


def largest(per_case: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The largest difference of each table column and summary figure over all cases, with
    the case it came from, and the cases whose tables diverge (rows out of step)."""
    out: dict[str, Any] = {"tables": {}, "summary": {}, "diverging": {}}
    for key, d in sorted(per_case.items()):
        for t, td in d["tables"].items():
            for c, v in td["max_abs"].items():
                cur = out["tables"].setdefault(t, {}).get(c)
                if cur is None or v > cur[0]:
                    out["tables"][t][c] = [v, key]
            if "aligned_rows" in td:
                out["diverging"].setdefault(key, {})[t] = {
                    k: td[k] for k in ("rows", "aligned_rows", "diverges_at_t")}
        for k, v in d["summary"].items():
            cur = out["summary"].get(k)
            if cur is None or v > cur[0]:
                out["summary"][k] = [v, key]
    return out


def _diff_one(args: tuple[str, tuple[str, dict[str, Any]]]) -> tuple[str, dict[str, Any]]:
    key, case = args
    return key, differences_case(case)


def write_differences(todo: dict[str, tuple[str, dict[str, Any]]], workers: int) -> int:
    """Run ``todo`` on both backends and write :data:`DIFFERENCES`."""
    import datetime

    per_case: dict[str, dict[str, Any]] = {}
    with ProcessPoolExecutor(workers) as pool:
        for key, d in pool.map(_diff_one, list(todo.items())):
            per_case[key] = d
            n = sum("aligned_rows" in td for td in d["tables"].values())
            print(f"compared {key}" + (f"  ({n} tables out of step)" if n else ""))
    doc = {"written": datetime.date.today().isoformat(),
           "what": ("compiled (numerics.backend = 'compiled', the default) against reference, "
                    "per case: each table column's largest |compiled - reference| in its unit "
                    "(over the rows both runs have in step) and each summary figure's"),
           "largest": largest(per_case), "cases": per_case}
    DIFFERENCES.write_text(json.dumps(doc, indent=1, sort_keys=True, allow_nan=True) + "\n")
    print(f"wrote {DIFFERENCES}")
    return 0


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
    g.add_argument("--differences", action="store_true",
                   help="run every case on both backends, write the largest differences")
    p.add_argument("--reference", action="store_true",
                   help="numerics.backend = 'reference', against its own digests")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--missing", action="store_true",
                   help="with --write: only the cases not stored yet (a new built-in scenario)")
    p.add_argument("--only", default=None, metavar="NAMES",
                   help="only the cases of these built-ins (comma-separated): with --write, a "
                        "deliberate change of their outputs re-bases them alone")
    a = p.parse_args(argv)
    if a.differences:
        return write_differences(cases(a.full), a.workers)
    reference = REFERENCE_BACKEND if a.reference else REFERENCE
    ref = json.loads(reference.read_text()) if reference.exists() else {"cases": {}}
    todo = cases(a.full)
    if a.reference:
        todo = {k: (name, {**ov, **REFERENCE_OVERRIDES}) for k, (name, ov) in todo.items()}
    if a.write and a.missing:
        todo = {k: v for k, v in todo.items() if k not in ref["cases"]}
    if a.only is not None:
        names = set(a.only.split(","))
        unknown = names - set(BUILTINS)
        if unknown:
            p.error(f"--only: not a built-in: {', '.join(sorted(unknown))}")
        todo = {k: v for k, v in todo.items() if v[0] in names}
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
