"""Fingerprints of a run's outputs, to prove that a refactor changed nothing.

A digest is the SHA-256 of a table's columns (names, dtypes and raw bytes, in name order)
or of a summary's JSON (keys sorted, floats written exactly by ``repr``).  Keys that differ
between identical runs (wall time, version, commit) are left out.  Digests are exact: one
changed bit in one float changes them.  They are specific to the platform's floating-point
libraries, so the stored ones hold for the machine that wrote them (``benchmarks/digests.py``
rewrites them deliberately).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from typing import Any

import numpy as np

#: Summary keys that vary between identical runs, left out of the digest.
VOLATILE_KEYS = frozenset({"wall_time_s", "hmpc_version", "git_commit"})

TABLES = ("uavs", "emitters", "tracks", "detections")

#: The columns and the per-emitter / per-UAV summary keys that the stored digests cover (the
#: outputs of 2026-12-16).  Columns and keys added later (the PCRLB and NEES of issue 12,
#: the detecting UAV's position) are tested by their own tests and do not change an old
#: digest; everything listed here must stay bit-identical.
DIGEST_COLUMNS = {
    "uavs": ("t", "uav", "x", "y", "vx", "vy", "heading", "assigned_emitter", "in_zone"),
    "emitters": ("t", "emitter", "x", "y"),
    "tracks": ("t", "emitter", "x", "y", "vx", "vy", "pxx", "pxy", "pyy", "update"),
    "detections": ("t", "uav", "emitter", "bearing", "range", "zx", "zy"),
}
NESTED_KEYS = {
    "emitters": ("id", "first_detection_s", "time_to_localize_s", "final_error_m",
                 "rms_error_last_300s_m", "final_ellipse_major_axis_m"),
    "uavs": ("id", "path_length_m", "min_emitter_range_m", "final_assignment"),
}


def columns_digest(cols: Mapping[str, np.ndarray]) -> str:
    """SHA-256 (hex) of a table given as column arrays."""
    h = hashlib.sha256()
    for name in sorted(cols):
        a = np.ascontiguousarray(cols[name])
        h.update(name.encode())
        h.update(a.dtype.str.encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def summary_digest(summary: Mapping[str, Any], keys: list[str] | None = None) -> str:
    """SHA-256 (hex) of a summary, without :data:`VOLATILE_KEYS`.

    ``keys``: only these top-level keys (the ones a stored digest was made from), so that a
    key added later does not by itself change an old digest.
    """
    kept = {k: v for k, v in summary.items() if k not in VOLATILE_KEYS
            and (keys is None or k in keys)}
    for name, nested in NESTED_KEYS.items():
        if isinstance(kept.get(name), list):
            kept[name] = [{k: v for k, v in row.items() if k in nested}
                          if isinstance(row, dict) else row for row in kept[name]]
    return hashlib.sha256(json.dumps(kept, sort_keys=True).encode()).hexdigest()


def run_digests(tables: Mapping[str, Mapping[str, np.ndarray]], summary: Mapping[str, Any],
                keys: list[str] | None = None) -> dict[str, str]:
    """Digests of the four tables and the summary: ``{"uavs": ..., ..., "summary": ...}``;
    a mixed team's run (issue 33) also of its ``platforms`` table, every column.
    """
    out = {name: columns_digest({c: v for c, v in tables[name].items()
                                 if c in DIGEST_COLUMNS[name]}) for name in TABLES}
    if "platforms" in tables:
        out["platforms"] = columns_digest(tables["platforms"])
    out["summary"] = summary_digest(summary, keys)
    return out


def _max_abs(a: np.ndarray, b: np.ndarray) -> float:
    """Largest ``|a - b|`` entrywise; 0 where both are NaN, inf where only one is."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.size == 0:
        return 0.0
    both = np.isnan(a) & np.isnan(b)
    d = np.where(both, 0.0, np.abs(a - b))
    d = np.where(np.isnan(d), np.inf, d)  # one NaN, or inf - inf
    return float(np.max(d))


def table_differences(a: Mapping[str, np.ndarray], b: Mapping[str, np.ndarray],
                      columns: tuple[str, ...]) -> dict[str, Any]:
    """How two runs' table differ: ``{"rows": [n_a, n_b], "max_abs": {column: largest
    |a - b|}}`` (in the column's unit), over the rows both have up to the first row whose
    time differs by more than 1e-6 s or whose integer columns differ (``"aligned_rows"``,
    and that row's time as ``"diverges_at_t"``, when there is one).
    """
    cols = [c for c in columns if c in a and c in b]
    n = min(len(a[cols[0]]), len(b[cols[0]])) if cols else 0
    same = np.ones(n, dtype=bool)
    for c in cols:
        x, y = np.asarray(a[c])[:n], np.asarray(b[c])[:n]
        if c == "t":
            same &= np.abs(x - y) <= 1e-6
        elif np.issubdtype(x.dtype, np.integer) or x.dtype == bool:
            same &= x == y
    k = n if same.all() else int(np.argmin(same))
    out: dict[str, Any] = {"rows": [len(a[cols[0]]) if cols else 0,
                                    len(b[cols[0]]) if cols else 0]}
    out["max_abs"] = {c: _max_abs(np.asarray(a[c])[:k], np.asarray(b[c])[:k]) for c in cols}
    if k < max(out["rows"]):
        out["aligned_rows"] = k
        out["diverges_at_t"] = float(np.asarray(a["t"])[k]) if k < len(a["t"]) else None
    return out


def summary_differences(a: Mapping[str, Any], b: Mapping[str, Any]) -> dict[str, float]:
    """Largest ``|a - b|`` of each numeric summary figure, per-emitter and per-UAV ones as
    ``"emitters.<key>"`` / ``"uavs.<key>"`` (the largest over ids present in both; None
    on one side and a number on the other: inf).  :data:`VOLATILE_KEYS` are left out.
    """

    def _num(v: Any) -> bool:
        return isinstance(v, int | float) and not isinstance(v, bool)

    out: dict[str, float] = {}

    def _put(key: str, x: Any, y: Any) -> None:
        if _num(x) and _num(y):
            d = _max_abs(np.array([x]), np.array([y]))
        elif x is None and y is None:
            d = 0.0
        elif (x is None and _num(y)) or (y is None and _num(x)):
            d = float("inf")
        else:
            return
        out[key] = max(out.get(key, 0.0), d)

    for k in sorted(set(a) & set(b) - VOLATILE_KEYS):
        x, y = a[k], b[k]
        if isinstance(x, list) and isinstance(y, list) and k in NESTED_KEYS:
            by_id = {r["id"]: r for r in y if isinstance(r, dict)}
            for r in x:
                other = by_id.get(r.get("id")) if isinstance(r, dict) else None
                if other is not None:
                    for kk in sorted(set(r) & set(other) - {"id"}):
                        _put(f"{k}.{kk}", r[kk], other[kk])
        else:
            _put(k, x, y)
    return out
