"""The bearing-only sensor as a sensor kind (``sensor.model = "bearing-only"``): the
bearing EKF (``tracker.model = "bearing-ekf"``) and the rank-one-information bound.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from hmpc.core.arrays import FloatArray
from hmpc.sensors.es.kind import init_r_scale
from hmpc.sensors.es.model import BearingOnlySensor
from hmpc.sensors.registry import OnlineFix, QualityInputs, SensorKind, register
from hmpc.tracking.config import white_interval

if TYPE_CHECKING:
    from hmpc.bounds.pcrlb import TrackQuality
    from hmpc.config.scenario import Scenario
    from hmpc.core.components import MeasurementModel
    from hmpc.sensors.bearing.config import BearingEkfConfig
    from hmpc.sensors.bearing.filter import BearingEkfTracker


def build(scn: Scenario) -> BearingOnlySensor:
    """The ``[sensor]`` table's bearing-only sensor, in SI units."""
    return BearingOnlySensor(detection_range=scn.sensor.detection_range_m,
                             bearing_sigma=np.deg2rad(scn.sensor.bearing_sigma_deg))


def build_filter(scn: Scenario) -> BearingEkfTracker:
    """``tracker.model = "bearing-ekf"``: a constant-velocity EKF updated with bearings."""
    from hmpc.sensors.bearing.filter import BearingEkfTracker

    t = cast("BearingEkfConfig", scn.tracker)  # the pairing check saw to it
    return BearingEkfTracker(t.accel_sigma, t.init_velocity_sigma, t.track_timeout_s,
                             white_s=white_interval(t),
                             init_r_scale=init_r_scale(scn),
                             bearing_sigma=float(np.deg2rad(scn.sensor.bearing_sigma_deg)),
                             iterations=t.ekf_iterations)


def check(scn: Scenario) -> None:
    """A bearing-only sensor needs the bearing EKF: its detections have no range."""
    if scn.sensor.model == "bearing-only" and scn.tracker.model != "bearing-ekf":
        raise ValueError(
            f"tracker.model: {scn.tracker.model!r} needs a position fix with range; with "
            "sensor.model = 'bearing-only' use tracker.model = 'bearing-ekf'")


def quality(q: QualityInputs) -> TrackQuality:
    """The bound with the detections after the first entering as (rank-one) information:
    a bearing's R is infinite along the line of sight.
    """
    from hmpc.bounds.pcrlb import track_quality

    sensor = q.sensor
    return track_quality(q.tracks, q.detections, q.truth_at, sensor.covariance, q.emitter_id,
                         q=q.q, velocity_sigma=q.scenario.tracker.init_velocity_sigma,
                         information=sensor.information,
                         kernels=q.scenario.numerics.parts.kernels)


def bearing_fix(sensor: MeasurementModel, t: float, uav_pos: FloatArray, bearing: float,
                range: float | None, fields: Mapping[str, Any],
                track_range: Callable[[], float | None]) -> OnlineFix:
    """What the simulated sensor reports: the bearing and its range-prior fix, no range (a
    range given is ignored: this sensor has none).
    """
    assert isinstance(sensor, BearingOnlySensor)
    z, r = sensor.fix(uav_pos, bearing)
    return OnlineFix(z=z, R=r, range=float("nan"))


BEARING_ONLY = register(SensorKind(
    name="bearing-only", build=build, filters={"bearing-ekf": build_filter}, check=check,
    quality=quality, online=bearing_fix))
