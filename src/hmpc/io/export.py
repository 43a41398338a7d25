"""A run directory in other formats: GeoJSON (RFC 7946), CZML (Cesium), CSV.

The CSV files are the Parquet tables with the unit in every header (``bearing_rad``;
:mod:`hmpc.io.columns`) and, for a run with an origin, ``lat_deg``/``lon_deg`` beside every
local position and ``course_deg`` (from true north, clockwise) beside the heading.

The geodetic formats place the run's local plane (x east, y north, m) on the WGS84 ellipsoid
at an origin (the scenario's, or one given) with :func:`hmpc.core.geodesy.to_geodetic`; heights
are 0 (on the ellipsoid).  Circles and 95 % error ellipses become polygons of
:data:`RING_VERTICES` vertices; every outer ring is closed and counter-clockwise (RFC 7946's
right-hand rule; east/north keep their orientation in lon/lat).  Zones and ellipses that
cross the antimeridian are not split.
"""

from __future__ import annotations

import datetime as dt
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hmpc.core.arrays import FloatArray
from hmpc.core.checks import parse_utc
from hmpc.core.geodesy import to_geodetic
from hmpc.core.linalg import eigh2, eigvalsh2, matmul
from hmpc.io.columns import OPTIONAL_TABLES, annotate, header

#: (lat_deg, lon_deg, alt_m) of the tangent point.
Origin = tuple[float, float, float]

TABLES = ("uavs", "emitters", "tracks", "detections")
#: Vertices of a circle's or an ellipse's polygon (before the closing repeat).
RING_VERTICES = 72
#: Chi-square quantile of 95 % with 2 degrees of freedom, -2 ln 0.05 (about 5.991).
CHI2_95_2DOF = -2.0 * math.log(0.05)
#: Decimals of a GeoJSON coordinate, deg: 1e-6 deg, about 0.1 m (RFC 7946, section 11.2).
GEOJSON_DECIMALS = 6
#: The placeholder CZML epoch (time 0 of the run) where neither ``--epoch`` nor the
#: scenario's ``epoch`` gives one; the document then says so.
DEFAULT_EPOCH = "2026-01-01T00:00:00Z"


class RunDirError(ValueError):
    """A directory that is not a readable run directory; the message says why."""


@dataclass(frozen=True)
class RunData:
    """A run directory's contents.

    Attributes
    ----------
    path : Path
    scenario : dict
        scenario.json (local positions in m; ``origin`` when geodetic).
    summary : dict
        summary.json.
    tables : dict of pyarrow.Table
        ``uavs``, ``emitters``, ``tracks``, ``detections``, and ``commands`` where the run
        recorded it.
    """

    path: Path
    scenario: dict[str, Any]
    summary: dict[str, Any]
    tables: dict[str, Any]

    def origin(self) -> Origin | None:
        """The scenario's origin, or None for a run in local metres only."""
        o = self.scenario.get("origin")
        if not o:
            return None
        return float(o["lat_deg"]), float(o["lon_deg"]), float(o.get("alt_m", 0.0))

    def columns(self, table: str, *names: str) -> list[FloatArray]:
        """Columns of a table as float arrays (nulls NaN)."""
        tab = self.tables[table]
        return [np.asarray(tab.column(n).to_numpy(zero_copy_only=False), float) for n in names]


def _bearing_lines(run: RunData, origin: Origin) -> list[dict[str, Any]]:
    """:func:`to_geojson`'s ``bearing-line`` features, in detection order."""
    t, uav, em, ux, uy, b = run.columns("detections", "t", "uav", "emitter", "uav_x", "uav_y",
                                        "bearing")
    length = float((run.scenario.get("sensor") or {}).get("detection_range_m") or 40_000.0)
    start = lon_lat(ux, uy, origin)
    end = lon_lat(ux + length * np.cos(b), uy + length * np.sin(b), origin)
    out = []
    for k in range(len(t)):
        coords = _positions(np.stack([start[k], end[k]]))
        out.append({"type": "Feature", "geometry": {"type": "LineString", "coordinates": coords},
                    "properties": {"kind": "bearing-line", "uav": int(uav[k]),
                                   "emitter": int(em[k]), "t_s": float(t[k]),
                                   "bearing_rad": float(b[k]), "length_m": length}})
    return out


def read_run_dir(path: str | Path) -> RunData:
    """Read a run directory written by ``hmpc run`` (or ``RunResult.write``) as its raw
    files, for the exports (:func:`hmpc.load_run` reads it back into a ``RunResult``).

    Raises
    ------
    RunDirError
        Missing directory, or a file of the run missing or unreadable.
    """
    import pyarrow.parquet as pq

    d = Path(path)
    if not d.is_dir():
        raise RunDirError(f"{d}: no such directory")
    missing = [n for n in ("scenario.json", "summary.json", *(f"{t}.parquet" for t in TABLES))
               if not (d / n).is_file()]
    if missing:
        raise RunDirError(f"{d}: not a run directory written by hmpc run (no "
                          f"{', '.join(missing)})")
    try:
        scenario = json.loads((d / "scenario.json").read_text(encoding="utf-8"))
        summary = json.loads((d / "summary.json").read_text(encoding="utf-8"))
        tables = {t: pq.read_table(d / f"{t}.parquet") for t in TABLES}
        for t in OPTIONAL_TABLES:  # commands.parquet, where the run recorded it
            if (d / f"{t}.parquet").is_file():
                tables[t] = pq.read_table(d / f"{t}.parquet")
    except (OSError, ValueError) as err:  # JSONDecodeError and pyarrow's errors included
        raise RunDirError(f"{d}: cannot read the run ({err})") from None
    if not isinstance(scenario, dict) or not isinstance(summary, dict):
        raise RunDirError(f"{d}: scenario.json and summary.json must be objects")
    return RunData(d, scenario, summary, tables)


def circle_ring(cx: float, cy: float, radius: float, n: int = RING_VERTICES) -> FloatArray:
    """A circle as a closed counter-clockwise ring, (n + 1, 2), m."""
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    ring = np.column_stack([cx + radius * np.cos(a), cy + radius * np.sin(a)])
    return np.vstack([ring, ring[:1]])


def ellipse_ring(cx: float, cy: float, pxx: float, pxy: float, pyy: float,
                 k2: float = CHI2_95_2DOF, n: int = RING_VERTICES) -> FloatArray:
    """The ellipse {p : (p - c)^T P^-1 (p - c) = k2} as a closed counter-clockwise ring.

    Parameters
    ----------
    cx, cy : float, m
        Centre.
    pxx, pxy, pyy : float, m^2
        Position covariance P.
    k2 : float
        Squared Mahalanobis radius (default: the 95 % quantile of 2 dof); semi-axes are
        sqrt(k2 * eigenvalues of P).
    n : int
        Vertices before the closing repeat.

    Returns
    -------
    ndarray, (n + 1, 2), m
    """
    lam, vec = eigh2(np.array([[pxx, pxy], [pxy, pyy]], float))
    axes = np.sqrt(k2 * np.clip(lam, 0.0, None))
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    ring = matmul(vec, np.vstack([axes[0] * np.cos(a), axes[1] * np.sin(a)])).T + [cx, cy]
    return ccw_closed(ring)  # the eigenvectors may form a reflection, which turns it clockwise


def ccw_closed(vertices: ArrayLike) -> FloatArray:
    """A polygon's vertices as a closed counter-clockwise ring, m."""
    v = np.asarray(vertices, float)
    if len(v) > 1 and np.array_equal(v[0], v[-1]):
        v = v[:-1]
    x, y = v[:, 0], v[:, 1]
    if np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) < 0:
        v = v[::-1]
    return np.vstack([v, v[:1]])


def lon_lat(x: ArrayLike, y: ArrayLike, origin: Origin) -> FloatArray:
    """Local points as (n, 2) [lon, lat], deg, at height 0."""
    lat, lon = to_geodetic(np.atleast_1d(np.asarray(x, float)),
                           np.atleast_1d(np.asarray(y, float)), *origin)
    return np.column_stack([lon, lat])


def _positions(a: FloatArray) -> list[list[float]]:
    """[lon, lat] pairs rounded to :data:`GEOJSON_DECIMALS`."""
    r = np.round(np.asarray(a, float), GEOJSON_DECIMALS)
    return [[float(lo), float(la)] for lo, la in r]


def _polygon(ring: FloatArray, origin: Origin) -> dict[str, Any]:
    """A GeoJSON Polygon of a closed local ring."""
    return {"type": "Polygon",
            "coordinates": [_positions(lon_lat(ring[:, 0], ring[:, 1], origin))]}


def zone_shapes(scenario: dict[str, Any]) -> list[tuple[str, Any]]:
    """(zone name, shapely (Multi)Polygon) of every zone: the union of its circles (as
    :data:`RING_VERTICES`-gons, :func:`circle_ring`) and polygons, in local metres.
    """
    from shapely.geometry import Polygon
    from shapely.ops import unary_union

    out = []
    for z in scenario.get("no_fly_zones", []):
        parts = [Polygon(circle_ring(c["x"], c["y"], c["radius"])) for c in z.get("circles", [])]
        parts += [Polygon(p) for p in z.get("polygons", [])]
        if parts:
            out.append((z["name"], unary_union(parts)))
    return out


def zone_parts(shape: Any) -> list[list[FloatArray]]:
    """The polygons of a shapely Polygon or MultiPolygon (local m), each as its closed rings:
    the exterior counter-clockwise first, then its holes clockwise (RFC 7946's right-hand
    rule; CZML takes the same).
    """
    out = []
    for poly in getattr(shape, "geoms", [shape]):
        rings = [ccw_closed(np.asarray(poly.exterior.coords))]
        rings += [ccw_closed(np.asarray(h.coords))[::-1] for h in poly.interiors]
        out.append(rings)
    return out


def _shape_geojson(shape: Any, origin: Origin) -> dict[str, Any]:
    """A shapely Polygon or MultiPolygon (local m) as GeoJSON in [lon, lat]
    (:func:`zone_parts`' orientation).
    """
    polys = [[_positions(lon_lat(r[:, 0], r[:, 1], origin)) for r in rings]
             for rings in zone_parts(shape)]
    if len(polys) == 1:
        return {"type": "Polygon", "coordinates": polys[0]}
    return {"type": "MultiPolygon", "coordinates": polys}


def _by_id(ids: FloatArray) -> list[tuple[int, NDArray[np.intp]]]:
    """(id, row indexes in order) for each id."""
    return [(int(i), np.flatnonzero(ids == i)) for i in np.unique(ids)]


def final_estimates(run: RunData) -> list[dict[str, float]]:
    """Each emitter's last track row: ``emitter, t, x, y, pxx, pxy, pyy``."""
    names = ("emitter", "t", "x", "y", "pxx", "pxy", "pyy")
    cols = dict(zip(names, run.columns("tracks", *names), strict=True))
    out = []
    for e, rows in _by_id(cols["emitter"]):
        k = rows[np.argmax(cols["t"][rows])]
        out.append({n: float(cols[n][k]) for n in names} | {"emitter": e})
    return out


def to_geojson(run: RunData, origin: Origin, bearing_lines: bool = False) -> dict[str, Any]:
    """A GeoJSON FeatureCollection of the run (RFC 7946: [lon, lat], WGS84).

    Features, ``properties.kind``: ``uav-track`` (LineString; ``uav``, ``times_s``),
    ``zone`` (one Polygon or MultiPolygon per zone, the union of its circles and polygons;
    ``name``, ``parts``), ``emitter-truth`` (Point, final true position; ``emitter``,
    ``t_s``), ``estimate-track`` (LineString of every recorded estimate of an emitter, time
    stamped: ``emitter``, ``times_s`` and ``pxx_m2``, ``pxy_m2``, ``pyy_m2`` per position),
    ``emitter-estimate`` (Point, final estimate; ``emitter``, ``t_s``, ``pxx_m2``,
    ``pxy_m2``, ``pyy_m2``, ``final_error_m``) and ``error-ellipse-95`` (Polygon, its 95 %
    ellipse; ``emitter``, ``t_s``, ``semi_axes_m``); with ``bearing_lines`` also
    ``bearing-line`` (LineString of each detection's line of bearing, from the detecting
    UAV's true position along the measured bearing to the sensor's detection range;
    ``uav``, ``emitter`` (-1: a false alarm), ``t_s``, ``bearing_rad``, ``length_m``).
    Coordinates are rounded to
    :data:`GEOJSON_DECIMALS` decimals of a degree (about 0.1 m).  The foreign member
    ``hmpc`` gives the scenario name and the origin.
    """
    feats: list[dict[str, Any]] = []

    def feature(geometry: dict[str, Any], **props: Any) -> None:
        feats.append({"type": "Feature", "properties": props, "geometry": geometry})

    t, uav, x, y = run.columns("uavs", "t", "uav", "x", "y")
    for u, rows in _by_id(uav):
        rows = rows[np.argsort(t[rows], kind="stable")]
        coords = _positions(lon_lat(x[rows], y[rows], origin))
        if len(coords) == 1:
            coords = coords * 2  # a LineString needs two positions
        feature({"type": "LineString", "coordinates": coords}, kind="uav-track", uav=u,
                times_s=[float(v) for v in t[rows]])
    n_parts = {z["name"]: len(z.get("circles", [])) + len(z.get("polygons", []))
               for z in run.scenario.get("no_fly_zones", [])}
    for name, shape in zone_shapes(run.scenario):
        feature(_shape_geojson(shape, origin), kind="zone", name=name, parts=n_parts[name])
    te, em, ex, ey = run.columns("emitters", "t", "emitter", "x", "y")
    for e, rows in _by_id(em):
        k = rows[np.argmax(te[rows])]
        feature({"type": "Point", "coordinates": _positions(lon_lat(ex[k], ey[k], origin))[0]},
                kind="emitter-truth", emitter=e, t_s=float(te[k]))
    names = ("emitter", "t", "x", "y", "pxx", "pxy", "pyy")
    trk = dict(zip(names, run.columns("tracks", *names), strict=True))
    for e, rows in _by_id(trk["emitter"]):
        rows = rows[np.argsort(trk["t"][rows], kind="stable")]
        coords = _positions(lon_lat(trk["x"][rows], trk["y"][rows], origin))
        feature({"type": "LineString", "coordinates": coords * (2 if len(coords) == 1 else 1)},
                kind="estimate-track", emitter=e, times_s=[float(v) for v in trk["t"][rows]],
                **{f"{k}_m2": [float(v) for v in trk[k][rows]] for k in ("pxx", "pxy", "pyy")})
    errors = {int(s["id"]): s.get("final_error_m") for s in run.summary.get("emitters", [])
              if isinstance(s, dict) and "id" in s}
    for est in final_estimates(run):
        e = int(est["emitter"])
        feature({"type": "Point",
                 "coordinates": _positions(lon_lat(est["x"], est["y"], origin))[0]},
                kind="emitter-estimate", emitter=e, t_s=est["t"], pxx_m2=est["pxx"],
                pxy_m2=est["pxy"], pyy_m2=est["pyy"], final_error_m=errors.get(e))
        ring = ellipse_ring(est["x"], est["y"], est["pxx"], est["pxy"], est["pyy"])
        lam = eigvalsh2(np.array([[est["pxx"], est["pxy"]], [est["pxy"], est["pyy"]]]))
        feature(_polygon(ring, origin),
                kind="error-ellipse-95", emitter=e, t_s=est["t"],
                semi_axes_m=[float(v) for v in np.sqrt(CHI2_95_2DOF * np.clip(lam, 0, None))
                             ][::-1])
    if bearing_lines:
        for line in _bearing_lines(run, origin):
            feats.append(line)
    return {"type": "FeatureCollection",
            "hmpc": {"scenario": run.scenario.get("name"),
                     "origin": {"lat_deg": origin[0], "lon_deg": origin[1],
                                "alt_m": origin[2]}},
            "features": feats}


def parse_epoch(text: str) -> dt.datetime:
    """An ISO 8601 time (``2026-01-01T00:00:00Z``) as an aware UTC datetime, UTC where it
    gives no zone (:func:`hmpc.core.checks.parse_utc`).

    Raises
    ------
    ValueError
        Not an ISO 8601 time.
    """
    return parse_utc(text, "--epoch", example=DEFAULT_EPOCH)


def _iso(t: dt.datetime) -> str:
    return t.strftime("%Y-%m-%dT%H:%M:%S") + (f".{t.microsecond:06d}" if t.microsecond
                                               else "") + "Z"


def _sampled(t: FloatArray, x: FloatArray, y: FloatArray, origin: Origin,
             height: float = 0.0) -> list[float]:
    """CZML cartographicDegrees [t, lon, lat, h, ...] at ``height`` m, one sample per time
    (the last).
    """
    order = np.argsort(t, kind="stable")
    t, x, y = t[order], x[order], y[order]
    keep = np.append(np.diff(t) > 0, True)
    ll = lon_lat(x[keep], y[keep], origin)
    out: list[float] = []
    for tk, (lo, la) in zip(t[keep], ll, strict=True):
        out += [float(tk), float(lo), float(la), float(height)]
    return out


def _ring_degrees(ring: FloatArray, origin: Origin) -> list[float]:
    out: list[float] = []
    for lo, la in lon_lat(ring[:-1, 0], ring[:-1, 1], origin):
        out += [float(lo), float(la), 0.0]
    return out


#: One colour per UAV, in turn (matplotlib's tab10 without the red of the truth and the
#: orange of the estimates), RGBA.
_UAV_PALETTE = [[31, 119, 180, 255], [44, 160, 44, 255], [148, 103, 189, 255],
                [140, 86, 75, 255], [227, 119, 194, 255], [127, 127, 127, 255],
                [188, 189, 34, 255], [23, 190, 207, 255]]
_TRUTH_RGBA = [200, 0, 0, 255]
_ESTIMATE_RGBA = [255, 140, 0, 255]
_ZONE_RGBA = [255, 0, 0, 70]
_ELLIPSE_RGBA = [255, 140, 0, 60]
#: A UAV's CZML height when its scenario gives no ``altitude_m``, m.
DEFAULT_ALTITUDE_M = 1000.0
#: Interval between two drawn error ellipses of an estimate, s.
ELLIPSE_INTERVAL_S = 30.0


def uav_altitudes(scenario: dict[str, Any]) -> dict[int, float]:
    """Each UAV's CZML height (``uavs[].altitude_m``, else :data:`DEFAULT_ALTITUDE_M`), m."""
    return {int(u["id"]): float(u.get("altitude_m") or DEFAULT_ALTITUDE_M)
            for u in scenario.get("uavs", [])}


def to_czml(run: RunData, origin: Origin, epoch: dt.datetime,
            epoch_note: str | None = None) -> list[dict[str, Any]]:
    """The run as a CZML document (a list of packets) for Cesium.

    The ``document`` packet comes first (its clock spans the run from ``epoch``;
    ``epoch_note``, where the epoch is a placeholder, becomes its description), then one
    packet per UAV (``uav-ID``: time-tagged ``position.cartographicDegrees`` [t, lon, lat,
    h] with t in s from ``epoch`` and h its ``altitude_m``, 1000 m by default; orientation
    along its velocity; a point and a trailing path in a colour of its own), per emitter
    its truth (``emitter-ID-truth``) and its estimate (``emitter-ID-estimate``, from its
    first track row) with its 95 % error ellipse as a polygon that changes every
    :data:`ELLIPSE_INTERVAL_S` (``emitter-ID-ellipse-95``, one interval per drawn
    ellipse), and the zones (``zone-NAME-K``: each part of the zone's union, extruded to
    twice the highest UAV, holes kept).
    """
    end_s = float(run.summary.get("sim_time_s") or 0.0)
    for tab in ("uavs", "emitters"):
        (tt,) = run.columns(tab, "t")
        if len(tt):
            end_s = max(end_s, float(tt.max()))
    start, end = _iso(epoch), _iso(epoch + dt.timedelta(seconds=end_s))
    interval = f"{start}/{end}"
    doc: dict[str, Any] = {
        "id": "document", "name": str(run.scenario.get("name", "hmpc run")), "version": "1.0",
        "clock": {"interval": interval, "currentTime": start, "multiplier": 10,
                  "range": "LOOP_STOP", "step": "SYSTEM_CLOCK_MULTIPLIER"},
    }
    if epoch_note:
        doc["description"] = epoch_note
    packets: list[dict[str, Any]] = [doc]

    def at(t_s: float) -> str:
        return _iso(epoch + dt.timedelta(seconds=float(t_s)))

    def moving(pid: str, name: str, kind: str, t: FloatArray, x: FloatArray, y: FloatArray,
               rgba: list[int], height: float = 0.0, **props: Any) -> dict[str, Any]:
        packet = {
            "id": pid, "name": name, "availability": f"{at(t.min())}/{end}",
            "properties": {"kind": kind, **props},
            "position": {"epoch": start,
                         "cartographicDegrees": _sampled(t, x, y, origin, height)},
            "point": {"pixelSize": 8, "color": {"rgba": rgba}},
            "path": {"leadTime": 0, "trailTime": 300, "width": 2, "resolution": 1,
                     "material": {"solidColor": {"color": {"rgba": rgba}}}},
        }
        packets.append(packet)
        return packet

    heights = uav_altitudes(run.scenario)
    t, uav, x, y = run.columns("uavs", "t", "uav", "x", "y")
    for n, (u, rows) in enumerate(_by_id(uav)):
        h = heights.get(u, DEFAULT_ALTITUDE_M)
        p = moving(f"uav-{u}", f"UAV {u}", "uav-track", t[rows], x[rows], y[rows],
                   _UAV_PALETTE[n % len(_UAV_PALETTE)], h, uav=u, altitude_m=h)
        p["orientation"] = {"velocityReference": f"uav-{u}#position"}
    te, em, ex, ey = run.columns("emitters", "t", "emitter", "x", "y")
    names = ("t", "emitter", "x", "y", "pxx", "pxy", "pyy")
    tk, tem, tx, ty, pxx, pxy, pyy = run.columns("tracks", *names)
    for e, rows in _by_id(em):
        moving(f"emitter-{e}-truth", f"emitter {e} (truth)", "emitter-truth", te[rows],
               ex[rows], ey[rows], _TRUTH_RGBA, emitter=e)
        trk = np.flatnonzero(tem == e)
        if not len(trk):
            continue
        trk = trk[np.argsort(tk[trk], kind="stable")]
        moving(f"emitter-{e}-estimate", f"emitter {e} (estimate)", "emitter-estimate",
               tk[trk], tx[trk], ty[trk], _ESTIMATE_RGBA, emitter=e)
        # one ellipse per interval, drawn at its first estimate
        slot = np.floor((tk[trk] - tk[trk][0]) / ELLIPSE_INTERVAL_S)
        firsts = trk[np.concatenate([[True], np.diff(slot) > 0])]
        shapes = []
        for j, k in enumerate(firsts):
            stop = at(tk[firsts[j + 1]]) if j + 1 < len(firsts) else end
            ring = ellipse_ring(tx[k], ty[k], pxx[k], pxy[k], pyy[k])
            shapes.append({"interval": f"{at(tk[k])}/{stop}",
                           "cartographicDegrees": _ring_degrees(ring, origin)})
        packets.append({
            "id": f"emitter-{e}-ellipse-95", "name": f"emitter {e}: 95 % error ellipse",
            "availability": f"{at(tk[trk][0])}/{end}",
            "properties": {"kind": "error-ellipse-95", "emitter": e,
                           "interval_s": ELLIPSE_INTERVAL_S},
            "polygon": {"positions": shapes, "height": 0, "outline": True,
                        "material": {"solidColor": {"color": {"rgba": _ELLIPSE_RGBA}}}},
        })
    top = 2.0 * max(heights.values(), default=DEFAULT_ALTITUDE_M)
    for name, shape in zone_shapes(run.scenario):
        for k, (ext, *holes) in enumerate(zone_parts(shape)):
            polygon: dict[str, Any] = {
                "positions": {"cartographicDegrees": _ring_degrees(ext, origin)},
                "height": 0, "extrudedHeight": top, "outline": True,
                "material": {"solidColor": {"color": {"rgba": _ZONE_RGBA}}}}
            if holes:
                polygon["holes"] = {"cartographicDegrees": [_ring_degrees(h, origin)
                                                            for h in holes]}
            packets.append({
                "id": f"zone-{name.replace(' ', '-')}-{k}", "name": f"{name} ({k + 1})",
                "properties": {"kind": "zone", "name": name, "part": k},
                "polygon": polygon})
    return packets


def csv_table(run: RunData, name: str, origin: Origin | None = None) -> Any:
    """Table ``name`` of the run as its CSV holds it (a pyarrow Table): the Parquet columns
    and values, each header with its unit (:func:`hmpc.io.columns.header`: ``t_s``,
    ``bearing_rad``, ``vx_m_s``; ids and flags bare) and, with an ``origin`` (by default
    the scenario's), the latitude, longitude and course columns beside the local ones
    (:func:`hmpc.io.columns.annotate`; those of the Parquet file where it has them).
    """
    tab = run.tables[name]
    origin = origin if origin is not None else run.origin()
    if origin is not None:
        tab = annotate(name, tab, origin)
    return tab.rename_columns(header(name, tab.column_names))


def write_csv(run: RunData, folder: Path, origin: Origin | None = None) -> list[Path]:
    """The four tables, and ``commands`` where the run has it, as ``folder/NAME.csv``
    (:func:`csv_table`: a header with units, one row per Parquet row, nulls empty; with an
    origin, by default the scenario's, latitude and longitude beside every position and the
    course beside the heading), each written to a temporary name and renamed; returns the
    paths.
    """
    import pyarrow.csv as pcsv

    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for name in (*TABLES, *(t for t in OPTIONAL_TABLES if t in run.tables)):
        path = folder / f"{name}.csv"
        tmp = path.with_name(f".{path.name}.tmp")
        pcsv.write_csv(csv_table(run, name, origin), tmp)
        tmp.replace(path)
        out.append(path)
    return out
