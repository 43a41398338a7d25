"""The recorder: samples UAVs, emitters and tracks, and logs detections, during a run.

Rows are appended as small numpy arrays and stacked once at the end into columns
(:class:`Recording`), which :mod:`hmpc.io.outputs` writes as Parquet and :mod:`hmpc.metrics.metrics`
reduces to the summary.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from hmpc.control.breakdown import TERMS, Choice
from hmpc.control.status import combine, command_status
from hmpc.core.arrays import FloatArray
from hmpc.core.components import Command
from hmpc.core.measurement import NO_PAYLOAD

Columns = dict[str, np.ndarray]


@dataclass
class Recording:
    """Everything recorded in one run, as column arrays (the Parquet file contents).

    ``uavs``: t, uav, x, y, vx, vy, heading, assigned_emitter (-1: none), in_zone, status,
    speed
    (int8 codes of :mod:`hmpc.control.status`, written as their names).
    ``emitters``: t, emitter, x, y.
    ``tracks``: t, emitter, x, y, vx, vy, pxx, pxy, pyy, update (True: right after an update,
    False: a sample, i.e. the prediction to a recorder time); with ``tracker.association =
    "gnn"`` the emitter column holds the *track* id and a ``confirmed`` column is added.
    ``detections``: t, uav, emitter (the true source, -1 for a false alarm), bearing, range,
    zx, zy, uav_x, uav_y (the detecting UAV's true position, m, which the PCRLB of
    :mod:`hmpc.bounds.pcrlb` is evaluated at),
    and, where a detection reports it, each payload column of the sensor kind
    (:attr:`hmpc.sensors.registry.SensorKind.fields`; ``sensor.model = "received-power"``:
    power_dbm, the received power, dBm).
    Ids are the scenario's UAV and emitter ids.
    """

    uavs: Columns
    emitters: Columns
    tracks: Columns
    detections: Columns
    #: ``commands`` (None: not recorded): t (the tick), uav, heading (rad), speed (m/s),
    #: accel (m/s^2, NaN for the idealized UAV), choice (option index, -1: emergency stop),
    #: status (int8 codes of the command itself, :func:`hmpc.control.status.command_status`),
    #: cost (the chosen option's C, the sum of the terms; NaN: none), C_E, C_d, C_v, C_R
    #: (:mod:`hmpc.control.breakdown`), idle (the thesis's keep-heading rule applied).
    commands: Columns | None = None


@dataclass
class Recorder:
    """Accumulates rows during a run (see :class:`Recording` for the columns).

    Two columns can be left to :meth:`finish`, which evaluates them once over every sample
    (the same elementwise arithmetic, so the same values, with far fewer calls):
    ``zone_test`` maps UAV positions (N, 2), m, to whether each is inside a zone (the
    ``in_zone`` column; then :meth:`sample` takes ``in_zone=None``), and ``emitter_truth``
    maps sample times (T,), s, to the emitters' true positions (T, E, 2), m (then
    :meth:`sample` takes ``emitter_pos=None``).  So can the tracks' predictions to the
    sample times: with ``track_predict`` (states x (N, 4), covariances P (N, 4, 4) and
    intervals dt (N,), s, to the predicted states and covariances, each row the
    arithmetic of the tracker's own prediction), :meth:`track_samples` keeps each track's
    posterior and its time, and :meth:`finish` predicts them all in one call.
    """

    uav_ids: NDArray[np.int64]
    emitter_ids: NDArray[np.int64]
    zone_test: Callable[[FloatArray], NDArray[np.bool_]] | None = None
    emitter_truth: Callable[[FloatArray], FloatArray] | None = None
    track_predict: Callable[[FloatArray, FloatArray, FloatArray],
                            tuple[FloatArray, FloatArray]] | None = None
    #: payload entries of the detections recorded as columns of their own (NaN: not
    #: reported; a column no detection reports is left out)
    payload_columns: tuple[str, ...] = ()
    # per sample: the arrays given (pos, vel, heading, assigned, in_zone), stacked at finish
    _uav: list[tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int64],
                     NDArray[np.bool_] | None]] = field(default_factory=list)
    _status: list[NDArray[np.int8] | None] = field(default_factory=list)
    _emi: list[FloatArray] = field(default_factory=list)
    _times: list[float] = field(default_factory=list)
    _trk: list[tuple[float, ...]] = field(default_factory=list)
    _det: list[tuple[float, ...]] = field(default_factory=list)
    _conf: list[tuple[int, bool]] = field(default_factory=list)
    #: the controller's :meth:`~hmpc.core.components.ExplainedController.explain`: the
    #: cost terms of every recorded tick's :class:`~hmpc.control.breakdown.Choice`, in one
    #: call at :meth:`finish` (None: the ``commands`` columns have NaN terms)
    explain: Callable[[Sequence[Choice]], tuple[dict[str, FloatArray],
                                                NDArray[np.bool_]]] | None = None
    # per controller tick: t, heading, speed, accel, choice, status, what its terms need
    _cmd: list[tuple[float, FloatArray, FloatArray, FloatArray | None, NDArray[np.int64],
                     NDArray[np.bool_] | None, Choice | None]] = field(
        default_factory=list)
    # track_samples: (row, dt, x, P) of each row predicted at finish
    _pending: list[tuple[int, float, FloatArray, FloatArray]] = field(default_factory=list)
    _last_sample_t: float = -np.inf

    def sample(
        self,
        t: float,
        pos: FloatArray,
        vel: FloatArray,
        heading: FloatArray,
        assigned: NDArray[np.int64],
        in_zone: NDArray[np.bool_] | None,
        emitter_pos: FloatArray | None,
        status: NDArray[np.int8] | None = None,
    ) -> None:
        """Record UAVs (U rows) and emitter truth (E rows) at time ``t`` (s).

        A second sample at the same time replaces the first (a controller tick that falls
        on a recorder time yields one row, with the newly applied velocity).
        ``in_zone``/``emitter_pos`` are None where ``zone_test``/``emitter_truth`` give them.
        The UAV arrays (pos (U, 2), vel (U, 2), heading (U,), assigned (U,), in_zone (U,))
        are kept as given and copied into the columns at :meth:`finish` (the same values):
        they must not be written in place meanwhile (the event loop's states never are).
        ``status`` (U,): the codes of :mod:`hmpc.control.status` of the command in effect
        (None: all ``ok``); :meth:`finish` sets ``inside_zone`` where ``in_zone``.
        """
        if t == self._last_sample_t:
            del self._uav[-1]
            del self._status[-1]
            del self._times[-1]
            if self.emitter_truth is None:
                del self._emi[-1]
        self._uav.append((pos, vel, heading, assigned, in_zone))
        self._status.append(status)
        self._times.append(t)
        if self.emitter_truth is None:
            assert emitter_pos is not None
            e = np.empty((len(emitter_pos), 4))
            e[:, 0] = t
            e[:, 1] = self.emitter_ids
            e[:, 2:4] = emitter_pos
            self._emi.append(e)
        self._last_sample_t = t

    def track(self, t: float, emitter: int, x: FloatArray, p: FloatArray, update: bool,
              confirmed: bool | None = None) -> None:
        """Record one track estimate (state x (4,), covariance p (4, 4)) of emitter id (of
        track id, with ``tracker.association = "gnn"``; then ``confirmed`` is given).
        """
        if confirmed is not None:
            self._conf.append((len(self._trk), confirmed))
        # plain floats (exact), one array at finish(): no small array per row
        x0, x1, x2, x3 = x.tolist()
        p0, p2 = p[0].tolist(), p[2].tolist()
        self._trk.append(
            (float(t), float(emitter), x0, x2, x1, x3, p0[0], p0[2], p2[2], float(update))
        )

    def track_samples(self, t: float,
                      posteriors: list[tuple[int, float, FloatArray, FloatArray]]) -> None:
        """Record every track predicted to ``t`` (s), from its posterior: ``(emitter id,
        time t0 (s) <= t, x (4,), P (4, 4))``, predicted over ``t - t0`` at :meth:`finish`
        by ``track_predict`` (then x and P must not be written in place meanwhile).
        """
        for emitter, t0, x, p in posteriors:
            if t < t0:
                raise ValueError(f"cannot predict emitter {emitter}'s track back to t = {t} s")
            self._pending.append((len(self._trk), t - t0, x, p))
            self._trk.append(_row_pending(t, emitter))

    def detection(
        self, t: float, uav: int, emitter: int, bearing: float, rng: float, z: FloatArray,
        uav_pos: FloatArray, payload: Mapping[str, float] = NO_PAYLOAD
    ) -> None:
        """Record one detection by UAV id ``uav`` (true position ``uav_pos``, m) of emitter
        id ``emitter``; of its ``payload`` the entries of :attr:`payload_columns`.
        """
        self._det.append(
            (t, int(uav), int(emitter), bearing, rng,
             float(z[0]), float(z[1]), float(uav_pos[0]), float(uav_pos[1]),
             *(payload.get(c, np.nan) for c in self.payload_columns))
        )

    def command(self, t: float, cmd: Command, choice: Choice | None = None) -> None:
        """Record the command of tick ``t`` (s) that takes effect: per UAV its heading,
        speed, acceleration, option and whether it passed the zone check (its status,
        :func:`hmpc.control.status.command_status`, at :meth:`finish`), and what the chosen
        options' cost terms need (``choice``; evaluated by :attr:`explain` at
        :meth:`finish`).  The arrays are kept as given (the loop never writes them in place).
        """
        self._cmd.append((t, cmd.heading, cmd.speed, cmd.accel, cmd.choice, cmd.safe, choice))

    def _commands(self) -> Columns | None:
        """The ``commands`` columns (None: no tick recorded)."""
        if not self._cmd:
            return None
        n_u = len(self.uav_ids)
        n_t = len(self._cmd)
        cols = list(zip(*self._cmd, strict=True))
        nan = np.full(n_u, np.nan)
        out: Columns = {
            "t": np.repeat(np.array(cols[0], dtype=float), n_u),
            "uav": np.tile(self.uav_ids, n_t),
            "heading": _rows(list(cols[1]), (n_u,)).astype(float),
            "speed": _rows(list(cols[2]), (n_u,)).astype(float),
            "accel": _rows([nan if a is None else a for a in cols[3]], (n_u,)).astype(float),
            "choice": _rows(list(cols[4]), (n_u,)).astype(np.int64),
        }
        safe = _rows([np.ones(n_u, bool) if c is None else c for c in cols[5]], (n_u,))
        out["status"] = command_status(Command(heading=out["heading"], speed=out["speed"],
                                               accel=None, choice=out["choice"],
                                               safe=safe.astype(bool)))
        terms = {name: np.full((n_t, n_u), np.nan) for name in TERMS}
        idle = np.zeros((n_t, n_u), dtype=bool)
        known = [k for k, c in enumerate(cols[6]) if c is not None]
        if known and self.explain is not None:
            got, got_idle = self.explain([cols[6][k] for k in known])
            for name in TERMS:
                terms[name][known] = got[name]
            idle[known] = got_idle
        out["cost"] = (terms["C_E"] + terms["C_d"] + terms["C_v"] + terms["C_R"]).ravel()
        out.update({name: terms[name].ravel() for name in TERMS})
        out["idle"] = idle.ravel()
        return out

    def _uav_rows(self) -> FloatArray:
        """The UAV samples as rows (T U, 9): t, uav, x, y, vx, vy, heading, assigned,
        in_zone (left 0 for ``zone_test``), each value as :meth:`sample` was given it.
        """
        n_u, n_t = len(self.uav_ids), len(self._uav)
        u = np.zeros((n_t * n_u, 9))
        if n_t == 0 or n_u == 0:
            return u
        cols = list(zip(*self._uav, strict=True))
        u[:, 0] = np.repeat(np.array(self._times, dtype=float), n_u)
        u[:, 1] = np.tile(self.uav_ids, n_t)
        u[:, 2:4] = _rows(list(cols[0]), (n_u, 2))
        u[:, 4:6] = _rows(list(cols[1]), (n_u, 2))
        u[:, 6] = _rows(list(cols[2]), (n_u,))
        u[:, 7] = _rows(list(cols[3]), (n_u,))
        if self.zone_test is None:
            u[:, 8] = _rows(list(cols[4]), (n_u,))
        return u

    def _status_rows(self) -> NDArray[np.int8]:
        """The samples' status codes (T U,), ``ok`` where a sample gave none."""
        n_u = len(self.uav_ids)
        out = np.zeros(len(self._status) * n_u, dtype=np.int8)
        for k, codes in enumerate(self._status):
            if codes is not None:
                out[k * n_u:(k + 1) * n_u] = codes
        return out

    def finish(self) -> Recording:
        """Stack everything into columns."""
        u = self._uav_rows()
        if self.zone_test is not None:
            u[:, 8] = self.zone_test(u[:, 2:4])
        if self.emitter_truth is not None:
            times = np.array(self._times, dtype=float)
            n_e = len(self.emitter_ids)
            truth = np.empty((len(times), n_e, 4))
            truth[:, :, 0] = times[:, None]
            truth[:, :, 1] = self.emitter_ids
            if len(times) and n_e:
                truth[:, :, 2:4] = self.emitter_truth(times)
            e = truth.reshape(-1, 4)
        else:
            e = np.concatenate(self._emi) if self._emi else np.zeros((0, 4))
        k = np.array(self._trk, dtype=float).reshape(-1, 10)
        if self._pending:
            assert self.track_predict is not None
            rows = np.array([r[0] for r in self._pending], dtype=np.intp)
            x, p = self.track_predict(np.array([r[1] for r in self._pending], dtype=float),
                                      np.array([r[2] for r in self._pending], dtype=float),
                                      np.array([r[3] for r in self._pending], dtype=float))
            k[rows, 2], k[rows, 3], k[rows, 4], k[rows, 5] = x[:, 0], x[:, 2], x[:, 1], x[:, 3]
            k[rows, 6], k[rows, 7], k[rows, 8] = p[:, 0, 0], p[:, 0, 2], p[:, 2, 2]
        d = np.array(self._det, dtype=float).reshape(-1, 9 + len(self.payload_columns))
        detections = {
            "t": d[:, 0], "uav": d[:, 1].astype(np.int64), "emitter": d[:, 2].astype(np.int64),
            "bearing": d[:, 3], "range": d[:, 4], "zx": d[:, 5], "zy": d[:, 6],
            "uav_x": d[:, 7], "uav_y": d[:, 8],
        }
        for j, name in enumerate(self.payload_columns):
            if np.isfinite(d[:, 9 + j]).any():
                detections[name] = d[:, 9 + j]
        tracks = {
            "t": k[:, 0], "emitter": k[:, 1].astype(np.int64), "x": k[:, 2], "y": k[:, 3],
            "vx": k[:, 4], "vy": k[:, 5], "pxx": k[:, 6], "pxy": k[:, 7], "pyy": k[:, 8],
            "update": k[:, 9].astype(bool),
        }
        if self._conf:
            conf = np.zeros(len(k), dtype=bool)
            rows = np.array([r for r, _ in self._conf], dtype=np.int64)
            conf[rows] = [c for _, c in self._conf]
            tracks["confirmed"] = conf
        in_zone = u[:, 8].astype(bool)
        return Recording(
            uavs={
                "t": u[:, 0], "uav": u[:, 1].astype(np.int64), "x": u[:, 2], "y": u[:, 3],
                "vx": u[:, 4], "vy": u[:, 5], "heading": u[:, 6],
                "assigned_emitter": u[:, 7].astype(np.int64), "in_zone": in_zone,
                "status": combine(self._status_rows(), inside=in_zone),
                # after the columns of the README's contract, whose order it keeps
                "speed": np.hypot(u[:, 4], u[:, 5]),
            },
            emitters={"t": e[:, 0], "emitter": e[:, 1].astype(np.int64), "x": e[:, 2],
                      "y": e[:, 3]},
            tracks=tracks,
            detections=detections,
            commands=self._commands(),
        )


def _rows(arrays: list[np.ndarray], shape: tuple[int, ...]) -> np.ndarray:
    """The samples' arrays, each broadcast to ``shape`` (one sample's rows), end to end."""
    try:
        out = np.concatenate(arrays)
        if out.shape == (len(arrays) * shape[0],) + shape[1:]:
            return out
    except ValueError:  # a scalar (0-d) among them
        pass
    return np.concatenate([np.broadcast_to(a, shape) for a in arrays])


def _row_pending(t: float, emitter: int) -> tuple[float, ...]:
    """A sample row of the tracks table whose estimate :meth:`Recorder.finish` fills in."""
    nan = math.nan
    return (float(t), float(emitter), nan, nan, nan, nan, nan, nan, nan, 0.0)
