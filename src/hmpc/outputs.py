"""Writing a run's directory: scenario.json, summary.json, Parquet tables, plots.

The layout is the public contract of design.md; extra columns are allowed, renames are not.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from hmpc.recorder import Columns, Recording

#: Columns that hold an emitter id or -1 for "none"; written as nullable integers.
_NULLABLE = {"assigned_emitter"}


def _table(cols: Columns) -> pa.Table:
    arrays = {}
    for name, values in cols.items():
        if name in _NULLABLE:
            arrays[name] = pa.array(values, mask=np.asarray(values) < 0, type=pa.int64())
        else:
            arrays[name] = pa.array(values)
    return pa.table(arrays)


def write_tables(out: Path, rec: Recording) -> None:
    """``uavs``, ``emitters``, ``tracks`` and ``detections`` as Parquet files in ``out``."""
    for name in ("uavs", "emitters", "tracks", "detections"):
        pq.write_table(_table(getattr(rec, name)), out / f"{name}.parquet")


def write_json(path: Path, data: Any) -> None:
    """Pretty JSON, written to a temporary name then renamed (no half-written files)."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    tmp.replace(path)
