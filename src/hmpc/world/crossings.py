"""The beam-crossing solve's pieces: bearings and their rates, Newton, the marching fallback.

:func:`hmpc.world.emitters.next_crossings` (the algorithm is in its docstring) and its
compiled twin :mod:`hmpc.kernels.numba.crossings` share them: the checked inputs
(:func:`crossing_inputs`), the emitter-UAV geometry (:func:`_geometry`,
:func:`_bearing_rate`), the Newton iterations of far pairs (:func:`_newton`) and the
marching fallback with its safeguarded refinement (:func:`_march`, :func:`_refine`).
Emitter and UAV motion come as callables ``t (E, U) -> (pos, vel)``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.angles import TWO_PI, wrap_angle
from hmpc.core.arrays import BoolArray, FloatArray

StateFn = Callable[[FloatArray], tuple[FloatArray, FloatArray]]
"""Motion callable: times ``t`` (E, U), s -> ``(pos, vel)``, each (E, U, 2), m and m/s."""


def _bearing_rate(
    t: FloatArray, emitter_state: StateFn, uav_state: StateFn
) -> tuple[FloatArray, FloatArray]:
    """Bearing emitter -> UAV (rad) and its rate ``(r x v_rel) / |r|^2`` (rad/s), each (E, U)."""
    pe, ve = emitter_state(t)
    pu, vu = uav_state(t)
    r = pu - pe
    v = vu - ve
    rx, ry = r[..., 0], r[..., 1]
    # r = 0 (UAV exactly over the emitter): bearing 0 by atan2's convention, rate 0.
    rate = rx * v[..., 1]
    rate -= ry * v[..., 0]
    r2 = rx * rx
    r2 += ry * ry
    rate /= np.maximum(r2, 1e-300, out=r2)
    return np.arctan2(ry, rx), rate


def _geometry(
    t: FloatArray, emitter_state: StateFn, uav_state: StateFn
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Bearing (rad), its rate (rad/s), range (m) and the sum of the two speeds (m/s), (E, U)."""
    pe, ve = emitter_state(t)
    pu, vu = uav_state(t)
    r = pu - pe
    v = vu - ve
    rx, ry = r[..., 0], r[..., 1]
    r2 = rx * rx + ry * ry
    rate = (rx * v[..., 1] - ry * v[..., 0]) / np.maximum(r2, 1e-300)
    speeds = np.hypot(vu[..., 0], vu[..., 1]) + np.hypot(ve[..., 0], ve[..., 1])
    return np.arctan2(ry, rx), rate, np.sqrt(r2), speeds


def crossing_inputs(t_now: ArrayLike, phase0: ArrayLike, omega: ArrayLike, tol: float,
                    n_uavs: int | None) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`hmpc.world.emitters.next_crossings`' arguments checked and as arrays:
    ``(phase0, omega, t_now)``, (E,) rad, (E,) rad/s and (E, U) s (a scalar ``t_now``
    repeated over ``n_uavs`` UAVs).
    """
    ph = np.asarray(phase0, dtype=float)
    om = np.asarray(omega, dtype=float)
    if ph.ndim != 1 or om.shape != ph.shape:
        raise ValueError("phase0 and omega must both have shape (E,)")
    if not (om.all() and np.isfinite(om).all()):
        raise ValueError("omega must be finite and non-zero")
    if not tol > 0:
        raise ValueError(f"tol must be > 0 s, got {tol}")
    tn = np.asarray(t_now, dtype=float)
    if tn.ndim == 0:
        if n_uavs is None:
            raise ValueError("n_uavs is required when t_now is a scalar")
        tn = np.full((ph.shape[0], n_uavs), float(tn))
    elif tn.ndim != 2 or tn.shape[0] != ph.shape[0]:
        raise ValueError(f"t_now must be a scalar or have shape (E, U), got {tn.shape}")
    return ph, om, tn


def _newton(t: FloatArray, tn: FloatArray, beta0: FloatArray, d0: FloatArray, w: FloatArray,
            s: FloatArray, far: BoolArray, emitter_state: StateFn, uav_state: StateFn,
            tol: float) -> tuple[FloatArray, BoolArray]:
    """:func:`hmpc.world.emitters.next_crossings`' Newton iterations from the first guess
    ``t`` (E, U), s: the iterate and where it converged within ``tol`` (at most 8 steps,
    fewer once every far pair has).
    """
    ok = np.zeros(tn.shape, dtype=bool)
    half_w = 0.5 * w
    near = ~far
    for _ in range(8):
        beta, rate = _bearing_rate(t, emitter_state, uav_state)
        # resid = w (t - tn) - s wrap_angle(beta - beta0) - d0, in place (same operations)
        wrapped = beta - beta0
        wrapped += np.pi
        np.remainder(wrapped, TWO_PI, out=wrapped)
        wrapped -= np.pi
        wrapped *= s
        resid = t - tn
        resid *= w
        resid -= wrapped
        resid -= d0
        # g' >= w / 2 holds for far pairs; the clamp only keeps near pairs finite
        rate *= s
        np.subtract(w, rate, out=rate)
        resid /= np.maximum(rate, half_w, out=rate)
        t = t - resid
        ok = np.abs(resid) < tol
        if (ok | near).all():  # near pairs go to the fallback anyway
            break
    return t, ok


def _march(
    tn: FloatArray,
    d0: FloatArray,
    beta0: FloatArray,
    w: FloatArray,
    s: FloatArray,
    todo: BoolArray,
    emitter_state: StateFn,
    uav_state: StateFn,
    tol: float,
    max_periods: float,
) -> FloatArray:
    """Fallback of :func:`hmpc.world.emitters.next_crossings`: march to the first bracket,
    then refine; (E, U), s.

    ``prog``, the phase the beam has gained on the bearing since ``tn`` (rad, in the scan's
    sense), is accumulated step by step, each step short enough for the bearing change to be
    unwrapped unambiguously.  The crossings are where ``prog`` takes one of the values
    ``d0 + 2 pi m``; near an emitter ``prog`` may also decrease (the bearing overtakes the
    beam), so both neighbouring levels are watched.  The search starts ``100 tol`` after
    ``tn`` so that a crossing at ``tn`` itself is not found again.
    """
    t_a = tn + 100.0 * tol
    beta_a, _, r_a, v_a = _geometry(t_a, emitter_state, uav_state)
    prog_a = w * (t_a - tn) - s * wrap_angle(beta_a - beta0)
    lvl_lo = d0 + TWO_PI * np.floor((prog_a - d0) / TWO_PI)
    lvl_hi = lvl_lo + TWO_PI
    lo = np.full_like(tn, np.nan)
    hi = np.full_like(tn, np.nan)
    beta_lo = np.zeros_like(tn)
    prog_lo = np.zeros_like(tn)
    level = np.zeros_like(tn)
    sense = np.ones_like(tn)  # +1: prog crosses its level upwards, -1: downwards
    on_level = todo & (prog_a == lvl_lo)
    active = todo & ~on_level
    t_max = tn + max_periods * TWO_PI / w
    while active.any():
        h = np.minimum(1.0 / w, 0.3 * r_a / np.maximum(v_a, 1e-300))
        h = np.maximum(h, 1e3 * tol)
        t_b = np.where(active, t_a + h, t_a)
        beta_b, _, r_b, v_b = _geometry(t_b, emitter_state, uav_state)
        prog_b = prog_a + w * (t_b - t_a) - s * wrap_angle(beta_b - beta_a)
        up = active & (prog_b >= lvl_hi)
        down = active & (prog_b <= lvl_lo)
        found = up | down
        lo = np.where(found, t_a, lo)
        hi = np.where(found, t_b, hi)
        beta_lo = np.where(found, beta_a, beta_lo)
        prog_lo = np.where(found, prog_a, prog_lo)
        level = np.where(up, lvl_hi, np.where(down, lvl_lo, level))
        sense = np.where(down, -1.0, sense)
        active &= ~found & (t_b < t_max)
        t_a, beta_a, prog_a, r_a, v_a = t_b, beta_b, prog_b, r_b, v_b
    bracketed = todo & np.isfinite(lo)
    out = np.where(on_level, tn + 100.0 * tol, np.inf)
    if not bracketed.any():
        return out
    lo = np.where(bracketed, lo, tn)
    hi = np.where(bracketed, hi, tn + 1.0)
    f_lo = np.where(bracketed, prog_lo - level, -1.0)
    root = _refine(lo, hi, beta_lo, f_lo, sense, ~bracketed, w, s, emitter_state, uav_state, tol)
    return np.where(bracketed, root, out)


def _refine(
    lo: FloatArray,
    hi: FloatArray,
    beta_lo: FloatArray,
    f_lo: FloatArray,
    sense: FloatArray,
    skip: BoolArray,
    w: FloatArray,
    s: FloatArray,
    emitter_state: StateFn,
    uav_state: StateFn,
    tol: float,
) -> FloatArray:
    """Root of ``f(t) = f_lo + w (t - lo) - s wrap(beta(t) - beta_lo)`` in ``[lo, hi]``.

    ``sense f`` goes from negative at ``lo`` to non-negative at ``hi`` and the bearing turns
    by less than pi over the bracket.  Newton with the exact derivative, replaced by
    bisection whenever a step leaves the bracket (which shrinks at every iteration); pairs
    in ``skip`` are not solved.  All arrays (E, U), s.
    """
    t_ref = lo.copy()
    t = 0.5 * (lo + hi)
    out = t.copy()
    done = skip.copy()
    for _ in range(100):
        beta, rate = _bearing_rate(t, emitter_state, uav_state)
        f = f_lo + w * (t - t_ref) - s * wrap_angle(beta - beta_lo)
        fp = w - s * rate
        neg = sense * f < 0
        lo = np.where(neg, t, lo)
        hi = np.where(neg, hi, t)
        newton = t - f / np.where(sense * fp > 0, fp, np.nan)
        small = np.abs(newton - t) < tol
        narrow = hi - lo < tol
        conv = ~done & (small | narrow)
        out = np.where(conv, np.where(small, newton, 0.5 * (lo + hi)), out)
        done |= conv
        if done.all():
            break
        inside = (newton > lo) & (newton < hi)
        t = np.where(done, t, np.where(inside, newton, 0.5 * (lo + hi)))
    return out
