"""Stand-off goals: where a pair observes an emitter that lies inside a zone (not in the
thesis; issue 34, item 1).

The thesis's planner (section 4.4) plans every UAV to its target itself.  A radar inside
the zone it defends, the normal case in this field, has no such path: Algorithm 4.1 and
rollout return none, the exact fallback skips pairs whose target is inside a zone, and the
pair went unassigned and flew away.  Here such a target (inside the zones inflated by the
planner's margin plus :attr:`Standoff.clearance_m`) gets *observation points* instead: on
each of :attr:`Standoff.n_directions` rays from the target, the nearest point at least
:attr:`Standoff.min_range_m` from it that lies outside every inflated zone
(:func:`observation_points`).  Each UAV's path length to the target is its length to the
nearest of them (the assignment of section 4.4.1 is unchanged), and once a pair is
assigned its two UAVs get two points chosen by the section 4.4.1 geometry
(:func:`pair_points`): as close to 90 degrees apart as seen from the target (the
bearing-only fix is best conditioned there), within [60, 120] degrees where the rays allow,
at the least longer of the two paths.  The controller then follows the path to the point
(C_d, section 4.5) and its estimation cost and the zone guarantee hold it at the edge.

The choice of the points is ours: the nearest free point per ray (not a point on a fixed
circle), 24 rays (every 15 degrees), only the rays whose point is not much farther than the
nearest one (:data:`RANGE_SLACK_M`: a ray through the zone ends on its far side), and the
clearance: a fixed-wing UAV's turn radius
(v^2 / a_max, 180 m at the thesis's 30 m/s and 5 m/s^2), so that it can turn at its point
without meeting the zone; 0 for the idealized UAV.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from hmpc.core.arrays import FloatArray
from hmpc.core.geometry import Zones, contains
from hmpc.planning.params import PathParams

if TYPE_CHECKING:
    from hmpc.config.scenario import Scenario

#: Rays per target (every 15 degrees).
N_DIRECTIONS = 24
#: Radial sampling step of :func:`observation_points` before its bisection, m.
RAY_STEP_M = 100.0
#: Bisection tolerance of an observation point, m.
RAY_TOL_M = 0.01
#: The pair's angular separation window at the target (section 4.4.1's geometry), deg.
SEPARATION_DEG = (60.0, 120.0)
#: Points are kept within this much (m), or half the nearest point's distance if more, of
#: the nearest point's distance from the target: a ray through the zone ends on its far
#: side, where a UAV sees the target from several times as far (its bearing error, in
#: metres, grows with the range), and the shortest path was seen to choose it.
RANGE_SLACK_M = 2000.0


@dataclass(frozen=True)
class Standoff:
    """When and where a target gets observation points.

    Attributes
    ----------
    margin_m : float, m
        The planner's zone inflation (its paths keep this far out).
    clearance_m : float, m
        Further room the points keep from every zone (a fixed-wing turn radius).
    min_range_m : float, m
        The points' least distance from the target (``controller.min_range_m``).
    max_range_m : float, m
        How far along a ray a point is looked for (the detection range: beyond it the
        target cannot be observed).
    n_directions : int
    """

    margin_m: float
    clearance_m: float
    min_range_m: float
    max_range_m: float
    n_directions: int = N_DIRECTIONS

    @property
    def keep_out_m(self) -> float:
        """The inflation the points are outside of: margin plus clearance, m."""
        return self.margin_m + self.clearance_m


def blocked(zones: Zones, targets: FloatArray, standoff: Standoff) -> NDArray[np.bool_]:
    """(T,) which targets (T, 2), m, lie inside the zones inflated by
    :attr:`Standoff.keep_out_m` and so get observation points.
    """
    if zones.empty or not len(targets):
        return np.zeros(len(targets), dtype=bool)
    return np.asarray(contains(zones, targets, standoff.keep_out_m), dtype=bool)


def observation_points(target: FloatArray, zones: Zones,
                       standoff: Standoff) -> tuple[FloatArray, FloatArray]:
    """The observation points of ``target`` (2,), m: per ray the nearest point at least
    ``min_range_m`` from it outside every zone inflated by ``keep_out_m`` (to
    :data:`RAY_TOL_M`, on the free side), of the rays whose point lies within
    :data:`RANGE_SLACK_M` (or half the distance, if more) of the nearest point's distance.

    Returns
    -------
    points : (J, 2) float array, m
        One per ray that has such a point within ``max_range_m`` (J <= n_directions).
    angles : (J,) float array, rad
        Each point's direction from the target, from +x anticlockwise.
    """
    n = standoff.n_directions
    angles = 2.0 * math.pi * np.arange(n) / n
    u = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (n, 2)
    r0 = max(standoff.min_range_m, 0.0)
    r_max = max(standoff.max_range_m, r0)
    radii = np.arange(r0, r_max + RAY_STEP_M, RAY_STEP_M)  # (K,)
    pts = target[None, None, :] + radii[None, :, None] * u[:, None, :]  # (n, K, 2)
    free = ~np.asarray(contains(zones, pts, standoff.keep_out_m), dtype=bool)
    has = free.any(axis=1)
    first = np.argmax(free, axis=1)  # the first free sample of each ray
    hi = radii[first]
    lo = np.where(first > 0, radii[np.maximum(first - 1, 0)], hi)
    rays = np.flatnonzero(has)
    lo, hi, ur = lo[rays], hi[rays], u[rays]
    while np.any(hi - lo > RAY_TOL_M):  # the boundary between a blocked and a free sample
        mid = 0.5 * (lo + hi)
        ok = ~np.asarray(contains(zones, target + mid[:, None] * ur, standoff.keep_out_m),
                         dtype=bool)
        hi = np.where(ok, mid, hi)
        lo = np.where(ok, lo, mid)
    near = hi.min() if len(hi) else 0.0
    keep = hi <= near + max(RANGE_SLACK_M, 0.5 * near)
    return target + hi[keep, None] * ur[keep], angles[rays][keep]


def pair_points(lengths: FloatArray, angles: FloatArray) -> list[int]:
    """The observation point of each UAV of one team (section 4.4.1's geometry).

    Parameters
    ----------
    lengths : (M, J) float array, m
        Path length of each of the team's M UAVs to each of the target's J points
        (``inf``: no path).
    angles : (J,) float array, rad
        The points' directions from the target.

    Returns
    -------
    list of int
        A point index per UAV.  One UAV: its nearest point.  Two: the pair of distinct
        points whose directions differ by an angle in :data:`SEPARATION_DEG` (else, any
        distinct pair) with the least longer path, ties to the separation nearer 90
        degrees; a team of three or more: each UAV its nearest point not yet taken.
    """
    m, j = lengths.shape
    nearest = [int(np.argmin(lengths[i])) for i in range(m)]
    if m == 1 or j < 2:
        return nearest
    if m > 2:
        taken: list[int] = []
        for i in range(m):
            order = np.argsort(lengths[i], kind="stable")
            pick = next((int(a) for a in order if int(a) not in taken), int(order[0]))
            taken.append(pick)
        return taken
    sep = np.abs((angles[:, None] - angles[None, :] + math.pi) % (2 * math.pi) - math.pi)
    worst = np.maximum(lengths[0][:, None], lengths[1][None, :])  # (J, J)
    np.fill_diagonal(worst, np.inf)
    lo, hi = np.radians(SEPARATION_DEG[0]), np.radians(SEPARATION_DEG[1])
    inside = (sep >= lo - 1e-12) & (sep <= hi + 1e-12)
    for allowed in (inside, np.ones_like(inside)):
        cost = np.where(allowed, worst, np.inf)
        best = float(cost.min())
        if math.isfinite(best):
            ties = np.argwhere(cost <= best * (1.0 + 1e-12))
            a, b = min(ties.tolist(), key=lambda ab: abs(sep[ab[0], ab[1]] - math.pi / 2))
            return [int(a), int(b)]
    return nearest


def standoff_of(scn: Scenario) -> Standoff | None:
    """The planner's stand-off settings (:mod:`hmpc.planning.standoff`) of ``scn``: the
    controller's zone margin (its UAVs keep that far out), a clearance of the fixed-wing
    turn radius v^2 / a_max at the fastest cruise speed (0 for the idealized UAV), the
    controller's minimum range and the detection range; None with
    ``planner.standoff = "none"``.
    """
    if scn.planner.standoff == "none":
        return None
    clearance = 0.0
    if scn.dynamics.model == "fixed-wing":
        a_max = max(abs(a) for a in scn.dynamics.accelerations)
        v = max(u.speed for u in scn.uavs)
        clearance = v * v / a_max if a_max > 0 else 0.0
    return Standoff(margin_m=max(PathParams().margin, scn.controller.nfz_margin_m),
                    clearance_m=clearance,
                    min_range_m=scn.controller.min_range_m,
                    max_range_m=scn.sensor.detection_range_m)
