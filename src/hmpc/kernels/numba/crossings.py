"""Beam crossings with the Newton solve compiled: ``numerics.kernels = "numba"``.

The same algorithm as :func:`hmpc.world.emitters.next_crossings`: a linear first guess from
``g'(t_now)``, then Newton on ``g(t) = phase0 + omega t - beta(t) = 2 pi n`` for the pairs
far from their emitter, where it is safe; near pairs, and any pair whose Newton does not
converge, go to the same numpy marching fallback (:func:`hmpc.world.crossings._march`).  The
compiled part works pair by pair on scalars: the emitters' piecewise-quadratic trajectory
table (:meth:`hmpc.world.emitters.EmitterTrajectories.table`) and the UAVs' straight legs or arcs
(:class:`hmpc.world.dynamics.UavMotion`) are handed over as arrays, not as Python callables.

What can differ from the numpy solver, and by how much:

- numba calls the C library's ``atan2``, ``sin`` and ``cos``, which may differ from numpy's
  in the last bit; each bearing then differs by about 1e-16 rad;
- each pair stops iterating when its own step is below ``tol``, while the numpy solver
  iterates every pair until all have converged (a converged pair then moves by a few ulp).

A root found by Newton is exact to about ``1e-12`` s either way, so the two solvers'
crossing times agree to about that (``tests/test_crossings_numba.py`` asserts ``1e-9`` s,
the solver's own tolerance); the runs differ only by rounding that the closed loop may
amplify.  A motion that is not a :class:`~hmpc.world.dynamics.UavMotion` (a user's own dynamics)
is solved by the numpy solver.

This module imports numba: :func:`crossing_solver` imports it only when the option is on.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from hmpc.core.arrays import FloatArray
from hmpc.kernels.numba.scalar import kernel_array
from hmpc.kernels.numba.scalar import turn as _turn
from hmpc.world.crossings import _march, crossing_inputs
from hmpc.world.dynamics import UavMotion
from hmpc.world.emitters import EmitterTrajectories, next_crossings

_TWO_PI = 2.0 * math.pi
_EPS = float(np.finfo(np.float64).eps)




@njit(cache=True, inline="always")
def _emitter(cols: FloatArray, row: int, t0: float, inv_dt: float, n_k: float,
             t: float) -> tuple[float, float, float, float]:  # pragma: no cover - compiled
    """Emitter position and velocity at ``t`` from its trajectory table (see
    :meth:`EmitterTrajectories.state`).
    """
    x = min(max(float(math.floor((t - t0) * inv_dt)), -1.0), n_k)
    j = int(x) + row
    tau = t - cols[0, j]
    h = 0.5 * tau * tau
    return (cols[1, j] + tau * cols[3, j] + h * cols[5, j],
            cols[2, j] + tau * cols[4, j] + h * cols[6, j],
            cols[3, j] + tau * cols[5, j],
            cols[4, j] + tau * cols[6, j])


@njit(cache=True, inline="always")
def _uav(p0: FloatArray, v0: FloatArray, om: FloatArray, turning: bool, tm0: float, u: int,
         t: float) -> tuple[float, float, float, float]:  # pragma: no cover - compiled
    """UAV position and velocity at ``t``: the straight leg or the arc of eq. (5.1)."""
    dt = t - tm0
    vx, vy = v0[u, 0], v0[u, 1]
    if not turning:
        return p0[u, 0] + vx * dt, p0[u, 1] + vy * dt, vx, vy
    return _turn(p0[u, 0], p0[u, 1], vx, vy, om[u], dt)


@njit(cache=True)
def _newton(tn: FloatArray, ph: FloatArray, omv: FloatArray, cols: FloatArray,
            rows: FloatArray, t0: float, inv_dt: float, n_k: float, p0: FloatArray,
            v0: FloatArray, om: FloatArray, turning: bool, tm0: float, tol: float
            ) -> tuple[FloatArray, NDArray[np.bool_], FloatArray, FloatArray
                       ]:  # pragma: no cover - compiled
    """Per pair (E, U): the crossing time, whether Newton settled it, ``d0`` and ``beta0``."""
    n_e, n_u = tn.shape
    out = np.empty((n_e, n_u))
    ok = np.zeros((n_e, n_u), dtype=np.bool_)
    d0s = np.empty((n_e, n_u))
    b0s = np.empty((n_e, n_u))
    for e in range(n_e):
        w = abs(omv[e])
        s = 1.0 if omv[e] > 0 else -1.0
        row = int(rows[e])
        for u in range(n_u):
            t_now = tn[e, u]
            pex, pey, vex, vey = _emitter(cols, row, t0, inv_dt, n_k, t_now)
            pux, puy, vux, vuy = _uav(p0, v0, om, turning, tm0, u, t_now)
            rx, ry = pux - pex, puy - pey
            r2 = rx * rx + ry * ry
            rate0 = (rx * (vuy - vey) - ry * (vux - vex)) / max(r2, 1e-300)
            beta0 = math.atan2(ry, rx)
            speed0 = math.hypot(vux, vuy) + math.hypot(vex, vey)
            g0 = s * (ph[e] + omv[e] * t_now - beta0)
            d0 = _TWO_PI * (math.floor((g0 + 100.0 * w * tol + 1e-12) / _TWO_PI) + 1.0) - g0
            d0s[e, u] = d0
            b0s[e, u] = beta0
            t = t_now + d0 / max(w - s * rate0, 0.5 * w)
            if math.sqrt(r2) < 30.0 * speed0 / w:  # near: the fallback decides
                out[e, u] = t
                continue
            conv = False
            for _ in range(8):
                pex, pey, vex, vey = _emitter(cols, row, t0, inv_dt, n_k, t)
                pux, puy, vux, vuy = _uav(p0, v0, om, turning, tm0, u, t)
                rx, ry = pux - pex, puy - pey
                r2 = max(rx * rx + ry * ry, 1e-300)
                rate = (rx * (vuy - vey) - ry * (vux - vex)) / r2
                wrapped = math.atan2(ry, rx) - beta0 + math.pi
                wrapped = (wrapped - _TWO_PI * math.floor(wrapped / _TWO_PI)) - math.pi
                resid = w * (t - t_now) - s * wrapped - d0
                resid /= max(w - s * rate, 0.5 * w)
                t = t - resid
                if abs(resid) < tol:
                    conv = True
                    break
            out[e, u] = t
            ok[e, u] = conv and t > t_now
    return out, ok, d0s, b0s


def next_crossings_numba(
    t_now: ArrayLike,
    phase0: ArrayLike,
    omega: ArrayLike,
    trajectories: EmitterTrajectories,
    motion: UavMotion,
    tol: float = 1e-9,
    *,
    n_uavs: int | None = None,
    max_periods: float = 20.0,
) -> FloatArray:
    """:func:`hmpc.world.emitters.next_crossings` with the Newton part compiled; (E, U), s.

    Same arguments, except that the emitters come as their trajectory table and the UAVs
    as a :class:`~hmpc.world.dynamics.UavMotion` (the data behind the callables).
    """
    ph, om, tn = crossing_inputs(t_now, phase0, omega, tol, n_uavs)
    cols, rows, grid = trajectories.table()
    t, _ = _solve(tn, ph, om, (cols, rows.astype(np.float64), grid), trajectories, motion,
                  tol, max_periods)
    return t


_NO_TURN = np.zeros(0)

#: A UAV motion's data as the kernels take it: p0 (U, 2) m, v0 (U, 2) m/s, turn rates (U,)
#: rad/s (empty on straight legs), turning, t0 s.
MotionData = tuple[FloatArray, FloatArray, FloatArray, bool, float]


def _solve(tn: FloatArray, ph: FloatArray, om: FloatArray,
           table: tuple[FloatArray, FloatArray, tuple[float, float, float]],
           trajectories: EmitterTrajectories, motion: UavMotion, tol: float,
           max_periods: float) -> tuple[FloatArray, MotionData]:
    """The crossings (E, U), s, after checked inputs (:func:`hmpc.world.crossings.crossing_inputs`):
    the compiled Newton solve, and :func:`hmpc.world.crossings._march` for the pairs it leaves;
    with the motion's data as passed to the kernels (for :func:`_valid`).
    """
    cols, rows, (t0, inv_dt, n_k) = table
    turning = motion.omega is not None
    data: MotionData = (
        kernel_array(motion.p0), kernel_array(motion.v0),
        kernel_array(motion.omega if motion.omega is not None else _NO_TURN),
        turning, float(motion.t0))
    t, ok, d0, beta0 = _newton(np.ascontiguousarray(tn), ph, om, cols, rows, t0, inv_dt, n_k,
                               *data, float(tol))
    if not ok.all():
        w = np.abs(om)[:, None]
        s = np.sign(om)[:, None]
        fallback = _march(tn, d0, beta0, w, s, ~ok, trajectories.state, motion, tol,
                          max_periods)
        t = np.where(ok, t, fallback)
    return t, data


#: Half-width (m) of the band around the detection range inside which the compiled range
#: test defers to numpy's (:meth:`CompiledCrossings.with_valid`): the compiled UAV position of a
#: turn may differ from numpy's by a few ulp (C library sin and cos), ~1e-11 m here.
RANGE_GUARD_M = 1e-6


@njit(cache=True)
def _valid(tc: FloatArray, cols: FloatArray, rows: FloatArray, t0: float, inv_dt: float,
           n_k: float, p0: FloatArray, v0: FloatArray, om: FloatArray, turning: bool,
           tm0: float, win_s: FloatArray, win_e: FloatArray, detection_range: float,
           guard: float, out: FloatArray) -> bool:  # pragma: no cover - compiled
    """Write into ``out`` (E, U): ``tc`` where the pair is in range at ``tc`` and the emitter
    on (some window ``win_s <= tc < win_e``), else inf; NaN where the range lies within
    ``guard`` m of ``detection_range`` (numpy decides those).  Whether any is NaN.

    The emitter position is :meth:`EmitterTrajectories.state`'s arithmetic and a straight
    UAV leg :class:`UavMotion`'s (the same IEEE products and sums: the same bits).
    """
    n_e, n_u = tc.shape
    unsure = False
    for e in range(n_e):
        row = int(rows[e])
        for u in range(n_u):
            t = tc[e, u]
            on = False
            for j in range(win_s.shape[1]):
                if t >= win_s[e, j] and t < win_e[e, j]:
                    on = True
                    break
            if not on:
                out[e, u] = math.inf
                continue
            pex, pey, _, _ = _emitter(cols, row, t0, inv_dt, n_k, t)
            pux, puy, _, _ = _uav(p0, v0, om, turning, tm0, u, t)
            dx, dy = pex - pux, pey - puy
            dist = math.sqrt(dx * dx + dy * dy)
            if abs(dist - detection_range) <= guard:
                out[e, u] = math.nan
                unsure = True
            else:
                out[e, u] = t if dist <= detection_range else math.inf
    return unsure


class CompiledCrossings:
    """The crossing solver with :func:`next_crossings`'s signature (callables for the
    states; the compiled kernel whenever the UAV motion is a :class:`UavMotion`), and
    :meth:`with_valid`, the crossings and their validity in compiled code.
    """

    def __init__(self, trajectories: EmitterTrajectories) -> None:
        self.trajectories = trajectories
        cols, rows, grid = trajectories.table()
        self._table = (cols, rows.astype(np.float64), grid)
        self._checked: tuple[object, object, FloatArray, FloatArray] | None = None

    def __call__(self, t_now: ArrayLike, phase0: ArrayLike, omega: ArrayLike,
                 emitter_state: Callable, uav_state: Callable, tol: float = 1e-9,
                 **kw: object) -> FloatArray:
        """(E, U) crossing times, s, as :func:`next_crossings` (compiled for a UavMotion)."""
        if isinstance(uav_state, UavMotion) and emitter_state == self.trajectories.state:
            return next_crossings_numba(t_now, phase0, omega, self.trajectories, uav_state,
                                        tol, **kw)  # type: ignore[arg-type]
        return next_crossings(t_now, phase0, omega, emitter_state, uav_state, tol,
                              **kw)  # type: ignore[arg-type]

    def with_valid(self, t_now: float | FloatArray, phase0: FloatArray, omega: FloatArray,
                   motion: object, n_uavs: int, win_start: FloatArray, win_end: FloatArray,
                   detection_range: float, tol: float = 1e-9
                   ) -> tuple[FloatArray, FloatArray] | None:
        """``(tc, valid)`` (E, U), s, of :meth:`hmpc.sim.truth.Truth.crossings` for a radar-only
        truth: the crossings (:func:`next_crossings_numba`), and ``tc`` where that crossing
        is a detection (in range, emitter on) else inf, the tests compiled (:func:`_valid`)
        with numpy's booleans; None for a motion that is not a :class:`UavMotion`.
        """
        if not isinstance(motion, UavMotion):
            return None
        chk = self._checked
        if chk is None or chk[0] is not phase0 or chk[1] is not omega:
            ph, om, _ = crossing_inputs(0.0, phase0, omega, tol, 1)
            chk = self._checked = (phase0, omega, ph, om)
        ph, om = chk[2], chk[3]
        if not tol > 0:
            raise ValueError(f"tol must be > 0 s, got {tol}")
        if isinstance(t_now, float):
            tn = np.full((ph.shape[0], n_uavs), t_now)
        else:
            _, _, tn = crossing_inputs(t_now, ph, om, tol, n_uavs)
        t, data = _solve(tn, ph, om, self._table, self.trajectories, motion, tol, 20.0)
        cols, rows, (t0, inv_dt, n_k) = self._table
        valid = np.empty_like(t)
        if _valid(t, cols, rows, t0, inv_dt, n_k, *data, win_start, win_end,
                  float(detection_range), RANGE_GUARD_M, valid):
            again = np.isnan(valid)
            e_pos, _ = self.trajectories.state(t)
            u_pos, _ = motion(t)
            d = e_pos - u_pos
            d *= d
            near = np.sqrt(d[..., 0] + d[..., 1]) <= detection_range
            valid[again] = np.where(near, t, np.inf)[again]
        return t, valid


CrossingSolver = Callable[..., FloatArray]


def crossing_solver(trajectories: EmitterTrajectories) -> CompiledCrossings:
    """A solver with :func:`next_crossings`'s signature (callables for the states) that
    runs the compiled kernel whenever the UAV motion is a :class:`UavMotion`
    (:class:`CompiledCrossings`, with :meth:`~CompiledCrossings.with_valid`).
    """
    return CompiledCrossings(trajectories)
