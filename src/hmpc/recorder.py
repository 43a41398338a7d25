"""The recorder: samples UAVs, emitters and tracks, and logs detections, during a run.

Rows are appended as small numpy arrays and stacked once at the end into columns
(:class:`Recording`), which :mod:`hmpc.outputs` writes as Parquet and :mod:`hmpc.metrics`
reduces to the summary.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
Columns = dict[str, np.ndarray]


@dataclass
class Recording:
    """Everything recorded in one run, as column arrays (the Parquet file contents).

    ``uavs``: t, uav, x, y, vx, vy, heading, assigned_emitter (-1: none), in_zone.
    ``emitters``: t, emitter, x, y.
    ``tracks``: t, emitter, x, y, vx, vy, pxx, pxy, pyy, update (True: right after an update,
    False: a sample, i.e. the prediction to a recorder time); with ``tracker.association =
    "gnn"`` the emitter column holds the *track* id and a ``confirmed`` column is added.
    ``detections``: t, uav, emitter (the true source, -1 for a false alarm), bearing, range,
    zx, zy, uav_x, uav_y (the detecting UAV's true position, m, which the PCRLB of
    :mod:`hmpc.bound` is evaluated at),
    and, only when the sensor reports it (``sensor.model = "received-power"``), power_dbm
    (received power, dBm).
    Ids are the scenario's UAV and emitter ids.
    """

    uavs: Columns
    emitters: Columns
    tracks: Columns
    detections: Columns


@dataclass
class Recorder:
    """Accumulates rows during a run (see :class:`Recording` for the columns).

    Two columns can be left to :meth:`finish`, which evaluates them once over every sample
    (the same elementwise arithmetic, so the same values, with far fewer calls):
    ``zone_test`` maps UAV positions (N, 2), m, to whether each is inside a zone (the
    ``in_zone`` column; then :meth:`sample` takes ``in_zone=None``), and ``emitter_truth``
    maps sample times (T,), s, to the emitters' true positions (T, E, 2), m (then
    :meth:`sample` takes ``emitter_pos=None``).
    """

    uav_ids: NDArray[np.int64]
    emitter_ids: NDArray[np.int64]
    zone_test: Callable[[FloatArray], NDArray[np.bool_]] | None = None
    emitter_truth: Callable[[FloatArray], FloatArray] | None = None
    _uav: list[FloatArray] = field(default_factory=list)
    _emi: list[FloatArray] = field(default_factory=list)
    _times: list[float] = field(default_factory=list)
    _trk: list[tuple[float, ...]] = field(default_factory=list)
    _det: list[tuple[float, ...]] = field(default_factory=list)
    _conf: list[tuple[int, bool]] = field(default_factory=list)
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
    ) -> None:
        """Record UAVs (U rows) and emitter truth (E rows) at time ``t`` (s).

        A second sample at the same time replaces the first (a controller tick that falls
        on a recorder time yields one row, with the newly applied velocity).
        ``in_zone``/``emitter_pos`` are None where ``zone_test``/``emitter_truth`` give them.
        """
        n_u = len(pos)
        if t == self._last_sample_t:
            del self._uav[-1]
            del self._times[-1]
            if self.emitter_truth is None:
                del self._emi[-1]
        u = np.empty((n_u, 9))
        u[:, 0] = t
        u[:, 1] = self.uav_ids
        u[:, 2:4] = pos
        u[:, 4:6] = vel
        u[:, 6] = heading
        u[:, 7] = assigned
        if self.zone_test is None:
            u[:, 8] = in_zone
        self._uav.append(u)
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

    def detection(
        self, t: float, uav: int, emitter: int, bearing: float, rng: float, z: FloatArray,
        uav_pos: FloatArray, power_dbm: float = np.nan
    ) -> None:
        """Record one ES detection by UAV id ``uav`` (true position ``uav_pos``, m) of emitter
        id ``emitter``; ``power_dbm``: its received power, dBm, if the sensor reports one.
        """
        self._det.append(
            (t, int(uav), int(emitter), bearing, rng,
             float(z[0]), float(z[1]), float(uav_pos[0]), float(uav_pos[1]), power_dbm)
        )

    def finish(self) -> Recording:
        """Stack everything into columns."""
        u = np.concatenate(self._uav) if self._uav else np.zeros((0, 9))
        if self.zone_test is not None:
            u[:, 8] = self.zone_test(u[:, 2:4])
        if self.emitter_truth is not None:
            times = np.array(self._times, dtype=float)
            n_e = len(self.emitter_ids)
            rows = np.empty((len(times), n_e, 4))
            rows[:, :, 0] = times[:, None]
            rows[:, :, 1] = self.emitter_ids
            if len(times) and n_e:
                rows[:, :, 2:4] = self.emitter_truth(times)
            e = rows.reshape(-1, 4)
        else:
            e = np.concatenate(self._emi) if self._emi else np.zeros((0, 4))
        k = np.array(self._trk, dtype=float).reshape(-1, 10)
        d = np.array(self._det, dtype=float).reshape(-1, 10)
        detections = {
            "t": d[:, 0], "uav": d[:, 1].astype(np.int64), "emitter": d[:, 2].astype(np.int64),
            "bearing": d[:, 3], "range": d[:, 4], "zx": d[:, 5], "zy": d[:, 6],
            "uav_x": d[:, 7], "uav_y": d[:, 8],
        }
        if np.isfinite(d[:, 9]).any():
            detections["power_dbm"] = d[:, 9]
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
        return Recording(
            uavs={
                "t": u[:, 0], "uav": u[:, 1].astype(np.int64), "x": u[:, 2], "y": u[:, 3],
                "vx": u[:, 4], "vy": u[:, 5], "heading": u[:, 6],
                "assigned_emitter": u[:, 7].astype(np.int64), "in_zone": u[:, 8].astype(bool),
            },
            emitters={"t": e[:, 0], "emitter": e[:, 1].astype(np.int64), "x": e[:, 2],
                      "y": e[:, 3]},
            tracks=tracks,
            detections=detections,
        )
