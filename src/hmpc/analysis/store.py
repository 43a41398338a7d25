"""A campaign directory's results: one Parquet row and one curve file per run.

The layout, the atomic writes and the lock are those of :mod:`hmpc.analysis.montecarlo`'s
docstring ("Storage"); :class:`ResultStore` writes them (the driver, the only writer),
:func:`load_summary` and :func:`load_curves` read them back (reports, benchmarks).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

import hmpc
from hmpc.analysis.campaign import Campaign
from hmpc.core.schema import ScenarioError

_STRING_COLUMNS = {"error", "traceback", "planner", "controller", "dynamics", "worker"}
SUMMARY_DIR = "summary"
CURVES_DIR = "curves"


@dataclass(frozen=True)
class RunOutcome:
    """What a worker sends back for one run.

    Attributes
    ----------
    run_id : str
    status : str
        ``"ok"``, ``"error"`` or ``"interrupted"`` (never written).
    row : dict
        The summary row (:func:`~hmpc.analysis.montecarlo.flatten_summary` plus
        configuration columns).
    curves : dict of arrays
        ``emitter`` (int), ``t`` (s), ``error_m`` (m), all (K,); empty for a failed run.
    """

    run_id: str
    status: str
    row: dict[str, Any]
    curves: dict[str, np.ndarray] = field(default_factory=dict)



def _pa_type(name: str, value: Any) -> pa.DataType:
    if isinstance(value, bool):
        return pa.bool_()
    if isinstance(value, int):
        return pa.int64()
    if isinstance(value, str) or name in _STRING_COLUMNS:
        return pa.string()
    if name.endswith("final_assignment"):
        return pa.int64()
    return pa.float64()


def row_table(row: dict[str, Any]) -> pa.Table:
    """One summary row as a one-row Arrow table (None: null of the column's type)."""
    return pa.table({k: pa.array([v], type=_pa_type(k, v)) for k, v in row.items()})


def _write_atomic(table: pa.Table, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as f:
        pq.write_table(table, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


class ResultStore:
    """The Parquet datasets of one campaign directory (see the module docstring)."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.summary_dir = self.root / SUMMARY_DIR
        self.curves_dir = self.root / CURVES_DIR

    def prepare(self) -> None:
        """Create the directories; raise :class:`ScenarioError` if that is impossible."""
        try:
            for d in (self.summary_dir, self.curves_dir, self.root / "scenarios"):
                d.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise ScenarioError(f"--out: cannot create {self.root} ({err})") from None

    @contextlib.contextmanager
    def lock(self) -> Iterator[None]:
        """Hold the directory's lock (released even if the process is killed)."""
        with open(self.root / ".lock", "w") as f:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise ScenarioError(
                    f"--out: another sweep is writing {self.root}"
                ) from None
            for stale in (*self.summary_dir.glob(".*.tmp"), *self.curves_dir.glob(".*.tmp")):
                stale.unlink(missing_ok=True)
            yield

    def completed(self) -> dict[str, str]:
        """Status (``ok``/``error``) of every run id written."""
        out = {}
        for p in self.summary_dir.glob("*.parquet"):
            status = pq.read_table(p, columns=["status"]).column("status")[0].as_py()
            out[p.stem] = str(status)
        return out

    def write(self, outcome: RunOutcome) -> None:
        """Write one run: its curves (if any), then its row, each atomically."""
        if outcome.curves:
            c = outcome.curves
            n = len(c["t"])
            _write_atomic(pa.table({
                "run_id": pa.array([outcome.run_id] * n, type=pa.string()),
                "emitter": pa.array(c["emitter"], type=pa.int64()),
                "t": pa.array(c["t"], type=pa.float64()),
                "error_m": pa.array(c["error_m"], type=pa.float64()),
            }), self.curves_dir / f"{outcome.run_id}.parquet")
        row = {**outcome.row, "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
        _write_atomic(row_table(row), self.summary_dir / f"{outcome.run_id}.parquet")

    def write_campaign(self, campaign: Campaign, command: str | None) -> None:
        """campaign.json, campaign.toml, the resolved scenarios and the command log."""
        meta = {
            "name": campaign.name,
            "description": campaign.spec.campaign.description,
            "source": campaign.source,
            "spec": campaign.spec.model_dump(mode="json"),
            "baseline": campaign.spec.baseline,
            "scenarios": campaign.scenario_names,
            "variants": campaign.variant_names,
            "seeds": campaign.spec.seed_list(),
            "tuning_seeds": campaign.spec.tuning_seed_list(),
            "tuning_note": campaign.spec.campaign.tuning_note,
            "hmpc_version": hmpc.__version__,
            "runs": [{"run_id": t.run_id, "scenario": t.scenario, "variant": t.variant,
                      "seed": t.seed} for t in campaign.tasks],
        }
        _write_text(self.root / "campaign.json", json.dumps(meta, indent=1) + "\n")
        if campaign.text:
            _write_text(self.root / "campaign.toml", campaign.text)
        for (s, v), scn in campaign.configs.items():
            _write_text(self.root / "scenarios" / f"{s}__{v}.json",
                        json.dumps(scn.model_dump(mode="json"), indent=2) + "\n")
        if command:
            with open(self.root / "commands.log", "a", encoding="utf-8") as f:
                f.write(f"{time.strftime('%Y-%m-%dT%H:%M:%S')}\t{command}\n")


def _write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def load_summary(root: Path, run_ids: list[str] | None = None) -> pa.Table:
    """Every summary row of a campaign directory (one table; columns unioned).

    Parameters
    ----------
    root : Path
        The campaign directory.
    run_ids : list of str, optional
        Keep only these runs (e.g. those of the current spec).
    """
    paths = sorted((Path(root) / SUMMARY_DIR).glob("*.parquet"))
    if run_ids is not None:
        keep = set(run_ids)
        paths = [p for p in paths if p.stem in keep]
    if not paths:
        return pa.table({"run_id": pa.array([], type=pa.string())})
    tables = [pq.read_table(p) for p in paths]
    table = pa.concat_tables(tables, promote_options="permissive")
    return table.sort_by([("scenario", "ascending"), ("variant", "ascending"),
                          ("seed", "ascending")])


def load_curves(root: Path, run_ids: list[str]) -> pa.Table:
    """The stored error curves of the given runs (``run_id, emitter, t, error_m``)."""
    d = Path(root) / CURVES_DIR
    paths = [d / f"{r}.parquet" for r in run_ids if (d / f"{r}.parquet").exists()]
    if not paths:
        return pa.table({"run_id": pa.array([], pa.string()), "emitter": pa.array([], pa.int64()),
                         "t": pa.array([], pa.float64()), "error_m": pa.array([], pa.float64())})
    return pa.concat_tables([pq.read_table(p) for p in paths])
