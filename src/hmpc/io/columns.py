"""The names, units and meanings of the run tables' columns: the one list of them.

Every column of ``uavs``, ``emitters``, ``tracks`` and ``detections`` (the Parquet files of
a run directory, :meth:`hmpc.sim.result.RunResult.tables`, the CSV export) has one entry in
:data:`COLUMNS`: its name, its unit (``""`` for ids, flags, codes and dimensionless
numbers) and a line saying what it holds.  From it come

- the Arrow metadata of every table written (:func:`annotate`): each field's ``unit`` and
  ``description``, and the schema's ``hmpc.units`` (JSON: column -> unit) and
  ``hmpc.table``;
- the CSV headers, which carry the unit (:func:`labelled`: ``bearing_rad``, ``vx_m_s``;
  ids and flags bare);
- the table of docs/outputs.md (:func:`markdown`; a test checks they agree).

A geodetic run (a scenario with an ``origin``) adds, beside each local position pair, its
latitude and longitude (WGS84, :func:`hmpc.core.geodesy.to_geodetic`), and beside the
UAVs' heading their course from true north (:func:`hmpc.core.geodesy.course_at`):
:data:`LAT_LON` and :data:`COURSES` say which, :func:`annotate` computes them.  A column
the list lacks (a plug-in sensor kind's payload) is written without a unit.

Imports neither numpy nor pyarrow at module level (the command line's start-up).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    import pyarrow as pa

#: The four tables, in the order of the run directory.
TABLES = ("uavs", "emitters", "tracks", "detections")
#: The tables a run directory may also hold (``commands.parquet``: ``record_commands``;
#: ``platforms.parquet`` and ``looks.parquet``: a mixed team, ``[mixed]``).
OPTIONAL_TABLES = ("commands", "platforms", "looks")

#: Each unit's suffix in a CSV header (:func:`labelled`).
UNIT_SUFFIX = {"s": "s", "m": "m", "m/s": "m_s", "m^2": "m2", "rad": "rad", "deg": "deg",
               "dBm": "dbm", "m/s^2": "m_s2"}

#: Schema metadata keys.
UNITS_KEY = b"hmpc.units"
TABLE_KEY = b"hmpc.table"
ORIGIN_KEY = b"hmpc.origin"


@dataclass(frozen=True)
class Column:
    """One column of a run table.

    Attributes
    ----------
    name : str
        The column's name in Parquet and the API.
    unit : str
        Its unit: one of :data:`UNIT_SUFFIX`'s keys, or ``""`` (ids, flags, status codes,
        dimensionless numbers).
    description : str
        One line: what it holds.
    when : str
        ``""``: always written; else the condition of an optional column (a table of
        docs/outputs.md shows it).
    """

    name: str
    unit: str
    description: str
    when: str = ""


_GEO = "geodetic runs"
_MIX = "a mixed team ([mixed])"


def _lat_lon(prefix: str, of: str) -> tuple[Column, Column]:
    return (Column(f"{prefix}lat_deg", "deg", f"latitude (WGS84) of {of}", _GEO),
            Column(f"{prefix}lon_deg", "deg", f"longitude (WGS84) of {of}", _GEO))


#: Per table, every column it may have, in the order written.
COLUMNS: Mapping[str, tuple[Column, ...]] = {
    "uavs": (
        Column("t", "s", "sample time"),
        Column("uav", "", "UAV id (the scenario's)"),
        Column("x", "m", "position, east (local plane)"),
        Column("y", "m", "position, north (local plane)"),
        *_lat_lon("", "x, y"),
        Column("vx", "m/s", "velocity, east"),
        Column("vy", "m/s", "velocity, north"),
        Column("heading", "rad", "heading, from +x (east) counter-clockwise"),
        Column("course_deg", "deg", "course from true north, clockwise, in [0, 360)", _GEO),
        Column("assigned_emitter", "", "emitter id the UAV is assigned to (null: none)"),
        Column("in_zone", "", "the sample lies inside a no-fly zone"),
        Column("status", "", "safety status of the command in effect: ok, "
               "no_safe_continuation, inside_zone, stale or emergency_stop"),
        Column("speed", "m/s", "ground speed, the norm of (vx, vy) (0: stopped)"),
    ),
    "emitters": (
        Column("t", "s", "sample time"),
        Column("emitter", "", "emitter id (the scenario's)"),
        Column("x", "m", "true position, east"),
        Column("y", "m", "true position, north"),
        *_lat_lon("", "x, y"),
    ),
    "tracks": (
        Column("t", "s", "time of the estimate"),
        Column("emitter", "", "emitter id (tracker.association = \"gnn\": the track id)"),
        Column("x", "m", "estimated position, east"),
        Column("y", "m", "estimated position, north"),
        *_lat_lon("", "x, y"),
        Column("vx", "m/s", "estimated velocity, east"),
        Column("vy", "m/s", "estimated velocity, north"),
        Column("pxx", "m^2", "position covariance, x x"),
        Column("pxy", "m^2", "position covariance, x y"),
        Column("pyy", "m^2", "position covariance, y y"),
        Column("update", "", "true: right after an update; false: a prediction to a sample "
               "time"),
        Column("confirmed", "", "the track is confirmed", "tracker.association = \"gnn\""),
        Column("pcrlb_m", "m", "square root of the trace of the position PCRLB (NaN with "
               "GNN association)"),
        Column("nees", "", "position NEES, 2 degrees of freedom (NaN with GNN association)"),
    ),
    "detections": (
        Column("t", "s", "detection time"),
        Column("uav", "", "id of the detecting UAV"),
        Column("emitter", "", "id of the true source (-1: a false alarm)"),
        Column("bearing", "rad", "measured bearing, from +x (east) counter-clockwise"),
        Column("range", "m", "measured range (NaN: the sensor measures none)"),
        Column("zx", "m", "the detection as a position, east"),
        Column("zy", "m", "the detection as a position, north"),
        *_lat_lon("z_", "zx, zy"),
        Column("uav_x", "m", "the detecting UAV's true position, east"),
        Column("uav_y", "m", "the detecting UAV's true position, north"),
        *_lat_lon("uav_", "uav_x, uav_y"),
        Column("power_dbm", "dBm", "received power", "sensor.model = \"received-power\""),
        Column("arrival_time_s", "s", "the emission's time of arrival at the UAV (common "
               "time base)", "sensor.model = \"tdoa\""),
    ),
    "commands": (
        Column("t", "s", "controller tick (with [delays]: the command takes effect "
               "delays.command_s later)"),
        Column("uav", "", "UAV id (the scenario's)"),
        Column("heading", "rad", "commanded heading, from +x (east) counter-clockwise"),
        Column("speed", "m/s", "commanded speed (0: stopped)"),
        Column("accel", "m/s^2", "commanded transverse acceleration, positive: left (NaN: "
               "idealized UAV)"),
        Column("choice", "", "index of the chosen control option (-1: emergency stop)"),
        Column("status", "", "what the command itself says: ok, no_safe_continuation or "
               "emergency_stop (inside_zone is a state: uavs.parquet)"),
        Column("cost", "", "C of the chosen option, C_E + C_d + C_v + C_R (0 where idle)"),
        Column("C_E", "", "estimation cost, k_lambda lambda_max summed over the targets S"),
        Column("C_d", "", "path cost of the distance from the planner leg, k_d d^2"),
        Column("C_v", "", "path cost of the speed deficit along the leg, k_v v_diff^2"),
        Column("C_R", "", "range cost inside the minimum range (section 5.4; 0 when off)"),
        Column("idle", "", "the thesis's rule held (no leg, nothing in range): the UAV kept "
               "its heading, the terms are 0"),
    ),
    "platforms": (
        Column("t", "s", "a platform step (every platform is recorded at every group's "
               "tick)", _MIX),
        Column("platform", "", "platform id (mixed.platforms[].members[].id)", _MIX),
        Column("kind", "", "0 optical UAV, 1 jammer UAV, 2 manned aircraft", _MIX),
        Column("x", "m", "position at the tick, east", _MIX),
        Column("y", "m", "position at the tick, north", _MIX),
        Column("heading", "rad", "heading, from +x (east) counter-clockwise", _MIX),
        Column("speed", "m/s", "speed (0: stopped)", _MIX),
        Column("phase", "", "the aircraft's phase: 0 hold, 1 ingress, 2 egress", _MIX),
        Column("jamming", "", "the jammers radiate", _MIX),
        Column("js_db", "", "J/S at the true threat along the aircraft's line of sight, dB "
               "(-inf: no jammer radiates)", _MIX),
        Column("hazard", "", "the threat's detection hazard rate against the aircraft, 1/s", _MIX),
        Column("exposure", "", "the crew's accumulated exposure, the hazard's integral", _MIX),
        Column("threat_sigma_deg", "deg", "the threat radar's 1-sigma angle error on the "
               "aircraft, beamwidth / (1.6 sqrt(2 SINR))", _MIX),
        Column("in_zone", "", "the member is inside a no-fly zone (an intrusion)", _MIX),
        Column("threat_range", "m", "distance from the threat's estimate (NaN: no track)", _MIX),
    ),
    "looks": (
        Column("t", "s", "time of the optical bearing or the aircraft's radar fix", _MIX),
        Column("platform", "", "platform id", _MIX),
        Column("kind", "", "0 optical bearing, 2 aircraft radar fix", _MIX),
        Column("emitter", "", "the track's (and the true) emitter id", _MIX),
        Column("bearing", "rad", "measured bearing, from +x (east) counter-clockwise", _MIX),
        Column("range", "m", "measured range (NaN: a bearing)", _MIX),
        Column("sensor_x", "m", "the platform's position, east", _MIX),
        Column("sensor_y", "m", "the platform's position, north", _MIX),
    ),
}

#: Per table, the geodetic columns of its position pairs: (x, y, lat, lon).
LAT_LON: Mapping[str, tuple[tuple[str, str, str, str], ...]] = {
    "uavs": (("x", "y", "lat_deg", "lon_deg"),),
    "emitters": (("x", "y", "lat_deg", "lon_deg"),),
    "tracks": (("x", "y", "lat_deg", "lon_deg"),),
    "detections": (("zx", "zy", "z_lat_deg", "z_lon_deg"),
                   ("uav_x", "uav_y", "uav_lat_deg", "uav_lon_deg")),
}
#: Per table, its courses: (heading, x, y, course), the course flown at (x, y).
COURSES: Mapping[str, tuple[tuple[str, str, str, str], ...]] = {
    "uavs": (("heading", "x", "y", "course_deg"),),
}


class OriginLike(Protocol):
    """A scenario's origin (:class:`hmpc.config.world.Origin`, a frozen model: read-only)."""

    @property
    def lat_deg(self) -> float: ...  # noqa: D102
    @property
    def lon_deg(self) -> float: ...  # noqa: D102
    @property
    def alt_m(self) -> float: ...  # noqa: D102


#: (lat_deg, lon_deg, alt_m) of the tangent point, or an origin model.
AnyOrigin = tuple[float, float, float] | OriginLike


def column(table: str, name: str) -> Column:
    """The entry of column ``name`` of ``table``.

    Raises
    ------
    KeyError
        No such table, or the table has no such column.
    """
    for c in COLUMNS[table]:
        if c.name == name:
            return c
    raise KeyError(f"{table}.{name}: not a column of hmpc.io.columns.COLUMNS")


def units(table: str) -> dict[str, str]:
    """Column name -> unit of every column ``table`` may have."""
    return {c.name: c.unit for c in COLUMNS[table]}


def labelled(name: str, unit: str) -> str:
    """A column's name with its unit, as a CSV header: ``name_SUFFIX`` (:data:`UNIT_SUFFIX`),
    unless the name ends in it already (``pcrlb_m``, ``lat_deg``); ``name`` for no unit.
    """
    if not unit:
        return name
    suffix = UNIT_SUFFIX[unit]
    return name if name.endswith(f"_{suffix}") else f"{name}_{suffix}"


def header(table: str, names: list[str]) -> list[str]:
    """The CSV header of ``table``'s columns ``names`` (:func:`labelled`; a column without
    an entry keeps its name).
    """
    known = units(table)
    return [labelled(n, known[n]) if n in known else n for n in names]


def origin_tuple(origin: AnyOrigin) -> tuple[float, float, float]:
    """``(lat_deg, lon_deg, alt_m)`` of an origin given as a tuple or a model."""
    if isinstance(origin, tuple):
        return float(origin[0]), float(origin[1]), float(origin[2])
    return float(origin.lat_deg), float(origin.lon_deg), float(origin.alt_m)


def annotate(table: str, tab: pa.Table, origin: AnyOrigin | None = None) -> pa.Table:
    """``tab``, a table of :data:`TABLES`, with each column's unit and description in its
    field's metadata (``unit``, ``description``) and the schema metadata ``hmpc.table``,
    ``hmpc.units`` (JSON: column -> unit, of the columns that have an entry) and, with an
    ``origin``, ``hmpc.origin`` (JSON: ``lat_deg``, ``lon_deg``, ``alt_m``).

    With an ``origin`` (a geodetic run), the columns of :data:`LAT_LON` and
    :data:`COURSES` that ``tab`` lacks are computed from its local columns and inserted
    beside them (after the pair's y, after the heading); NaN positions give NaN.  The
    values of the columns given are untouched (the same buffers).
    """
    import pyarrow as pa

    if origin is not None:
        tab = _with_geodetic(table, tab, origin_tuple(origin))
    known = {c.name: c for c in COLUMNS[table]}
    fields = []
    for f in tab.schema:
        c = known.get(f.name)
        meta = dict(f.metadata or {})
        if c is not None:
            meta |= {b"unit": c.unit.encode(), b"description": c.description.encode()}
        fields.append(f.with_metadata(meta) if meta else f)
    meta = dict(tab.schema.metadata or {})
    meta[TABLE_KEY] = table.encode()
    meta[UNITS_KEY] = json.dumps({n: known[n].unit for n in tab.column_names
                                  if n in known}).encode()
    if origin is not None:
        lat, lon, alt = origin_tuple(origin)
        meta[ORIGIN_KEY] = json.dumps({"lat_deg": lat, "lon_deg": lon, "alt_m": alt}).encode()
    return pa.Table.from_arrays(tab.columns, schema=pa.schema(fields, metadata=meta))


def _with_geodetic(table: str, tab: pa.Table, origin: tuple[float, float, float]) -> pa.Table:
    """``tab`` with the geodetic columns it lacks, each inserted after its anchor."""
    import numpy as np
    import pyarrow as pa

    from hmpc.core.geodesy import course_at, to_geodetic

    def values(name: str) -> Any:
        return _floats(tab.column(name))

    new: dict[str, tuple[str, Any]] = {}  # name -> (anchor, values)
    have = set(tab.column_names)
    for x, y, lat, lon in LAT_LON.get(table, ()):
        if {x, y} <= have and not {lat, lon} & have:
            xs, ys = values(x), values(y)
            la, lo = np.full(len(xs), np.nan), np.full(len(xs), np.nan)
            ok = np.isfinite(xs) & np.isfinite(ys)
            if ok.any():
                la[ok], lo[ok] = to_geodetic(xs[ok], ys[ok], *origin)
            new[lat], new[lon] = (y, la), (lat, lo)
    for heading, x, y, course in COURSES.get(table, ()):
        if {heading, x, y} <= have and course not in have:
            h, xs, ys = values(heading), values(x), values(y)
            c = np.full(len(h), np.nan)
            ok = np.isfinite(h) & np.isfinite(xs) & np.isfinite(ys)
            if ok.any():
                c[ok] = course_at(h[ok], xs[ok], ys[ok], *origin)
            new[course] = (heading, c)
    for name, (anchor, v) in new.items():  # in insertion order: lat before lon
        data = pa.py_buffer(np.ascontiguousarray(v, dtype=np.float64))
        # from the buffer: pa.array would import pandas (issue 29)
        tab = tab.add_column(tab.column_names.index(anchor) + 1, name,
                             pa.Array.from_buffers(pa.float64(), len(v), [None, data]))
    return tab


def _floats(col: Any) -> Any:
    """An Arrow column as a float64 numpy array, nulls NaN, read from its buffers
    (``to_numpy`` imports pandas, issue 29).
    """
    import numpy as np
    import pyarrow as pa

    a = col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col
    if a.type != pa.float64():
        a = a.cast(pa.float64())
    n, off = len(a), a.offset
    validity, data = a.buffers()[:2]
    out = np.frombuffer(data, dtype=np.float64)[off:off + n] if n else np.zeros(0)
    if a.null_count:
        valid = np.unpackbits(np.frombuffer(validity, dtype=np.uint8),
                              bitorder="little")[off:off + n].astype(bool)
        out = np.where(valid, out, np.nan)
    return out


def markdown() -> str:
    """The table of docs/outputs.md: one row per column of every table (name, CSV header,
    unit, what it holds, when it is written).
    """
    rows = ["| table | column | CSV header | unit | what | written |",
            "|---|---|---|---|---|---|"]
    for table, cols in COLUMNS.items():
        for c in cols:
            unit = c.unit.replace("^2", "²") if c.unit else "–"
            rows.append(f"| {table} | `{c.name}` | `{labelled(c.name, c.unit)}` | {unit} | "
                        f"{c.description} | {c.when or 'always'} |")
    return "\n".join(rows) + "\n"
