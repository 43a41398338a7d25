"""Behaviour unchanged: every output table and summary of the built-in scenarios matches the
stored digests (tests/data/digests.json, written by benchmarks/digests.py).

A refactor must keep these bit for bit; an intentional change of behaviour rewrites them in
a commit of its own, with its reason.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("digests_tool", ROOT / "benchmarks" / "digests.py")
assert _spec is not None and _spec.loader is not None
tool = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tool)

REF = json.loads((ROOT / "tests" / "data" / "digests.json").read_text())["cases"]
SHORT = tool.cases(full=False)
# thesis-fig4.1 (idealized UAVs) stays in the fast suite; every other case is a slow test
# (thesis-5.5 alone takes ~1 s).
FAST = {"thesis-fig4.1/seed1/300s"}


def test_reference_covers_every_builtin_twice_at_full_length() -> None:
    from hmpc.config.load import builtin_names

    full = [k for k in REF if k.endswith("/full")]
    assert sorted({REF[k]["scenario"] for k in full}) == sorted(builtin_names())
    assert len(full) == 2 * len(builtin_names())
    assert set(SHORT) <= set(REF)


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
