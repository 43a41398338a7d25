"""The safe terminal set of the fixed-wing look-ahead: loiter circles that clear every zone.

Algorithm 5.1 (thesis section 5.2) admits a first-step control when some continuation of
N_s - 1 further updates stays clear of the no-fly zones.  That proves N_s T seconds of
clearance, not that the UAV can still get out afterwards: in the notch where two
overlapping circles meet, a UAV can be led in step by step until every continuation hits a
zone.  The remedy is the safe-terminal-set argument of receding-horizon control: a
continuation counts only if it *ends* in a state from which the UAV can stay clear forever.
Here that state is one whose loiter circle (the hardest turn of the look-ahead subset, held
for ever; radius v^2 / a_L) clears every zone by the margin.

Recursive feasibility (docs/safety.md): if at tick k the first step u_0 is admitted through
the continuation u_1 .. u_{N_s-1} followed by the loiter circle C, then at tick k + 1 the
shifted sequence u_1 (a first-step option), u_2 .. u_{N_s-1}, a_L (one step along C) followed
by C itself is a candidate of the same search, and every arc of it was already checked.  So
a tick that found an admissible option leaves the next tick one, and a UAV whose start is
admissible never runs out of admissible options, whatever the costs choose.

The circle test is exact for the circle curve, with the chord tolerance of the arc checks
added to the margin so that the look-ahead's chord tests of the loiter arcs pass as well.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hmpc.core.arrays import BoolArray, FloatArray
from hmpc.core.geometry import Zones, _polygon_table
from hmpc.core.polygons import _crossings_odd
from hmpc.core.segments import _point_segment_distance


@dataclass(frozen=True)
class LoiterSet:
    """The terminal loiter circles tried at the end of every continuation.

    Attributes
    ----------
    accelerations : (K,) float array, m/s^2
        Signed transverse accelerations of the loiter turns (positive: left), each of the
        largest magnitude in the look-ahead subset.
    chord_time : float, s
        Duration of one chord of the look-ahead's arc checks; its sagitta on the loiter
        circle is added to the margin.
    """

    accelerations: FloatArray
    chord_time: float


def loiter_accelerations(subset: FloatArray) -> FloatArray:
    """The hardest left and right turns of a look-ahead subset (m/s^2), those present."""
    s = np.asarray(subset, dtype=float)
    a_max = float(np.max(np.abs(s))) if len(s) else 0.0
    if a_max <= 0:
        return np.zeros(0)
    return np.asarray(np.unique(s[np.abs(s) == a_max]))


def loiter_centres(pos: FloatArray, vel: FloatArray, accel: float) -> tuple[FloatArray, FloatArray]:
    """Centres (..., 2) and radii (...) of the circles flown at constant ``accel``.

    A left turn (``accel > 0``, anticlockwise) has its centre on the left of the velocity,
    at the turn radius ``v^2 / |accel|`` (m).
    """
    speed = np.hypot(vel[..., 0], vel[..., 1])
    radius = speed**2 / abs(accel)
    sign = 1.0 if accel > 0 else -1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        nx = np.where(speed > 0, -vel[..., 1] / speed, 0.0) * sign
        ny = np.where(speed > 0, vel[..., 0] / speed, 0.0) * sign
    centres = np.stack([pos[..., 0] + radius * nx, pos[..., 1] + radius * ny], axis=-1)
    return centres, np.asarray(radius)


def circle_curve_clear(
    zones: Zones, centres: FloatArray, radii: FloatArray, margin: FloatArray | float
) -> BoolArray:
    """Whether each circle *curve* stays farther than ``margin`` (m) from every zone.

    A circle clears a zone when the inflated zone lies wholly outside it or wholly inside it
    (a UAV circling round a small zone never enters it).  For a circle zone at distance d
    with radius r: ``d > R + r + m`` or ``d + r + m < R``.  For a polygon with distance
    d_min from the centre to its region (0 inside) and farthest vertex d_max:
    ``d_min > R + m`` or ``d_max + m < R``.

    Parameters
    ----------
    zones : Zones
        No-fly zones.
    centres : (..., 2) float array, m
        Circle centres.
    radii : (...) float array, m
        Circle radii.
    margin : float or (...) float array, m
        Required clearance.

    Returns
    -------
    (...) bool array
    """
    c = np.asarray(centres, dtype=float)
    big_r = np.asarray(radii, dtype=float)
    m = np.asarray(margin, dtype=float)
    ok = np.ones(c.shape[:-1], dtype=bool)
    for cx, cy, r in zones.circles:
        d = np.hypot(c[..., 0] - cx, c[..., 1] - cy)
        ok &= (d > big_r + r + m) | (d + r + m < big_r)
    for poly, e in zip(zones.polygons, _polygon_table(zones).polygons, strict=True):
        d_min = np.min(_point_segment_distance(c[..., 0, None], c[..., 1, None],
                                               e.xa, e.ya, e.dx, e.dy), axis=-1)
        d_min = np.where(_crossings_odd(c, e), 0.0, d_min)
        d_max = np.max(np.hypot(c[..., None, 0] - poly[:, 0], c[..., None, 1] - poly[:, 1]),
                       axis=-1)
        ok &= (d_min > big_r + m) | (d_max + m < big_r)
    return ok


def chord_sagitta(radius: FloatArray | float, speed: FloatArray | float, chord_time: float
                  ) -> FloatArray:
    """Largest gap (m) between a turn arc and the chord over ``chord_time`` s of it."""
    r = np.asarray(radius, dtype=float)
    half_angle = 0.5 * np.asarray(speed, dtype=float) * chord_time / r
    return np.asarray(r * (1.0 - np.cos(np.minimum(half_angle, np.pi / 2))))


def loiter_clear(
    zones: Zones, pos: FloatArray, vel: FloatArray, loiter: LoiterSet, margin: float
) -> BoolArray:
    """Whether some loiter circle of each state (..., 2) clears every zone by ``margin``.

    Parameters
    ----------
    zones : Zones
        No-fly zones.
    pos, vel : (..., 2) float arrays
        States, m and m/s.
    loiter : LoiterSet
        Loiter turns to try (either suffices).
    margin : float
        Zone inflation, m.

    Returns
    -------
    (...) bool array
    """
    out = np.zeros(pos.shape[:-1], dtype=bool)
    if zones.empty:
        return ~out
    speed = np.hypot(vel[..., 0], vel[..., 1])
    for a in loiter.accelerations:
        centres, radii = loiter_centres(pos, vel, float(a))
        tol = chord_sagitta(radii, speed, loiter.chord_time)
        # The look-ahead tests the loiter arcs' chords with max(margin, sagitta); a chord
        # lies up to one sagitta inside the circle, hence the extra tolerance.
        out |= circle_curve_clear(zones, centres, radii, np.maximum(margin, tol) + 2 * tol)
    return out


def loiter_reach(speed: FloatArray | float, loiter: LoiterSet) -> FloatArray:
    """Farthest a loiter circle takes a UAV from where it starts (2 v^2 / a_L), plus the
    chord tolerance, m: a state farther than this (plus the margin) from every zone has a
    clear loiter circle.
    """
    v = np.asarray(speed, dtype=float)
    if len(loiter.accelerations) == 0:
        return np.zeros_like(v)
    a = float(np.min(np.abs(loiter.accelerations)))
    r = v**2 / a
    s = chord_sagitta(r, v, loiter.chord_time)
    return np.asarray(2.0 * r + 3.0 * s)
