"""The planner's steps as a table, ``plans.parquet``, and back (issue 32, item 3).

One row per plan and UAV:

- ``plan`` (the step's index), ``t`` (s), ``uav`` (id), ``target`` (the emitter or track id
  it is sent to; null: unassigned);
- ``path_x``, ``path_y`` (m, lists: the planned path's vertices; null: none),
  ``leg`` (m, [x1, y1, x2, y2], the first leg; NaN when unassigned);
- ``lengths`` (m, a list over the plan's targets: this UAV's shortest distance to each,
  inf where unreachable), ``fallback`` (a list of bools, the pairs the exact fallback
  filled; null: no fallback configured), ``goal_x``, ``goal_y`` (m; the observation point
  of a stand-off goal, null when the plan has none);
- the step's own figures on every row: ``targets`` (list of the targets' ids), ``cost`` (m,
  C_Am), ``assignment_gap``, ``budget_work``, ``budget_clock`` (null when not counted).

:func:`plans_table` writes it from :class:`~hmpc.planning.planner.Plan` objects,
:func:`plans_from_table` reads the same plans back (every array bit for bit).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hmpc.core.arrays import IntArray
from hmpc.planning.algorithms import BudgetHits
from hmpc.planning.planner import Plan


def plans_table(plans: list[Plan], uav_ids: IntArray) -> Any:
    """The plans as a pyarrow Table (module docstring)."""
    import pyarrow as pa

    rows: dict[str, list[Any]] = {k: [] for k in (
        "plan", "t", "uav", "target", "path_x", "path_y", "leg", "lengths", "fallback",
        "goal_x", "goal_y", "targets", "cost", "assignment_gap", "budget_work",
        "budget_clock")}
    for n, p in enumerate(plans):
        ids = list(p.target_ids) if p.target_ids is not None else list(
            range(p.lengths.shape[1]))
        for i, uid in enumerate(np.asarray(uav_ids).tolist()):
            a = int(p.assignment[i])
            path = p.paths[i]
            rows["plan"].append(n)
            rows["t"].append(float(p.time))
            rows["uav"].append(int(uid))
            rows["target"].append(ids[a] if a >= 0 else None)
            rows["path_x"].append(None if path is None else np.asarray(path)[:, 0].tolist())
            rows["path_y"].append(None if path is None else np.asarray(path)[:, 1].tolist())
            rows["leg"].append(np.asarray(p.legs[i], float).reshape(4).tolist())
            rows["lengths"].append(np.asarray(p.lengths[i], float).tolist())
            rows["fallback"].append(None if p.fallback is None
                                    else np.asarray(p.fallback[i], bool).tolist())
            g = None if p.goals is None else np.asarray(p.goals[i], float)
            rows["goal_x"].append(None if g is None else float(g[0]))
            rows["goal_y"].append(None if g is None else float(g[1]))
            rows["targets"].append(ids)
            rows["cost"].append(float(p.cost))
            rows["assignment_gap"].append(float(p.assignment_gap))
            hits = p.budget_hits
            rows["budget_work"].append(None if hits is None else int(hits.work))
            rows["budget_clock"].append(None if hits is None else int(hits.clock))
    lists = {"path_x": np.float64, "path_y": np.float64, "leg": np.float64,
             "lengths": np.float64, "fallback": np.bool_, "targets": np.int64}
    scalars = {"plan": np.int64, "t": np.float64, "uav": np.int64, "target": np.int64,
               "goal_x": np.float64, "goal_y": np.float64, "cost": np.float64,
               "assignment_gap": np.float64, "budget_work": np.int64,
               "budget_clock": np.int64}
    cols = {}
    for k, v in rows.items():
        cols[k] = (_list_array(pa, v, lists[k]) if k in lists
                   else _scalar_array(pa, v, scalars[k]))
    return pa.table(cols)


def _scalar_array(pa: Any, values: list[Any], dtype: Any) -> Any:
    """A nullable primitive column from a list with None, built from buffers (``pa.array``
    of a list would import pandas: :func:`hmpc.io.outputs._arrow`).
    """
    from hmpc.io.outputs import _arrow

    valid = np.array([v is not None for v in values], dtype=bool)
    a = np.array([0 if v is None else v for v in values], dtype=dtype)
    return _arrow(pa, a, None if valid.all() else valid)


def _list_array(pa: Any, values: list[Any], dtype: Any) -> Any:
    """A nullable list column (None: a null list) from buffers, as :func:`_scalar_array`."""
    from hmpc.io.outputs import _arrow

    parts = [np.asarray([] if v is None else v, dtype=dtype) for v in values]
    offsets = np.concatenate([[0], np.cumsum([len(x) for x in parts])]).astype(np.int32)
    flat = np.concatenate(parts) if parts else np.zeros(0, dtype=dtype)
    null = np.array([v is None for v in values], dtype=bool)
    return pa.ListArray.from_arrays(_arrow(pa, offsets), _arrow(pa, flat),
                                    mask=_arrow(pa, null) if null.any() else None)


#: Columns a run directory's tables carry beyond the recorder's: the tracks' bound and NEES
#: (:meth:`hmpc.sim.result.RunResult.track_columns`); the geodetic ones end in ``_deg``.
DERIVED_COLUMNS = {"tracks": ("nees", "pcrlb_m")}


def recording_columns(tab: Any, name: str) -> dict[str, np.ndarray]:
    """A run directory's table back as the recorder's column arrays: nullable ids null ->
    -1 (int64), the status names -> their int8 codes (:mod:`hmpc.control.status`), the
    derived and geodetic columns dropped.
    """
    import pyarrow as pa

    from hmpc.control.status import STATUSES

    out: dict[str, np.ndarray] = {}
    for col in tab.column_names:
        if col.endswith("_deg") or col in DERIVED_COLUMNS.get(name, ()):
            continue
        arr = tab.column(col).combine_chunks()
        if pa.types.is_dictionary(arr.type):
            codes = {n: k for k, n in enumerate(STATUSES)}
            names = arr.to_pylist()
            out[col] = np.array([codes[v] for v in names], dtype=np.int8)
        elif pa.types.is_integer(arr.type) and arr.null_count:
            out[col] = np.asarray(arr.fill_null(-1).to_numpy(), dtype=np.int64)
        elif pa.types.is_boolean(arr.type):
            out[col] = np.asarray(arr.to_numpy(zero_copy_only=False), dtype=bool)
        else:
            out[col] = np.asarray(arr.to_numpy(zero_copy_only=False))
    return out


def plans_from_table(tab: Any) -> list[Plan]:
    """The plans of a :func:`plans_table` Table, in order."""
    cols = tab.to_pydict()
    out: list[Plan] = []
    n_rows = len(cols["plan"])
    start = 0
    while start < n_rows:
        stop = start
        while stop < n_rows and cols["plan"][stop] == cols["plan"][start]:
            stop += 1
        r = range(start, stop)
        ids = list(cols["targets"][start])
        index = {k: j for j, k in enumerate(ids)}
        assignment = np.array([-1 if cols["target"][i] is None else index[cols["target"][i]]
                               for i in r], dtype=np.int64)
        paths = tuple(None if cols["path_x"][i] is None else
                      np.column_stack([cols["path_x"][i], cols["path_y"][i]]) for i in r)
        lengths = np.array([cols["lengths"][i] for i in r], float).reshape(len(r), len(ids))
        fb = None if cols["fallback"][start] is None else np.array(
            [cols["fallback"][i] for i in r], bool).reshape(len(r), len(ids))
        goals = None if cols["goal_x"][start] is None else np.array(
            [[cols["goal_x"][i], cols["goal_y"][i]] for i in r], float)
        hits = None if cols["budget_work"][start] is None else BudgetHits(
            clock=int(cols["budget_clock"][start]), work=int(cols["budget_work"][start]))
        out.append(Plan(time=float(cols["t"][start]), assignment=assignment, lengths=lengths,
                        paths=paths, legs=np.array([cols["leg"][i] for i in r],
                                                   float).reshape(len(r), 2, 2),
                        cost=float(cols["cost"][start]), fallback=fb, goals=goals,
                        budget_hits=hits,
                        assignment_gap=float(cols["assignment_gap"][start]),
                        target_ids=tuple(int(k) for k in ids)))
        start = stop
    return out
