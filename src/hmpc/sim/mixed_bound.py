"""The threat's PCRLB with every sensor of a mixed team (issue 33).

The ES detections of the threat and the platforms' looks at it (optical bearings, the
aircraft's radar fixes; ``looks.parquet`` rows whose ``emitter`` is the threat) in one
information recursion (:func:`hmpc.bounds.pcrlb.pcrlb` with ``det_info``), each at the true
geometry: the ES sensor's Fisher information (``scenario.pcrlb``: the exact one, with the
range-dependent R's term, or R^-1), :meth:`hmpc.sensors.optical.model.OpticalSensor.
information` and :meth:`hmpc.sensors.radar.model.ActiveRadar.information`.  The first row
is an ES fix (a look needs a track), whose inverse information starts the recursion.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hmpc.bounds.pcrlb import TrackQuality, pcrlb, track_quality_with
from hmpc.config.scenario import Scenario
from hmpc.core.arrays import FloatArray
from hmpc.core.linalg import inv

__all__ = ["threat_quality"]


def threat_quality(scn: Scenario, sensor: Any, tracks: dict[str, np.ndarray],
                   detections: dict[str, np.ndarray], looks: dict[str, np.ndarray],
                   truth_at: Any, q: float, kernels: str) -> TrackQuality:
    """The threat's bound and NEES (module docstring).

    ``sensor`` the ES team's measurement model; ``truth_at(t)`` (N, 2) the threat's true
    positions (m) at times (N,) (s); ``q`` (m^2/s^3) the truth's acceleration density;
    ``kernels`` :func:`hmpc.bounds.pcrlb.pcrlb`'s.
    """
    mx = scn.mixed
    assert mx is not None
    models = {m.id: (g.optical.model() if g.kind == "optical" else g.radar.model())
              for g in mx.groups() if g.kind != "jammer" for m in g.members}
    sel = detections["emitter"] == mx.threat_emitter
    n_es = int(sel.sum())
    mine = (np.asarray(looks.get("emitter", np.zeros(0, np.int64))) == mx.threat_emitter)
    t = np.concatenate([detections["t"][sel], np.asarray(looks.get("t", np.zeros(0)))[mine]])
    ux = np.concatenate([detections["uav_x"][sel],
                         np.asarray(looks.get("sensor_x", np.zeros(0)))[mine]])
    uy = np.concatenate([detections["uav_y"][sel],
                         np.asarray(looks.get("sensor_y", np.zeros(0)))[mine]])
    who = np.concatenate([np.full(n_es, -1),
                          np.asarray(looks.get("platform", np.zeros(0, np.int64)))[mine]])
    order = np.argsort(t, kind="stable")
    merged = {"t": t[order], "uav_x": ux[order], "uav_y": uy[order],
              "emitter": np.full(len(t), mx.threat_emitter)}
    who = who[order]
    fisher = getattr(sensor, "fisher_information", None)

    def info_of(delta: FloatArray) -> FloatArray:
        out = np.empty((len(delta), 2, 2))
        es = who < 0
        if es.any():
            d = delta[es]
            out[es] = (fisher(d) if fisher is not None and scn.pcrlb == "exact"
                       else np.stack([inv(r) for r in sensor.covariance(d)]))
        for pid in np.unique(who[~es]):
            rows = who == pid
            out[rows] = models[int(pid)].information(delta[rows])
        return out

    def bound_at(det_t: FloatArray, delta: FloatArray, sample_t: FloatArray) -> FloatArray:
        v0 = scn.tracker.init_velocity_sigma
        if not len(det_t):
            return np.asarray(pcrlb(det_t, np.zeros((0, 2, 2)), sample_t, q, v0,
                                    kernels=kernels))
        info = info_of(delta)
        cov = np.zeros((len(det_t), 2, 2))
        cov[0] = inv(info[0])  # the first is an ES fix (a look needs a track)
        return np.asarray(pcrlb(det_t, cov, sample_t, q, v0, det_info=info, kernels=kernels))

    return track_quality_with(tracks, merged, truth_at, mx.threat_emitter, bound_at)
