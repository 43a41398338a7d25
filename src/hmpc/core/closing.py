"""The zones closed by a turn radius: the pockets a fixed-wing UAV cannot turn in (issue 34).

The morphological closing of the zones' union (inflated by a margin) with a disc of radius
R, ``union.buffer(R).buffer(-R)``, fills every gap and concavity narrower than 2 R; the
closing minus the union is a set of *pockets*.  A fixed-wing UAV that turns on radius R
cannot turn back inside a pocket, so its safe look-ahead (chapter 5, docs/safety.md) keeps
it out of them: they are obstacles it cannot pass, whatever the planner says.
:func:`turn_pockets` computes them; the scenario warning of narrow passages
(:func:`hmpc.control.safety.narrow_passages`) names them, and the planner plans a
fixed-wing team around them (``planner.closing = "turn"``: :func:`with_pockets`).

Shapely (GEOS) does the geometry: circles become polygons of 64 segments per quarter
(inscribed, within 0.6 m of a 6 km circle), so a pocket is at least as large as the true
one, and each planning pocket is grown by :data:`POCKET_PAD_M` and then simplified by half of
that, so it still covers the computed pocket with fewer vertices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hmpc.core.arrays import FloatArray
from hmpc.core.geometry import Zones, contains, make_zones

#: Growth (m) of a planning pocket before it is simplified by half of it.
POCKET_PAD_M = 2.0
#: Segments per quarter circle of the shapely polygons of circles and buffers.
_QUAD_SEGS = 64


@dataclass(frozen=True)
class Pocket:
    """One pocket of the closing.

    Attributes
    ----------
    vertices : (V, 2) float array, m
        The pocket's outline (its exterior; counter-clockwise after :func:`make_zones`).
    touching : tuple of int
        Indices of the zones it touches (one: a concavity; several: a gap between them).
    area_m2 : float, m^2
        Its area.
    """

    vertices: FloatArray
    touching: tuple[int, ...]
    area_m2: float


def turn_pockets(zones: Zones, radius_m: float, margin_m: float = 0.0,
                 min_area_m2: float = 1.0) -> list[Pocket]:
    """The pockets of the zones (each inflated by ``margin_m``) closed by ``radius_m``.

    Parameters
    ----------
    zones : Zones
        The no-fly zones.
    radius_m : float, m
        The turn radius R (v^2 / a_max); <= 0: none.
    margin_m : float, m
        The zones' inflation before the closing (the controller's margin).
    min_area_m2 : float, m^2
        Smaller pockets (rounding slivers) are dropped.

    Returns
    -------
    list of Pocket
        In shapely's order of the closing's parts.
    """
    if zones.empty or not radius_m > 0.0:
        return []
    from shapely.geometry import Point, Polygon
    from shapely.ops import unary_union

    shapes = []
    for k in range(zones.n_zones):
        parts = [Point(c[0], c[1]).buffer(c[2], _QUAD_SEGS)
                 for c in zones.circles[zones.circle_zone == k]]
        parts += [Polygon(p) for p, z in zip(zones.polygons, zones.polygon_zone, strict=True)
                  if z == k]
        shapes.append(unary_union(parts).buffer(margin_m, _QUAD_SEGS))
    union = unary_union(shapes)
    closed = union.buffer(radius_m, _QUAD_SEGS).buffer(-radius_m, _QUAD_SEGS)
    rest = closed.difference(union)
    out = []
    for g in getattr(rest, "geoms", [rest]):
        if g.is_empty or g.area <= min_area_m2 or g.geom_type != "Polygon":
            continue
        touching = tuple(k for k, s in enumerate(shapes) if s.distance(g) < 1.0)
        out.append(Pocket(np.asarray(g.exterior.coords, dtype=float)[:-1], touching,
                          float(g.area)))
    return out


def planning_pockets(pockets: list[Pocket]) -> tuple[FloatArray, ...]:
    """The pockets as planner obstacles: each grown by :data:`POCKET_PAD_M` and simplified
    by half of it (so it still covers the pocket), its outline (V, 2) m.
    """
    from shapely.geometry import Polygon

    out = []
    for p in pockets:
        g = Polygon(p.vertices).buffer(POCKET_PAD_M, 4).simplify(0.5 * POCKET_PAD_M)
        if g.geom_type == "Polygon" and not g.is_empty:
            out.append(np.asarray(g.exterior.coords, dtype=float)[:-1])
    return tuple(out)


def with_pockets(zones: Zones, pockets: tuple[FloatArray, ...], free: FloatArray) -> Zones:
    """``zones`` with each pocket added as a zone of its own (``closing 1``, ...), except
    pockets that contain a point of ``free`` (N, 2) m, e.g. a UAV already inside one, which
    would otherwise have no path out: :func:`zones_with` of :func:`kept_pockets`.
    """
    return zones_with(zones, pockets, kept_pockets(pockets, free))


def pocket_zones(pockets: tuple[FloatArray, ...]) -> tuple[Zones, ...]:
    """Each pocket (a polygon (K, 2), m) as a Zones of its own, for :func:`kept_pockets`."""
    return tuple(make_zones([("p", [], [v])]) for v in pockets)


def kept_pockets(pockets: tuple[FloatArray, ...], free: FloatArray,
                 as_zones: tuple[Zones, ...] | None = None) -> tuple[int, ...]:
    """Indices of the pockets that contain no point of ``free`` (N, 2), m; ``as_zones``:
    their :func:`pocket_zones`, if already built.
    """
    pts = np.asarray(free, dtype=float).reshape(-1, 2)
    if not len(pts):
        return tuple(range(len(pockets)))
    each = pocket_zones(pockets) if as_zones is None else as_zones
    return tuple(j for j, z in enumerate(each) if not np.any(contains(z, pts, 0.0)))


def zones_with(zones: Zones, pockets: tuple[FloatArray, ...], kept: tuple[int, ...]) -> Zones:
    """``zones`` with the pockets ``kept`` (indices) added as zones named ``closing 1``, ...
    in that order (``zones`` itself when none is kept).
    """
    if not kept:
        return zones
    spec = [(zones.names[k],
             [tuple(c) for c in zones.circles[zones.circle_zone == k]],
             [p for p, z in zip(zones.polygons, zones.polygon_zone, strict=True) if z == k])
            for k in range(zones.n_zones)]
    spec += [(f"closing {j + 1}", [], [pockets[i]]) for j, i in enumerate(kept)]
    return make_zones(spec)
