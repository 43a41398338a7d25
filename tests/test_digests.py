"""Behaviour unchanged: every output table and summary of the built-in scenarios matches the
stored digests (tests/data/digests.json, the default compiled backend; and
tests/data/digests-reference.json, ``numerics.backend = "reference"``; both written by
benchmarks/digests.py), and the two backends agree on every built-in.

A refactor must keep these bit for bit; an intentional change of behaviour rewrites them in
a commit of its own, with its reason.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("digests_tool", ROOT / "benchmarks" / "digests.py")
assert _spec is not None and _spec.loader is not None
tool = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tool)

REF = json.loads((ROOT / "tests" / "data" / "digests.json").read_text())["cases"]
REF_BACKEND = json.loads(tool.REFERENCE_BACKEND.read_text())["cases"]
SHORT = tool.cases(full=False)
# thesis-fig4.1 (idealized UAVs) stays in the fast suite; every other case is a slow test
# (thesis-5.5 alone takes ~1 s).
FAST = {"thesis-fig4.1/seed1/300s"}


@pytest.mark.parametrize("ref", [REF, REF_BACKEND], ids=["compiled", "reference"])
def test_reference_covers_every_builtin_twice_at_full_length(ref: dict[str, Any]) -> None:
    from hmpc.config.load import builtin_names

    full = [k for k in ref if k.endswith("/full")]
    assert sorted({ref[k]["scenario"] for k in full}) == sorted(builtin_names())
    assert len(full) == 2 * len(builtin_names())
    assert set(SHORT) <= set(ref)


@pytest.mark.parametrize(
    "key", [k if k in FAST else pytest.param(k, marks=pytest.mark.slow) for k in SHORT])
def test_outputs_match_stored_digests(key: str) -> None:
    want = REF[key]
    got, _ = tool.digest_case(SHORT[key], want["summary_keys"])
    differs = sorted(t for t in got if got[t] != want["digests"][t])
    assert not differs, f"{key}: {differs} differ from tests/data/digests.json"


def test_digest_sees_one_bit() -> None:
    import numpy as np

    from hmpc.metrics.digests import columns_digest, summary_digest

    a = {"t": np.array([0.0, 1.0]), "x": np.array([1.0, 2.0])}
    b = {"t": np.array([0.0, 1.0]), "x": np.array([1.0, np.nextafter(2.0, 3.0)])}
    assert columns_digest(a) != columns_digest(b)
    assert summary_digest({"a": 1.0, "wall_time_s": 3.0}) == summary_digest({"a": 1.0})
    assert summary_digest({"a": 1.0}) != summary_digest({"a": 1.0 + 1e-16 * 4})


#: Each built-in's first short case: where the two backends are compared.
FIRST = [k for k in SHORT if k.split("/")[1] == f"seed{tool.load_seed(k.split('/')[0])}"]
#: Bounds on |compiled - reference|: 100 times the largest difference measured over all 54
#: cases, full length included (tests/data/digests-differences.json: detection times
#: 6.8e-13 s, positions 7e-9 m, UAV positions 1.2e-9 m, track covariances 4.2e-7 m^2
#: (entries ~1e3-1e7 m^2), summary figures 2.7e-9 m), so that a change of a kernel's
#: arithmetic shows, not only a change of decisions.
ATOL = {"t": 1e-10, "bearing": 1e-10, "heading": 1e-12, "pxx": 1e-4, "pxy": 1e-4, "pyy": 1e-4}
ATOL_M = 1e-6


@pytest.mark.parametrize(
    "key", [k if k in FAST else pytest.param(k, marks=pytest.mark.slow) for k in FIRST])
def test_compiled_agrees_with_reference_on_every_builtin(key: str) -> None:
    """The reference backend reproduces its digests, and the compiled backend (the default)
    makes the same decisions: the same detections by the same UAVs of the same emitters,
    the same assignments and track updates, every number within :data:`ATOL`."""
    from hmpc.metrics.digests import (
        DIGEST_COLUMNS,
        TABLES,
        run_digests,
        summary_differences,
        table_differences,
    )

    name, ov = SHORT[key]
    rt, rs = tool.run_case((name, {**ov, **tool.REFERENCE_OVERRIDES}))
    want = REF_BACKEND[key]
    got = run_digests(rt, rs, want["summary_keys"])
    assert not sorted(t for t in got if got[t] != want["digests"][t]), (
        f"{key}: the reference backend differs from tests/data/digests-reference.json")
    ct, cs = tool.run_case((name, ov))
    for t in TABLES:
        d = table_differences(ct[t], rt[t], DIGEST_COLUMNS[t])
        assert d["rows"][0] == d["rows"][1] and "aligned_rows" not in d, (key, t, d)
        for c, v in d["max_abs"].items():
            assert v <= ATOL.get(c, ATOL_M), (key, t, c, v)
    for k, v in summary_differences(cs, rs).items():
        assert v <= ATOL_M, (key, k, v)
    assert cs["backend"] == "compiled" and rs["backend"] == "reference"
