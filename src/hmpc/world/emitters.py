"""Truth motion of the radar emitters, their scanning main beams and the detection times.

Motion (thesis section 4.3): constant velocity disturbed by a piecewise-constant white-noise
acceleration.  On a grid of interval ``dt`` the acceleration ``a_k ~ N(0, sigma_a^2 I)`` is held
constant over ``[t_k, t_k + dt)``, so between grid points the position is an exact quadratic in
time and position and velocity are continuous (C1) everywhere.  Sampled at the grid, the truth
follows exactly the tracker's model ``x(k+1) = F x(k) + Gamma a(k)``.

Beam (section 4.1): each emitter is a mechanically scanned radar whose narrow main beam points
along ``phi_e(t) = phase0_e + omega_e t`` (rad, from +x counter-clockwise).  An ES sensor on a
UAV detects the emitter when the beam centre sweeps over the bearing from the emitter to the
UAV; the detection time is that crossing time, the centre of the ``beamwidth / |omega|`` dwell.
:func:`next_crossings` computes these times analytically-iteratively for all emitter-UAV pairs
at once, for any emitter and UAV motion supplied as callables.

Conventions: metres, seconds, radians; x east, y north; angles from +x counter-clockwise.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hmpc.core.angles import TWO_PI
from hmpc.core.arrays import BoolArray, FloatArray
from hmpc.world.crossings import StateFn, _geometry, _march, _newton, crossing_inputs

#: Largest number of emitters whose positions at one time :meth:`EmitterTrajectories.
#: positions_at` evaluates one by one, on Python floats (the same bits either way).
_SCALAR_EMITTERS = 16


@dataclass(frozen=True)
class EmitterTrajectories:
    """Truth trajectories of E emitters on a common grid, evaluable at any time.

    Attributes
    ----------
    times : (K + 1,) float array, s
        Grid times ``t_0 + k dt``.
    positions : (E, K + 1, 2) float array, m
        Positions at the grid times.
    velocities : (E, K + 1, 2) float array, m/s
        Velocities at the grid times.
    accelerations : (E, K, 2) float array, m/s^2
        Acceleration held constant over ``[t_k, t_k + dt)``.

    Notes
    -----
    Before ``t_0`` and after ``t_K`` the trajectories continue in straight lines with the first
    and last velocity respectively.
    """

    times: FloatArray
    positions: FloatArray
    velocities: FloatArray
    accelerations: FloatArray
    # Anchors extended by one segment on each side (zero acceleration), so that evaluation is
    # one gather with no special cases: column e (K + 2) + j with j = clip(floor(.), -1, K)
    # + 1, rows (t_anchor, px, py, vx, vy, ax, ay).  Stored (7, E (K + 2)) so that the
    # gathered components are contiguous (E, ...) blocks: small-array arithmetic is fastest
    # on them.
    _columns: FloatArray = field(init=False, repr=False, compare=False)
    _row0: NDArray[np.intp] = field(init=False, repr=False, compare=False)
    _grid: tuple[float, float, float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n_e, n_k1 = self.positions.shape[:2]
        if (
            n_k1 < 2
            or self.times.shape != (n_k1,)
            or self.positions.shape != (n_e, n_k1, 2)
            or self.velocities.shape != (n_e, n_k1, 2)
            or self.accelerations.shape != (n_e, n_k1 - 1, 2)
        ):
            raise ValueError("inconsistent trajectory array shapes")
        zero = np.zeros((n_e, 1, 2))
        t_anchor = np.broadcast_to(np.concatenate([self.times[:1], self.times]), (n_e, n_k1 + 1))
        table = np.concatenate(
            [
                t_anchor[..., None],
                np.concatenate([self.positions[:, :1], self.positions], axis=1),
                np.concatenate([self.velocities[:, :1], self.velocities], axis=1),
                np.concatenate([zero, self.accelerations, zero], axis=1),
            ],
            axis=-1,
        )
        object.__setattr__(self, "_columns",
                           np.ascontiguousarray(table.reshape(n_e * (n_k1 + 1), 7).T))
        # row of emitter e's anchor for segment index -1 is e (K + 2); the index adds 1
        object.__setattr__(self, "_row0", (n_k1 + 1) * np.arange(n_e, dtype=np.intp) + 1)
        dt = float(self.times[1] - self.times[0])
        if not dt > 0:
            raise ValueError("grid times must increase")
        object.__setattr__(self, "_grid", (float(self.times[0]), 1.0 / dt, float(n_k1 - 1)))

    @property
    def n_emitters(self) -> int:
        """Number of emitters E."""
        return int(self.positions.shape[0])

    @property
    def dt(self) -> float:
        """Grid interval, s."""
        return float(self.times[1] - self.times[0])

    def state(self, t: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Exact position and velocity of every emitter at per-emitter times.

        Parameters
        ----------
        t : (E, ...) float array, s
            Row ``e`` holds the times at which emitter ``e`` is evaluated.

        Returns
        -------
        pos : (E, ..., 2) float array, m
        vel : (E, ..., 2) float array, m/s
        """
        tt = np.asarray(t, dtype=float)
        if tt.ndim == 0 or tt.shape[0] != self._row0.shape[0]:
            raise ValueError(
                f"t must have shape (E, ...) with E = {self.n_emitters}, got {tt.shape}"
            )
        t0, inv_dt, n_k = self._grid
        # Few, in-place ufunc calls: this runs at every Newton iteration of the crossings.
        x = tt - t0
        x *= inv_dt
        np.floor(x, out=x)
        np.maximum(x, -1.0, out=x)
        np.minimum(x, n_k, out=x)
        j = x.astype(np.intp)
        j += self._row0.reshape((-1,) + (1,) * (tt.ndim - 1))
        col = self._columns.take(j, axis=1)  # (7, E, ...)
        tau = tt - col[0]
        # [p + tau v, v + tau a], then p += tau^2 a / 2
        out = col[3:7] * tau
        out += col[1:5]
        h = 0.5 * tau
        h *= tau
        h = h * col[5:7]
        out[:2] += h
        out = out.transpose(tuple(range(1, out.ndim)) + (0,))  # (E, ..., 4), a view
        return out[..., :2], out[..., 2:]

    def positions_at(self, t: float) -> FloatArray:
        """Positions of all emitters at one time ``t`` (s): (E, 2) float array, m.

        Up to :data:`_SCALAR_EMITTERS` emitters, :meth:`position` per emitter (the same
        bits as :meth:`state`, with far less overhead for a few); more, :meth:`state`.
        """
        n_e = self.n_emitters
        if n_e > _SCALAR_EMITTERS or not math.isfinite(t):
            return self.state(np.full(n_e, float(t)))[0]
        return np.array([self.position(k, t) for k in range(n_e)], dtype=float).reshape(n_e, 2)

    def table(self) -> tuple[FloatArray, NDArray[np.intp], tuple[float, float, float]]:
        """The data :meth:`state` evaluates, for compiled solvers
        (:mod:`hmpc.kernels.numba.crossings`).

        Returns ``columns`` (7, E (K + 2)): rows (t_anchor, px, py, vx, vy, ax, ay) per
        segment; ``row0`` (E,): emitter e's column for segment index 0 (segment j of
        emitter e is column ``row0[e] + clip(floor((t - t_0) / dt), -1, K)``); and
        ``(t_0, 1 / dt, K)``.  Read-only views: do not modify.
        """
        return self._columns, self._row0, self._grid

    def position(self, emitter: int, t: float) -> tuple[float, float]:
        """Position (x, y), m, of emitter index ``emitter`` at one time ``t`` (s).

        :meth:`state`'s arithmetic on Python floats, operation for operation (IEEE
        products and sums, no fused multiply-add), so the same bits as
        ``positions_at(t)[emitter]`` without evaluating every emitter.
        """
        t = float(t)
        t0, inv_dt, n_k = self._grid
        x = min(max(math.floor((t - t0) * inv_dt), -1.0), n_k)
        j = int(x) + int(self._row0[emitter])
        # one column as Python floats: t_anchor, px, py, vx, vy, ax, ay
        ta, px, py, vx, vy, ax, ay = self._columns[:, j].tolist()
        tau = t - ta
        h = 0.5 * tau * tau
        return (vx * tau + px + h * ax, vy * tau + py + h * ay)


def simulate_trajectories(
    p0: ArrayLike,
    v0: ArrayLike,
    accel_sigma: ArrayLike,
    duration: float,
    dt: float,
    rngs: Sequence[np.random.Generator],
    t0: float = 0.0,
    nominal: Sequence[Callable[[float, float, int], FloatArray] | None] | None = None,
) -> EmitterTrajectories:
    """Simulate constant-velocity emitters with piecewise-constant white-noise acceleration.

    Parameters
    ----------
    p0 : (E, 2) float array, m
        Initial positions.
    v0 : (E, 2) float array, m/s
        Initial velocities.
    accel_sigma : (E,) float array, m/s^2
        Standard deviation ``sigma_a`` of each acceleration component (0: constant velocity).
    duration : float, s
        Length of the simulated span; the grid covers at least ``[t0, t0 + duration]``.
    dt : float, s
        Grid interval over which each acceleration is held.
    rngs : sequence of E numpy Generators
        One independent stream per emitter, so that each emitter's motion depends only on its
        own stream (common random numbers across configurations).
    t0 : float, s
        Start time.
    nominal : sequence of E callables or None, optional
        Per emitter, ``(t0, dt, n_k) -> (n_k, 2)`` planned accelerations (m/s^2) added to the
        noise over each grid interval (:func:`hmpc.world.manoeuvres.nominal_accelerations`);
        None: none.

    Returns
    -------
    EmitterTrajectories
    """
    p = np.asarray(p0, dtype=float)
    v = np.asarray(v0, dtype=float)
    sig = np.asarray(accel_sigma, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"p0 must have shape (E, 2), got {p.shape}")
    n_e = p.shape[0]
    if v.shape != (n_e, 2):
        raise ValueError(f"v0 must have shape ({n_e}, 2), got {v.shape}")
    if sig.shape != (n_e,) or np.any(sig < 0) or not np.all(np.isfinite(sig)):
        raise ValueError(f"accel_sigma must be {n_e} finite values >= 0")
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be > 0 s, got {duration}")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be > 0 s, got {dt}")
    if len(rngs) != n_e:
        raise ValueError(f"need one Generator per emitter ({n_e}), got {len(rngs)}")
    n_k = max(1, int(np.ceil(duration / dt - 1e-9)))
    times = np.asarray(t0 + dt * np.arange(n_k + 1), dtype=np.float64)
    acc = np.stack([rng.standard_normal((n_k, 2)) for rng in rngs]) * sig[:, None, None]
    for k, planned in enumerate(nominal or ()):
        if planned is not None:
            acc[k] += planned(t0, dt, n_k)
    dv = acc * dt
    vel = np.concatenate([v[:, None], v[:, None] + np.cumsum(dv, axis=1)], axis=1)
    dp = vel[:, :-1] * dt + 0.5 * acc * dt**2
    pos = np.concatenate([p[:, None], p[:, None] + np.cumsum(dp, axis=1)], axis=1)
    return EmitterTrajectories(times=times, positions=pos, velocities=vel, accelerations=acc)


def in_windows(t: ArrayLike, starts: ArrayLike, ends: ArrayLike) -> BoolArray:
    """Whether an emitter with on windows ``[starts[j], ends[j])`` radiates at time ``t``.

    Parameters
    ----------
    t : float or (..., N) array, s
        Query times (inf or NaN: never on).
    starts : (J,) or (..., J) float array, s
        Window starts; leading dimensions broadcast against ``t``'s (one row of windows
        per emitter for ``t`` of shape (E, N)).  Padding windows ``[inf, inf)`` never hold.
    ends : like ``starts``, s
        Window ends (inf: open).

    Returns
    -------
    bool array, the shape of ``t``
    """
    tt = np.asarray(t, dtype=float)[..., None]
    s = np.asarray(starts, dtype=float)[..., None, :]
    e = np.asarray(ends, dtype=float)[..., None, :]
    return np.asarray(np.any((tt >= s) & (tt < e), axis=-1)).reshape(np.shape(t))


def next_crossings(
    t_now: ArrayLike,
    phase0: ArrayLike,
    omega: ArrayLike,
    emitter_state: StateFn,
    uav_state: StateFn,
    tol: float = 1e-9,
    *,
    n_uavs: int | None = None,
    max_periods: float = 20.0,
) -> FloatArray:
    """First time after ``t_now`` at which each emitter's beam centre sweeps over each UAV.

    Solves ``g(t) = phase0_e + omega_e t - beta_eu(t) = 2 pi n`` (any integer n) for the
    smallest ``t > t_now``, where ``beta_eu(t)`` is the bearing from emitter e to UAV u.
    Crossings within about ``100 tol`` after ``t_now`` are ignored, so that passing a
    returned crossing time back as ``t_now`` yields the following crossing (about one scan
    period ``2 pi / |omega|`` later, except near an emitter).

    For each pair: a linear first guess from ``g'(t_now)``, then Newton with the exact
    derivative ``g' = omega - beta'``, ``beta' = (r x v_rel) / |r|^2``, all pairs vectorized.
    Newton alone is used only where it is safe: far from the emitter
    (``|r| >= 30 (|v_uav| + |v_emitter|) / |omega|``, 835 m at 30 + 5 m/s and 72 deg/s)
    ``|beta'| < |omega| / 2`` and the bearing turns by less than pi / 2 during the search, so
    ``g`` is increasing and the root unique.  Nearer pairs, and any pair whose Newton does
    not converge, are solved by marching forward in steps over which the beam turns by at
    most 1 rad and the bearing by at most about 0.45 rad, then refining the first bracket by
    safeguarded Newton (bisection when a step leaves the bracket).  This also finds the
    crossings where ``|beta'| > |omega|`` (a UAV within ``|v| / |omega|``, ~25 m, of the
    emitter): there the bearing overtakes the beam and ``g`` decreases through a multiple
    of 2 pi, and a single beam revolution can illuminate the UAV three times.

    Parameters
    ----------
    t_now : float or (E, U) float array, s
        Search start, per pair if an array.
    phase0 : (E,) float array, rad
        Beam direction at t = 0, from +x counter-clockwise.
    omega : (E,) float array, rad/s
        Scan rates, non-zero (positive: counter-clockwise).
    emitter_state : callable
        ``t`` (E, U), s -> ``(pos, vel)``, each (E, U, 2), m and m/s: emitter e's state at
        ``t[e, u]`` (e.g. :meth:`EmitterTrajectories.state`).
    uav_state : callable
        ``t`` (E, U), s -> ``(pos, vel)``, each (E, U, 2), m and m/s: UAV u's state at
        ``t[e, u]``.  It must be valid (e.g. extrapolate the current straight leg or arc) up to
        the crossing times; a caller who only knows the motion until the next controller tick
        discards crossings after the tick.
    tol : float, s
        Tolerance on the crossing times (the result is usually exact to ~1e-12 s).
    n_uavs : int, optional
        Number of UAVs U; required when ``t_now`` is a scalar.
    max_periods : float
        Search horizon of the marching fallback, in scan periods; pairs not illuminated
        within it (a UAV circling the emitter at the beam's own rate) get ``inf``.

    Returns
    -------
    (E, U) float array, s
        Crossing times, each ``> t_now`` (``inf`` where none was found).
    """
    ph, om, tn = crossing_inputs(t_now, phase0, omega, tol, n_uavs)
    # Work in the scan's own sense: s g increases at the rate w - s beta'.
    w = np.abs(om)[:, None]
    s = np.sign(om)[:, None]
    beta0, rate0, r0, speed0 = _geometry(tn, emitter_state, uav_state)
    g0 = s * (ph[:, None] + om[:, None] * tn - beta0)
    # Phase (rad, in (0, 2 pi]) the beam must gain on the bearing to reach the next crossing
    # (the next multiple of 2 pi, skipping one within 100 |omega| tol of g(t_now)).
    d0 = TWO_PI * (np.floor((g0 + 100.0 * w * tol + 1e-12) / TWO_PI) + 1.0) - g0
    far = r0 >= 30.0 * speed0 / w
    # Linear first guess from g'(t_now) (>= w / 2 for far pairs), then Newton.
    t = tn + d0 / np.maximum(w - s * rate0, 0.5 * w)
    t, ok = _newton(t, tn, beta0, d0, w, s, far, emitter_state, uav_state, tol)
    ok &= far & (t > tn)
    if ok.all():
        return t
    return np.where(
        ok, t, _march(tn, d0, beta0, w, s, ~ok, emitter_state, uav_state, tol, max_periods)
    )
