"""Geodetic input resolved at load: lat/lon positions and GeoJSON zones onto the local plane.

A scenario with an ``origin`` (the tangent point, hmpc.core.geodesy) may give UAVs and
emitters ``lat_deg``/``lon_deg`` instead of ``x``/``y``, and further no-fly zones in
``no_fly_zones_geojson`` (hmpc.config.geozones); :func:`resolve_geodetic` turns both into
local metres before the models validate, so ``scenario.json`` keeps both forms.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from hmpc.core.limits import ALTITUDE

#: Largest disagreement between a position's x/y and its lat_deg/lon_deg, m.
GEODETIC_TOLERANCE_M = 1e-3


def resolve_geodetic(data: dict[str, Any], base_dir: Path | str | None) -> dict[str, Any]:
    """``data`` with geodetic positions given x/y and GeoJSON zones added (see Scenario)."""
    origin = _origin_of(data.get("origin"))
    out = dict(data)
    for label in ("uavs", "emitters"):
        items = data.get(label)
        if isinstance(items, list) and any(
                isinstance(it, dict) and ("lat_deg" in it or "lon_deg" in it) for it in items):
            out[label] = [_resolve_position(it, origin, f"{label}[{k}]")
                          if isinstance(it, dict) else it for k, it in enumerate(items)]
    uavs = out.get("uavs")
    if isinstance(uavs, list) and any(isinstance(u, dict) and "course_deg" in u for u in uavs):
        out["uavs"] = [_resolve_course(u, origin, f"uavs[{k}]") if isinstance(u, dict) else u
                       for k, u in enumerate(uavs)]
    files = data.get("no_fly_zones_geojson")
    zones = data.get("no_fly_zones", [])
    resolved = isinstance(zones, list) and any(
        isinstance(z, dict) and z.get("source") is not None for z in zones)
    if files is not None and not resolved:
        if isinstance(files, str):
            files = [files]
        if not (isinstance(files, list) and files and all(isinstance(f, str) for f in files)):
            raise ValueError("no_fly_zones_geojson: a file name or a non-empty list of them")
        if origin is None:
            raise ValueError("no_fly_zones_geojson: needs origin = {lat_deg, lon_deg} (the "
                             "tangent point of the local plane)")
        from hmpc.config.geozones import read_zones

        base = Path.cwd() if base_dir is None else Path(base_dir)
        extra = read_zones(files, base, origin)
        out["no_fly_zones"] = [*(zones if isinstance(zones, list) else []), *extra]
    return out


def _origin_of(raw: Any) -> tuple[float, float, float] | None:
    """The origin's (lat_deg, lon_deg, alt_m), or None; a bad one raises naming its field."""
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise ValueError("origin: must be a table {lat_deg, lon_deg[, alt_m]}")
    lat = _degrees("origin.lat_deg", raw.get("lat_deg"), 90)
    lon = _degrees("origin.lon_deg", raw.get("lon_deg"), 180)
    alt = raw.get("alt_m", 0.0)
    if isinstance(alt, bool) or not isinstance(alt, int | float) or not math.isfinite(alt):
        raise ValueError(f"origin.alt_m: must be a finite number, m (got {alt!r})")
    problem = ALTITUDE.problem(alt)
    if problem is not None:
        raise ValueError(f"origin.alt_m: {problem}")
    return lat, lon, float(alt)


def _degrees(field: str, v: Any, limit: float) -> float:
    if v is None:
        raise ValueError(f"{field}: required")
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ValueError(f"{field}: must be a finite number of degrees (got {v!r})")
    if not -limit <= v <= limit:
        raise ValueError(f"{field}: {v} outside [-{limit:g}, {limit:g}]")
    return float(v)


def _resolve_position(item: dict[str, Any], origin: tuple[float, float, float] | None,
                      where: str) -> dict[str, Any]:
    """A UAV or emitter with lat_deg/lon_deg given its local x/y (kept if given and agreeing)."""
    if "lat_deg" not in item and "lon_deg" not in item:
        return item
    for a, b in (("lat_deg", "lon_deg"), ("lon_deg", "lat_deg")):
        if a in item and b not in item:
            raise ValueError(f"{where}.{b}: required with {a}")
    if origin is None:
        raise ValueError(f"{where}.lat_deg: a geodetic position needs origin = "
                         "{lat_deg, lon_deg} (the tangent point of the local plane)")
    lat = _degrees(f"{where}.lat_deg", item["lat_deg"], 90)
    lon = _degrees(f"{where}.lon_deg", item["lon_deg"], 180)
    from hmpc.core.geodesy import to_local

    ex, ny = (float(v) for v in to_local(lat, lon, *origin))
    out = dict(item)
    for key, local in (("x", ex), ("y", ny)):
        given = item.get(key)
        if given is None:
            out[key] = local
        elif (isinstance(given, int | float) and not isinstance(given, bool)
              and abs(given - local) > GEODETIC_TOLERANCE_M):
            raise ValueError(
                f"{where}.{key}: {given} m disagrees with lat_deg/lon_deg ({lat}, {lon}), "
                f"which give {local:.3f} m at the origin; give one or the other")
    return out



#: Largest disagreement between a UAV's heading_deg and its course_deg, deg.
COURSE_TOLERANCE_DEG = 1e-6


def _resolve_course(item: dict[str, Any], origin: tuple[float, float, float] | None,
                    where: str) -> dict[str, Any]:
    """A UAV with ``course_deg`` (deg from true north at its start, clockwise: aviation's
    convention) given its ``heading_deg`` (deg from the plane's +x, east, counter-clockwise:
    the models' convention), or checked against it (:func:`hmpc.core.geodesy.heading_at`).
    """
    if "course_deg" not in item:
        return item
    if origin is None:
        raise ValueError(f"{where}.course_deg: a course from true north needs origin = "
                         "{lat_deg, lon_deg}; a local scenario gives heading_deg (from +x, "
                         "east, counter-clockwise)")
    course = _degrees(f"{where}.course_deg", item["course_deg"], 360_000)
    x, y = item.get("x"), item.get("y")
    if not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
               for v in (x, y)):
        return item  # the position's own error is reported by the model
    from hmpc.core.geodesy import heading_at

    assert isinstance(x, int | float) and isinstance(y, int | float)  # checked above
    heading = math.degrees(float(heading_at(course, x, y, *origin)))
    out = dict(item)
    given = item.get("heading_deg")
    if given is None:
        out["heading_deg"] = heading
    elif (isinstance(given, int | float) and not isinstance(given, bool)
          and abs((given - heading + 180.0) % 360.0 - 180.0) > COURSE_TOLERANCE_DEG):
        raise ValueError(f"{where}.heading_deg: {given} deg disagrees with course_deg "
                         f"{course} (heading {heading:.6f} deg from east, counter-clockwise, "
                         "at its start); give one or the other")
    return out
