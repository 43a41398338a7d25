"""Random no-fly-zone fields for safety testing, and an independent intrusion oracle.

:func:`random_field` draws a scenario (a plain dict, as a scenario file would hold) with the
zone shapes that stress the no-fly-zone guarantee: unions of 1-3 overlapping circles (whose
*notches*, where two circles meet, are concave corners), convex and concave polygons,
U-shaped *pockets*, and mixtures of circles and polygons; 2-6 UAVs, some started just
outside a zone heading at it, in a notch's mouth or inside a pocket; 1-3 emitters, some
inside a zone.  :func:`valid_field` redraws until every configuration of a list accepts the
field (a start that validation rejects is counted, not an error).

:func:`segment_intrusions` recomputes intrusions from a run's recorded UAV samples with
shapely (not :mod:`hmpc.core.geometry`), along the straight segment between consecutive samples
as well as at them; :func:`oracle_row` is its Monte Carlo hook
(:attr:`hmpc.analysis.campaign.RunTask.extra`).  Used by ``benchmarks/safety.py`` and
``tests/test_safety_fields.py``.
"""

from __future__ import annotations

import json
import math
import time
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Point, Polygon

from hmpc.config.scenario import parse_scenario
from hmpc.core.arrays import FloatArray
from hmpc.core.linalg import matmul
from hmpc.core.schema import ScenarioError

#: An intrusion deeper than this (m) counts; shallower is a graze (boundaries are outside).
DEPTH_TOL_M = 1e-6
ZONE_KINDS = ("circles", "convex", "concave", "pocket", "mixed")


# -- shapes --------------------------------------------------------------------------------

def _rot(p: FloatArray, angle: float) -> FloatArray:
    c, s = math.cos(angle), math.sin(angle)
    return np.asarray(matmul(p, np.array([[c, s], [-s, c]])))


def _circles(
    rng: np.random.Generator, centre: FloatArray, k: int, sharp: bool = False
) -> list[list[float]]:
    """``k`` circles, each overlapping an earlier one (never nested), m.  ``sharp``: centres
    75-97 % of the sum of the radii apart (narrow notches) instead of 55-90 %.
    """
    out = [[float(centre[0]), float(centre[1]), float(rng.uniform(1500.0, 6000.0))]]
    lo, hi = (0.75, 0.97) if sharp else (0.55, 0.9)
    while len(out) < k:
        j = out[int(rng.integers(len(out)))]
        r = float(rng.uniform(1500.0, 6000.0))
        d = max(rng.uniform(lo, hi) * (j[2] + r), abs(j[2] - r) + 300.0)
        a = rng.uniform(0, 2 * math.pi)
        out.append([j[0] + d * math.cos(a), j[1] + d * math.sin(a), r])
    return out


def _angles(rng: np.random.Generator, n: int) -> FloatArray:
    """``n`` sorted angles (rad) with every gap under 0.8 pi: vertices at these angles
    around a centre make a simple polygon containing it (a gap over pi could cross).
    """
    while True:
        ang = np.sort(rng.uniform(0, 2 * math.pi, n))
        if np.max(np.diff(np.append(ang, ang[0] + 2 * math.pi))) < 0.8 * math.pi:
            return ang


def _convex(rng: np.random.Generator, centre: FloatArray) -> FloatArray:
    """3-8 vertices on a rotated ellipse, in angle order (a convex polygon), m."""
    ang = _angles(rng, int(rng.integers(3, 9)))
    a, b = rng.uniform(1500.0, 6000.0, 2)
    p = np.column_stack([a * np.cos(ang), b * np.sin(ang)])
    return _rot(p, rng.uniform(0, 2 * math.pi)) + centre


def _concave(rng: np.random.Generator, centre: FloatArray) -> FloatArray:
    """A star: 5-10 points alternating between an outer and an inner radius, m."""
    n = 2 * int(rng.integers(3, 6))
    ang = _angles(rng, n)
    r_out = rng.uniform(2500.0, 6000.0)
    r = np.where(np.arange(n) % 2 == 0, r_out, r_out * rng.uniform(0.3, 0.7))
    return np.column_stack([r * np.cos(ang), r * np.sin(ang)]) + centre


def _pocket(rng: np.random.Generator, centre: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    """A U shape: the polygon (m), a point in the pocket's mouth (m), the direction into it.

    The pocket (inner width 2-5 km) opens towards local -y before the rotation.
    """
    inner = rng.uniform(2000.0, 5000.0)
    wall = rng.uniform(600.0, 1500.0)
    depth = rng.uniform(3000.0, 8000.0)
    w = inner / 2 + wall
    p = np.array([[-w, 0], [w, 0], [w, -depth], [w - wall, -depth], [w - wall, -wall],
                  [-w + wall, -wall], [-w + wall, -depth], [-w, -depth]])
    rot = rng.uniform(0, 2 * math.pi)
    mouth = _rot(np.array([[0.0, -depth + rng.uniform(0.0, depth - wall - 500.0)]]), rot)[0]
    return _rot(p, rot) + centre, mouth + centre, rot + math.pi / 2


def _notches(circles: list[list[float]]) -> list[tuple[FloatArray, FloatArray]]:
    """Each point where two circles' boundaries cross, with the unit vector out of the notch."""
    out = []
    for i in range(len(circles)):
        for j in range(i + 1, len(circles)):
            (x0, y0, r0), (x1, y1, r1) = circles[i], circles[j]
            c0, c1 = np.array([x0, y0]), np.array([x1, y1])
            d = float(np.hypot(*(c1 - c0)))
            if not abs(r0 - r1) < d < r0 + r1:
                continue
            a = (r0**2 - r1**2 + d**2) / (2 * d)
            h = math.sqrt(max(r0**2 - a**2, 0.0))
            u = (c1 - c0) / d
            n = np.array([-u[1], u[0]])
            base = c0 + a * u
            out += [(base + h * n, n), (base - h * n, -n)]
    return out


# -- the field -----------------------------------------------------------------------------

def _zone_shapes(zones: list[dict[str, Any]]) -> tuple[FloatArray, list[Polygon]]:
    circles = [[c["x"], c["y"], c["radius"]] for z in zones for c in z["circles"]]
    polys = [Polygon(p) for z in zones for p in z["polygons"]]
    return np.asarray(circles, dtype=float).reshape(-1, 3), polys


def clearance(zones: list[dict[str, Any]], p: FloatArray) -> float:
    """Signed distance (m) from ``p`` (2,) to the nearest zone part: negative inside one."""
    circles, polys = _zone_shapes(zones)
    best = math.inf
    if len(circles):
        best = float(np.min(np.hypot(*(p - circles[:, :2]).T) - circles[:, 2]))
    pt = Point(float(p[0]), float(p[1]))
    for poly in polys:
        d = poly.exterior.distance(pt)
        best = min(best, -d if poly.contains(pt) else d)
    return best


def random_field(
    rng: np.random.Generator,
    *,
    n_uavs: int | None = None,
    n_emitters: int | None = None,
    n_zones: int | None = None,
    notch: bool | None = None,
    duration_s: float = 600.0,
    size_m: float = 30000.0,
    start_clearance_m: float = 500.0,
    name: str = "random-field",
) -> dict[str, Any]:
    """A random scenario (the dict a scenario file holds) for safety testing.

    Parameters
    ----------
    rng : numpy.random.Generator
        The only source of randomness: the same generator state gives the same field.
    n_uavs, n_emitters, n_zones : int, optional
        Default: drawn from 2-6, 1-3 and 1-3.
    notch : bool, optional
        True: the first zone is two overlapping circles (a narrow notch) and UAV 1 starts in
        the mouth of one of their notches, heading into it, with emitter 1 beyond the zone
        behind the notch (the lure of thesis 4.6.1).  Default: so with probability 1/4.
    duration_s : float, s
        Simulated time.
    size_m : float, m
        Side of the square area (origin at its south-west corner); each zone grows from a
        point in its middle 60 %.
    start_clearance_m : float, m
        Every UAV starts at least this far outside every zone (a fixed-wing UAV at 30 m/s
        turns on a 180 m radius at 5 m/s^2, so 500 m leaves room to turn away).
    name : str
        Scenario name.

    Returns
    -------
    dict
        ``name, duration_s, uavs, emitters, no_fly_zones`` (zones ``Z1, Z2, ...``); the
        rest (seed, dynamics, controller, planner) is left to the caller.
    """
    n_uavs = int(rng.integers(2, 7)) if n_uavs is None else n_uavs
    n_emitters = int(rng.integers(1, 4)) if n_emitters is None else n_emitters
    n_zones = int(rng.integers(1, 4)) if n_zones is None else n_zones
    notch = bool(rng.random() < 0.25) if notch is None else notch
    lo, hi = 0.2 * size_m, 0.8 * size_m
    zones: list[dict[str, Any]] = []
    notches: list[tuple[FloatArray, FloatArray]] = []
    pockets: list[tuple[FloatArray, float]] = []
    for k in range(n_zones):
        zones.append(_random_zone(rng, k, notch, lo, hi, notches, pockets))
    uavs = []
    for i in range(n_uavs):
        p, heading = _uav_start(rng, zones, notches, pockets, i, notch, size_m,
                                start_clearance_m)
        uavs.append({"id": i + 1, "x": float(p[0]), "y": float(p[1]),
                     "heading_deg": float(np.rad2deg(heading) % 360.0)})
    emitters = [_random_emitter(rng, j, notch, notches, zones, size_m)
                for j in range(n_emitters)]
    return {"name": name, "duration_s": float(duration_s), "uavs": uavs,
            "emitters": emitters, "no_fly_zones": zones}


def _random_zone(rng: np.random.Generator, k: int, notch: bool, lo: float, hi: float,
                 notches: list[tuple[FloatArray, FloatArray]],
                 pockets: list[tuple[FloatArray, float]]) -> dict[str, Any]:
    """:func:`random_field`'s zone ``k`` (its scenario dict), grown from a point in
    ``[lo, hi]^2``, m; its notches and pocket mouths appended to ``notches``, ``pockets``.
    """
    centre = rng.uniform(lo, hi, 2)
    kind = "circles" if (notch and k == 0) else ZONE_KINDS[int(rng.integers(len(ZONE_KINDS)))]
    circles: list[list[float]] = []
    polys: list[FloatArray] = []
    if kind == "circles" and notch and k == 0:
        circles = _circles(rng, centre, 2, sharp=True)
    elif kind == "circles":
        circles = _circles(rng, centre, int(rng.integers(1, 4)))
    elif kind == "convex":
        polys = [_convex(rng, centre)]
    elif kind == "concave":
        polys = [_concave(rng, centre)]
    elif kind == "pocket":
        poly, mouth, into = _pocket(rng, centre)
        polys = [poly]
        pockets.append((mouth, into))
    else:
        circles = _circles(rng, centre, int(rng.integers(1, 3)))
        polys = [(_convex if rng.random() < 0.5 else _concave)(rng, centre + rng.uniform(
            -3000.0, 3000.0, 2))]
    notches += _notches(circles)
    return {
        "name": f"Z{k + 1}",
        "circles": [{"x": c[0], "y": c[1], "radius": c[2]} for c in circles],
        "polygons": [[[float(x), float(y)] for x, y in p] for p in polys],
    }


def _random_emitter(rng: np.random.Generator, j: int, notch: bool,
                    notches: list[tuple[FloatArray, FloatArray]], zones: list[dict[str, Any]],
                    size_m: float) -> dict[str, Any]:
    """:func:`random_field`'s emitter ``j`` (its scenario dict): behind the notch for the
    lure, inside a zone (probability 0.2) or anywhere; stationary or at 5 m/s.
    """
    if notch and j == 0:
        # Beyond the zone, behind the notch UAV 1 starts in (the lure of thesis 4.6.1).
        (pt, out), (other, _) = notches[0], notches[1]
        q = pt - out * (float(np.hypot(*(pt - other))) + rng.uniform(300.0, 3000.0))
    elif rng.random() < 0.2:
        z = zones[int(rng.integers(len(zones)))]
        if z["circles"]:
            c = z["circles"][0]
            q = np.array([c["x"], c["y"]]) + rng.uniform(-0.5, 0.5, 2) * c["radius"]
        else:
            rp = Polygon(z["polygons"][0]).representative_point()
            q = np.array([rp.x, rp.y])
    else:
        q = rng.uniform(0.0, size_m, 2)
    course = rng.uniform(0, 2 * math.pi)
    speed = 5.0 if rng.random() < 0.5 else 0.0  # stationary or the thesis's 5 m/s
    v = speed * np.array([math.cos(course), math.sin(course)])
    return {"id": j + 1, "x": float(q[0]), "y": float(q[1]),
            "vx": float(v[0]), "vy": float(v[1])}


def _uav_start(
    rng: np.random.Generator,
    zones: list[dict[str, Any]],
    notches: list[tuple[FloatArray, FloatArray]],
    pockets: list[tuple[FloatArray, float]],
    i: int,
    notch: bool,
    size_m: float,
    margin: float,
) -> tuple[FloatArray, float]:
    """Start (m) and heading (rad) of UAV ``i``: in a notch's mouth, in a pocket, near a
    zone (half of them heading at it) or anywhere, always ``margin`` clear of every zone.
    """
    if (notch and i == 0) or (notches and rng.random() < 0.15):
        pt, out = notches[0] if (notch and i == 0) else notches[int(rng.integers(len(notches)))]
        for _ in range(20):
            p = pt + out * rng.uniform(margin, margin + 5000.0)
            if clearance(zones, p) >= margin:
                return p, math.atan2(-out[1], -out[0]) + rng.uniform(-0.3, 0.3)
    if pockets and rng.random() < 0.2:
        mouth, into = pockets[int(rng.integers(len(pockets)))]
        if clearance(zones, mouth) >= margin:
            return mouth, into + rng.uniform(-0.3, 0.3)
    near = rng.random() < 0.5
    for k in range(4000):
        # After 2000 tries (zones covering most of the area) look in a square 3 times wider.
        p = rng.uniform(0.0, size_m, 2) if k < 2000 else rng.uniform(-size_m, 2 * size_m, 2)
        c = clearance(zones, p)
        if c >= margin and (not near or c <= margin + 3000.0 or k >= 2000):
            if near and rng.random() < 0.5:
                return p, _toward_nearest_zone(zones, p)
            return p, rng.uniform(0, 2 * math.pi)
    raise RuntimeError("no start clear of the zones found")


def _toward_nearest_zone(zones: list[dict[str, Any]], p: FloatArray) -> float:
    """Heading (rad) from ``p`` toward the nearest point of the nearest zone part."""
    circles, polys = _zone_shapes(zones)
    best, target = math.inf, p
    for cx, cy, r in circles:
        d = math.hypot(p[0] - cx, p[1] - cy) - r
        if d < best:
            best, target = d, np.array([cx, cy])
    for poly in polys:
        d = poly.exterior.distance(Point(*p))
        if d < best:
            q = poly.exterior.interpolate(poly.exterior.project(Point(*p)))
            best, target = d, np.array([q.x, q.y])
    return math.atan2(target[1] - p[1], target[0] - p[0])


def valid_field(
    seed: int, variants: list[dict[str, Any]], max_tries: int = 50, **kwargs: Any
) -> tuple[dict[str, Any], list[str]]:
    """The first field, over sub-seeds ``0, 1, ...`` of ``seed``, that every variant accepts.

    Parameters
    ----------
    seed : int
        Field seed; the generator of try ``k`` is ``default_rng([seed, k])``.
    variants : list of dict
        Dotted overrides (``{"dynamics.model": "fixed-wing"}``); each is applied to the field
        and validated with :func:`hmpc.config.scenario.parse_scenario`.
    max_tries : int
        Tries before giving up.
    **kwargs
        Passed to :func:`random_field`.

    Returns
    -------
    field : dict
        The accepted field (no overrides applied).
    rejected : list of str
        The validation message of every rejected try ("rejected starts").

    Raises
    ------
    RuntimeError
        When ``max_tries`` fields in a row are rejected.
    """
    rejected: list[str] = []
    for k in range(max_tries):
        data = random_field(np.random.default_rng([seed, k]), **kwargs)
        try:
            for ov in variants:
                parse_scenario(apply_overrides(data, ov | {"seed": seed}), source=data["name"])
        except ScenarioError as err:
            rejected.append(f"seed {seed} try {k}: {err}")
            continue
        return data, rejected
    raise RuntimeError(f"seed {seed}: {max_tries} random fields in a row were rejected")


def apply_overrides(data: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """A deep copy of scenario ``data`` with dotted fields set (sections created as needed)."""
    out: dict[str, Any] = json.loads(json.dumps(data))
    for key, value in overrides.items():
        node = out
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return out


# -- the oracle ----------------------------------------------------------------------------

def segment_intrusions(
    no_fly_zones: list[dict[str, Any]], uavs: dict[str, np.ndarray]
) -> list[dict[str, Any]]:
    """Every recorded flight segment that enters a zone, found with shapely.

    Parameters
    ----------
    no_fly_zones : list of dict
        The scenario's ``no_fly_zones`` (``circles``: x, y, radius; ``polygons``: vertices).
    uavs : dict of arrays
        The recording's UAV columns (``t, uav, x, y``; ``uavs.parquet``).

    Returns
    -------
    list of dict
        One per UAV and segment between consecutive samples (a UAV flies straight between
        them) that goes deeper than :data:`DEPTH_TOL_M` into a circle or polygon:
        ``uav, t0, t1`` (s), ``zone`` (name) and ``depth_m`` (how deep the segment goes
        into that part: radius minus the segment's distance to a circle's centre; the
        largest distance from a polygon's boundary of points sampled along the part of
        the segment inside it), the deepest part first.  A sample inside a zone makes both
        its segments count (and a UAV with a single sample, a zero-length one).
    """
    parts: list[tuple[str, Any]] = []
    for z in no_fly_zones:
        for c in z.get("circles", []):
            parts.append((z["name"], (float(c["x"]), float(c["y"]), float(c["radius"]))))
        for p in z.get("polygons", []):
            parts.append((z["name"], Polygon(p)))
    out: list[dict[str, Any]] = []
    if not parts:
        return out
    for uid in np.unique(uavs["uav"]):
        sel = uavs["uav"] == uid
        order = np.argsort(uavs["t"][sel], kind="stable")
        t = uavs["t"][sel][order]
        p = np.column_stack([uavs["x"][sel][order], uavs["y"][sel][order]])
        if len(p) == 1:
            t, p = np.repeat(t, 2), np.repeat(p, 2, axis=0)
        segs = np.stack([p[:-1], p[1:]], axis=1)
        depth = np.zeros(len(segs))
        zone = np.full(len(segs), "", dtype=object)
        for name, geom in parts:
            d = _depths(geom, segs)
            deeper = d > depth
            depth[deeper], zone[deeper] = d[deeper], name
        for k in np.flatnonzero(depth > DEPTH_TOL_M):
            out.append({"uav": int(uid), "t0": float(t[k]), "t1": float(t[k + 1]),
                        "zone": str(zone[k]), "depth_m": float(depth[k])})
    return sorted(out, key=lambda r: -r["depth_m"])


def _depths(geom: Any, segs: FloatArray) -> FloatArray:
    """How deep (m) each segment (S, 2, 2) goes into a circle ``(x, y, r)`` or a Polygon."""
    short = np.hypot(*(segs[:, 1] - segs[:, 0]).T) == 0
    lines = shapely.linestrings(np.where(short[:, None, None], segs + [[0, 0], [1e-9, 0]],
                                         segs))
    if isinstance(geom, tuple):
        x, y, r = geom
        return np.maximum(r - shapely.distance(lines, Point(x, y)), 0.0)
    depth = np.zeros(len(segs))
    hit = np.flatnonzero(shapely.relate_pattern(geom, lines, "T********"))
    if len(hit):
        inside = shapely.intersection(geom, lines[hit])
        for k, piece in zip(hit, inside, strict=True):
            pts = [piece.interpolate(f, normalized=True) for f in np.linspace(0, 1, 21)]
            depth[k] = max(float(geom.exterior.distance(q)) for q in pts)
    return depth


def oracle_row(scn: Any, result: Any) -> dict[str, Any]:
    """Monte Carlo hook (:attr:`~hmpc.analysis.campaign.RunTask.extra`): the oracle's columns.

    ``oracle_intrusions`` (segments found by :func:`segment_intrusions`),
    ``oracle_max_depth_m``, ``oracle_intruding_uavs`` (JSON list), ``oracle_intrusions_json``
    (the 20 deepest, JSON), ``oracle_segments`` (segments checked), ``oracle_wall_s``.
    """
    t0 = time.perf_counter()
    zones = scn.model_dump(mode="json")["no_fly_zones"]
    uavs = result.recording.uavs
    hits = segment_intrusions(zones, uavs)
    return {
        "oracle_intrusions": len(hits),
        "oracle_max_depth_m": max((h["depth_m"] for h in hits), default=0.0),
        "oracle_intruding_uavs": json.dumps(sorted({h["uav"] for h in hits})),
        "oracle_intrusions_json": json.dumps(hits[:20]),
        "oracle_segments": int(max(len(uavs["t"]) - len(np.unique(uavs["uav"])), 0)),
        "oracle_wall_s": time.perf_counter() - t0,
    }
