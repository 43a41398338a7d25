"""TDOA as a sensor kind (``sensor.model = "tdoa"``): the iterated EKF over emissions
(``tracker.model = "tdoa-ekf"``) and the per-emission bound.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from hmpc.core.arrays import FloatArray
from hmpc.core.checks import require_finite
from hmpc.core.components import MeasurementModel
from hmpc.sensors.registry import (
    OnlineFix,
    QualityInputs,
    SensorKind,
    register,
    require_together,
)
from hmpc.tracking.config import white_interval

if TYPE_CHECKING:
    from hmpc.bounds.pcrlb import TrackQuality
    from hmpc.config.scenario import Scenario
    from hmpc.sensors.tdoa.config import TdoaConfig, TdoaEkfConfig
    from hmpc.sensors.tdoa.filter import TdoaEkfTracker
    from hmpc.sensors.tdoa.model import TdoaSensor


def _sensor(scn: Scenario) -> TdoaConfig:
    """The scenario's ``[sensor]`` table as this kind's class (the union chose it by
    ``sensor.model``; every use here is for this kind's scenarios).
    """
    return cast("TdoaConfig", scn.sensor)


def build(scn: Scenario) -> TdoaSensor:
    """The ``[sensor]`` table's TDOA sensor, in SI units."""
    from hmpc.sensors.tdoa.model import TdoaSensor

    return TdoaSensor(
        detection_range=_sensor(scn).detection_range_m,
        bearing_sigma=float(np.deg2rad(_sensor(scn).bearing_sigma_deg)),
        tdoa_sigma=_sensor(scn).tdoa_sigma)


def build_filter(scn: Scenario) -> TdoaEkfTracker:
    """``tracker.model = "tdoa-ekf"``: an iterated EKF of each emission's bearings and
    time differences of arrival.
    """
    from hmpc.sensors.tdoa.filter import TdoaEkfTracker

    t = cast("TdoaEkfConfig", scn.tracker)  # the pairing check saw to it
    return TdoaEkfTracker(t.accel_sigma, t.init_velocity_sigma, t.track_timeout_s,
                          white_s=white_interval(t),
                          bearing_sigma=float(np.deg2rad(_sensor(scn).bearing_sigma_deg)),
                          tdoa_sigma=_sensor(scn).tdoa_sigma, iterations=t.ekf_iterations)


def check(scn: Scenario) -> None:
    """The sensor and its filter go together, and some emitter must be omnidirectional."""
    require_together(scn, "tdoa", "tdoa-ekf", "the filter fuses the time differences of arrival")
    if scn.sensor.model == "tdoa" and not any(e.kind == "comms" for e in scn.emitters):
        raise ValueError(
            "emitters: sensor.model = 'tdoa' needs a comms emitter (kind = 'comms'): only "
            "an omnidirectional emission reaches two UAVs at once")


def quality(q: QualityInputs) -> TrackQuality:
    """One bound step per emission: the bearings plus the receivers' TDOAs."""
    from hmpc.sensors.tdoa.model import TdoaSensor, track_quality

    assert isinstance(q.sensor, TdoaSensor)
    return track_quality(q.tracks, q.detections, q.truth_at, q.sensor, q.emitter_id, q=q.q,
                         velocity_sigma=q.scenario.tracker.init_velocity_sigma)


def tdoa_fix(sensor: MeasurementModel, t: float, uav_pos: FloatArray, bearing: float,
             range: float | None, fields: Mapping[str, Any],
             track_range: Callable[[], float | None]) -> OnlineFix:
    """An online report of one emission: the bearing (rad) and the time of arrival
    (``arrival_time_s``, s on the receivers' common time base, required), as the simulation
    measures them (:meth:`hmpc.sensors.tdoa.model.TdoaSensor.measure`: the bearing's
    range-prior fix, no range; a range given is ignored).  The reports of one emission by
    several UAVs carry the same ``t``, the time the system tags that emission with: the
    filter fuses their arrival-time differences together (:mod:`hmpc.sensors.tdoa.filter`).
    """
    from hmpc.sensors.tdoa.model import TdoaSensor

    assert isinstance(sensor, TdoaSensor)
    toa = fields.get("arrival_time_s")
    if toa is None:
        raise ValueError("arrival_time_s is required with sensor.model = 'tdoa' (the "
                         "emission's time of arrival at the UAV, s)")
    require_finite(arrival_time_s=toa)
    if abs(float(toa) - t) > 1.0:
        raise ValueError(f"arrival_time_s must be within 1 s of t (an emission reaches a "
                         f"receiver within range in microseconds), got {toa} at t = {t}")
    z, r = sensor.bearings.fix(uav_pos, bearing)
    return OnlineFix(z=z, R=r, range=math.nan, payload={"arrival_time_s": float(toa)})


TDOA = register(SensorKind(
    name="tdoa", build=build, filters={"tdoa-ekf": build_filter}, check=check,
    quality=quality, online=tdoa_fix, fields=("arrival_time_s",)))
