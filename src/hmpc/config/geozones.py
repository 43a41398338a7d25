"""No-fly zones from GeoJSON files (RFC 7946), resolved onto a scenario's local plane.

Polygon and MultiPolygon features become polygons (their outer rings; a polygon with holes
is refused: a zone is a union of simple polygons, and filling a hole silently would change
where the UAVs may fly), Point features with a ``radius_m`` property (m) become circles.  A
zone is named by its features' ``name`` property; features sharing a name form one zone, a
feature without one is zone ``geojson-K`` (K its index in the file; ``geojson-J-K`` for the
J-th file of a list, from 0).  Coordinates are [lon, lat] (a third, height, is ignored).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hmpc.core.checks import unique_keys
from hmpc.core.geodesy import to_local

if TYPE_CHECKING:
    from hmpc.config.scenario import Scenario

#: The ``source`` of a zone read from GeoJSON starts with this.
SOURCE_PREFIX = "geojson:"


def read_zones(files: list[str], base_dir: Path, origin: tuple[float, float, float],
               field: str = "no_fly_zones_geojson") -> list[dict[str, Any]]:
    """The zones of the GeoJSON ``files`` as ``no_fly_zones`` entries, in local metres.

    Parameters
    ----------
    files : list of str
        Paths, relative to ``base_dir`` unless absolute.
    base_dir : Path
        The scenario file's directory.
    origin : (lat_deg, lon_deg, alt_m)
        The scenario's tangent point.
    field : str
        The scenario field, for messages.

    Returns
    -------
    list of dict
        ``{"name", "circles", "polygons", "source"}`` in the order of each zone's first
        feature; ``source`` is ``"geojson:FILE#K,L"`` (the file as given, the feature indexes).

    Raises
    ------
    ValueError
        Unreadable or missing file, invalid JSON, not a FeatureCollection or Feature, a
        feature of another geometry type, holes, a Point without a positive ``radius_m``,
        coordinates out of range; the message names the field, the file and the feature.
    """
    zones: dict[str, dict[str, Any]] = {}
    indexes: dict[str, list[str]] = {}
    for j, name in enumerate(files):
        where = f"{field}: {name}"
        features = _features(_load(Path(base_dir) / name, where), where)
        if not features:
            raise ValueError(f"{where}: no features")
        for k, feat in enumerate(features):
            fwhere = f"{where}: feature {k}"
            circles, polygons = _geometry(feat, origin, fwhere)
            props = feat.get("properties") or {}
            zname = props.get("name") if isinstance(props, dict) else None
            if zname is None:
                zname = f"geojson-{k}" if len(files) == 1 else f"geojson-{j}-{k}"
            elif not isinstance(zname, str) or not zname:
                raise ValueError(f"{fwhere}: property name must be a non-empty string")
            z = zones.setdefault(zname, {"name": zname, "circles": [], "polygons": []})
            z["circles"] += circles
            z["polygons"] += polygons
            indexes.setdefault(zname, []).append(f"{name}#{k}")
    for zname, z in zones.items():
        z["source"] = SOURCE_PREFIX + ",".join(indexes[zname])
    return list(zones.values())


def _load(path: Path, where: str) -> Any:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ValueError(f"{where}: no such file ({path})") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ValueError(f"{where}: cannot read file ({err})") from None
    try:
        return json.loads(text, object_pairs_hook=unique_keys)
    except ValueError as err:  # json.JSONDecodeError, or a key given twice
        raise ValueError(f"{where}: invalid JSON: {err}") from None
    except RecursionError:
        raise ValueError(f"{where}: invalid JSON: nesting too deep") from None


def _features(doc: Any, where: str) -> list[Any]:
    kind = doc.get("type") if isinstance(doc, dict) else None
    if kind == "FeatureCollection" and isinstance(doc.get("features"), list):
        return list(doc["features"])
    if kind == "Feature":
        return [doc]
    raise ValueError(f"{where}: not a GeoJSON FeatureCollection or Feature "
                     f"(type {kind!r})")


def _geometry(feat: Any, origin: tuple[float, float, float], where: str) -> tuple[
        list[dict[str, float]], list[list[list[float]]]]:
    """A feature's circles and polygons, local m."""
    if not isinstance(feat, dict) or feat.get("type") != "Feature":
        raise ValueError(f"{where}: not a GeoJSON Feature")
    geom = feat.get("geometry")
    gtype = geom.get("type") if isinstance(geom, dict) else None
    coords = geom.get("coordinates") if isinstance(geom, dict) else None
    if gtype == "Point":
        props = feat.get("properties") or {}
        r = props.get("radius_m") if isinstance(props, dict) else None
        if (isinstance(r, bool) or not isinstance(r, int | float) or not math.isfinite(r)
                or r <= 0):
            raise ValueError(f"{where}: a Point needs a positive radius_m property, m "
                             f"(got {r!r})")
        ((x, y),) = _local([coords], origin, where)
        return [{"x": x, "y": y, "radius": float(r)}], []
    if gtype == "Polygon":
        return [], [_outer_ring(coords, origin, where)]
    if gtype == "MultiPolygon":
        if not isinstance(coords, list) or not coords:
            raise ValueError(f"{where}: MultiPolygon coordinates must be a non-empty list")
        return [], [_outer_ring(p, origin, f"{where}: polygon {m}")
                    for m, p in enumerate(coords)]
    raise ValueError(f"{where}: geometry type {gtype!r} is not a zone (Polygon, MultiPolygon, "
                     "or Point with radius_m)")


def _outer_ring(rings: Any, origin: tuple[float, float, float],
                where: str) -> list[list[float]]:
    if not isinstance(rings, list) or not rings:
        raise ValueError(f"{where}: Polygon coordinates must be a non-empty list of rings")
    if len(rings) > 1:
        raise ValueError(f"{where}: polygons with holes are not supported ({len(rings) - 1} "
                         "inner ring(s)); drop the inner rings to fill them, or split the zone")
    ring = rings[0]
    if not isinstance(ring, list):
        raise ValueError(f"{where}: a ring must be a list of [lon, lat] positions")
    if len(ring) >= 2 and ring[0] == ring[-1]:
        ring = ring[:-1]  # RFC 7946 rings repeat their first position at the end
    return [list(p) for p in _local(ring, origin, where)]


def _local(positions: list[Any], origin: tuple[float, float, float],
           where: str) -> list[tuple[float, float]]:
    lats, lons = [], []
    for p in positions:
        if (not isinstance(p, list) or len(p) < 2
                or not all(isinstance(v, int | float) and not isinstance(v, bool)
                           and math.isfinite(v) for v in p[:2])):
            raise ValueError(f"{where}: a position must be [lon, lat] numbers (got {p!r})")
        lon, lat = float(p[0]), float(p[1])
        if not -180 <= lon <= 180:
            raise ValueError(f"{where}: longitude {lon} outside [-180, 180] (positions are "
                             "[lon, lat])")
        if not -90 <= lat <= 90:
            raise ValueError(f"{where}: latitude {lat} outside [-90, 90] (positions are "
                             "[lon, lat])")
        lats.append(lat)
        lons.append(lon)
    x, y = to_local(lats, lons, *origin)
    return [(float(a), float(b)) for a, b in zip(x, y, strict=True)]


#: A GeoJSON zone is far from the field when its nearest point is more than this many times
#: the field's extent (:func:`hmpc.config.limits.field_extent`, at least the detection
#: range) from every UAV and emitter: a zone there cannot matter to the run.
FAR_FACTOR = 10.0


def far_zones(scn: Scenario) -> list[str]:
    """Warnings about GeoJSON zones far from every UAV and emitter, one per file.

    The likely cause is positions given as [lat, lon] instead of RFC 7946's [lon, lat]: a
    zone read so lands thousands of kilometres away and keeps nothing out.  "Far" is more
    than :data:`FAR_FACTOR` times the field's extent (at least the detection range) from
    the nearest UAV or emitter start.  Each far zone's positions are also read swapped (its
    latitudes as longitudes and back); where that brings every far zone of the file within
    that distance the warning says the file is in [lat, lon] order, else only that it is
    far.  Empty without GeoJSON zones.
    """
    zones = [z for z in scn.no_fly_zones if (z.source or "").startswith(SOURCE_PREFIX)]
    if not zones or scn.origin is None:
        return []
    from hmpc.config.limits import field_extent

    points = [(u.x, u.y) for u in scn.uavs] + [(e.x, e.y) for e in scn.emitters]
    far = FAR_FACTOR * max(field_extent(scn), scn.sensor.detection_range_m)
    origin = (scn.origin.lat_deg, scn.origin.lon_deg, scn.origin.alt_m)
    by_file: dict[str, list[tuple[str, float, float]]] = {}
    for z in zones:
        d = _zone_distance(z.circles, z.polygons, points)
        if d <= far:
            continue
        swapped = _swapped(z.circles, z.polygons, origin)
        d_swapped = math.inf if swapped is None else _zone_distance(*swapped, points)
        for name in _source_files(z.source or ""):
            by_file.setdefault(name, []).append((z.name, d, d_swapped))
    out = []
    for name, found in by_file.items():
        names = [repr(n) for n, _, _ in found]
        listed = ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
        nearest = min(d for _, d, _ in found)
        what = (f"zone {listed} lies" if len(found) == 1 else f"zones {listed} lie at least")
        head = (f"no_fly_zones_geojson: {name}: {what} {nearest / 1e3:,.0f} km from the nearest "
                f"UAV or emitter (more than {FAR_FACTOR:g} times the field's extent, "
                f"{far / 1e3:,.0f} km): ")
        worst_swapped = max(ds for _, _, ds in found)
        it = "it" if len(found) == 1 else "they"
        if worst_swapped <= far:
            out.append(head + f"the file's positions look like [lat, lon]; read as [lon, lat], "
                       f"RFC 7946's order, {it} would lie within {worst_swapped / 1e3:,.0f} km. "
                       "Swap the two numbers of every position in the file")
        else:
            out.append(head + f"{it} can keep nothing out; check that the file's positions "
                       "are [lon, lat] (RFC 7946's order) and the scenario's origin")
    return out


def _source_files(source: str) -> list[str]:
    """The files of a zone's ``source`` (``geojson:FILE#K,FILE#L``), each once."""
    files = [part.rsplit("#", 1)[0] for part in source.removeprefix(SOURCE_PREFIX).split(",")]
    return list(dict.fromkeys(files))


def _zone_distance(circles: Sequence[Any], polygons: Sequence[Sequence[Sequence[float]]],
                   points: list[tuple[float, float]]) -> float:
    """The distance from a zone (circles with x, y, radius; polygons of [x, y]) to the
    nearest of ``points``, m (0 inside).
    """
    from shapely.geometry import MultiPoint, Polygon

    best = math.inf
    for c in circles:
        best = min(best, *(max(0.0, math.hypot(x - c.x, y - c.y) - c.radius)
                           for x, y in points))
    if polygons:
        pts = MultiPoint(points)
        best = min(best, *(Polygon(p).distance(pts) for p in polygons))
    return best


@dataclass(frozen=True)
class _Circle:
    x: float
    y: float
    radius: float


def _swapped(circles: Sequence[Any], polygons: Sequence[Sequence[Sequence[float]]],
             origin: tuple[float, float, float]) -> tuple[
                 list[_Circle], list[list[tuple[float, float]]]] | None:
    """The zone with each position's latitude and longitude swapped, local m; None where a
    longitude is beyond +-90 deg (it cannot have been a latitude).
    """
    from hmpc.core.geodesy import to_geodetic

    xy = [(c.x, c.y) for c in circles] + [tuple(v) for p in polygons for v in p]
    lat, lon = to_geodetic([p[0] for p in xy], [p[1] for p in xy], *origin)
    if not all(-90.0 <= v <= 90.0 for v in lon.tolist()):
        return None
    x, y = to_local(lon, lat, *origin)
    local = list(zip(x.tolist(), y.tolist(), strict=True))
    out_c = [_Circle(px, py, c.radius) for (px, py), c in zip(local, circles, strict=False)]
    rest = local[len(circles):]
    out_p = []
    for p in polygons:
        out_p.append(rest[: len(p)])
        rest = rest[len(p):]
    return out_c, out_p
