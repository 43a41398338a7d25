"""The per-detection path compiled: ``numerics.kernels = "numba"``.

Every ES detection does the same small arithmetic, which numpy spends mostly in per-call
overhead on 2- and 4-element arrays.  This module compiles it, scalar by scalar:

- the ES measurement (:func:`hmpc.sensors.es.model.measure`, section 4.3): R at the true geometry,
  its Cholesky factor, the noise ``w = L n``, the reported bearing and range, and the
  Cartesian fix with R at the measured geometry.  The standard normals ``n`` are drawn by
  the caller, from the same Generator, in the same order, two per detection: the random
  streams are consumed exactly as by the reference;
- the Kalman prediction and the Joseph-form update of one track with one Cartesian fix
  (:func:`hmpc.tracking.kalman.predict`, :func:`hmpc.tracking.kalman.update`, section 4.3's CV
  filter),
  and the fusion of a detection with R at the *predicted* geometry
  (:func:`hmpc.tracking.tracker.fuse_fix`), in one call;
- the detecting UAV's position alone, from the motion of the last change
  (:class:`hmpc.world.dynamics.UavMotion`, eq. (5.1)), with closed-form positions
  (``numerics.uav_positions = "closed-form"``), instead of all UAVs'.

The numpy code stays the reference.  What differs, and by how much:

- numba calls the C library's ``atan2``, ``hypot``, ``sin`` and ``cos``, which may differ
  from numpy's in the last bit;
- the 2 x 2 Cholesky factor and the 2 x 2 solve of the gain are written out (``l11 =
  sqrt(a)``, ``l21 = b / l11``, ``l22 = sqrt(d - l21^2)``; the gain from the adjugate of S
  over its determinant) instead of LAPACK's, and the products with F and H skip their
  exact zeros and ones.

Each is a few ulp of each entry (``tests/test_detection_numba.py`` derives the tolerances);
the runs then differ only by rounding that the closed loop may amplify.

This module imports numba: :func:`hmpc.sim.assembly.assemble` imports it only when the option is
on (a default run never imports numba).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from hmpc.core.arrays import FloatArray
from hmpc.core.components import ClosedFormInformation, MeasurementModel
from hmpc.core.measurement import Measurement
from hmpc.kernels.numba.scalar import kernel_array
from hmpc.kernels.numba.scalar import turn as _turn
from hmpc.sensors.es.model import SensorModel
from hmpc.tracking.store import Track, TrackTable
from hmpc.tracking.tracker import KalmanTracker, fuse_fix
from hmpc.world.dynamics import MotionFn, UavMotion

_EPS = float(np.finfo(np.float64).eps)
_MIN_RANGE = 1.0  # m, the range floor of hmpc.sensors.es.model.measurement_covariance


# -- ES measurement (section 4.3) -------------------------------------------------------------
@njit(cache=True, inline="always")
def _cov(dx: float, dy: float, bs: float, rsf: float
         ) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """Entries ``(xx, xy, yy)`` of R (m^2) at the geometry ``(dx, dy)``, m (section 4.3)."""
    r = max(math.hypot(dx, dy), _MIN_RANGE)
    c, s = dx / r, dy / r
    if dx == 0.0 and dy == 0.0:  # coincident points: bearing 0, as the reference
        c = 1.0
    vr = (rsf * r) ** 2
    vt = (r * bs) ** 2
    return vr * c * c + vt * s * s, (vr - vt) * c * s, vr * s * s + vt * c * c


@njit(cache=True)
def covariance_nb(dx: float, dy: float, bs: float, rsf: float
                  ) -> FloatArray:  # pragma: no cover - compiled
    """R (2, 2), m^2, at the geometry ``(dx, dy)`` = emitter - sensor, m: bearing sigma
    ``bs`` (rad), range sigma ``rsf`` times the range (:func:`measurement_covariance`).
    """
    xx, xy, yy = _cov(dx, dy, bs, rsf)
    out = np.empty((2, 2))
    out[0, 0], out[0, 1], out[1, 0], out[1, 1] = xx, xy, xy, yy
    return out


@njit(cache=True)
def es_measure_nb(ux: float, uy: float, ex: float, ey: float, n0: float, n1: float,
                  bs: float, rsf: float
                  ) -> tuple[float, float, FloatArray, FloatArray]:  # pragma: no cover
    """One ES detection of the emitter at ``(ex, ey)`` from the UAV at ``(ux, uy)``, m,
    with the standard normals ``(n0, n1)`` already drawn (:func:`hmpc.sensors.es.model.measure`).

    Returns the bearing (rad), the range (m), the fix z (2,), m, and R (2, 2), m^2, at the
    measured geometry (:func:`hmpc.sensors.es.model.fix`).
    """
    a, b, d = _cov(ex - ux, ey - uy, bs, rsf)
    l11 = math.sqrt(a)
    l21 = b / l11
    l22 = math.sqrt(d - l21 * l21)
    wx = l11 * n0
    wy = l21 * n0 + l22 * n1
    dzx = (ex + wx) - ux
    dzy = (ey + wy) - uy
    bearing = math.atan2(dzy, dzx)
    rng_m = math.hypot(dzx, dzy)
    fx = rng_m * math.cos(bearing)
    fy = rng_m * math.sin(bearing)
    z = np.empty(2)
    z[0], z[1] = ux + fx, uy + fy
    return bearing, rng_m, z, covariance_nb(fx, fy, bs, rsf)


@dataclass(frozen=True)
class CompiledSensorModel(SensorModel):
    """The ES sensor of section 4.3 with :meth:`measure` compiled (:func:`es_measure_nb`);
    the same parameters, covariance and information as :class:`~hmpc.sensors.es.model.SensorModel`.
    """

    def measure(self, t: float, uav: int, emitter: int, uav_pos: FloatArray,
                emitter_pos: FloatArray, rng: np.random.Generator) -> Measurement:
        """One simulated detection: the same two standard normals drawn from ``rng``."""
        n = rng.standard_normal(2)
        bearing, rng_m, z, r_meas = es_measure_nb(
            float(uav_pos[0]), float(uav_pos[1]), float(emitter_pos[0]),
            float(emitter_pos[1]), float(n[0]), float(n[1]), self.bearing_sigma,
            self.range_sigma_frac)
        return Measurement(t=t, uav=uav, emitter=emitter, z=z, R=r_meas, bearing=bearing,
                           range=rng_m)


# -- the CV Kalman filter (section 4.3) -------------------------------------------------------
@njit(cache=True, inline="always")
def _predict(x: FloatArray, P: FloatArray, dt: float, sigma_a: float, white_s: float
             ) -> tuple[FloatArray, FloatArray]:  # pragma: no cover - compiled
    fp = np.empty((4, 4))
    for j in range(4):  # F P: rows 0 and 2 gain dt times rows 1 and 3
        fp[0, j] = P[0, j] + dt * P[1, j]
        fp[1, j] = P[1, j]
        fp[2, j] = P[2, j] + dt * P[3, j]
        fp[3, j] = P[3, j]
    pp = np.empty((4, 4))
    for i in range(4):  # (F P) F^T: columns 0 and 2 gain dt times columns 1 and 3
        pp[i, 0] = fp[i, 0] + dt * fp[i, 1]
        pp[i, 1] = fp[i, 1]
        pp[i, 2] = fp[i, 2] + dt * fp[i, 3]
        pp[i, 3] = fp[i, 3]
    s2 = sigma_a * sigma_a
    if white_s > 0.0:  # continuous white noise (kalman._process_noise_terms, the same bits)
        q = s2 * white_s
        aa, ad, dd = q * (dt * dt * dt / 3.0), q * (dt * dt / 2.0), q * dt
    else:
        a = 0.5 * dt * dt
        aa, ad, dd = s2 * (a * a), s2 * (a * dt), s2 * (dt * dt)
    for k in (0, 2):  # Q = sigma_a^2 Gamma Gamma^T, one 2 x 2 block per axis
        pp[k, k] += aa
        pp[k, k + 1] += ad
        pp[k + 1, k] += ad
        pp[k + 1, k + 1] += dd
    out = np.empty((4, 4))
    for i in range(4):
        for j in range(4):
            out[i, j] = 0.5 * (pp[i, j] + pp[j, i])
    xp = np.empty(4)
    xp[0], xp[1], xp[2], xp[3] = x[0] + dt * x[1], x[1], x[2] + dt * x[3], x[3]
    return xp, out


@njit(cache=True)
def predict_nb(x: FloatArray, P: FloatArray, dt: float, sigma_a: float, white_s: float
               ) -> tuple[FloatArray, FloatArray]:  # pragma: no cover - compiled
    """:func:`hmpc.tracking.kalman.predict`: ``x <- F x``, ``P <- F P F^T + Q`` over ``dt`` >= 0 s,
    P symmetrised; state ``[x, x', y, y']`` (m, m/s), ``sigma_a`` m/s^2, ``white_s`` s
    (0: held over dt).
    """
    return _predict(x, P, dt, sigma_a, white_s)


@njit(cache=True)
def predict_many_nb(dt: FloatArray, x: FloatArray, P: FloatArray, sigma_a: float,
                    white_s: float) -> tuple[FloatArray, FloatArray]:  # pragma: no cover - compiled
    """:func:`predict_nb` of each row: states x (N, 4), covariances P (N, 4, 4) over dt (N,)
    s; the same arithmetic (the same inlined prediction), so the same bits row by row.
    """
    n = dt.shape[0]
    xo = np.empty((n, 4))
    po = np.empty((n, 4, 4))
    for r in range(n):
        xp, pp = _predict(x[r], P[r], dt[r], sigma_a, white_s)
        # element by element: an array-to-slice assignment costs numba ~4 s of compiling
        for i in range(4):
            xo[r, i] = xp[i]
            for j in range(4):
                po[r, i, j] = pp[i, j]
    return xo, po


@njit(cache=True)
def positions_nb(dt: FloatArray, x: FloatArray, P: FloatArray, sigma_a: float,
                 white_s: float) -> tuple[FloatArray, FloatArray]:  # pragma: no cover - compiled
    """The position block of :func:`predict_nb` of each row: positions (N, 2), m, and their
    covariances (N, 2, 2), m^2, of states x (N, 4), covariances P (N, 4, 4) predicted over
    dt (N,) s; the same inlined prediction, so the same bits.
    """
    n = dt.shape[0]
    pos = np.empty((n, 2))
    cov = np.empty((n, 2, 2))
    for r in range(n):
        xp, pp = _predict(x[r], P[r], dt[r], sigma_a, white_s)
        pos[r, 0], pos[r, 1] = xp[0], xp[2]
        cov[r, 0, 0], cov[r, 0, 1] = pp[0, 0], pp[0, 2]
        cov[r, 1, 0], cov[r, 1, 1] = pp[2, 0], pp[2, 2]
    return pos, cov


@njit(cache=True, inline="always")
def _update(x: FloatArray, P: FloatArray, zx: float, zy: float, rxx: float, rxy: float,
            ryy: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray
                                 ]:  # pragma: no cover - compiled
    nu0, nu1 = zx - x[0], zy - x[2]
    s00 = P[0, 0] + rxx
    s11 = P[2, 2] + ryy
    s01 = 0.5 * ((P[0, 2] + rxy) + (P[2, 0] + rxy))
    det = s00 * s11 - s01 * s01
    k = np.empty((4, 2))  # W = P H^T S^-1, S^-1 = adj(S) / det(S)
    for i in range(4):
        a, b = P[i, 0], P[i, 2]
        k[i, 0] = (a * s11 - b * s01) / det
        k[i, 1] = (b * s00 - a * s01) / det
    am = np.empty((4, 4))  # A = I - W H: H picks columns 0 and 2
    for i in range(4):
        am[i, 0] = -k[i, 0]
        am[i, 1] = 0.0
        am[i, 2] = -k[i, 1]
        am[i, 3] = 0.0
        am[i, i] += 1.0
    ap = np.zeros((4, 4))
    for i in range(4):
        for m in range(4):
            a = am[i, m]
            for j in range(4):
                ap[i, j] += a * P[m, j]
    pu = np.empty((4, 4))
    for i in range(4):  # A P A^T + W R W^T (Joseph form)
        kr0 = k[i, 0] * rxx + k[i, 1] * rxy
        kr1 = k[i, 0] * rxy + k[i, 1] * ryy
        for j in range(4):
            acc = 0.0
            for m in range(4):
                acc += ap[i, m] * am[j, m]
            pu[i, j] = acc + (kr0 * k[j, 0] + kr1 * k[j, 1])
    out = np.empty((4, 4))
    for i in range(4):
        for j in range(4):
            out[i, j] = 0.5 * (pu[i, j] + pu[j, i])
    xu = np.empty(4)
    for i in range(4):
        xu[i] = x[i] + (k[i, 0] * nu0 + k[i, 1] * nu1)
    nu = np.empty(2)
    nu[0], nu[1] = nu0, nu1
    s = np.empty((2, 2))
    s[0, 0], s[0, 1], s[1, 0], s[1, 1] = s00, s01, s01, s11
    return xu, out, nu, s


@njit(cache=True)
def update_nb(x: FloatArray, P: FloatArray, z: FloatArray, R: FloatArray
              ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray
                         ]:  # pragma: no cover - compiled
    """:func:`hmpc.tracking.kalman.update`: the Joseph-form update with the fix z (2,), m, of
    covariance R (2, 2), m^2; returns x (4,), P (4, 4), the innovation nu (2,), m, and S
    (2, 2), m^2.
    """
    return _update(x, P, z[0], z[1], R[0, 0], 0.5 * (R[0, 1] + R[1, 0]), R[1, 1])


@njit(cache=True)
def fuse_nb(x: FloatArray, P: FloatArray, dt: float, sigma_a: float, white_s: float,
            zx: float, zy: float, ux: float, uy: float, bs: float, rsf: float
            ) -> tuple[FloatArray, FloatArray]:  # pragma: no cover - compiled
    """:func:`hmpc.tracking.tracker.fuse_fix` for an existing track: predict over ``dt`` s, R at the
    predicted geometry (predicted position minus the UAV's ``(ux, uy)``, m), update with the
    fix ``(zx, zy)``, m.  Returns the posterior x (4,) and P (4, 4).
    """
    xp, pp = _predict(x, P, dt, sigma_a, white_s)
    rxx, rxy, ryy = _cov(xp[0] - ux, xp[2] - uy, bs, rsf)
    xu, pu, _, _ = _update(xp, pp, zx, zy, rxx, rxy, ryy)
    return xu, pu


class CompiledTrackTable(TrackTable):
    """:class:`~hmpc.tracking.store.TrackTable` whose prediction and update are compiled
    (:func:`predict_nb`, :func:`update_nb`); the same checks, memo and bookkeeping.
    """

    def _predict(self, track: Track, t: float) -> tuple[FloatArray, FloatArray]:
        hit = self._memo.get(track.emitter_id)
        if hit is not None and hit[0] == t and hit[1] is track.x and hit[2] is track.P:
            return hit[3], hit[4]
        x, p = predict_nb(track.x, track.P, float(t - track.t), self.sigma_a, self.white_s)
        self._memo[track.emitter_id] = (t, track.x, track.P, x, p)
        return x, p

    def update(self, emitter_id: int, t: float, z: object, R: object
               ) -> tuple[FloatArray, FloatArray]:
        """:meth:`TrackTable.update`, compiled."""
        track = self._check(emitter_id, t)
        x, p = self._predict(track, t)
        x, p, nu, s = update_nb(x, p, np.asarray(z, dtype=float), np.asarray(R, dtype=float))
        self._store(track, t, x, p)
        return nu, s

    def fuse(self, emitter_id: int, t: float, z: FloatArray, uav_pos: FloatArray,
             bearing_sigma: float, range_sigma_frac: float) -> None:
        """:func:`fuse_nb` of an existing track with the fix ``z`` (2,), m, made at ``t`` (s)
        from ``uav_pos`` (2,), m, by the ES sensor of these parameters.
        """
        track = self._check(emitter_id, t)
        hit = self._memo.get(emitter_id)
        if hit is not None and hit[0] == t and hit[1] is track.x and hit[2] is track.P:
            # the prediction is already known (asked for at this time): the same one
            x, p = hit[3], hit[4]
            rxx_xy_yy = covariance_nb(float(x[0] - uav_pos[0]), float(x[2] - uav_pos[1]),
                                      bearing_sigma, range_sigma_frac)
            x, p, _, _ = update_nb(x, p, z, rxx_xy_yy)
        else:
            x, p = fuse_nb(track.x, track.P, float(t - track.t), self.sigma_a, self.white_s,
                           float(z[0]), float(z[1]), float(uav_pos[0]), float(uav_pos[1]),
                           bearing_sigma, range_sigma_frac)
        self._store(track, t, x, p)

    def _check(self, emitter_id: int, t: float) -> Track:
        track = self._get(emitter_id)
        if t < track.t:
            raise ValueError(
                f"measurement at t = {t} s is before emitter {emitter_id}'s track time "
                f"{track.t} s; measurements must come in time order per track"
            )
        return track

    @staticmethod
    def _store(track: Track, t: float, x: FloatArray, p: FloatArray) -> None:
        track.t = track.t_last_update = float(t)
        track.x, track.P = x, p
        track.n_updates += 1


@dataclass
class CompiledKalmanTracker(KalmanTracker):
    """The tracker of section 4.3 (:class:`~hmpc.tracking.tracker.KalmanTracker`) with its
    prediction, update and fusion compiled (:class:`CompiledTrackTable`).

    Attributes
    ----------
    sensor : ClosedFormInformation or None
        The ES sensor (section 4.3's closed form) whose R :meth:`fuse` evaluates in the
        compiled kernel; a detection from any other sensor goes through
        :func:`hmpc.tracking.tracker.fuse_fix`.
    """

    sensor: ClosedFormInformation | None = None

    def __post_init__(self) -> None:
        self.table = CompiledTrackTable(self.sigma_a, white_s=self.white_s)

    def posteriors(self) -> list[tuple[int, float, FloatArray, FloatArray]]:
        """``(id, t (s), x (4,), P (4, 4))`` of every track's latest posterior, by id (the
        arrays are replaced, never written, by an update).
        """
        return [(k, tr.t, tr.x, tr.P) for k, tr in sorted(self.table.tracks.items())]

    def positions(self, ids: Sequence[int], t: float) -> tuple[FloatArray, FloatArray]:
        """Positions (J, 2), m, and covariances (J, 2, 2), m^2, of the tracks ``ids``
        predicted to ``t`` (s): :meth:`position` of each, stacked, in one compiled call
        (:func:`positions_nb`; the same bits).
        """
        table = self.table
        tracks = [table._get(k) for k in ids]
        if not tracks:
            return np.zeros((0, 2)), np.zeros((0, 2, 2))
        for tr in tracks:
            if t < tr.t:
                raise ValueError(
                    f"cannot predict emitter {tr.emitter_id}'s track back to t = {t} s")
        return positions_nb(np.array([t - tr.t for tr in tracks], dtype=float),
                            np.array([tr.x for tr in tracks], dtype=float),
                            np.array([tr.P for tr in tracks], dtype=float),
                            float(table.sigma_a), float(table.white_s))

    def predict_many(self, dt: FloatArray, x: FloatArray, P: FloatArray
                     ) -> tuple[FloatArray, FloatArray]:
        """States x (N, 4) and covariances P (N, 4, 4) predicted over dt (N,) s
        (:func:`predict_many_nb`): row by row the bits of :meth:`predicted`.
        """
        return predict_many_nb(np.ascontiguousarray(dt, dtype=float),
                               np.ascontiguousarray(x, dtype=float).reshape(-1, 4),
                               np.ascontiguousarray(P, dtype=float).reshape(-1, 4, 4),
                               float(self.table.sigma_a), float(self.table.white_s))

    def fuse(self, emitter: int, m: Measurement, uav_pos: FloatArray,
             sensor: MeasurementModel) -> None:
        """:func:`hmpc.tracking.tracker.fuse_fix`, the update of an existing track compiled."""
        es = self.sensor
        if es is None or emitter not in self.table or not (sensor is es or sensor == es):
            fuse_fix(self, emitter, m, uav_pos, sensor)
            return
        table = self.table
        assert isinstance(table, CompiledTrackTable)
        table.fuse(emitter, m.t, m.z, uav_pos, es.bearing_sigma, es.range_sigma_frac)


# -- the detecting UAV's position (eq. (5.1)) -------------------------------------------------


@njit(cache=True)
def uav_position_nb(p0: FloatArray, v0: FloatArray, om: FloatArray, turning: bool,
                    t0: float, u: int, t: float) -> FloatArray:  # pragma: no cover
    """UAV index ``u``'s position (2,), m, at ``t`` (s): the straight leg or the arc of
    eq. (5.1) from ``p0[u]`` (m), ``v0[u]`` (m/s) at ``t0`` (s), turn rate ``om[u]`` (rad/s).
    """
    dt = t - t0
    vx, vy = v0[u, 0], v0[u, 1]
    out = np.empty(2)
    if not turning:
        out[0], out[1] = p0[u, 0] + vx * dt, p0[u, 1] + vy * dt
        return out
    out[0], out[1], _, _ = _turn(p0[u, 0], p0[u, 1], vx, vy, om[u], dt)
    return out


_NO_TURN = np.zeros(0)


def uav_position(motion: MotionFn, i: int, t: float) -> FloatArray:
    """UAV index ``i``'s position (2,), m, at ``t`` (s) under ``motion``: compiled for a
    :class:`~hmpc.world.dynamics.UavMotion` (that UAV only), else every UAV's, indexed.
    """
    if isinstance(motion, UavMotion):
        om = motion.omega
        return uav_position_nb(kernel_array(motion.p0), kernel_array(motion.v0),
                               _NO_TURN if om is None else kernel_array(om),
                               om is not None, motion.t0, i, float(t))
    return np.asarray(motion(np.array(t))[0][i])
