"""An interactive replay of a run directory: one self-contained HTML file.

:func:`replay_data` reads a run directory (``scenario.json``, ``summary.json`` and the
Parquet tables of the README's Outputs section) into plain JSON-able data on one common time grid;
:func:`replay_html` puts that data, the page's script and its styles (package data in
``hmpc/viewer/``) into one HTML document that loads nothing from the network;
:func:`write_replay` writes it atomically (``hmpc view DIR``).

The grid is the run's own sample times (those of ``uavs.parquet``), thinned to at most
``max_steps`` of them, nearly evenly spaced in time, first and last always kept.  Every
value on the grid is a recorded value at that very time (no resampling), so the page, which
interpolates linearly between grid times, shows the recorded positions exactly at grid
times; between two grid times dt apart a UAV with lateral acceleration at most a leaves the
chord by at most a dt^2 / 8 (0.6 m for 5 m/s^2 and dt = 1 s).  Track estimates on the grid
are the latest track row (after an update or at a sample); the error curves have their own
times, the tracks' sample times (thinned the same way).  Positions are rounded to
0.1 m, times to 1 ms, headings to 1 mrad, covariances to 6 significant digits.

A run with a mixed team (``[mixed]``: ``platforms.parquet`` and ``looks.parquet``) adds
``platforms`` (each platform's rows at its own group ticks, thinned like the commands; the
page shows the latest row at or before its time), ``looks`` (the optical bearings and radar
fixes) and ``mixed`` (the threat's lethal range); a run without them embeds none of these
keys, so its page data is exactly that of a run before the mixed team.
"""

from __future__ import annotations

import html
import json
import os
import secrets
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hmpc.control.status import STATUSES
from hmpc.core.arrays import FloatArray
from hmpc.core.schema import ScenarioError
from hmpc.io.outputs import OutputDirError

__all__ = ["MAX_DETECTIONS", "MAX_STEPS", "MAX_UAV_SAMPLES", "MIN_STEPS", "PLATFORM_KINDS",
           "RunDirError",
           "default_steps",
           "replay_data", "replay_html", "sample_grid", "write_replay"]

#: Default largest number of time steps embedded in a page (a 30-minute run sampled every
#: second fits whole; with 4 UAVs and the run record (commands, bearing rays, plans) a page
#: then weighs about 0.8 MB: thesis-5.5 and thesis-4.6.1, 30 minutes).
MAX_STEPS = 3000

#: Default largest number of UAV samples (UAVs x time steps) embedded: a large team gets
#: fewer time steps (never under :data:`MIN_STEPS`), so its page stays a few MB.
MAX_UAV_SAMPLES = 48_000
MIN_STEPS = 500

_TABLES = ("uavs", "emitters", "tracks")

#: Default largest number of detections (bearing rays) embedded; more are thinned evenly.
MAX_DETECTIONS = 20_000

#: Names of ``platforms.parquet``'s ``kind`` codes (0, 1, 2), as the page shows them.
PLATFORM_KINDS = ("optical UAV", "jammer UAV", "manned aircraft")

_ATOL_T = 1e-9  # s: a grid time finds the row recorded at that very time


class RunDirError(ScenarioError):
    """A directory that is not a readable run directory; the CLI answers exit code 2."""


def sample_grid(t: FloatArray, max_steps: int = MAX_STEPS) -> NDArray[np.intp]:
    """Indices into the sorted unique sample times ``t`` (s) kept on the page's grid.

    All of them when there are at most ``max_steps``; otherwise for each of ``max_steps``
    evenly spaced target times the nearest sample time, duplicates dropped (the first and the
    last sample are always kept).

    Parameters
    ----------
    t : (N,) float array, s
        Sorted unique sample times.
    max_steps : int
        Largest number of indices returned (at least 2).

    Returns
    -------
    (M,) int array
        Increasing indices, M <= max_steps.
    """
    if max_steps < 2:
        raise ValueError(f"max_steps: must be at least 2 (got {max_steps})")
    n = len(t)
    if n <= max_steps:
        return np.arange(n)
    targets = np.linspace(t[0], t[-1], max_steps)
    right = np.clip(np.searchsorted(t, targets), 1, n - 1)
    left = right - 1
    nearest = np.where(targets - t[left] <= t[right] - targets, left, right)
    return np.unique(nearest)


def default_steps(n_uavs: int) -> int:
    """The default largest number of time steps of a page for a team of ``n_uavs``:
    :data:`MAX_STEPS`, less for teams over 16 UAVs (:data:`MAX_UAV_SAMPLES`), at least
    :data:`MIN_STEPS`.
    """
    return min(MAX_STEPS, max(MIN_STEPS, MAX_UAV_SAMPLES // max(n_uavs, 1)))


def _read_tables(folder: Path) -> dict[str, dict[str, Any]]:
    """The tables every run directory has (:data:`_TABLES`), by :func:`_read_optional`."""
    out = {}
    for name in _TABLES:
        tab = _read_optional(folder / f"{name}.parquet")
        if tab is None:
            raise RunDirError(f"DIR: {folder} is not a run directory ({name}.parquet is "
                              "missing)")
        out[name] = tab
    return out


def _read_optional(path: Path) -> dict[str, Any] | None:
    """A table of a run directory as column arrays (None: absent, e.g. an older run's
    ``commands.parquet``); its list and dictionary columns as Python lists.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    if not path.is_file():
        return None
    try:
        tab = pq.read_table(path)
    except Exception as err:  # a truncated or foreign file: say which
        raise RunDirError(f"DIR: cannot read {path} ({err})") from None
    out: dict[str, Any] = {}
    for c in tab.column_names:
        col = tab.column(c)
        if pa.types.is_list(col.type) or pa.types.is_dictionary(col.type):
            out[c] = col.to_pylist()
        else:
            out[c] = col.to_numpy(zero_copy_only=False)
    return out


def _read_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise RunDirError(f"DIR: {path.parent} is not a run directory ({path.name} is missing)")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise RunDirError(f"DIR: cannot read {path} ({err})") from None
    if not isinstance(data, dict):
        raise RunDirError(f"DIR: {path} does not hold a JSON object")
    return data


def _on_grid(t: FloatArray, cols: dict[str, np.ndarray], grid: FloatArray,
             names: tuple[str, ...], max_age: float = _ATOL_T) -> dict[str, FloatArray]:
    """Columns ``names`` of one entity's rows (times ``t``, s) at the grid times (s): the
    last row recorded at or before each grid time and at most ``max_age`` (s) older than it
    (by default: recorded at that very time), NaN where there is none.
    """
    order = np.argsort(t, kind="stable")
    ts = t[order]
    idx = np.searchsorted(ts, grid + _ATOL_T, side="right") - 1
    ok = idx >= 0
    ok[ok] = grid[ok] - ts[idx[ok]] <= max_age
    out = {}
    for name in names:
        col = np.full(len(grid), np.nan)
        col[ok] = np.asarray(cols[name], dtype=float)[order][idx[ok]]
        out[name] = col
    return out


def _rounded(a: FloatArray, decimals: int) -> list[float | None]:
    r = np.round(a, decimals)
    return [None if np.isnan(v) else v for v in r.tolist()]


def _significant(a: FloatArray, digits: int) -> list[float | None]:
    return [None if np.isnan(v) else float(f"{v:.{digits}g}") for v in a.tolist()]


def _error_curve(te: FloatArray, e: dict[str, np.ndarray], sel: NDArray[np.bool_],
                 k: dict[str, np.ndarray], ks: NDArray[np.bool_], max_steps: int
                 ) -> dict[str, Any]:
    """One emitter's error curve: ``error_t`` (s), ``error`` (m) and ``pcrlb`` (m, or None
    when not recorded) at its track's sample times that have a truth row (those of
    :func:`hmpc.metrics.metrics.error_curves`), thinned to ``max_steps``.
    """
    tk = np.unique(np.asarray(k["t"][ks], float))
    if len(tk):
        tk = tk[sample_grid(tk, max_steps)]
    truth = _on_grid(te, {c: e[c][sel] for c in ("x", "y")}, tk, ("x", "y"))
    names = ("x", "y") + (("pcrlb_m",) if "pcrlb_m" in k else ())
    est = _on_grid(np.asarray(k["t"][ks], float), {c: k[c][ks] for c in names}, tk, names)
    ok = ~np.isnan(truth["x"])
    error = np.hypot(est["x"] - truth["x"], est["y"] - truth["y"])[ok]
    return {"error_t": _rounded(tk[ok], 3), "error": _significant(error, 4),
            "pcrlb": _significant(est["pcrlb_m"][ok], 4) if "pcrlb_m" in est else None}


def _zones(scenario: dict[str, Any]) -> list[dict[str, Any]]:
    zones = []
    for k, z in enumerate(scenario.get("no_fly_zones") or []):
        zones.append({
            "name": str(z.get("name") or f"zone {k + 1}"),
            "circles": [[float(c["x"]), float(c["y"]), float(c["radius"])]
                        for c in z.get("circles") or []],
            "polygons": [[[float(x), float(y)] for x, y in poly]
                         for poly in z.get("polygons") or []],
        })
    return zones


def replay_data(folder: str | Path, max_steps: int | None = None,
                max_detections: int = MAX_DETECTIONS) -> dict[str, Any]:
    """The data a replay page embeds, read from a run directory.

    Parameters
    ----------
    folder : path
        A run directory (``hmpc run --out``, :meth:`hmpc.sim.result.RunResult.write`).
    max_steps : int, optional
        Largest number of time steps kept (:func:`sample_grid`); default
        :func:`default_steps` of the team's size.
    max_detections : int
        Largest number of detections (bearing rays) kept, thinned evenly.

    Returns
    -------
    dict
        ``meta`` (scenario, seed, planner, controller, dynamics, threshold_m, ...), ``t``
        (grid times, s), ``uavs`` (per UAV ``id``, ``x``, ``y`` (m), ``heading`` (rad, from
        +x counter-clockwise), ``assigned`` (emitter id or None) on the grid), ``emitters``
        (per emitter ``id``, truth ``x``, ``y`` (m) on the grid, the track estimate ``est``
        with ``x``, ``y`` (m) and ``pxx``, ``pxy``, ``pyy`` (m^2) on the grid (the latest
        track row, None before the first detection and once a track is dropped), the error
        curve ``error_t`` (s), ``error`` (m) and ``pcrlb`` (m, None when not recorded) at
        the track's own sample times, ``time_to_localize_s``) and
        ``zones`` (``name``, ``circles`` [[x, y, r]], ``polygons`` [[[x, y], ...]], m),
        ``detections`` (the bearing rays, :func:`_detections`), ``plans`` (every planner
        step's paths, :func:`_plans`) and, where the run recorded ``commands.parquet``,
        each UAV's ``command`` at its ticks (:func:`_commands`); ``meta`` also has
        ``sensor_range_m`` (m), ``origin`` (a geodetic run's tangent point, else None) and
        ``commands`` (whether the commands were recorded).  Only a run with a mixed team
        has ``platforms`` (:func:`_platforms`, where it recorded ``platforms.parquet``),
        ``looks`` (:func:`_looks`, where it recorded ``looks.parquet``) and ``mixed``
        (:func:`_mixed`, where its scenario has a ``mixed`` section).

    Raises
    ------
    RunDirError
        ``folder`` is not a run directory, or one of its files cannot be read.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise RunDirError(f"DIR: {folder} is not a directory")
    scenario = _read_json(folder / "scenario.json")
    summary = _read_json(folder / "summary.json")
    tabs = _read_tables(folder)
    u, e, k = tabs["uavs"], tabs["emitters"], tabs["tracks"]

    times = np.unique(np.asarray(u["t"], dtype=float))
    if max_steps is None:
        max_steps = default_steps(len(np.unique(u["uav"])))
    grid = times[sample_grid(times, max_steps)] if len(times) else times

    uavs = _uavs_on_grid(u, grid)
    # Track rows come after each update and at each record sample (every record_interval_s);
    # the map shows the latest row, the error curves the samples alone.
    interval = float(scenario.get("record_interval_s") or 1.0)
    emitters = _emitters_on_grid(e, k, summary, grid, interval, max_steps)

    meta = {key: summary.get(key) for key in (
        "scenario", "seed", "planner", "controller", "dynamics", "sim_time_s",
        "nfz_intrusions", "interrupted", "hmpc_version")}
    meta["scenario"] = meta["scenario"] or scenario.get("name")
    meta["description"] = scenario.get("description")
    meta["threshold_m"] = summary.get("localize_threshold_m",
                                      scenario.get("localize_threshold_m"))
    meta["steps_recorded"] = int(len(times))
    meta["record_interval_s"] = interval
    sensor = scenario.get("sensor") or {}
    meta["sensor_range_m"] = sensor.get("detection_range_m")
    origin = scenario.get("origin")
    meta["origin"] = ({k: float(origin[k]) for k in ("lat_deg", "lon_deg", "alt_m")
                       if origin.get(k) is not None} if isinstance(origin, dict) else None)
    commands = _read_optional(folder / "commands.parquet")
    if commands is not None:
        _commands(commands, uavs, max_steps)
    meta["commands"] = commands is not None
    meta["statuses"] = list(STATUSES)
    out = {"meta": meta, "t": _rounded(grid, 3), "uavs": uavs, "emitters": emitters,
           "zones": _zones(scenario),
           "detections": _detections(folder / "detections.parquet", max_detections),
           "plans": _plans(_read_optional(folder / "plans.parquet"))}
    out.update(_mixed_team(folder, scenario, max_steps, max_detections))
    return out


def _mixed_team(folder: Path, scenario: dict[str, Any], max_steps: int,
                max_detections: int) -> dict[str, Any]:
    """:func:`replay_data`'s keys of a mixed team: ``platforms``, ``looks`` and ``mixed``,
    each only where the run has it (none at all for a run without a mixed team).
    """
    out: dict[str, Any] = {}
    p = _read_optional(folder / "platforms.parquet")
    if p is not None:
        out["platforms"] = _platforms(p, max_steps)
    looks = _read_optional(folder / "looks.parquet")
    if looks is not None:
        out["looks"] = _looks(looks, max_detections)
    mixed = _mixed(scenario)
    if mixed is not None:
        out["mixed"] = mixed
    return out


def _mixed(scenario: dict[str, Any]) -> dict[str, Any] | None:
    """:func:`replay_data`'s ``mixed``: the threat's ``lethal_range_m`` (m, None: not
    given) about the true emitter ``threat_emitter`` (its id, None: none) and the names of
    the platform ``kinds`` (:data:`PLATFORM_KINDS`); None for a scenario without a
    ``mixed`` section.
    """
    m = scenario.get("mixed")
    if not isinstance(m, dict):
        return None
    lethal, threat = m.get("lethal_range_m"), m.get("threat_emitter")
    return {"lethal_range_m": None if lethal is None else float(lethal),
            "threat_emitter": None if threat is None else int(threat),
            "kinds": list(PLATFORM_KINDS)}


def _platforms(p: dict[str, Any], max_steps: int) -> list[dict[str, Any]]:
    """:func:`replay_data`'s ``platforms``: per platform of ``platforms.parquet`` (by id)
    its ``id``, ``kind`` (0 optical UAV, 1 jammer UAV, 2 manned aircraft) and its rows at
    its own group ticks: ``t`` (s, increasing; the page shows the latest row at or before
    its time), ``x``, ``y`` (m), ``heading`` (rad, from +x counter-clockwise), ``speed``
    (m/s), ``in_zone``; a jammer UAV's also ``jamming`` (the jammers radiate), the manned
    aircraft's also ``phase`` (0 hold, 1 ingress, 2 egress), ``js_db`` (J/S, dB; None: no
    jamming power, -inf), ``hazard`` (1/s), ``exposure`` and ``threat_range`` (m, None: no
    track).  Each platform's ticks are thinned to ``max_steps`` (:func:`sample_grid`), and
    a large mixed team to :func:`default_steps` of its size.
    """
    ids = np.asarray(p["platform"]).astype(np.int64)
    kinds = np.asarray(p["kind"]).astype(np.int64)
    t_all = np.asarray(p["t"], float)
    unique = np.unique(ids)
    steps = min(max_steps, default_steps(len(unique)))
    out = []
    for pid in unique.tolist():
        rows = np.flatnonzero(ids == pid)
        order = np.argsort(t_all[rows], kind="stable")
        rows = rows[order]
        t = t_all[rows]
        last = np.append(t[1:] != t[:-1], True)  # one row per tick: the last
        rows, t = rows[last], t[last]
        keep = sample_grid(t, steps)
        rows, t = rows[keep], t[keep]

        def col(name: str, rows: NDArray[np.intp] = rows) -> FloatArray:
            return np.asarray(p[name], float)[rows]

        def flag(name: str, rows: NDArray[np.intp] = rows) -> list[bool]:
            return [bool(v) for v in np.asarray(p[name])[rows].tolist()]

        kind = int(kinds[rows[0]])
        entry: dict[str, Any] = {
            "id": int(pid), "kind": kind, "t": _rounded(t, 3),
            "x": _rounded(col("x"), 1), "y": _rounded(col("y"), 1),
            "heading": _rounded(col("heading"), 3), "speed": _rounded(col("speed"), 2),
            "in_zone": flag("in_zone")}
        if kind == 1:
            entry["jamming"] = flag("jamming")
        if kind == 2:
            js = col("js_db")
            entry.update({
                "phase": [int(v) for v in np.asarray(p["phase"])[rows].tolist()],
                "js_db": _significant(np.where(np.isfinite(js), js, np.nan), 4),
                "hazard": _significant(col("hazard"), 4),
                "exposure": _significant(col("exposure"), 4),
                "threat_range": _rounded(col("threat_range"), 1)})
        out.append(entry)
    return out


def _looks(lk: dict[str, Any], max_n: int) -> dict[str, Any]:
    """:func:`replay_data`'s ``looks``, the optical bearings and the radar fixes of
    ``looks.parquet``: ``t`` (s, increasing), ``platform``, ``kind`` (0 optical bearing,
    2 radar fix), the sensor's ``x``, ``y`` (m), the measured ``bearing`` (rad, from +x
    counter-clockwise) and ``range`` (m, None: a bearing), thinned evenly to ``max_n``
    (``total``: how many there were).
    """
    t = np.asarray(lk["t"], float)
    n = len(t)
    order = np.argsort(t, kind="stable")  # the page bisects on t
    keep = order[np.arange(n) if n <= max_n
                 else np.unique(np.linspace(0, n - 1, max_n).round().astype(np.intp))]
    return {"t": _rounded(t[keep], 3),
            "platform": np.asarray(lk["platform"])[keep].astype(int).tolist(),
            "kind": np.asarray(lk["kind"])[keep].astype(int).tolist(),
            "x": _rounded(np.asarray(lk["sensor_x"], float)[keep], 1),
            "y": _rounded(np.asarray(lk["sensor_y"], float)[keep], 1),
            "bearing": _rounded(np.asarray(lk["bearing"], float)[keep], 5),
            "range": _rounded(np.asarray(lk["range"], float)[keep], 1),
            "total": int(n)}


def _detections(path: Path, max_n: int) -> dict[str, Any]:
    """:func:`replay_data`'s ``detections``, the bearing rays: ``t`` (s), ``uav``,
    ``emitter`` (-1: a false alarm), the detecting UAV's true ``x``, ``y`` (m) and the
    measured ``bearing`` (rad, from +x counter-clockwise) of every detection, thinned evenly
    to ``max_n`` (``total``: how many there were).
    """
    d = _read_optional(path)
    if d is None or not len(d["t"]):
        return {"t": [], "uav": [], "emitter": [], "x": [], "y": [], "bearing": [],
                "total": 0}
    n = len(d["t"])
    order = np.argsort(np.asarray(d["t"], float), kind="stable")  # the page bisects on t
    keep = order[np.arange(n) if n <= max_n
                 else np.unique(np.linspace(0, n - 1, max_n).round().astype(np.intp))]
    return {"t": _rounded(np.asarray(d["t"], float)[keep], 3),
            "uav": np.asarray(d["uav"])[keep].astype(int).tolist(),
            "emitter": np.asarray(d["emitter"])[keep].astype(int).tolist(),
            "x": _rounded(np.asarray(d["uav_x"], float)[keep], 1),
            "y": _rounded(np.asarray(d["uav_y"], float)[keep], 1),
            "bearing": _rounded(np.asarray(d["bearing"], float)[keep], 5),
            "total": int(n)}


def _plans(p: dict[str, Any] | None) -> list[dict[str, Any]]:
    """:func:`replay_data`'s ``plans``: per planner step its time ``t`` (s) and, per UAV
    id, the planned ``path`` [[x, y], ...] (m, None: no path) and ``target`` (emitter or
    track id, None: unassigned), from ``plans.parquet`` (none in an older run directory).
    """
    if p is None:
        return []
    steps: dict[int, dict[str, Any]] = {}
    for k, n in enumerate(np.asarray(p["plan"]).tolist()):
        step = steps.setdefault(int(n), {"t": round(float(p["t"][k]), 3), "uavs": {}})
        xs, ys = p["path_x"][k], p["path_y"][k]
        target = p["target"][k]
        path = None if xs is None else [[round(float(x), 1), round(float(y), 1)]
                                        for x, y in zip(xs, ys, strict=True)]
        step["uavs"][str(int(p["uav"][k]))] = {
            "path": path,
            "target": None if target is None or np.isnan(float(target)) else int(target)}
    return [steps[n] for n in sorted(steps)]


def _commands(c: dict[str, Any], uavs: list[dict[str, Any]], max_steps: int) -> None:
    """Each UAV's commands at its own controller ticks (``commands.parquet``), thinned to
    ``max_steps`` ticks (:func:`sample_grid`), added to its :func:`replay_data` entry as
    ``command``: the tick times ``t`` (s, increasing; the page shows the latest at or
    before its time), ``heading`` (rad), ``speed`` (m/s), ``accel`` (m/s^2, None:
    idealized), ``choice``, ``status`` (indices into ``meta.statuses``), ``idle`` and the
    cost terms ``cost``, ``C_E``, ``C_d``, ``C_v``, ``C_R`` (4 significant digits; None:
    not known).
    """
    codes = {name: k for k, name in enumerate(STATUSES)}
    status = np.array([codes[str(v)] for v in c["status"]], dtype=np.int64)
    uav_col = np.asarray(c["uav"])
    for u in uavs:
        rows = np.flatnonzero(uav_col == u["id"])
        t = np.asarray(c["t"], float)[rows]
        order = np.argsort(t, kind="stable")
        rows, t = rows[order], t[order]
        # the last command of each tick time (a tick at a detection and at the grid: one)
        last = np.append(t[1:] != t[:-1], True) if len(t) else np.zeros(0, bool)
        rows, t = rows[last], t[last]
        if len(t):
            keep = sample_grid(t, max_steps)
            rows, t = rows[keep], t[keep]

        def col(name: str, rows: NDArray[np.intp] = rows) -> FloatArray:
            return np.asarray(c[name], float)[rows]

        u["command"] = {
            "t": _rounded(t, 3), "heading": _rounded(col("heading"), 4),
            "speed": _rounded(col("speed"), 2), "accel": _rounded(col("accel"), 4),
            "choice": [int(v) for v in np.asarray(c["choice"])[rows].tolist()],
            "status": status[rows].tolist(),
            "idle": [bool(v) for v in np.asarray(c["idle"])[rows].tolist()],
            **{name: _significant(col(name), 4) for name in ("cost", "C_E", "C_d", "C_v",
                                                             "C_R")},
        }

def _uavs_on_grid(u: dict[str, np.ndarray], grid: FloatArray) -> list[dict[str, Any]]:
    """:func:`replay_data`'s ``uavs``: each UAV's position, heading and assignment on the
    grid, from the ``uavs`` table ``u``.
    """
    uavs = []
    for uid in np.unique(u["uav"]).tolist():
        sel = u["uav"] == uid
        cols = {c: u[c][sel] for c in ("x", "y", "heading", "assigned_emitter")}
        g = _on_grid(np.asarray(u["t"][sel], float), cols, grid, tuple(cols))
        uavs.append({
            "id": int(uid), "x": _rounded(g["x"], 1), "y": _rounded(g["y"], 1),
            "heading": _rounded(g["heading"], 3),
            "assigned": [None if np.isnan(a) or a < 0 else int(a)
                         for a in g["assigned_emitter"].tolist()],
        })
    return uavs


def _emitters_on_grid(e: dict[str, np.ndarray], k: dict[str, np.ndarray],
                      summary: dict[str, Any], grid: FloatArray, interval: float,
                      max_steps: int) -> list[dict[str, Any]]:
    """:func:`replay_data`'s ``emitters``: each emitter's truth and track estimate on the
    grid and its error curve, from the ``emitters`` and ``tracks`` tables ``e``, ``k``.
    """
    per_emitter = {int(s["id"]): s for s in summary.get("emitters") or []
                   if isinstance(s, dict) and "id" in s}
    sample = ~np.asarray(k["update"], bool) if "update" in k else np.ones(len(k["t"]), bool)
    est_names = ("x", "y", "pxx", "pxy", "pyy")
    emitters = []
    for eid in np.unique(e["emitter"]).tolist():
        sel = e["emitter"] == eid
        te = np.asarray(e["t"][sel], float)
        truth = _on_grid(te, {c: e[c][sel] for c in ("x", "y")}, grid, ("x", "y"))
        mine = k["emitter"] == eid
        est = _on_grid(np.asarray(k["t"][mine], float), {c: k[c][mine] for c in est_names},
                       grid, est_names, max_age=1.5 * interval)
        emitters.append({
            "id": int(eid), "x": _rounded(truth["x"], 1), "y": _rounded(truth["y"], 1),
            "est": {"x": _rounded(est["x"], 1), "y": _rounded(est["y"], 1),
                    **{c: _significant(est[c], 6) for c in ("pxx", "pxy", "pyy")}},
            **_error_curve(te, e, sel, k, sample & mine, max_steps),
            "time_to_localize_s": per_emitter.get(int(eid), {}).get("time_to_localize_s"),
        })
    return emitters


def _asset(name: str) -> str:
    return resources.files("hmpc").joinpath("viewer", name).read_text(encoding="utf-8")


def replay_html(data: dict[str, Any]) -> str:
    """The replay page of ``data`` (:func:`replay_data`): one HTML document, with its
    script, styles and data inline; it loads nothing from the network.
    """
    script, style = _asset("replay.js"), _asset("replay.css")
    if "</script" in script.lower() or "</style" in style.lower():
        raise ValueError("hmpc/viewer assets must not close their own element")
    # "</" never appears inside the data element, so no string in the data can end it.
    payload = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    meta = data.get("meta", {})
    title = f"hmpc replay: {meta.get('scenario') or 'run'}"
    return (_asset("replay.html")
            .replace("{{title}}", html.escape(title))
            .replace("/*{{style}}*/", style)
            .replace("/*{{data}}*/", payload)
            .replace("/*{{script}}*/", script))


def write_replay(folder: str | Path, out: str | Path | None = None,
                 max_steps: int | None = None) -> Path:
    """Write the replay page of the run directory ``folder`` to ``out`` (default
    ``folder/replay.html``), atomically (a temporary file beside it, renamed); returns
    ``out``.  ``max_steps`` as for :func:`replay_data`.
    """
    folder = Path(folder)
    page = replay_html(replay_data(folder, max_steps))
    path = Path(out) if out is not None else folder / "replay.html"
    if path.is_dir():
        raise OutputDirError(f"--out: {path} is a directory")
    tmp = path.parent / f".{path.name}.{os.getpid()}-{secrets.token_hex(4)}.tmp"
    try:
        tmp.write_text(page, encoding="utf-8")
        tmp.replace(path)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        raise OutputDirError(f"--out: cannot write {path} ({err})") from None
    return path
