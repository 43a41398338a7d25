"""An interacting multiple model (IMM) tracker: constant-velocity models of different
process noise, mixed by a Markov chain (not in the thesis; issue 12).

The thesis's tracker (:class:`hmpc.tracking.tracker.KalmanTracker`) is one constant-velocity Kalman
filter with sigma_a = 1 m/s^2, a hundred times the built-in emitters' own acceleration
noise, so its error sits at about three times the PCRLB (:mod:`hmpc.bounds.pcrlb`).  One low-noise
filter would reach the bound on those emitters but diverge on an emitter that turns, stops
or relocates.  The IMM runs one filter per model ``j`` (acceleration noise
``sigma_j``) and at every fix, the standard IMM cycle (Blom and Bar-Shalom 1988):

1. **Interaction.** Over the interval ``T`` since the last fix, mode ``i`` stays with
   probability ``p_ii = exp(-T / tau)`` (``tau``: mean sojourn time) and otherwise moves to
   each other mode equally.  Predicted mode probabilities ``c_j = sum_i p_ij mu_i``; mixing
   weights ``mu_i|j = p_ij mu_i / c_j``; each filter restarts from the mixture
   ``x0_j = sum_i mu_i|j x_i``, ``P0_j = sum_i mu_i|j (P_i + (x_i - x0_j)(x_i - x0_j)^T)``.
2. **Filtering.** Each filter predicts over ``T`` with its own noise and updates with the
   fix (:func:`hmpc.tracking.kalman.predict`, :func:`hmpc.tracking.kalman.update`).
3. **Mode probabilities.** ``mu_j ∝ c_j N(nu_j; 0, S_j)`` from each filter's innovation.
4. **Combination.** The output is the moment-matched mixture
   ``x = sum_j mu_j x_j``, ``P = sum_j mu_j (P_j + (x_j - x)(x_j - x)^T)``; this is what the
   controller's C_E and the recorder see.

A prediction without a fix (:meth:`ImmTracker.predicted`) does steps 1, 2 (prediction
only) and 4.  State order ``[x, x', y, y']`` (m, m/s), as :mod:`hmpc.tracking.kalman`.

**Mode kinds** (:class:`ImmMode`, ``tracker.imm_models``; the default is one ``cv`` mode per
``tracker.imm_sigmas``).  Every mode shares the 4-D state, so the mixing of step 1 is exact,
and every mode is linear, so each filter is a Kalman filter:

- ``cv``: constant velocity, ``F = cv_transition(T)``, ``Q = process_noise(T, sigma)``
  (section 4.3);
- ``stop``: a stopped emitter, ``F = diag(1, 0, 1, 0)`` (position held, velocity reset to
  zero), then the same held-acceleration noise ``Q = process_noise(T, sigma)``: the velocity
  restarts from zero at each fix, so a stopped emitter's track averages every fix since it
  stopped instead of learning a velocity;
- ``turn``: a coordinated turn at a *known* rate ``omega`` (rad/s, positive CCW), the
  velocity rotated by ``omega T`` and the position moved along the arc
  (:func:`mode_transition`), with ``Q = process_noise(T, sigma)`` (the usual approximation
  of the known-rate turn model, Bar-Shalom, Li and Kirubarajan 2001, section 11.7).

Each mode may carry its own mean sojourn (:func:`mode_transition_matrix`).

**Where a mode goes when it leaves** (``ImmMode.exits``, ``tracker.imm_models[].exit_to``;
opt-in).  By default a mode that leaves moves to each other mode equally.  The transition
probabilities are a design parameter of the IMM, chosen from what is known of the
target's motion (Bar-Shalom, Li and Kirubarajan 2001, *Estimation with Applications to
Tracking and Navigation*, section 11.6.6; Li and Jilkov 2005, "Survey of maneuvering
target tracking, Part V: multiple-model methods", section 3): a manoeuvre is a short
excursion from a quiet motion, so a manoeuvre mode (a high-noise ``cv``) should have a short
sojourn and return to the quiet modes, not to another manoeuvre mode.  With ``exits``, mode
``i`` stays with ``exp(-T / tau_i)`` and otherwise moves to each mode in ``exits`` equally
(:func:`mode_transition_matrix`).  Without it two modes that the fixes cannot tell apart
(a ``cv`` of 0.01 and one of 0.1 m/s^2, whose predictions differ by metres against fixes of
hundreds of metres) share the probability after a manoeuvre for as long as their sojourns
allow, and the mixture keeps the noisier filter's short velocity memory
(docs/tracking.md, "Where the excess error comes from").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from hmpc.core.arrays import FloatArray
from hmpc.core.linalg import matmul, sandwich, solve
from hmpc.tracking.kalman import cv_transition, initial_state, predict, process_noise, update
from hmpc.tracking.tracker import fuse_fix

if TYPE_CHECKING:
    from hmpc.core.components import MeasurementModel
    from hmpc.core.measurement import Measurement


_POS = [0, 2]


@dataclass
class ImmTrack:
    """One emitter's IMM state: per-model filters and mode probabilities.

    Attributes
    ----------
    t : float, s
        Time of the filters' states.
    x : (M, 4) float array
        Per-model states.
    P : (M, 4, 4) float array
        Per-model covariances.
    mu : (M,) float array
        Mode probabilities.
    t_last_update : float, s
    n_updates : int
    """

    t: float
    x: FloatArray
    P: FloatArray
    mu: FloatArray
    t_last_update: float
    n_updates: int = 1


def transition_matrix(dt: float, n_models: int, sojourn_s: float) -> FloatArray:
    """(M, M) mode transition probabilities over ``dt`` (s): stay ``exp(-dt / sojourn_s)``,
    else move to each other mode with equal probability.
    """
    if n_models == 1:
        return np.ones((1, 1))
    stay = math.exp(-dt / sojourn_s)
    out = np.full((n_models, n_models), (1.0 - stay) / (n_models - 1))
    np.fill_diagonal(out, stay)
    return out


MODE_KINDS = ("cv", "stop", "turn")


@dataclass(frozen=True)
class ImmMode:
    """One IMM mode (module docstring, *Mode kinds*).

    Attributes
    ----------
    kind : str
        ``"cv"``, ``"stop"`` or ``"turn"``.
    sigma : float, m/s^2
        Acceleration noise of the mode's ``Q``.
    rate : float, rad/s
        ``turn``: the known turn rate (positive: counter-clockwise); 0 otherwise.
    sojourn_s : float or None, s
        Mean time in this mode; None: the tracker's ``sojourn_s``.
    exits : tuple of int or None
        Indices (0-based, into the tracker's modes) of the modes this mode moves to when it
        leaves, each equally likely (module docstring); None: every other mode.
    """

    kind: str
    sigma: float
    rate: float = 0.0
    sojourn_s: float | None = None
    exits: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if self.kind not in MODE_KINDS:
            raise ValueError(f"kind must be one of {MODE_KINDS}, got {self.kind!r}")
        if not (math.isfinite(self.sigma) and self.sigma >= 0):
            raise ValueError(f"sigma must be finite and >= 0 m/s^2, got {self.sigma}")
        if not math.isfinite(self.rate) or (self.kind == "turn") != (self.rate != 0):
            raise ValueError(f"rate: a turn needs a finite non-zero rate and other kinds 0, "
                             f"got {self.kind!r} with {self.rate}")
        if self.sojourn_s is not None and not (math.isfinite(self.sojourn_s)
                                               and self.sojourn_s > 0):
            raise ValueError(f"sojourn_s must be > 0 s, got {self.sojourn_s}")
        if self.exits is not None and (not self.exits or len(set(self.exits)) != len(self.exits)
                                       or min(self.exits) < 0):
            raise ValueError(f"exits must be distinct mode indices >= 0, got {self.exits}")


def mode_transition(mode: ImmMode, dt: float) -> FloatArray:
    """(4, 4) state transition of ``mode`` over ``dt`` (s), state ``[x, x', y, y']``.

    ``cv``: :func:`hmpc.tracking.kalman.cv_transition`.  ``stop``: ``diag(1, 0, 1, 0)``.  ``turn``
    at rate ``w``: with ``s = sin(w T)``, ``c = cos(w T)``, ``x += (s v_x - (1 - c) v_y) / w``,
    ``y += ((1 - c) v_x + s v_y) / w``, ``v <- [[c, -s], [s, c]] v`` (the exact path of a
    constant-speed turn).
    """
    if mode.kind == "cv":
        return cv_transition(dt)
    if mode.kind == "stop":
        return np.diag([1.0, 0.0, 1.0, 0.0])
    w = mode.rate
    s, c = math.sin(w * dt), math.cos(w * dt)
    a, b = s / w, (1.0 - c) / w
    return np.array([[1.0, a, 0.0, -b], [0.0, c, 0.0, -s],
                     [0.0, b, 1.0, a], [0.0, s, 0.0, c]])


def mode_predict(mode: ImmMode, x: FloatArray, P: FloatArray,
                 dt: float, white_s: float = 0.0) -> tuple[FloatArray, FloatArray]:
    """Prediction of one mode's filter over ``dt`` (s): ``F x``, ``F P F^T + Q``
    (a ``cv`` mode is :func:`hmpc.tracking.kalman.predict`, bit for bit); ``white_s`` (s)
    the process-noise model of :func:`hmpc.tracking.kalman.process_noise`.
    """
    if mode.kind == "cv":
        return predict(x, P, dt, mode.sigma, white_s)
    if dt < 0 or not math.isfinite(dt):
        raise ValueError(f"dt must be finite and >= 0 s, got {dt}")
    f = mode_transition(mode, dt)
    pp = sandwich(f, P) + process_noise(dt, mode.sigma, white_s)
    return matmul(f, x), 0.5 * (pp + pp.T)


def mode_transition_matrix(dt: float, sojourns: tuple[float, ...],
                           exits: FloatArray | None = None) -> FloatArray:
    """(M, M) mode transition probabilities over ``dt`` (s) with a mean sojourn per mode
    (s): mode ``i`` stays with ``exp(-dt / sojourns[i])``, else moves to each other mode
    with equal probability.  Equal sojourns give :func:`transition_matrix`.

    ``exits`` (M, M), optional: row ``i`` is 1 on the modes mode ``i`` may move to and 0
    elsewhere (:func:`exit_shares`); its leaving probability ``1 - exp(-dt / sojourns[i])``
    is split equally among them.  None: among every other mode.
    """
    m = len(sojourns)
    if m == 1:
        return np.ones((1, 1))
    stay = np.exp(-dt / np.asarray(sojourns, dtype=float))
    if exits is not None:
        out = ((1.0 - stay) / exits.sum(axis=1))[:, None] * exits
        np.fill_diagonal(out, stay)
        return out
    out = np.repeat(((1.0 - stay) / (m - 1))[:, None], m, axis=1)
    np.fill_diagonal(out, stay)
    return out


def exit_shares(modes: tuple[ImmMode, ...]) -> FloatArray:
    """(M, M) exits of :func:`mode_transition_matrix` from each mode's ``exits``: row ``i``
    is 1 on ``exits_i`` (every other mode where None), 0 elsewhere.
    """
    m = len(modes)
    out = np.zeros((m, m))
    for i, md in enumerate(modes):
        to = [j for j in range(m) if j != i] if md.exits is None else list(md.exits)
        if any(j == i or j >= m for j in to):
            raise ValueError(f"mode {i}: exits must name other modes among 0..{m - 1}, "
                             f"got {md.exits}")
        out[i, to] = 1.0
    return out


def combine(x: FloatArray, p: FloatArray, w: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Moment-matched mixture of states ``x`` (M, n) and covariances ``p`` (M, n, n) with
    weights ``w`` (M,): the mean (n,) and covariance (n, n), symmetric.
    """
    mean = matmul(w, x)
    d = x - mean
    cov = np.einsum("m,mij->ij", w, p) + np.einsum("m,mi,mj->ij", w, d, d)
    return mean, 0.5 * (cov + cov.T)


def _mix(tr: ImmTrack, dt: float, sojourn_s: float,
         sojourns: tuple[float, ...] | None = None,
         exits: FloatArray | None = None) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Step 1: predicted mode probabilities c (M,), mixed states (M, 4) and covariances;
    ``sojourns``: one per mode (:func:`mode_transition_matrix`), None: ``sojourn_s`` for all;
    ``exits``: the exit shares (:func:`exit_shares`; needs ``sojourns``), None: equal.
    """
    m = len(tr.mu)
    pij = (transition_matrix(dt, m, sojourn_s) if sojourns is None
           else mode_transition_matrix(dt, sojourns, exits))
    c = matmul(tr.mu, pij)
    w = pij * tr.mu[:, None] / np.maximum(c, 1e-300)[None, :]  # w[i, j] = mu_i|j
    x0 = np.empty_like(tr.x)
    p0 = np.empty_like(tr.P)
    for j in range(m):
        x0[j], p0[j] = combine(tr.x, tr.P, w[:, j])
    return c, x0, p0


def _gauss_likelihood(nu: FloatArray, s: FloatArray) -> float:
    """N(nu; 0, S) for a 2-vector innovation."""
    det = float(s[0, 0] * s[1, 1] - s[0, 1] * s[1, 0])
    if not det > 0:
        return 0.0
    q = float(matmul(nu, solve(s, nu)))
    return math.exp(-0.5 * q) / (2.0 * math.pi * math.sqrt(det))


@dataclass
class ImmTracker:
    """IMM tracker behind :class:`hmpc.core.components.Tracker` (module docstring).

    Attributes
    ----------
    sigmas : tuple of float, m/s^2
        Acceleration noise of each constant-velocity model.
    sojourn_s : float, s
        Mean time the emitter stays in one mode.
    init_velocity_sigma : float, m/s
        Prior velocity standard deviation per axis of a new track (every model).
    timeout_s : float, s
        A track not updated for longer is not active.
    initial_probs : tuple of float or None
        Mode probabilities of a new track (default: equal).
    init_r_scale : float
        The initiating fix's R is multiplied by this (``tracker.init_range_sigmas``).
    white_s : float, s
        The process-noise model of every mode (``tracker.process_noise``; 0: held, the
        default; > 0: white noise of density ``sigma^2 white_s``,
        :func:`hmpc.tracking.kalman.process_noise`).
    modes : tuple of ImmMode or None
        The modes (``tracker.imm_models``); None: one ``cv`` mode per entry of ``sigmas``
        (``sigmas`` is then ignored otherwise).  A mode without its own sojourn uses
        ``sojourn_s``.
    """

    sigmas: tuple[float, ...]
    sojourn_s: float
    init_velocity_sigma: float
    timeout_s: float
    initial_probs: tuple[float, ...] | None = None
    init_r_scale: float = 1.0
    modes: tuple[ImmMode, ...] | None = None
    white_s: float = 0.0
    tracks: dict[int, ImmTrack] = field(default_factory=dict)
    _modes: tuple[ImmMode, ...] = field(init=False, repr=False)
    _sojourns: tuple[float, ...] | None = field(init=False, repr=False)
    _exits: FloatArray | None = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.modes is not None:
            if not self.modes:
                raise ValueError("modes: at least one mode")
            self.sigmas = tuple(md.sigma for md in self.modes)
        if not self.sigmas or any(not (math.isfinite(s) and s >= 0) for s in self.sigmas):
            raise ValueError(f"sigmas must be finite and >= 0 m/s^2, got {self.sigmas}")
        if not (math.isfinite(self.sojourn_s) and self.sojourn_s > 0):
            raise ValueError(f"sojourn_s must be > 0 s, got {self.sojourn_s}")
        self._modes = (self.modes if self.modes is not None
                       else tuple(ImmMode("cv", s) for s in self.sigmas))
        # Per-mode sojourns only when some mode has its own sojourn or exits (else the
        # original matrix, bit for bit).
        has_exits = any(md.exits is not None for md in self._modes)
        self._sojourns = (None if not has_exits and all(md.sojourn_s is None
                                                        for md in self._modes) else
                          tuple(self.sojourn_s if md.sojourn_s is None else md.sojourn_s
                                for md in self._modes))
        self._exits = exit_shares(self._modes) if has_exits else None
        if self.initial_probs is not None and (
                len(self.initial_probs) != len(self.sigmas)
                or abs(sum(self.initial_probs) - 1) > 1e-9
                or min(self.initial_probs) < 0):
            raise ValueError("initial_probs: one probability >= 0 per model, summing to 1")

    def __contains__(self, emitter: object) -> bool:
        return emitter in self.tracks

    def initiate(self, emitter: int, t: float, z: FloatArray, R: FloatArray) -> None:
        """Single-point initiation of every model (:func:`hmpc.tracking.kalman.initial_state`)."""
        if emitter in self.tracks:
            raise ValueError(f"emitter {emitter} already has a track")
        m = len(self.sigmas)
        x, p = initial_state(z, R * self.init_r_scale, self.init_velocity_sigma)
        mu = (np.full(m, 1.0 / m) if self.initial_probs is None
              else np.array(self.initial_probs, dtype=float))
        self.tracks[emitter] = ImmTrack(float(t), np.tile(x, (m, 1)), np.tile(p, (m, 1, 1)),
                                        mu, float(t))

    def update(self, emitter: int, t: float, z: FloatArray, R: FloatArray) -> None:
        """One IMM cycle (steps 1-3 of the module docstring) with the fix ``z``, ``R``."""
        tr = self._get(emitter)
        dt = float(t) - tr.t
        if dt < 0:
            raise ValueError(f"measurement at t = {t} s is before emitter {emitter}'s track "
                             f"time {tr.t} s")
        c, x0, p0 = _mix(tr, dt, self.sojourn_s, self._sojourns, self._exits)
        lik = np.empty(len(self._modes))
        for j, mode in enumerate(self._modes):
            xp, pp = mode_predict(mode, x0[j], p0[j], dt, self.white_s)
            tr.x[j], tr.P[j], nu, s = update(xp, pp, z, R)
            lik[j] = _gauss_likelihood(nu, s)
        w = c * lik
        total = float(w.sum())
        # Every likelihood underflowing (a wild fix): keep the predicted probabilities.
        tr.mu = w / total if total > 0 and math.isfinite(total) else c
        tr.t = tr.t_last_update = float(t)
        tr.n_updates += 1

    def fuse(self, emitter: int, m: Measurement, uav_pos: FloatArray,
             sensor: MeasurementModel) -> None:
        """Start or update ``emitter``'s track with the Cartesian fix of ``m``
        (:func:`hmpc.tracking.tracker.fuse_fix`).
        """
        fuse_fix(self, emitter, m, uav_pos, sensor)

    def predicted(self, emitter: int, t: float) -> tuple[FloatArray, FloatArray]:
        """The mixture's state (4,) and covariance (4, 4) predicted to ``t`` (s); no change."""
        tr = self._get(emitter)
        dt = float(t) - tr.t
        if dt < 0:
            raise ValueError(f"cannot predict emitter {emitter}'s track back to t = {t} s")
        c, x0, p0 = _mix(tr, dt, self.sojourn_s, self._sojourns, self._exits)
        xs = np.empty_like(x0)
        ps = np.empty_like(p0)
        for j, mode in enumerate(self._modes):
            xs[j], ps[j] = mode_predict(mode, x0[j], p0[j], dt, self.white_s)
        return combine(xs, ps, c)

    def position(self, emitter: int, t: float) -> tuple[FloatArray, FloatArray]:
        """Position (2,), m, and its covariance (2, 2), m^2, of the mixture at ``t`` (s)."""
        x, p = self.predicted(emitter, t)
        return x[_POS], p[np.ix_(_POS, _POS)]

    def estimate(self, emitter: int) -> tuple[float, FloatArray, FloatArray]:
        """Time (s), state (4,) and covariance (4, 4) of the latest posterior mixture."""
        tr = self._get(emitter)
        x, p = combine(tr.x, tr.P, tr.mu)
        return tr.t, x, p

    def mode_probabilities(self, emitter: int) -> FloatArray:
        """(M,) mode probabilities after the latest fix."""
        return self._get(emitter).mu.copy()

    def active(self, t: float) -> list[int]:
        """Sorted ids of the tracks updated within ``timeout_s`` before ``t``."""
        return sorted(k for k, tr in self.tracks.items() if t - tr.t_last_update <= self.timeout_s)

    def ids(self) -> list[int]:
        """Sorted ids of every track."""
        return sorted(self.tracks)

    def _get(self, emitter: int) -> ImmTrack:
        try:
            return self.tracks[emitter]
        except KeyError:
            raise ValueError(f"no track for emitter {emitter}") from None
