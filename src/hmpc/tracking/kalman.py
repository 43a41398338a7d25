"""The section 4.3 tracker: one Kalman filter per emitter, fed asynchronous Cartesian fixes.

Model (thesis section 4.3, piecewise-constant white-noise acceleration over each interval):

    x(k+1) = F(T) x(k) + Gamma(T) a(k),   a(k) ~ N(0, sigma_a^2 I),   T = t(k+1) - t(k)
    z(k)   = H x(k) + w(k),               w(k) ~ N(0, R(k))

with the state ``x = [x, x', y, y']`` (m, m/s; x east, y north) and ``z = [z_x, z_y]`` (m).
The interval ``T`` is the time between successive measurements of the track (any ``T >= 0``;
the detections are asynchronous).  The core is pure functions (:func:`predict`,
:func:`update`); :class:`TrackTable` is a thin stateful wrapper holding one :class:`Track`
per emitter.  Data association is behind the :class:`Associator` protocol; the thesis assumes
it perfect (:class:`PerfectAssociator`).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.arrays import FloatArray
from hmpc.core.linalg import matmul, sandwich, solve

if TYPE_CHECKING:
    from hmpc.core.components import FixTracker, MeasurementModel
    from hmpc.core.measurement import Measurement


H: FloatArray = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
"""Measurement matrix (2, 4): the filter observes position ``[x, y]`` (section 4.3)."""
H.setflags(write=False)

_POS = np.array([0, 2])
_POS_IX = np.ix_(_POS, _POS)
_I4 = np.eye(4)


def _check_dt(dt: float) -> float:
    dt = float(dt)
    if not (math.isfinite(dt) and dt >= 0):
        raise ValueError(f"dt must be finite and >= 0 s, got {dt}")
    return dt


def cv_transition(dt: float) -> FloatArray:
    """Constant-velocity transition matrix ``F(T)`` of section 4.3.

    Parameters
    ----------
    dt : float, s
        Prediction interval ``T >= 0``.

    Returns
    -------
    (4, 4) float array
        For the state ``[x, x', y, y']``.
    """
    dt = _check_dt(dt)
    f = np.eye(4)
    f[0, 1] = f[2, 3] = dt
    return f


def noise_gain(dt: float) -> FloatArray:
    """Noise gain ``Gamma(T)`` of section 4.3: (4, 2) float array (s^2 and s entries)."""
    dt = _check_dt(dt)
    g = np.zeros((4, 2))
    g[0, 0] = g[2, 1] = 0.5 * dt * dt
    g[1, 0] = g[3, 1] = dt
    return g


def process_noise(dt: float, sigma_a: float) -> FloatArray:
    """Process noise covariance ``Q = Gamma Q_a Gamma^T``, ``Q_a = sigma_a^2 I`` (section 4.3).

    Parameters
    ----------
    dt : float, s
        Prediction interval ``T >= 0``.
    sigma_a : float, m/s^2
        Standard deviation of each acceleration component, held over the interval.

    Returns
    -------
    (4, 4) float array, (m, m/s)^2
    """
    if not (np.isfinite(sigma_a) and sigma_a >= 0):
        raise ValueError(f"sigma_a must be finite and >= 0 m/s^2, got {sigma_a}")
    g = noise_gain(dt)
    return np.asarray((sigma_a * sigma_a) * matmul(g, g.T))


def predict(x: ArrayLike, P: ArrayLike, dt: float, sigma_a: float) -> tuple[FloatArray, FloatArray]:
    """Kalman prediction over ``dt``: ``x <- F x``, ``P <- F P F^T + Q``.

    Parameters
    ----------
    x : (4,) float array
        State ``[x, x', y, y']``, m and m/s.
    P : (4, 4) float array
        State covariance, (m, m/s)^2.
    dt : float, s
        Interval ``>= 0`` (0 returns the inputs unchanged, up to symmetrisation).
    sigma_a : float, m/s^2
        Acceleration noise standard deviation.

    Returns
    -------
    x : (4,) float array
    P : (4, 4) float array, symmetric
    """
    dt = _check_dt(dt)
    aa, ad, dd = _process_noise_terms(dt, sigma_a)
    # One 4 x 4 matrix: Python floats (the same IEEE operations as cv_sandwich's numpy
    # lines, so the same bits, in a fraction of the numpy calls' overhead).
    x0, x1, x2, x3 = np.asarray(x, dtype=float).tolist()
    p0, p1, p2, p3 = np.asarray(P, dtype=float).tolist()
    r0 = [a + dt * b for a, b in zip(p0, p1, strict=True)]  # F P: rows 0, 2 += dt rows 1, 3
    r2 = [a + dt * b for a, b in zip(p2, p3, strict=True)]
    fpf = [[r[0] + dt * r[1], r[1], r[2] + dt * r[3], r[3]] for r in (r0, p1, r2, p3)]
    q = ((aa, ad, 0.0, 0.0), (ad, dd, 0.0, 0.0), (0.0, 0.0, aa, ad), (0.0, 0.0, ad, dd))
    pp = [[fpf[i][j] + q[i][j] for j in range(4)] for i in range(4)]
    sym = [[0.5 * (pp[i][j] + pp[j][i]) for j in range(4)] for i in range(4)]
    return np.array([x0 + dt * x1, x1, x2 + dt * x3, x3]), np.array(sym)


def cv_sandwich(P: FloatArray, dt: ArrayLike) -> FloatArray:
    """``F P F^T`` of the constant-velocity transition ``F`` (:func:`cv_transition`) over
    ``dt`` (s; scalar or one per leading index of ``P``), for (..., 4, 4) ``P``, in closed
    form: ``F P`` adds ``dt`` times rows 1 and 3 to rows 0 and 2, ``(F P) F^T`` does the same
    with the columns.  Element-wise products and sums only (:mod:`hmpc.core.linalg`), so the
    result does not depend on the BLAS kernel; it is ``F @ P @ F.T`` to rounding.
    """
    t = np.asarray(dt, dtype=float)[..., None]
    fp = np.array(P, dtype=float)
    fp[..., 0, :] += t * fp[..., 1, :]
    fp[..., 2, :] += t * fp[..., 3, :]
    fp[..., :, 0] += t * fp[..., :, 1]
    fp[..., :, 2] += t * fp[..., :, 3]
    return fp


def _process_noise_terms(dt: float, sigma_a: float) -> tuple[float, float, float]:
    """The three distinct entries ``(aa, ad, dd)`` of :func:`process_noise` per axis, bit for
    bit: every entry of ``Gamma Gamma^T`` is one product ``Gamma_ik Gamma_jk`` (the other
    term is an exact zero), times ``sigma_a^2``.
    """
    if not (math.isfinite(sigma_a) and sigma_a >= 0):
        raise ValueError(f"sigma_a must be finite and >= 0 m/s^2, got {sigma_a}")
    s2 = sigma_a * sigma_a
    a = 0.5 * dt * dt
    return s2 * (a * a), s2 * (a * dt), s2 * (dt * dt)


def update(
    x: ArrayLike, P: ArrayLike, z: ArrayLike, R: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Kalman measurement update with a Cartesian position fix (Figure 3.1, section 4.3).

    The covariance uses the Joseph form ``(I - W H) P (I - W H)^T + W R W^T``, which stays
    symmetric positive semi-definite under rounding even for badly conditioned ``R``
    (bearing-only-like fixes), and is symmetrised explicitly.

    Parameters
    ----------
    x : (4,) float array
        Predicted state ``[x, x', y, y']``, m and m/s.
    P : (4, 4) float array
        Predicted covariance, (m, m/s)^2.
    z : (2,) float array, m
        Measured position ``[z_x, z_y]``.
    R : (2, 2) float array, m^2
        Measurement noise covariance (symmetric positive definite).

    Returns
    -------
    x : (4,) float array
        Updated state.
    P : (4, 4) float array
        Updated covariance, symmetric.
    nu : (2,) float array, m
        Innovation ``z - H x``.
    S : (2, 2) float array, m^2
        Innovation covariance ``H P H^T + R``.
    """
    xv = np.asarray(x, dtype=float)
    pm = np.asarray(P, dtype=float)
    rm = np.asarray(R, dtype=float)
    zv = np.asarray(z, dtype=float)
    if rm.shape != (2, 2) or zv.shape != (2,):
        raise ValueError(f"z must have shape (2,) and R (2, 2), got {zv.shape} and {rm.shape}")
    nu = zv - xv[_POS]
    ph_t = pm[:, _POS]  # P H^T, (4, 2)
    s = ph_t[_POS] + rm
    s = 0.5 * (s + s.T)
    gain = solve(s, ph_t.T).T  # W = P H^T S^-1 (S symmetric)
    a = _I4.copy()  # I - W H: H picks x and y, so W H holds W's columns at 0 and 2
    a[:, 0] -= gain[:, 0]
    a[:, 2] -= gain[:, 1]
    pu = sandwich(a, pm) + sandwich(gain, rm)
    return xv + matmul(gain, nu), 0.5 * (pu + pu.T), nu, s


def nees(x_true: ArrayLike, x: ArrayLike, P: ArrayLike) -> FloatArray:
    """Normalised estimation error squared ``(x_true - x)^T P^-1 (x_true - x)``.

    Parameters
    ----------
    x_true : (..., n) float array
        True states.
    x : (..., n) float array
        Estimates.
    P : (..., n, n) float array
        Estimate covariances.

    Returns
    -------
    (...) float array
        Chi-square with n degrees of freedom for a consistent filter.
    """
    e = np.asarray(x_true, dtype=float) - np.asarray(x, dtype=float)
    sol = solve(np.asarray(P, dtype=float), e[..., None])[..., 0]
    return np.asarray(np.sum(e * sol, axis=-1))


def initial_state(z: ArrayLike, R: ArrayLike,
                  velocity_sigma: float) -> tuple[FloatArray, FloatArray]:
    """State (4,) and covariance (4, 4) of a track started from one fix (single-point
    initiation, :meth:`TrackTable.initiate`): ``x = [z_x, 0, z_y, 0]``, P's position block
    ``R`` (symmetrised), its velocity block ``velocity_sigma^2 I`` (m/s).
    """
    if not (np.isfinite(velocity_sigma) and velocity_sigma > 0):
        raise ValueError(f"velocity_sigma must be > 0 m/s, got {velocity_sigma}")
    zv = np.asarray(z, dtype=float)
    rm = np.asarray(R, dtype=float)
    if zv.shape != (2,) or rm.shape != (2, 2):
        raise ValueError("z must have shape (2,) and R shape (2, 2)")
    x = np.array([zv[0], 0.0, zv[1], 0.0])
    p = np.diag([0.0, velocity_sigma**2, 0.0, velocity_sigma**2])
    p[np.ix_(_POS, _POS)] = 0.5 * (rm + rm.T)
    return x, p


@dataclass
class Track:
    """One emitter's Kalman filter state.

    Attributes
    ----------
    emitter_id : int
        The emitter this track follows.
    t : float, s
        Time of ``x`` and ``P``.
    x : (n,) float array
        State: ``[x, x', y, y']``, m and m/s, then (n > 4) the constant or tracker-predicted
        states an EKF augments it with (:meth:`TrackTable.augment`: a transmitted power,
        a scan phase and rate).
    P : (n, n) float array
        Covariance, (m, m/s)^2 in its kinematic block.
    n_updates : int
        Measurements incorporated, the initiating one included.
    t_first : float, s
        Time of the initiating measurement.
    t_last_update : float, s
        Time of the latest measurement.
    """

    emitter_id: int
    t: float
    x: FloatArray
    P: FloatArray
    n_updates: int
    t_first: float
    t_last_update: float

    @property
    def position(self) -> FloatArray:
        """Estimated position ``[x, y]``: (2,) float array, m."""
        return np.asarray(self.x[_POS])

    @property
    def position_covariance(self) -> FloatArray:
        """Covariance of :attr:`position`: (2, 2) float array, m^2."""
        return np.asarray(self.P[np.ix_(_POS, _POS)])


@dataclass
class TrackTable:
    """The centralized tracker: one :class:`Track` per emitter, keyed by emitter id.

    Each track is initiated from its first measurement (:meth:`initiate`) and then updated
    in time order (:meth:`update`) with the pure :func:`predict` and :func:`update`.

    Attributes
    ----------
    sigma_a : float, m/s^2
        Acceleration noise of the filter model (thesis: 1 m/s^2).
    tracks : dict of int to Track
    """

    sigma_a: float
    tracks: dict[int, Track] = field(default_factory=dict)
    _memo: dict[int, tuple[float, FloatArray, FloatArray, FloatArray, FloatArray]] = field(
        default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.sigma_a) and self.sigma_a >= 0):
            raise ValueError(f"sigma_a must be finite and >= 0 m/s^2, got {self.sigma_a}")

    def _predict(self, track: Track, t: float) -> tuple[FloatArray, FloatArray]:
        """:func:`predict` of ``track`` to ``t``, remembered per track until the next call:
        the same prediction asked again (a detection's R geometry, then its update) is the
        same arrays.  Keyed by the time and the identity of the track's ``x`` and ``P``
        (replaced, never written, by :meth:`update`); the arrays stay internal.
        """
        hit = self._memo.get(track.emitter_id)
        if hit is not None and hit[0] == t and hit[1] is track.x and hit[2] is track.P:
            return hit[3], hit[4]
        x, p = predict(track.x[:4], track.P[:4, :4], t - track.t, self.sigma_a)
        self._memo[track.emitter_id] = (t, track.x, track.P, x, p)
        return x, p

    def __contains__(self, emitter_id: object) -> bool:
        return emitter_id in self.tracks

    def __len__(self) -> int:
        return len(self.tracks)

    def __getitem__(self, emitter_id: int) -> Track:
        return self.tracks[emitter_id]

    def initiate(
        self, emitter_id: int, t: float, z: ArrayLike, R: ArrayLike, velocity_sigma: float
    ) -> Track:
        """Start the track of ``emitter_id`` from a single position fix.

        Single-point initiation (the thesis does not specify one): ``x = [z_x, 0, z_y, 0]``;
        the position block of ``P`` is ``R`` (the fix's own error) and the velocity block
        ``velocity_sigma^2 I``, uncorrelated with position, i.e. the emitter's velocity is a
        priori zero-mean with standard deviation ``velocity_sigma`` per axis.  This is the
        exact posterior after one fix for a target whose velocity is drawn from
        ``N(0, velocity_sigma^2 I)`` under a flat position prior.

        Parameters
        ----------
        emitter_id : int
            Key of the new track; must not exist yet.
        t : float, s
            Time of the fix.
        z : (2,) float array, m
            Measured position.
        R : (2, 2) float array, m^2
            Its covariance.
        velocity_sigma : float, m/s
            Prior velocity standard deviation per axis (> 0); e.g. the largest plausible
            emitter speed.

        Returns
        -------
        Track
        """
        if emitter_id in self.tracks:
            raise ValueError(f"emitter {emitter_id} already has a track")
        x, p = initial_state(z, R, velocity_sigma)
        track = Track(emitter_id, float(t), x, p, 1, float(t), float(t))
        self.tracks[emitter_id] = track
        return track

    def update(
        self, emitter_id: int, t: float, z: ArrayLike, R: ArrayLike
    ) -> tuple[FloatArray, FloatArray]:
        """Predict the track from its time to ``t``, then update it with the fix ``z``.

        Parameters
        ----------
        emitter_id : int
            An existing track.
        t : float, s
            Time of the fix, not before the track's time (same time allowed).
        z : (2,) float array, m
            Measured position.
        R : (2, 2) float array, m^2
            Its covariance.

        Returns
        -------
        nu : (2,) float array, m
            Innovation.
        S : (2, 2) float array, m^2
            Innovation covariance.
        """
        track = self._get(emitter_id)
        if t < track.t:
            raise ValueError(
                f"measurement at t = {t} s is before emitter {emitter_id}'s track time "
                f"{track.t} s; measurements must come in time order per track"
            )
        if len(track.x) != 4:
            raise ValueError(f"emitter {emitter_id}'s track is augmented ({len(track.x)} "
                             "states): its filter updates it (set_posterior)")
        x, p = self._predict(track, t)
        x, p, nu, s = update(x, p, z, R)
        track.t = track.t_last_update = float(t)
        track.x, track.P = x, p
        track.n_updates += 1
        return nu, s

    def set_posterior(self, emitter_id: int, t: float, x: FloatArray, P: FloatArray) -> None:
        """Replace a track's state by a posterior at ``t`` (s) that a filter outside this
        table computed (e.g. :class:`hmpc.sensors.bearing.filter.BearingEkfTracker`'s update): one
        more measurement incorporated at ``t``, not before the track's time.  ``x`` (n,) and
        ``P`` (n, n) may carry augmented states (:meth:`augment`).
        """
        track = self._get(emitter_id)
        if t < track.t:
            raise ValueError(
                f"measurement at t = {t} s is before emitter {emitter_id}'s track time "
                f"{track.t} s; measurements must come in time order per track"
            )
        track.t = track.t_last_update = float(t)
        track.x, track.P = np.asarray(x, dtype=float), np.asarray(P, dtype=float)
        track.n_updates += 1

    def augment(self, emitter_id: int, mean: FloatArray, cov: FloatArray) -> None:
        """Append states ``mean`` (k,), covariance ``cov`` (k, k), uncorrelated with the rest,
        to a track at its time (no measurement; its filter predicts and updates them).
        """
        track = self._get(emitter_id)
        n, k = len(track.x), len(mean)
        p = np.zeros((n + k, n + k))
        p[:n, :n] = track.P
        p[n:, n:] = cov
        track.x, track.P = np.concatenate([track.x, np.asarray(mean, dtype=float)]), p

    def predicted(self, emitter_id: int, t: float) -> tuple[FloatArray, FloatArray]:
        """Kinematic state and covariance of a track predicted to ``t`` (>= the track's time);
        no change.

        Parameters
        ----------
        emitter_id : int
            An existing track.
        t : float, s
            Prediction time.

        Returns
        -------
        x : (4,) float array
        P : (4, 4) float array
        """
        track = self._get(emitter_id)
        if t < track.t:
            raise ValueError(f"cannot predict emitter {emitter_id}'s track back to t = {t} s")
        x, p = self._predict(track, t)
        return x.copy(), p.copy()

    def predicted_position(self, emitter_id: int, t: float) -> tuple[FloatArray, FloatArray]:
        """Position (2,), m, and its covariance (2, 2), m^2, of :meth:`predicted` (copies)."""
        track = self._get(emitter_id)
        if t < track.t:
            raise ValueError(f"cannot predict emitter {emitter_id}'s track back to t = {t} s")
        x, p = self._predict(track, t)
        return x[_POS], p[_POS_IX]

    def active(self, t: float, timeout_s: float) -> list[int]:
        """Ids (sorted) of the tracks updated within ``timeout_s`` (s) before time ``t`` (s)."""
        return sorted(k for k, tr in self.tracks.items() if t - tr.t_last_update <= timeout_s)

    def _get(self, emitter_id: int) -> Track:
        try:
            return self.tracks[emitter_id]
        except KeyError:
            raise ValueError(f"no track for emitter {emitter_id}") from None


@dataclass
class TrackerBase(ABC):
    """What every one-filter-per-emitter tracker of hmpc shares, behind
    :class:`hmpc.core.components.Tracker`: a :class:`TrackTable` of the kinematic 4-state
    (its prediction, initiation and staleness) and the protocol's queries.  A subclass says
    how a detection is fused (:meth:`fuse`): :class:`KalmanTracker` as a Cartesian fix (and
    it alone has the fix update of :class:`hmpc.core.components.FixTracker`),
    :class:`hmpc.tracking.ekf.EkfTracker`'s subclasses with their sensors' raw measurements.

    Attributes
    ----------
    sigma_a : float, m/s^2
        Acceleration noise of the filter model (thesis: 1 m/s^2).
    init_velocity_sigma : float, m/s
        Prior velocity standard deviation per axis of a new track (:meth:`TrackTable.initiate`).
    timeout_s : float, s
        A track not updated for longer is not active.
    init_r_scale : float
        The initiating fix's R is multiplied by this (``tracker.init_range_sigmas``; 1: as
        given, the thesis's).
    """

    sigma_a: float
    init_velocity_sigma: float
    timeout_s: float
    init_r_scale: float = 1.0
    table: TrackTable = field(init=False)

    def __post_init__(self) -> None:
        self.table = TrackTable(self.sigma_a)

    def __contains__(self, emitter: object) -> bool:
        return emitter in self.table

    def initiate(self, emitter: int, t: float, z: FloatArray, R: FloatArray) -> None:
        """Start ``emitter``'s track at ``t`` (s) from one position fix ``z`` (2,), m, with
        ``R`` (2, 2), m^2, times ``init_r_scale`` (single-point initiation,
        :meth:`TrackTable.initiate`): how every tracker here starts a track.
        """
        if self.init_r_scale != 1.0:
            R = R * self.init_r_scale
        self.table.initiate(emitter, t, z, R, self.init_velocity_sigma)

    @abstractmethod
    def fuse(self, emitter: int, m: Measurement, uav_pos: FloatArray,
             sensor: MeasurementModel) -> None:
        """Start or update ``emitter``'s track with detection ``m`` made from ``uav_pos``
        (2,), m, by ``sensor``.
        """

    def predicted(self, emitter: int, t: float) -> tuple[FloatArray, FloatArray]:
        """State (4,) and covariance (4, 4) predicted to ``t`` (s)."""
        return self.table.predicted(emitter, t)

    def position(self, emitter: int, t: float) -> tuple[FloatArray, FloatArray]:
        """Position (2,), m, and its covariance (2, 2), m^2, predicted to ``t`` (s)."""
        return self.table.predicted_position(emitter, t)

    def estimate(self, emitter: int) -> tuple[float, FloatArray, FloatArray]:
        """Time (s), state (4,) and covariance (4, 4) of the latest posterior (the kinematic
        marginal of an augmented track).
        """
        tr = self.table[emitter]
        if len(tr.x) == 4:
            return tr.t, tr.x, tr.P
        return tr.t, tr.x[:4], tr.P[:4, :4]

    def active(self, t: float) -> list[int]:
        """Sorted ids of the tracks updated within ``timeout_s`` before ``t``."""
        return self.table.active(t, self.timeout_s)

    def ids(self) -> list[int]:
        """Sorted ids of every track."""
        return sorted(self.table.tracks)


@dataclass
class KalmanTracker(TrackerBase):
    """The centralized tracker of section 4.3 behind
    :class:`hmpc.core.components.FixTracker`: a :class:`TrackerBase` fed Cartesian fixes,
    updated with the linear Kalman filter (:meth:`TrackTable.update`).

    The attributes are :class:`TrackerBase`'s.
    """

    def update(self, emitter: int, t: float, z: FloatArray, R: FloatArray) -> None:
        """Kalman update at ``t`` (:meth:`TrackTable.update`)."""
        self.table.update(emitter, t, z, R)

    def fuse(self, emitter: int, m: Measurement, uav_pos: FloatArray,
             sensor: MeasurementModel) -> None:
        """Start or update ``emitter``'s track with the Cartesian fix of ``m``
        (:func:`fuse_fix`).
        """
        fuse_fix(self, emitter, m, uav_pos, sensor)


def fuse_fix(tracker: FixTracker, emitter: int, m: Measurement, uav_pos: FloatArray,
             sensor: MeasurementModel) -> None:
    """Section 4.3's fusion of one detection as a Cartesian fix ``m.z`` (m).

    A new track starts from ``m.z`` with ``m.R`` (R at the measured geometry).  An existing
    track is updated with R at the *predicted* geometry, not the measured one: with a
    coarse range a short measured range would shrink R and pull the estimate toward the
    UAV at ``uav_pos`` (2,), m.
    """
    if emitter in tracker:
        pos_pred, _ = tracker.position(emitter, m.t)
        tracker.update(emitter, m.t, m.z, sensor.covariance(pos_pred - uav_pos))
    else:
        tracker.initiate(emitter, m.t, m.z, m.R)
