"""Stone Soup interoperability (issue 32, item 1, in part; not in the thesis).

Stone Soup (``stonesoup``, the optional ``[bench]`` extra, 1.9.1 in the lock) is the
field's open tracking framework.  This module converts hmpc's states, fixes and tracks to
Stone Soup's ``GaussianState``, ``Detection`` and ``Track`` and back, with the models
attached the way Stone Soup expects, so the same data runs through both:

- the state order is the same, ``[x, x', y, y']`` (m, m/s);
- an ES fix is a Cartesian position measurement ``z = H x + v``, ``H`` picking x and y,
  with the fix's own covariance R (:func:`fix_model`: a ``LinearGaussian`` of mapping
  (0, 2)).  R depends on the geometry: hmpc's tracker evaluates it at the predicted
  position (``fuse_fix``), and a Stone Soup user should too (an EKF fed R at the measured
  range ended 4.7 km off on a thesis-4.6.1 run, issue 32);
- hmpc's motion model is section 4.3's piecewise-constant white acceleration,
  ``Q = sigma_a^2 Gamma Gamma^T`` (``hmpc.tracking.kalman.process_noise``); Stone Soup's
  ``ConstantVelocity`` is the continuous white-noise one, ``q [[T^3/3, T^2/2], [T^2/2,
  T]]``.  They differ by design, so :class:`PiecewiseConstantVelocity` is hmpc's model as
  a Stone Soup transition model; with it Stone Soup's ``KalmanPredictor`` and
  ``KalmanUpdater`` give hmpc's filter (tests/test_stonesoup.py, to rounding).

Time: Stone Soup wants datetimes; hmpc's seconds from the run's start map to
``epoch + timedelta(seconds=t)`` (:data:`EPOCH` unless given) and back.
"""

from __future__ import annotations

import datetime as dt
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.arrays import FloatArray
from hmpc.tracking.kalman import cv_transition, process_noise

#: The default datetime of t = 0 s in the conversions (UTC).
EPOCH = dt.datetime(2026, 1, 1, tzinfo=dt.UTC)


def _when(t: float, epoch: dt.datetime) -> dt.datetime:
    return epoch + dt.timedelta(seconds=float(t))


def seconds(when: dt.datetime, epoch: dt.datetime = EPOCH) -> float:
    """Seconds of a Stone Soup timestamp from ``epoch``."""
    return (when - epoch).total_seconds()


def _transition_class() -> Any:
    from stonesoup.base import Property
    from stonesoup.models.base import LinearModel
    from stonesoup.models.transition.linear import LinearGaussianTransitionModel

    class PiecewiseConstantVelocity(LinearGaussianTransitionModel, LinearModel):
        """hmpc's 2-D constant-velocity model (section 4.3), state ``[x, x', y, y']``:
        ``F = cv_transition(T)``, ``Q = sigma_a^2 Gamma Gamma^T``.
        """

        sigma_a: float = Property(doc="acceleration noise standard deviation, m/s^2")

        @property
        def ndim_state(self) -> int:
            return 4

        def matrix(self, time_interval: dt.timedelta, **kwargs: Any) -> FloatArray:
            return cv_transition(time_interval.total_seconds())

        def covar(self, time_interval: dt.timedelta, **kwargs: Any) -> Any:
            from stonesoup.types.array import CovarianceMatrix

            return CovarianceMatrix(process_noise(time_interval.total_seconds(), self.sigma_a))

    return PiecewiseConstantVelocity


def __getattr__(name: str) -> Any:
    if name == "PiecewiseConstantVelocity":  # built on first use: stonesoup is optional
        cls = _transition_class()
        globals()[name] = cls
        return cls
    raise AttributeError(name)


def transition_model(sigma_a: float) -> Any:
    """Hmpc's motion model at ``sigma_a`` (m/s^2) as a Stone Soup transition model."""
    return __getattr__("PiecewiseConstantVelocity")(sigma_a=float(sigma_a))


def fix_model(R: ArrayLike) -> Any:
    """A position fix's measurement model: Stone Soup ``LinearGaussian``, mapping (0, 2),
    noise ``R`` (2, 2) m^2.
    """
    from stonesoup.models.measurement.linear import LinearGaussian

    return LinearGaussian(ndim_state=4, mapping=(0, 2), noise_covar=np.asarray(R, float))


def to_state(x: ArrayLike, P: ArrayLike, t: float, epoch: dt.datetime = EPOCH) -> Any:
    """An hmpc state (4,) and covariance (4, 4) at ``t`` s as a Stone Soup
    ``GaussianState``.
    """
    from stonesoup.types.state import GaussianState

    return GaussianState(np.asarray(x, float).reshape(4, 1), np.asarray(P, float),
                         timestamp=_when(t, epoch))


def from_state(state: Any, epoch: dt.datetime = EPOCH) -> tuple[FloatArray, FloatArray, float]:
    """A Stone Soup Gaussian state back: ``(x (4,), P (4, 4), t s)``."""
    return (np.asarray(state.state_vector, float).reshape(-1),
            np.asarray(state.covar, float), seconds(state.timestamp, epoch))


def to_detection(z: ArrayLike, R: ArrayLike, t: float, epoch: dt.datetime = EPOCH,
                 **metadata: Any) -> Any:
    """A position fix ``z`` (2,) m with covariance ``R`` at ``t`` s as a Stone Soup
    ``Detection`` carrying its :func:`fix_model`; ``metadata`` (e.g. ``uav=3``) kept.
    """
    from stonesoup.types.detection import Detection

    return Detection(np.asarray(z, float).reshape(2, 1), timestamp=_when(t, epoch),
                     measurement_model=fix_model(R), metadata=dict(metadata))


def detections_of(tables: dict[str, Any], R_of: Any, epoch: dt.datetime = EPOCH) -> list[Any]:
    """A run's detections (``detections`` columns: t, uav, emitter, zx, zy, ...) as Stone
    Soup Detections; ``R_of(row)`` gives each fix's covariance (m^2), e.g. the sensor
    model's R at the tracker's predicted geometry.  Metadata: ``uav``, ``emitter``.
    """
    det = tables["detections"]
    out = []
    for i in range(len(det["t"])):
        out.append(to_detection([det["zx"][i], det["zy"][i]], R_of(i), float(det["t"][i]),
                                epoch, uav=int(det["uav"][i]), emitter=int(det["emitter"][i])))
    return out


def track_of(tracks: dict[str, Any], emitter: int, epoch: dt.datetime = EPOCH) -> Any:
    """One emitter's rows of a tracks table (t, emitter, x, vx, y, vy, pxx, pxy, pyy) as a
    Stone Soup ``Track`` of Gaussian states (position covariance; the velocity block,
    which the table does not keep, is zero).
    """
    from stonesoup.types.track import Track

    rows = np.flatnonzero(np.asarray(tracks["emitter"]) == emitter)
    rows = rows[np.argsort(np.asarray(tracks["t"])[rows], kind="stable")]
    states = []
    for r in rows:
        p = np.zeros((4, 4))
        p[0, 0], p[0, 2], p[2, 0], p[2, 2] = (tracks["pxx"][r], tracks["pxy"][r],
                                              tracks["pxy"][r], tracks["pyy"][r])
        x = [tracks["x"][r], tracks["vx"][r], tracks["y"][r], tracks["vy"][r]]
        states.append(to_state(x, p, float(tracks["t"][r]), epoch))
    return Track(states, id=str(emitter))


class StoneSoupTracker:
    """hmpc's :class:`~hmpc.core.components.Tracker` protocol served by any Stone Soup
    predictor/updater pair, one Gaussian state per emitter (issue 32).

    A track starts as hmpc's do (single-point initiation from the first fix,
    :func:`hmpc.tracking.kalman.initial_state`, its R times ``init_r_scale``); each later
    fix is a :func:`to_detection` with R evaluated at the *predicted* geometry (as
    :func:`hmpc.tracking.tracker.fuse_fix`), through ``predictor.predict`` and
    ``updater.update``.  Queries predict without changing the track.  Plug it in with
    ``dataclasses.replace(hmpc.assemble(scn), tracker=StoneSoupTracker(...))``.

    Parameters
    ----------
    predictor : Stone Soup predictor (default: ``KalmanPredictor`` of
        :func:`transition_model` at ``sigma_a``)
    updater : Stone Soup updater (default: ``KalmanUpdater``)
    sigma_a : float, m/s^2
        The default predictor's acceleration noise.
    init_velocity_sigma : float, m/s
        A new track's velocity standard deviation per axis.
    timeout_s : float, s
        A track not updated for longer is not active.
    init_r_scale : float
        The initiating fix's R is multiplied by this.
    """

    def __init__(self, predictor: Any = None, updater: Any = None, sigma_a: float = 1.0,
                 init_velocity_sigma: float = 20.0, timeout_s: float = 60.0,
                 init_r_scale: float = 1.0, epoch: dt.datetime = EPOCH) -> None:
        from stonesoup.predictor.kalman import KalmanPredictor
        from stonesoup.updater.kalman import KalmanUpdater

        self.predictor = predictor or KalmanPredictor(transition_model(sigma_a))
        self.updater = updater or KalmanUpdater(measurement_model=None)
        self.init_velocity_sigma = float(init_velocity_sigma)
        self.timeout_s = float(timeout_s)
        self.init_r_scale = float(init_r_scale)
        self.epoch = epoch
        self.states: dict[int, Any] = {}

    def __contains__(self, emitter: object) -> bool:
        return emitter in self.states

    def fuse(self, emitter: int, m: Any, uav_pos: FloatArray, sensor: Any) -> None:
        """Start or update ``emitter``'s track with the fix of detection ``m``."""
        from stonesoup.types.hypothesis import SingleHypothesis

        from hmpc.tracking.kalman import initial_state

        if emitter not in self.states:
            x, p = initial_state(m.z, np.asarray(m.R) * self.init_r_scale,
                                 self.init_velocity_sigma)
            self.states[emitter] = to_state(x, p, m.t, self.epoch)
            return
        pos, _ = self.position(emitter, m.t)
        det = to_detection(m.z, sensor.covariance(pos - uav_pos), m.t, self.epoch)
        pred = self.predictor.predict(self.states[emitter], timestamp=det.timestamp)
        self.states[emitter] = self.updater.update(SingleHypothesis(pred, det))

    def predicted(self, emitter: int, t: float) -> tuple[FloatArray, FloatArray]:
        """State (4,) and covariance (4, 4) predicted to ``t`` (s)."""
        state = self.states[emitter]
        when = _when(t, self.epoch)
        if when != state.timestamp:
            state = self.predictor.predict(state, timestamp=when)
        x, p, _ = from_state(state, self.epoch)
        return x, p

    def position(self, emitter: int, t: float) -> tuple[FloatArray, FloatArray]:
        """Position (2,), m, and covariance (2, 2), m^2, predicted to ``t`` (s)."""
        x, p = self.predicted(emitter, t)
        return x[[0, 2]], p[np.ix_([0, 2], [0, 2])]

    def estimate(self, emitter: int) -> tuple[float, FloatArray, FloatArray]:
        """Time (s), state (4,) and covariance (4, 4) of the latest posterior."""
        x, p, t = from_state(self.states[emitter], self.epoch)
        return t, x, p

    def active(self, t: float) -> list[int]:
        """Sorted ids of the tracks updated within ``timeout_s`` before ``t``."""
        return sorted(k for k, s in self.states.items()
                      if t - seconds(s.timestamp, self.epoch) <= self.timeout_s)

    def ids(self) -> list[int]:
        """Sorted ids of every track."""
        return sorted(self.states)
