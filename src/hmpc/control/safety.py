"""Scenario-level no-fly-zone safety: admissible starts, narrow passages, the look-ahead.

The controllers guarantee that a UAV never enters a no-fly zone once its start is
admissible (docs/safety.md):

- an idealized UAV (chapter 4) only flies segments checked against the inflated zones and
  stops when none is admissible;
- a fixed-wing UAV (chapter 5) only takes a first step whose continuation ends on a clear
  loiter circle (:mod:`hmpc.control.terminal`), which is recursively feasible.

So a start must itself be admissible: outside every zone by the margin, and, for a
fixed-wing UAV, with some first control that passes the look-ahead.  :func:`start_problems`
names the UAVs (and the nearest zone) for which that fails; the scenario validation rejects
them.  :func:`narrow_passages` finds the gaps and concavities narrower than a turn diameter
that the thesis excludes (section 5.2): they are allowed, and the UAVs stay safe, but a
fixed-wing UAV may be unable to use them, so the user is warned.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from hmpc.control.fixed_wing import LookaheadParams, admissible_options
from hmpc.control.lookahead import ARC_SUBSTEPS
from hmpc.control.terminal import LoiterSet, loiter_accelerations
from hmpc.core.arrays import FloatArray
from hmpc.core.closing import turn_pockets
from hmpc.core.geometry import Zones, contains, distance_to_zones, segments_intersect
from hmpc.world.dynamics import FixedWingDynamics, UavState

if TYPE_CHECKING:
    from hmpc.config.control import Controller, Dynamics
    from hmpc.config.scenario import Scenario



def build_lookahead(c: Controller, dm: Dynamics, force_terminal: bool = False) -> LookaheadParams:
    """The fixed-wing look-ahead settings of a scenario's ``controller`` table.

    ``force_terminal`` uses the loiter terminal set even where the scenario asks for
    Algorithm 5.1 as written (the start check asks whether *some* safe continuation exists).
    """
    subset = np.array(c.lookahead_accelerations, dtype=float)
    terminal = None
    if c.terminal == "loiter" or force_terminal:
        terminal = LoiterSet(loiter_accelerations(subset), chord_time=dm.update_interval_s
                             / ARC_SUBSTEPS)
    variant = c.lookahead
    if force_terminal and c.terminal == "none":
        variant = "dfs"
    return LookaheadParams(variant=variant, n_steps=c.lookahead_steps, subset=subset,
                           terminal=terminal)


def _nearest_zone(zones: Zones, point: FloatArray) -> tuple[str, float]:
    """Name and distance (m) of the zone nearest to ``point`` (2,)."""
    d = [float(distance_to_zones(zones.subset(k), point)) for k in range(zones.n_zones)]
    k = int(np.argmin(d))
    return zones.names[k], d[k]


def start_problems(scn: Scenario) -> list[str]:
    """One message per UAV whose start is not admissible (empty: every start is).

    A start is admissible when it lies outside every zone inflated by
    ``controller.nfz_margin_m`` and, for fixed-wing UAVs, some first control passes the
    look-ahead with the loiter terminal set (the scenario's own look-ahead when
    ``controller.terminal = "loiter"``, Algorithm 5.1's depth-first search otherwise).
    """
    zones = scn.zones()
    if zones.empty:
        return []
    margin = scn.controller.nfz_margin_m
    pos = np.array([[u.x, u.y] for u in scn.uavs], dtype=float)
    problems: list[str] = []
    inside = contains(zones, pos, margin)
    for k in np.flatnonzero(inside):
        u = scn.uavs[k]
        name, d = _nearest_zone(zones, pos[k])
        where = "inside" if d < 0 else "on the boundary of" if d == 0 else f"{d:.1f} m from"
        problems.append(
            f"uavs[{k}] (id {u.id}): starts {where} no-fly zone {name!r}, within its "
            f"{margin:g} m margin (controller.nfz_margin_m); no admissible move exists"
        )
    dm = scn.dynamics
    speed = np.array([u.speed for u in scn.uavs], dtype=float)
    heading = np.deg2rad([u.heading_deg for u in scn.uavs])
    d_c = 0.0 if scn.delays is None else scn.delays.command_s
    if d_c > 0:
        # the first command takes effect at d_c: until then each UAV flies straight on
        ahead = pos + d_c * np.stack([speed * np.cos(heading), speed * np.sin(heading)], -1)
        hit = segments_intersect(zones, pos, ahead, margin) & ~inside
        for k in np.flatnonzero(hit):
            u = scn.uavs[k]
            problems.append(
                f"delays.command_s: uavs[{k}] (id {u.id}) flies straight for {d_c:g} s "
                "from its start before its first command takes effect, and that enters a "
                "no-fly zone (within controller.nfz_margin_m)")
        inside = inside | hit
        pos = ahead
    if dm.model != "fixed-wing":
        return problems
    dyn = FixedWingDynamics(speed, np.array(dm.accelerations, dtype=float),
                            dm.update_interval_s)
    state = UavState(pos=pos, heading=heading,
                     speed=speed, accel=np.zeros(len(pos)))
    look = build_lookahead(scn.controller, dm, True)
    _, _, ok = admissible_options(state, dyn, zones, margin, look)
    a_max = float(np.max(np.abs(dm.accelerations)))
    for k in np.flatnonzero(~np.any(ok, axis=1) & ~inside):
        u = scn.uavs[k]
        name, d = _nearest_zone(zones, pos[k])
        problems.append(
            f"uavs[{k}] (id {u.id}): no zone-free continuation from the start, {d:.0f} m "
            f"from no-fly zone {name!r} at heading {u.heading_deg:g} deg: at {u.speed:g} m/s "
            f"a fixed-wing UAV turns on a {u.speed**2 / a_max:.0f} m radius and cannot turn "
            "away in time; start it farther away or heading away from the zone"
        )
    return problems


def narrow_passages(scn: Scenario, min_area_m2: float = 1.0) -> list[str]:
    """Warnings about gaps and concavities narrower than a fixed-wing turn diameter.

    Found as the morphological closing of the inflated zones' union with the smallest turn
    radius ``v^2 / a_max`` minus the union itself (:func:`hmpc.core.closing.turn_pockets`):
    every part of it is a pocket that a circle of that radius cannot enter.  Each pocket of
    more than ``min_area_m2`` is named by the zones it touches.  Empty for idealized UAVs,
    which turn in place.
    """
    if scn.dynamics.model != "fixed-wing" or not scn.no_fly_zones:
        return []
    a_max = float(np.max(np.abs(scn.dynamics.accelerations)))
    radius = min(u.speed for u in scn.uavs) ** 2 / a_max
    zones = scn.zones()
    found: dict[tuple[str, ...], int] = {}
    for pocket in turn_pockets(zones, radius, scn.controller.nfz_margin_m, min_area_m2):
        touching = tuple(zones.names[k] for k in pocket.touching)
        found[touching] = found.get(touching, 0) + 1
    out = []
    for names, count in sorted(found.items()):
        what = (f"{count} concavit{'y' if count == 1 else 'ies'} of no-fly zone {names[0]!r}"
                if len(names) == 1 else
                f"{count} gap{'' if count == 1 else 's'} between no-fly zones "
                + ", ".join(repr(n) for n in names))
        plans = ("so planned paths through there may not be flown"
                 if scn.planner.closing == "none" else
                 "and the planner plans around there (planner.closing = 'turn')")
        out.append(
            f"no_fly_zones: {what} narrower than a turn diameter ({2 * radius:.0f} m): "
            f"fixed-wing UAVs keep out of where they could not turn back, {plans}; "
            "Algorithm 5.1 as written (controller.terminal = 'none') can be trapped there "
            "(thesis section 5.2)"
        )
    return out
