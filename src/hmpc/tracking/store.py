"""The track store: one :class:`Track` per emitter, of any state dimension.

The kinematic block is the section 4.3 constant-velocity state ``[x, x', y, y']``
(predicted by :func:`hmpc.tracking.kalman.predict`); an EKF may augment it with states of
its own (a transmitted power, a beam phase and rate: :meth:`TrackTable.augment`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.arrays import FloatArray
from hmpc.tracking.kalman import _POS, _POS_IX, initial_state, predict, update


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
    white_s : float, s
        0: the acceleration held over each prediction (section 4.3); > 0: continuous white
        noise of density ``sigma_a^2 white_s`` (:func:`hmpc.tracking.kalman.process_noise`).
    """

    sigma_a: float
    tracks: dict[int, Track] = field(default_factory=dict)
    white_s: float = 0.0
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
        x, p = predict(track.x[:4], track.P[:4, :4], t - track.t, self.sigma_a, self.white_s)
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
