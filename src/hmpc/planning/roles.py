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
  cue it waits at the same bearing, ``stage_m`` farther out.  With several optical UAVs the
  directions are spread by ``spread`` about the threat.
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
                 stage_m: float = 5000.0, spread: float = 0.0) -> FloatArray:
    """The optical UAV's goal (2,), m: at ``intended_range`` from the threat's estimate
    ``threat`` across the major axis of ``p_pos`` (2, 2), on the side of ``member_pos``,
    turned by ``spread`` (rad); ``stage_m`` farther out until ``cued``.  A point inside a
    zone moves out along its ray (:func:`ray_clear_point`).
    """
    across = major_axis_direction(p_pos) + math.pi / 2
    side = np.array([math.cos(across), math.sin(across)])
    rel = member_pos - threat
    if float(rel[0] * side[0] + rel[1] * side[1]) < 0:
        across += math.pi
    across += spread
    r = intended_range if cued else intended_range + stage_m
    return ray_clear_point(threat, across, zones, keep_out, r, r + 20000.0)


def assign_cues(member_pos: FloatArray, speed: FloatArray, goals: FloatArray,
                track_ids: list[int]) -> NDArray[np.int64]:
    """The optical cue assignment: each track to at most one optical UAV, the assignment of
    least total time to the cue points (``|goal - position| / speed``, straight line), by
    :func:`scipy.optimize.linear_sum_assignment`.

    Parameters
    ----------
    member_pos : (U, 2) float array, m
        The optical UAVs.
    speed : (U,) float array, m/s
        Their cruise speeds.
    goals : (U, T, 2) float array, m
        Each member's cue point for each cue-ready track.
    track_ids : list of int
        The T tracks' ids.

    Returns
    -------
    (U,) int array
        Each member's track id; -1 for a member left without one (more UAVs than tracks).
    """
    from scipy.optimize import linear_sum_assignment

    out = np.full(len(member_pos), -1, dtype=np.int64)
    if not len(track_ids) or not len(member_pos):
        return out
    d = goals - member_pos[:, None, :]
    cost = np.hypot(d[..., 0], d[..., 1]) / speed[:, None]
    rows, cols = linear_sum_assignment(cost)
    out[rows] = np.asarray(track_ids, dtype=np.int64)[cols]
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
