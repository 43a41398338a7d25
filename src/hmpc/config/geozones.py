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
from pathlib import Path
from typing import Any

from hmpc.core.geodesy import to_local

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
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"{where}: invalid JSON: {err}") from None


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
