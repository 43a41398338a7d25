"""UAV dynamics models.

Chapter 4's idealized UAV (section 4.5): constant pre-set speed v_M, instantaneous heading
changes in fixed increments, or zero speed.  Between controller ticks a UAV flies straight.

State convention: positions (U, 2) m, heading (U,) rad from +x counter-clockwise, speed (U,)
m/s.  ``velocity = speed * (cos heading, sin heading)`` (docs/architecture.md, conventions).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from hmpc.core.arrays import FloatArray

if TYPE_CHECKING:
    from hmpc.core.components import Command

MotionFn = Callable[[FloatArray], tuple[FloatArray, FloatArray]]


@dataclass(frozen=True)
class UavState:
    """Kinematic state of all UAVs at one time.

    Attributes
    ----------
    pos : (U, 2) float array, m
    heading : (U,) float array, rad
    speed : (U,) float array, m/s (0 when stopped)
    accel : (U,) float array, m/s^2, or None
        Transverse acceleration being applied (fixed-wing UAVs; None: all zero).
    """

    pos: FloatArray
    heading: FloatArray
    speed: FloatArray
    accel: FloatArray | None = None

    @property
    def turn_accel(self) -> FloatArray:
        """(U,) applied transverse acceleration, m/s^2 (zeros if none)."""
        return np.zeros(len(self.pos)) if self.accel is None else self.accel

    @cached_property
    def vel(self) -> FloatArray:
        """(U, 2) velocity, m/s (computed once per state, read-only: the event loop asks
        for it at every event).
        """
        v = velocity(self.heading, self.speed)
        v.flags.writeable = False
        return v


def velocity(heading: FloatArray, speed: FloatArray) -> FloatArray:
    """Velocity vectors (..., 2) in m/s from heading (rad) and speed (m/s)."""
    h = np.asarray(heading, dtype=float)
    v = np.asarray(speed, dtype=float)
    out = np.empty(np.broadcast(h, v).shape + (2,))  # np.broadcast_shapes, cheaper
    np.multiply(v, np.cos(h), out=out[..., 0])
    np.multiply(v, np.sin(h), out=out[..., 1])
    return out


@dataclass(frozen=True)
class ControlOptions:
    """The control options of every UAV at one tick.

    Attributes
    ----------
    heading : (U, P) float array, rad
    speed : (U, P) float array, m/s
    accel : (U, P) float array, m/s^2, or None
        Transverse accelerations (fixed-wing options); None for the idealized UAV.
    """

    heading: FloatArray
    speed: FloatArray
    accel: FloatArray | None = None

    @property
    def vel(self) -> FloatArray:
        """(U, P, 2) option velocities, m/s."""
        return velocity(self.heading, self.speed)


@dataclass(frozen=True)
class IdealizedDynamics:
    """Chapter 4 idealized UAV (section 4.5).

    Attributes
    ----------
    cruise_speed : (U,) float array, m/s
        The pre-set speed v_M of each UAV.
    heading_increment : float, rad
        Heading-change options are k * heading_increment over the full circle.
    allow_stop : bool
        Whether zero speed is an option.
    """

    cruise_speed: FloatArray
    heading_increment: float
    allow_stop: bool = True
    name: str = "idealized"

    @property
    def heading_changes(self) -> FloatArray:
        """(P_h,) heading changes, rad, from 0 anticlockwise in increments (no duplicates)."""
        n = max(1, int(round(2 * np.pi / self.heading_increment)))
        k = np.arange(n)
        return np.asarray(np.where(k <= n // 2, k, k - n) * self.heading_increment)

    def options(self, state: UavState) -> ControlOptions:
        """Headings ``heading + k * increment`` at cruise speed, plus (optionally) stop.

        The heading changes and the (U, P) speeds depend on the parameters only and are
        built once (kept on the instance, read-only).
        """
        dh, speed = self._option_table(len(state.heading))
        heading = np.empty(speed.shape)
        np.add(state.heading[:, None], dh[None, :], out=heading[:, :len(dh)])
        if self.allow_stop:
            heading[:, len(dh)] = state.heading
        return ControlOptions(heading=heading, speed=speed)

    def _option_table(self, n_uavs: int) -> tuple[FloatArray, FloatArray]:
        """``heading_changes`` (P_h,) and the options' speeds (U, P), cached per U."""
        cache = self.__dict__.setdefault("_options_cache", {})
        hit = cache.get(n_uavs)
        if hit is None:
            dh = self.heading_changes
            speed = np.broadcast_to(self.cruise_speed[:, None], (n_uavs, len(dh)))
            if self.allow_stop:
                speed = np.concatenate([speed, np.zeros((n_uavs, 1))], axis=1)
            speed = np.array(speed, dtype=float)
            dh.setflags(write=False)
            speed.setflags(write=False)
            hit = cache[n_uavs] = (dh, speed)
        return hit

    def apply(self, state: UavState, command: Command) -> UavState:
        """The commanded heading and speed, at once (section 4.5)."""
        # the constructor, not dataclasses.replace: the same state, less overhead per tick
        return UavState(state.pos, command.heading, command.speed, state.accel)

    def advance(self, state: UavState, dt: float) -> UavState:
        """Straight-line motion for ``dt`` s (heading and speed, so the velocity, kept)."""
        vel = state.vel
        out = UavState(state.pos + vel * dt, state.heading, state.speed, state.accel)
        out.__dict__["vel"] = vel  # the same heading and speed: the same (read-only) velocity
        return out

    def motion(self, state: UavState, t0: float) -> MotionFn:
        """Straight-line motion from ``t0``: ``f(t) -> (pos (..., U, 2), vel (..., U, 2))``."""
        return UavMotion(state.pos, state.vel, t0)


#: The 11 transverse-acceleration options of section 5.1, m/s^2.
FIXED_WING_ACCELERATIONS = np.array(
    [-5.0, -5 / 2, -5 / 4, -5 / 8, -5 / 16, 0.0, 5 / 16, 5 / 8, 5 / 4, 5 / 2, 5.0]
)
#: The look-ahead subset of Algorithm 5.1 (straight, hard left, hard right), m/s^2.
LOOKAHEAD_ACCELERATIONS = np.array([0.0, 5.0, -5.0])

def turn_coefficients(omega_t: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``sin(wT)/(wT)`` and ``(1 - cos(wT))/(wT)``, exact and smooth through wT = 0.

    Written with ``numpy.sinc`` (``sin(pi x)/(pi x)``, 1 at 0) and
    ``1 - cos x = 2 sin^2(x/2)``, so the straight-line limit needs no special case.
    """
    wt = np.asarray(omega_t, dtype=float)
    half = _sinc(wt / (2 * np.pi))
    return _sinc(wt / np.pi), np.asarray(0.5 * wt * half * half)


_EPS = float(np.finfo(np.float64).eps)


def _sinc(x: FloatArray) -> FloatArray:
    """``numpy.sinc`` of a float array, its arithmetic verbatim without its overhead:
    ``y = pi x`` (``eps`` where 0), ``sin(y) / y``.
    """
    y = np.pi * x
    y = np.where(y != 0, y, _EPS)
    return np.asarray(np.sin(y) / y)


def coordinated_turn(
    pos: FloatArray, vel: FloatArray, accel: FloatArray | float, dt: FloatArray | float
) -> tuple[FloatArray, FloatArray]:
    """Equation 5.1: the coordinated turn at constant speed, vectorized.

    The UAV turns at ``omega = a_t / v`` (equation 5.2, positive: anticlockwise, i.e. a left
    turn).  As ``omega -> 0`` the transition tends to the straight line; the coefficients
    are evaluated in a form that is exact there (:func:`turn_coefficients`).

    Parameters
    ----------
    pos, vel : (..., 2) float arrays
        Position (m) and velocity (m/s), broadcast together with ``accel`` and ``dt``.
    accel : (...) float array
        Transverse acceleration a_t, m/s^2.
    dt : float or (...) float array
        Time T, s.

    Returns
    -------
    pos, vel : (..., 2) float arrays
        State after ``dt``.
    """
    v = np.asarray(vel, dtype=float)
    return _turn(np.asarray(pos, dtype=float), v, turn_rate(v, accel), dt)


def turn_rate(vel: FloatArray, accel: FloatArray | float) -> FloatArray:
    """Equation 5.2: the turn rate ``omega = a_t / v`` (rad/s) of velocities ``vel``
    (..., 2), m/s, under transverse accelerations ``accel`` (m/s^2); 0 where v = 0.
    """
    v = np.asarray(vel, dtype=float)
    a = np.asarray(accel, dtype=float)
    speed = np.hypot(v[..., 0], v[..., 1])
    moving = speed > 0
    if moving.all():
        return np.asarray(a / speed)  # what the masked form below gives when every UAV moves
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.asarray(np.where(moving, a / np.where(moving, speed, 1.0), 0.0))


def _turn(p: FloatArray, v: FloatArray, omega: FloatArray, dt: FloatArray | float
          ) -> tuple[FloatArray, FloatArray]:
    """:func:`coordinated_turn` from position ``p`` and velocity ``v`` (..., 2) at the turn
    rate ``omega`` (rad/s) from :func:`turn_rate`, for ``dt`` s.
    """
    t = np.asarray(dt, dtype=float)
    if t.ndim == 0 and p.ndim == 2 and p.shape == v.shape and len(p) <= _SCALAR_UAVS \
            and np.shape(omega) == (len(p),):
        return _turn_floats(p, v, omega, float(t))
    wt = omega * t
    s, c = turn_coefficients(wt)
    vx, vy = v[..., 0], v[..., 1]
    shape = np.broadcast(p, v, np.asarray(wt)[..., None]).shape  # np.broadcast_shapes, cheaper
    new_p = np.empty(shape)
    new_v = np.empty(shape)
    new_p[..., 0] = p[..., 0] + t * (s * vx - c * vy)
    new_p[..., 1] = p[..., 1] + t * (c * vx + s * vy)
    cw, sw = np.cos(wt), np.sin(wt)
    new_v[..., 0] = cw * vx - sw * vy
    new_v[..., 1] = sw * vx + cw * vy
    return new_p, new_v


#: Up to this many UAVs, one state's eq. (5.1) runs on Python floats (:func:`_turn_floats`).
_SCALAR_UAVS = 16
_PI = float(np.pi)


def _turn_floats(p: FloatArray, v: FloatArray, omega: FloatArray, t: float
                 ) -> tuple[FloatArray, FloatArray]:
    """:func:`_turn` for one state of a few UAVs (p, v (U, 2), omega (U,), one ``t``), on
    Python floats: its arithmetic operation for operation (``_sinc``'s ``pi (x / pi)`` and
    ``eps`` at 0, ``0.5 wt h h``; ``math.sin``/``math.cos`` give numpy's bits here, tested),
    so the same bits with far less overhead than numpy on (4, 2) arrays.
    """
    out_p, out_v = [], []
    for (px, py), (vx, vy), w in zip(p.tolist(), v.tolist(), omega.tolist(), strict=True):
        wt = w * t
        y = _PI * (wt / _PI)
        y = y if y != 0 else _EPS
        s = math.sin(y) / y
        y = _PI * (wt / (2 * _PI))
        y = y if y != 0 else _EPS
        half = math.sin(y) / y
        c = 0.5 * wt * half * half
        out_p.append((px + t * (s * vx - c * vy), py + t * (c * vx + s * vy)))
        cw, sw = math.cos(wt), math.sin(wt)
        out_v.append((cw * vx - sw * vy, sw * vx + cw * vy))
    return np.array(out_p, dtype=float).reshape(-1, 2), np.array(out_v, dtype=float).reshape(-1, 2)


def heading_of(vel: FloatArray) -> FloatArray:
    """Heading (rad, from +x counter-clockwise) of velocity vectors (..., 2)."""
    v = np.asarray(vel, dtype=float)
    return np.asarray(np.arctan2(v[..., 1], v[..., 0]))


@dataclass(frozen=True)
class FixedWingDynamics:
    """Chapter 5 fixed-wing UAV: constant speed, coordinated turns (equation 5.1).

    Attributes
    ----------
    cruise_speed : (U,) float array, m/s
    accelerations : (P,) float array, m/s^2
        Transverse-acceleration options (section 5.1: 0, +-5/16, ..., +-5).
    update_interval : float, s
        Controller update interval T (section 5.2: 3 s).
    """

    cruise_speed: FloatArray
    accelerations: FloatArray
    update_interval: float
    name: str = "fixed-wing"

    @property
    def max_turn_rate(self) -> FloatArray:
        """(U,) largest turn rate a_max / v, rad/s (0.1667 at 5 m/s^2 and 30 m/s)."""
        return np.asarray(np.max(np.abs(self.accelerations)) / self.cruise_speed)

    def option_states(self, state: UavState, dt: float) -> tuple[FloatArray, FloatArray]:
        """Position and velocity (U, P, 2) after ``dt`` under every acceleration option."""
        return coordinated_turn(
            state.pos[:, None, :], state.vel[:, None, :], self.accelerations[None, :], dt
        )

    def options(self, state: UavState) -> ControlOptions:
        """Every acceleration option of every UAV, at the current heading and speed."""
        shape = (len(state.pos), len(self.accelerations))
        return ControlOptions(
            heading=np.broadcast_to(state.heading[:, None], shape),
            speed=np.broadcast_to(state.speed[:, None], shape),
            accel=np.broadcast_to(self.accelerations[None, :], shape),
        )

    def apply(self, state: UavState, command: Command) -> UavState:
        """The commanded transverse acceleration, held until the next update."""
        out = UavState(state.pos, state.heading, state.speed, command.accel)
        if "vel" in state.__dict__:  # the same heading and speed: the same velocity
            out.__dict__["vel"] = state.__dict__["vel"]
        return out

    def advance(self, state: UavState, dt: float) -> UavState:
        """The coordinated turn of the applied accelerations for ``dt`` s."""
        pos, vel = coordinated_turn(state.pos, state.vel, state.turn_accel, dt)
        return UavState(pos, heading_of(vel), state.speed, state.accel)

    def motion(self, state: UavState, t0: float) -> MotionFn:
        """Arcs from ``t0``: ``f(t) -> (pos (..., U, 2), vel (..., U, 2))``."""
        v0 = np.asarray(state.vel, dtype=float)
        # the turn rates once per motion, not per evaluation
        return UavMotion(np.asarray(state.pos, dtype=float), v0, t0,
                         turn_rate(v0, state.turn_accel))


@dataclass(frozen=True, eq=False)
class UavMotion:
    """Every UAV's motion from ``t0`` under fixed controls, as a callable
    ``f(t) -> (pos (..., U, 2), vel (..., U, 2))`` and as the data behind it (for compiled
    solvers, :mod:`hmpc.kernels.numba.crossings`).

    Attributes
    ----------
    p0, v0 : (U, 2) float arrays
        Position (m) and velocity (m/s) at ``t0``.
    t0 : float, s
    omega : (U,) float array or None
        Turn rates (rad/s) of the coordinated turns (eq. 5.1); None: straight lines
        (chapter 4's idealized UAV between ticks).
    """

    p0: FloatArray
    v0: FloatArray
    t0: float
    omega: FloatArray | None = None
    # read-only broadcasts of v0 per shape, for straight lines
    _views: dict[tuple[int, ...], FloatArray] = field(default_factory=dict, repr=False)

    def __call__(self, t: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Positions (..., U, 2), m, and velocities (..., U, 2), m/s, at times ``t`` (...),
        s.
        """
        dt = np.asarray(t, dtype=float) - self.t0
        if self.omega is not None:
            return _turn(self.p0, self.v0, self.omega, dt)
        pos = self.p0 + self.v0 * dt[..., None]
        vel = self._views.get(pos.shape)
        if vel is None:
            # v0 repeated, read-only (cheaper than np.broadcast_to for one motion's few calls)
            vel = np.empty(pos.shape)
            vel[...] = self.v0
            vel.flags.writeable = False
            self._views[pos.shape] = vel
        return pos, vel
