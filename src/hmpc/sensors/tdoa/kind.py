"""TDOA as a sensor kind (``sensor.model = "tdoa"``): the iterated EKF over emissions
(``tracker.model = "tdoa-ekf"``) and the per-emission bound.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, cast

import numpy as np

from hmpc.sensors.es.kind import range_fix
from hmpc.sensors.registry import QualityInputs, SensorKind, register, require_together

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


TDOA = register(SensorKind(
    name="tdoa", build=build, filters={"tdoa-ekf": build_filter}, check=check,
    quality=quality, online=range_fix))
