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
    """Digests of the four tables and the summary: ``{"uavs": ..., ..., "summary": ...}``."""
    out = {name: columns_digest({c: v for c, v in tables[name].items()
                                 if c in DIGEST_COLUMNS[name]}) for name in TABLES}
    out["summary"] = summary_digest(summary, keys)
    return out
