"""The planner's zones for a fixed-wing team: the zones closed by its turn radius (issue 34,
item 4; not in the thesis).

A fixed-wing UAV's safe look-ahead (chapter 5 with the loiter terminal set, docs/safety.md)
keeps it out of every gap or concavity narrower than a turn diameter, where it could not
turn back.  A path planned through such a gap is one the team cannot fly: the pair circles
at its mouth.  With ``planner.closing = "turn"`` the planner plans around them instead: each
pocket of the closing (:func:`hmpc.core.closing.turn_pockets`) is an extra zone for the
planner only; the controllers and the zone check keep the true zones.  The radius is the
largest turn radius of the team, v^2 / a_max at the fastest cruise speed (180 m at the
thesis's 30 m/s and 5 m/s^2), so every UAV can fly the plan; the zones are inflated by the
controller's margin first, as for the warning.  A pocket that holds a UAV at a planner step
is left out of that step, so a UAV inside one still gets a path out.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from hmpc.core.arrays import FloatArray
from hmpc.core.closing import planning_pockets, turn_pockets

if TYPE_CHECKING:
    from hmpc.config.scenario import Scenario


def pockets_of(scn: Scenario) -> tuple[FloatArray, ...]:
    """The planner's extra obstacles (V, 2) m of ``scn``: the pockets of its zones closed by
    the team's largest turn radius; empty for an idealized team, without zones, or with
    ``planner.closing = "none"``.
    """
    if scn.planner.closing == "none" or scn.dynamics.model != "fixed-wing":
        return ()
    a_max = max(abs(a) for a in scn.dynamics.accelerations)
    if not a_max > 0.0:
        return ()
    radius = max(u.speed for u in scn.uavs) ** 2 / a_max
    return planning_pockets(turn_pockets(scn.zones(), radius, scn.controller.nfz_margin_m))
