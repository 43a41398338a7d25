"""Roles of a mixed team's platforms: where each one is sent (issue 33; not in the thesis).

The ES UAVs keep the thesis's planner (section 4.4: shortest paths, then the assignment of
pairs to emitters; :mod:`hmpc.planning.planner`).  The other platforms each get a goal
point, from the threat's track, and a leg toward it (the first segment of the shortest
path around the zones, :func:`leg_to`), which their controllers follow with C_d + C_v
(:mod:`hmpc.control.platforms`).  The objective, role by role:

- **optical cue** (:func:`optical_goal`): a UAV with an optical sensor is cued to the threat's
  track once its 95 % ellipse fits the field of view at the intended range
  (:func:`hmpc.sensors.optical.model.cue_ready`), and sent to the point at that range across
  the ellipse's long axis (where one bearing shrinks it most), on its own side; before the
  cue it waits at the same bearing, ``stage_m`` farther out.  With several optical UAVs and
  tracks, :func:`assign_cues`: a UAV keeps its track, the threat is served first, the rest
  by least total time.
- **jammer cover** (:func:`jammer_station`): a jammer protects the aircraft's ingress from
  inside the threat's main beam as it looks at the aircraft: on the ray from the threat's
  estimate toward the aircraft, at the nearest point outside every zone by ``keep_out_m``
  (its J/S grows as the jammer closes, ``R_j^-2``).
- **the aircraft** (:func:`aircraft_goal`): holds at its start until cleared (the threat
  localized to the strike accuracy and jammed), then flies to the release point on the
  ray from the threat toward itself at the release range, then back to its start.

Pure functions over numpy arrays; m, rad.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from hmpc.core.arrays import FloatArray
from hmpc.core.geometry import Zones, contains, segments_intersect
from hmpc.planning.exact import ExactField
from hmpc.planning.visibility import zone_graph

__all__ = ["aircraft_goal", "assign_cues", "jammer_station", "leg_to", "major_axis_direction",
           "optical_goal", "ray_clear_point"]

#: Step along a ray in :func:`ray_clear_point`, m.
RAY_STEP_M = 100.0


def major_axis_direction(p_pos: FloatArray) -> float:
    """Direction (rad) of a 2x2 covariance's major axis (m^2)."""
    a, c, b = float(p_pos[0, 0]), float(p_pos[1, 1]), float(p_pos[0, 1])
    return 0.5 * math.atan2(2.0 * b, a - c)


def ray_clear_point(origin: FloatArray, direction: float, zones: Zones, keep_out: float,
                    start: float, stop: float) -> FloatArray:
    """The first point on the ray from ``origin`` (2,) at ``direction`` (rad), between
    ``start`` and ``stop`` (m) from it, outside every zone inflated by ``keep_out`` (m);
    the point at ``stop`` if none is.
    """
    u = np.array([math.cos(direction), math.sin(direction)])
    radii = np.arange(start, max(stop, start) + RAY_STEP_M, RAY_STEP_M)
    pts = origin[None, :] + radii[:, None] * u[None, :]
    if zones.empty:
        return np.asarray(pts[0])
    free = ~np.asarray(contains(zones, pts, keep_out), dtype=bool)
    k = int(np.argmax(free)) if free.any() else len(radii) - 1
    return np.asarray(pts[k])


def optical_goal(threat: FloatArray, p_pos: FloatArray, member_pos: FloatArray,
                 intended_range: float, cued: bool, zones: Zones, keep_out: float,
                 stage_m: float = 5000.0) -> FloatArray:
    """The optical UAV's goal (2,), m: at ``intended_range`` from the track's estimate
    ``threat`` across the major axis of ``p_pos`` (2, 2), on the side of ``member_pos``;
    ``stage_m`` farther out until ``cued``.  A point inside a zone moves out along its ray
    (:func:`ray_clear_point`).
    """
    across = major_axis_direction(p_pos) + math.pi / 2
    side = np.array([math.cos(across), math.sin(across)])
    rel = member_pos - threat
    if float(rel[0] * side[0] + rel[1] * side[1]) < 0:
        across += math.pi
    r = intended_range if cued else intended_range + stage_m
    return ray_clear_point(threat, across, zones, keep_out, r, r + 20000.0)


def assign_cues(times: FloatArray, ready: NDArray[np.bool_], track_ids: list[int],
                held: NDArray[np.int64], priority: int | None = None) -> NDArray[np.int64]:
    """The optical cue assignment (module docstring): each track to at most one optical
    UAV.

    1. A UAV keeps the track it holds while that track stays cue-ready for it (so a cue
       does not flip between tracks from one tick to the next).
    2. The ``priority`` track (the threat), if cue-ready and not held, goes to the free UAV
       that reaches its cue point soonest.
    3. The other free UAVs and cue-ready tracks: the assignment of least total time, by
       :func:`scipy.optimize.linear_sum_assignment`.

    Parameters
    ----------
    times : (U, T) float array, s
        Each UAV's time to each track's cue point (straight line at cruise speed).
    ready : (U, T) bool array
        Whether the track is cue-ready for that UAV (its field of view and intended range).
    track_ids : list of int
        The T tracks' ids.
    held : (U,) int array
        Each UAV's current track id, -1 for none.
    priority : int, optional
        The track served first.

    Returns
    -------
    (U,) int array
        Each UAV's track id; -1 for a UAV without one.
    """
    from scipy.optimize import linear_sum_assignment

    n_u = len(held)
    out = np.full(n_u, -1, dtype=np.int64)
    col = {k: j for j, k in enumerate(track_ids)}
    taken: set[int] = set()
    for i, k in enumerate(held):
        j = col.get(int(k))
        if k >= 0 and j is not None and ready[i, j] and int(k) not in taken:
            out[i] = k
            taken.add(int(k))
    if priority is not None and priority in col and priority not in taken:
        j = col[priority]
        free = [i for i in range(n_u) if out[i] < 0 and ready[i, j]]
        if free:
            i = min(free, key=lambda i: (times[i, j], i))
            out[i] = priority
            taken.add(priority)
    rows = [i for i in range(n_u) if out[i] < 0]
    cols = [j for j, k in enumerate(track_ids) if k not in taken]
    if rows and cols:
        sub = times[np.ix_(rows, cols)]
        ok = ready[np.ix_(rows, cols)]
        r, c = linear_sum_assignment(np.where(ok, sub, 1e18))
        for a, b in zip(r, c, strict=True):
            if ok[a, b]:
                out[rows[a]] = track_ids[cols[b]]
    return out


def jammer_station(threat: FloatArray, aircraft: FloatArray, zones: Zones, keep_out: float,
                   min_range: float) -> FloatArray:
    """The jammer's station (2,), m: on the ray from ``threat`` toward ``aircraft``, the
    nearest point at least ``min_range`` from the threat outside every zone by ``keep_out``,
    and not beyond the aircraft.
    """
    d = aircraft - threat
    dist = float(np.hypot(d[0], d[1]))
    direction = math.atan2(d[1], d[0])
    return ray_clear_point(threat, direction, zones, keep_out, min_range,
                           max(dist, min_range))


def aircraft_goal(phase: str, threat: FloatArray | None, aircraft: FloatArray,
                  home: FloatArray, release_range: float) -> FloatArray:
    """The aircraft's goal (2,), m: ``home`` while holding or egressing; the release point
    (on the ray from the threat toward the aircraft, ``release_range`` from the estimate)
    while ingressing.
    """
    if phase != "ingress" or threat is None:
        return np.asarray(home, dtype=float)
    d = aircraft - threat
    n = float(np.hypot(d[0], d[1]))
    u = d / n if n > 0 else np.array([1.0, 0.0])
    return np.asarray(threat + release_range * u)


def leg_to(pos: FloatArray, goal: FloatArray, zones: Zones, margin: float) -> FloatArray:
    """The leg (2, 2), m, from ``pos`` toward ``goal``: the straight segment where it stays
    out of every zone (inflated by ``margin``), else the first segment of the exact shortest
    path around them (:func:`hmpc.planning.exact.exact_shortest_path`'s, on the zones'
    cached :class:`~hmpc.planning.visibility.ZoneGraph`: the same path); the straight
    segment if no path exists.
    """
    seg = np.stack([pos, goal]).astype(float)
    if zones.empty or not bool(segments_intersect(zones, pos, goal, margin)):
        return seg
    path, _ = ExactField(zone_graph(zones, margin), goal).path(pos)
    if path is None or len(path) < 2:
        return seg
    return np.stack([np.asarray(pos, float), np.asarray(path[1], float)])
