"""The received-power sensor as a sensor kind (``sensor.model = "received-power"``): the
augmented-state EKF (``tracker.model = "power-ekf"``) and the augmented bound.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from hmpc.core.arrays import FloatArray
from hmpc.core.checks import require_finite
from hmpc.sensors.registry import OnlineFix, QualityInputs, SensorKind, register, require_together
from hmpc.tracking.config import white_interval

if TYPE_CHECKING:
    from hmpc.bounds.pcrlb import TrackQuality
    from hmpc.config.scenario import Scenario
    from hmpc.core.components import MeasurementModel
    from hmpc.sensors.power.config import PowerEkfConfig, ReceivedPowerConfig
    from hmpc.sensors.power.filter import PowerEkfTracker
    from hmpc.sensors.power.model import ReceivedPowerSensor


def _sensor(scn: Scenario) -> ReceivedPowerConfig:
    """The scenario's ``[sensor]`` table as this kind's class (the union chose it by
    ``sensor.model``; every use here is for this kind's scenarios).
    """
    return cast("ReceivedPowerConfig", scn.sensor)


def build(scn: Scenario) -> ReceivedPowerSensor:
    """The ``[sensor]`` table's received-power sensor, in SI units; it also carries the
    emitters' true powers, to simulate with.
    """
    from hmpc.sensors.power.model import ReceivedPowerSensor

    return ReceivedPowerSensor(
        detection_range=_sensor(scn).detection_range_m,
        bearing_sigma=float(np.deg2rad(_sensor(scn).bearing_sigma_deg)),
        path_loss_exponent=_sensor(scn).path_loss_exponent,
        shadowing_db=_sensor(scn).shadowing_db,
        powers=tuple((e.id, e.power_dbm) for e in scn.emitters))


def build_filter(scn: Scenario) -> PowerEkfTracker:
    """``tracker.model = "power-ekf"``: an EKF on ``[x, x', y, y', P_t]``."""
    from hmpc.sensors.power.filter import PowerEkfTracker

    t = cast("PowerEkfConfig", scn.tracker)  # the pairing check saw to it
    return PowerEkfTracker(t.accel_sigma, t.init_velocity_sigma, t.track_timeout_s,
                           white_s=white_interval(t),
                           bearing_sigma=float(np.deg2rad(_sensor(scn).bearing_sigma_deg)),
                           shadowing_db=_sensor(scn).shadowing_db,
                           path_loss_exponent=_sensor(scn).path_loss_exponent,
                           power_prior_dbm=t.power_prior_dbm,
                           power_prior_sigma=t.power_prior_sigma_db,
                           iterations=t.ekf_iterations)


def check(scn: Scenario) -> None:
    """The sensor and its filter go together: the filter estimates the unknown power."""
    require_together(scn, "received-power", "power-ekf", "the filter estimates the unknown power")


def quality(q: QualityInputs) -> TrackQuality:
    """``P_t`` is a nuisance parameter: the position block of the augmented bound."""
    from hmpc.sensors.power.model import ReceivedPowerSensor, track_quality

    assert isinstance(q.sensor, ReceivedPowerSensor)
    tr = cast("PowerEkfConfig", q.scenario.tracker)  # the pairing check saw to it
    return track_quality(q.tracks, q.detections, q.truth_at, q.sensor, q.emitter_id, q=q.q,
                         velocity_sigma=q.scenario.tracker.init_velocity_sigma,
                         power_sigma=tr.power_prior_sigma_db)


def power_fix(sensor: MeasurementModel, t: float, uav_pos: FloatArray, bearing: float,
              range: float | None, fields: Mapping[str, Any],
              track_range: Callable[[], float | None]) -> OnlineFix:
    """An online bearing with its received power (``power_dbm``, dBm, required); a range
    given is ignored (the simulated sensor reports none).
    """
    from hmpc.sensors.power.model import ReceivedPowerSensor

    assert isinstance(sensor, ReceivedPowerSensor)
    power = fields.get("power_dbm")
    if power is None:
        raise ValueError("power_dbm is required with sensor.model = 'received-power'")
    require_finite(power_dbm=power)
    z, r = sensor.bearings.fix(uav_pos, bearing)
    return OnlineFix(z=z, R=r, range=float("nan"), payload={"power_dbm": float(power)})


RECEIVED_POWER = register(SensorKind(
    name="received-power", build=build, filters={"power-ekf": build_filter}, check=check,
    quality=quality, online=power_fix, fields=("power_dbm",)))
