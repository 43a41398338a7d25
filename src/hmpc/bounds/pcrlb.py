"""The posterior Cramér–Rao lower bound (PCRLB) of each emitter's track, and its NEES.

Not in the thesis (issue 12).  The bound is the covariance recursion of an information
filter run on the *true* geometry at the *actual* detection times, with the truth's own
process noise, so it is the best mean-square position error any tracker could reach on
this run's detections:

- prior at the first detection: velocity ``N(0, velocity_sigma^2 I)`` per axis (the
  tracker's own initiation prior, ``tracker.init_velocity_sigma``), nothing on position;
- measurement information ``J_z = H^T R^-1 H`` of one bearing-and-range detection, with
  ``R`` evaluated at the true emitter-UAV geometry
  (:meth:`hmpc.sensors.es.model.SensorModel.covariance`);
- prediction ``P <- F P F^T + Q`` between detections, with ``Q`` the continuous
  white-noise-acceleration covariance of spectral density ``q = sigma^2 Delta`` (the
  truth's acceleration ``sigma`` held over intervals ``Delta``, ``truth_accel_interval_s``,
  diffuses the velocity at exactly this rate over intervals longer than ``Delta``; over
  shorter gaps it is an approximation, and for the built-in scenarios' 0.01 m/s^2 the
  process noise is negligible against the measurements anyway).

With no process noise the recursion equals the batch Fisher information of the initial
state (``tests/test_bound.py`` checks this on a static emitter).

A planned manoeuvre (:mod:`hmpc.world.manoeuvres`) is a known input to the truth, and a known
input adds no uncertainty: this bound credits the tracker with knowing every turn, stop
and relocation.  ``pcrlb(q_windows=...)`` gives a second, *manoeuvre-aware* bound: extra
white noise of density ``q_m`` over each manoeuvre's window
(:func:`hmpc.world.manoeuvres.white_noise_equivalents`), the bound of a tracker told when the
emitter manoeuvres but not how (conditioned on the true mode sequence of a two-mode
jump-Markov model).  It is not written to the run's outputs; ``benchmarks/refilter.py``
reports both.

The NEES of a sample is the 2-degree-of-freedom position statistic
``e^T P_pos^-1 e`` (``e``: estimate minus truth), chi-square with 2 degrees of freedom
for a consistent tracker; its two-sided 95 % band is :data:`NEES_BAND_95`.

State order ``[x, x', y, y']`` (m, m/s), as :mod:`hmpc.tracking.kalman`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hmpc.core.arrays import FloatArray
from hmpc.core.backend import compiled
from hmpc.core.linalg import matmul, sandwich, solve
from hmpc.tracking.kalman import cv_sandwich

#: Two-sided 95 % band of a chi-square with 2 degrees of freedom (CDF ``1 - exp(-x/2)``).
NEES_BAND_95 = (-2.0 * math.log(0.975), -2.0 * math.log(0.025))

_POS = [0, 2]


def white_noise_covariance(dt: ArrayLike, q: float) -> FloatArray:
    """(..., 4, 4) continuous white-noise-acceleration covariance over ``dt`` (s), q in m^2/s^3.

    Per axis ``q [[dt^3/3, dt^2/2], [dt^2/2, dt]]``.
    """
    t = np.asarray(dt, dtype=float)[..., None, None]
    axis = q * np.concatenate([np.concatenate([t**3 / 3, t**2 / 2], -1),
                               np.concatenate([t**2 / 2, t], -1)], -2)
    out = np.zeros(np.shape(dt) + (4, 4))
    out[..., 0:2, 0:2] = axis
    out[..., 2:4, 2:4] = axis
    return out


def transition(dt: ArrayLike) -> FloatArray:
    """(..., 4, 4) constant-velocity transition over ``dt`` (s)."""
    t = np.asarray(dt, dtype=float)
    f = np.broadcast_to(np.eye(4), t.shape + (4, 4)).copy()
    f[..., 0, 1] = f[..., 2, 3] = t
    return f


def windowed_noise(t0: FloatArray, t1: FloatArray,
                   q_windows: Sequence[tuple[float, float, float]]) -> FloatArray:
    """(N, 4, 4) covariance at ``t1`` added by white acceleration noise of density ``q_m``
    (m^2/s^3) on each window ``(start_s, end_s, q_m)``, over the intervals ``[t0, t1]`` (s):
    a window's overlap ``[s, e]`` adds ``F(t1 - e) Q(e - s, q_m) F(t1 - e)^T``.
    """
    t0 = np.asarray(t0, dtype=float)
    t1 = np.asarray(t1, dtype=float)
    out = np.zeros(t0.shape + (4, 4))
    for start, end, qm in q_windows:
        s = np.maximum(start, t0)
        e = np.minimum(end, t1)
        on = e > s
        if not np.any(on):
            continue
        out[on] += cv_sandwich(white_noise_covariance(e[on] - s[on], qm), t1[on] - e[on])
    return out


def pcrlb(det_t: FloatArray, det_cov: FloatArray, sample_t: FloatArray, q: float,
          velocity_sigma: float, det_info: FloatArray | None = None,
          q_windows: Sequence[tuple[float, float, float]] | None = None,
          kernels: str = "numpy") -> FloatArray:
    """Bound on the full state covariance at ``sample_t``, from detections of one emitter.

    The information recursion ``J <- (F J^-1 F^T + Q)^-1 + H^T R^-1 H`` run in covariance
    form (a Kalman filter's covariance on the true geometry, which needs only 2 x 2
    inverses); the first detection gives ``P = diag(R, velocity_sigma^2 I)``.

    Parameters
    ----------
    det_t : (D,) float array, s
        Detection times, non-decreasing.
    det_cov : (D, 2, 2) float array, m^2
        Position covariance R of each detection at the true geometry.
    sample_t : (S,) float array, s
        Times at which the bound is wanted; a sample at a detection's time includes it.
    q : float, m^2/s^3
        Spectral density of the emitter's acceleration noise (0: none).
    velocity_sigma : float, m/s
        Prior velocity standard deviation per axis at the first detection.
    det_info : (D, 2, 2) float array, 1/m^2, optional
        Position information ``J`` of each detection, for sensors whose ``R`` is singular
        or infinite (a bearing-only sensor's rank-one ``J``).  Given, detections after the
        first update by ``P <- P - P H^T J (I + H P H^T J)^-1 H P`` (the information
        update ``(P^-1 + H^T J H)^-1`` by the Woodbury identity), and ``det_cov[0]`` is
        only the first detection's starting covariance.
    q_windows : sequence of (start_s, end_s, q_m), optional
        Extra white acceleration noise of density ``q_m`` (m^2/s^3) on each window
        (:func:`windowed_noise`): the manoeuvre-aware bound.  None: the truth's noise only.
    kernels : {"numpy", "numba"}
        "numba" (``numerics.kernels``): the recursion over the detections compiled
        (:func:`hmpc.kernels.numba.bound.posteriors_numba`, equal to rounding); the process noise
        and
        the prediction to the samples stay these numpy lines.

    Returns
    -------
    (S, 4, 4) float array
        The bound (symmetric positive definite); NaN before the first detection.
    """
    det_t = np.asarray(det_t, dtype=float)
    sample_t = np.asarray(sample_t, dtype=float)
    out = np.full((len(sample_t), 4, 4), np.nan)
    if len(det_t) == 0:
        return out
    gaps = np.diff(det_t)
    qs = white_noise_covariance(gaps, q)
    if q_windows:
        qs = qs + windowed_noise(det_t[:-1], det_t[1:], q_windows)
    if kernels == "numba":
        post = compiled("posteriors_numba")(gaps, qs, det_cov, det_info, velocity_sigma**2)
    else:
        post = _posteriors(gaps, qs, det_cov, det_info, velocity_sigma)
    idx = np.searchsorted(det_t, sample_t, side="right") - 1
    ok = idx >= 0
    dt = sample_t[ok] - det_t[idx[ok]]
    pp = cv_sandwich(post[idx[ok]], dt) + white_noise_covariance(dt, q)
    if q_windows:
        pp = pp + windowed_noise(det_t[idx[ok]], sample_t[ok], q_windows)
    out[ok] = 0.5 * (pp + np.swapaxes(pp, -1, -2))
    return out


def _posteriors(gaps: FloatArray, qs: FloatArray, det_cov: FloatArray,
                det_info: FloatArray | None, velocity_sigma: float) -> FloatArray:
    """(D, 4, 4) covariance after each detection (:func:`pcrlb`'s recursion, the
    reference): ``gaps`` (D - 1,) s between detections, ``qs`` (D - 1, 4, 4) the process
    noise over each gap.
    """
    n = len(gaps) + 1
    post = np.empty((n, 4, 4))
    p = np.diag([0.0, velocity_sigma**2, 0.0, velocity_sigma**2])
    p[np.ix_(_POS, _POS)] = det_cov[0]
    post[0] = p
    for j in range(1, n):
        if gaps[j - 1] > 0:
            p = cv_sandwich(p, gaps[j - 1]) + qs[j - 1]
        ph = p[:, _POS]  # P H^T
        if det_info is None:
            s = ph[_POS] + det_cov[j]
            det = s[0, 0] * s[1, 1] - s[0, 1] * s[1, 0]
            s_inv = np.array([[s[1, 1], -s[0, 1]], [-s[1, 0], s[0, 0]]]) / det
            p = p - sandwich(ph, s_inv)
        else:
            jz = det_info[j]
            p = p - matmul(matmul(ph, jz), solve(np.eye(2) + matmul(ph[_POS], jz), ph.T))
        p = 0.5 * (p + p.T)
        post[j] = p
    return post


def position_nees(err: FloatArray, pxx: FloatArray, pxy: FloatArray,
                  pyy: FloatArray) -> FloatArray:
    """(N,) 2-dof position NEES ``e^T P^-1 e`` for errors ``err`` (N, 2), m, and covariances
    given by their entries (m^2).
    """
    det = pxx * pyy - pxy * pxy
    ex, ey = err[:, 0], err[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.asarray((pyy * ex * ex - 2 * pxy * ex * ey + pxx * ey * ey) / det)


@dataclass(frozen=True)
class TrackQuality:
    """Per-row bound and consistency of one emitter's recorded track.

    Attributes
    ----------
    rows : (N,) int array
        Rows of the tracks table (this emitter's).
    pcrlb_m : (N,) float array, m
        ``sqrt(trace)`` of the position bound at each row's time.
    nees : (N,) float array
        2-dof position NEES of each row's estimate (NaN where no truth row matches).
    """

    rows: NDArray[np.intp]
    pcrlb_m: FloatArray
    nees: FloatArray


def track_quality_with(tracks: dict[str, FloatArray], detections: dict[str, FloatArray],
                       truth_at: Callable[[FloatArray], FloatArray], emitter: int,
                       bound_at: Callable[[FloatArray, FloatArray, FloatArray], FloatArray],
                       ) -> TrackQuality:
    """Bound and NEES of emitter ``emitter``'s rows of a recording's tracks table, for any
    bound.

    ``truth_at(t)``: (N, 2) true emitter position at times ``t`` (s), m.
    ``bound_at(det_t, delta, sample_t)``: the (S, n, n) state bound at ``sample_t`` (s)
    from this emitter's detection times ``det_t`` (D,), s, non-decreasing, and true
    emitter-minus-UAV offsets ``delta`` (D, 2), m; state order ``[x, x', y, y', ...]``.
    The detections table must carry the true UAV positions (``uav_x``, ``uav_y``).
    """
    rows = np.flatnonzero(tracks["emitter"] == emitter)
    t = tracks["t"][rows]
    sel = detections["emitter"] == emitter
    det_t = detections["t"][sel]
    order = np.argsort(det_t, kind="stable")
    det_t = det_t[order]
    uav = np.stack([detections["uav_x"][sel][order], detections["uav_y"][sel][order]], -1)
    delta = truth_at(det_t) - uav if len(det_t) else np.zeros((0, 2))
    bound = bound_at(det_t, delta, t)
    pcrlb_m = np.sqrt(bound[:, 0, 0] + bound[:, 2, 2])
    est = np.stack([tracks["x"][rows], tracks["y"][rows]], -1)
    nees = position_nees(est - truth_at(t), tracks["pxx"][rows], tracks["pxy"][rows],
                         tracks["pyy"][rows])
    return TrackQuality(rows=rows, pcrlb_m=pcrlb_m, nees=nees)


def track_quality(tracks: dict[str, FloatArray], detections: dict[str, FloatArray],
                  truth_at: Callable[[FloatArray], FloatArray],
                  covariance: Callable[[FloatArray], FloatArray], emitter: int, q: float,
                  velocity_sigma: float,
                  information: Callable[[FloatArray], FloatArray] | None = None,
                  kernels: str = "numpy") -> TrackQuality:
    """:func:`track_quality_with` the :func:`pcrlb` of a sensor.

    ``covariance(delta)``: (N, 2, 2) R (m^2) at emitter-minus-UAV offsets (m).
    ``information(delta)``: (N, 2, 2) its information (1/m^2), for a sensor whose R is not
    finite (bearing-only): then the detections after the first add it (:func:`pcrlb`'s
    ``det_info``) and ``covariance`` is the first detection's starting covariance.
    ``kernels``: :func:`pcrlb`'s (``numerics.kernels``).
    """
    def bound_at(det_t: FloatArray, delta: FloatArray, sample_t: FloatArray) -> FloatArray:
        cov = covariance(delta) if len(det_t) else np.zeros((0, 2, 2))
        info = None if information is None or not len(det_t) else information(delta)
        return pcrlb(det_t, cov, sample_t, q, velocity_sigma, det_info=info, kernels=kernels)

    return track_quality_with(tracks, detections, truth_at, emitter, bound_at)


def predict_augmented(p: FloatArray, dt: float, q: float,
                      f: FloatArray | None = None) -> FloatArray:
    """``F P F^T + Q`` (n, n) of a state ``[x, x', y, y', nuisance...]`` over ``dt`` (s),
    symmetric: ``Q`` the white-noise acceleration (``q``, m^2/s^3) on the kinematic block
    only, ``F`` constant velocity with constant nuisance parameters unless given.
    """
    if f is None:
        f = np.eye(len(p))
        f[:4, :4] = transition(dt)
    pp = sandwich(f, p)
    pp[:4, :4] += white_noise_covariance(dt, q)
    return np.asarray(0.5 * (pp + pp.T))


def update_covariance(p: FloatArray, h: FloatArray, r: FloatArray) -> FloatArray:
    """The information update ``(P^-1 + H^T R^-1 H)^-1`` in covariance form,
    ``P - P H^T (H P H^T + R)^-1 H P``, symmetric; ``h`` (m, n), ``r`` (m, m).
    """
    ph = matmul(p, h.T)
    s = matmul(h, ph) + r
    pu = p - matmul(ph, solve(s, ph.T))
    return np.asarray(0.5 * (pu + pu.T))
