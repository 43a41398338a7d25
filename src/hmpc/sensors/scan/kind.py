"""Scan-based localization as a sensor kind (``sensor.model = "scan-based"``): the EKF on
the beam phase (``tracker.model = "scan-ekf"``) and the augmented bound.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from hmpc.core.arrays import FloatArray
from hmpc.sensors.registry import OnlineFix, QualityInputs, SensorKind, register, require_together
from hmpc.tracking.config import white_interval

if TYPE_CHECKING:
    from hmpc.bounds.pcrlb import TrackQuality
    from hmpc.config.scenario import Scenario
    from hmpc.core.components import MeasurementModel
    from hmpc.sensors.scan.config import ScanBasedConfig, ScanEkfConfig
    from hmpc.sensors.scan.filter import ScanEkfTracker
    from hmpc.sensors.scan.model import ScanSensor


def _sensor(scn: Scenario) -> ScanBasedConfig:
    """The scenario's ``[sensor]`` table as this kind's class (the union chose it by
    ``sensor.model``; every use here is for this kind's scenarios).
    """
    return cast("ScanBasedConfig", scn.sensor)


def nominal_scan_rate_deg_s(scn: Scenario) -> float:
    """The scan rate C_E assumes, deg/s: the emitters' mean rate when the tracker knows
    them (``tracker.scan_rate_known``), else the tracker's prior mean.
    """
    t = cast("ScanEkfConfig", scn.tracker)  # the pairing check saw to it
    if t.scan_rate_known:
        return float(np.mean([e.scan_rate_deg_s for e in scn.emitters]))
    return t.scan_rate_prior_deg_s


def build(scn: Scenario) -> ScanSensor:
    """The ``[sensor]`` table's scan-based sensor, in SI units."""
    from hmpc.sensors.scan.model import ScanSensor

    return ScanSensor(
        detection_range=_sensor(scn).detection_range_m,
        bearing_sigma=float(np.deg2rad(_sensor(scn).bearing_sigma_deg)),
        timing_sigma=_sensor(scn).scan_timing_sigma_s,
        scan_rate=float(np.deg2rad(nominal_scan_rate_deg_s(scn))))


def build_filter(scn: Scenario) -> ScanEkfTracker:
    """``tracker.model = "scan-ekf"``: an EKF on ``[x, x', y, y', phi]`` (or with omega)."""
    from hmpc.sensors.scan.filter import ScanEkfTracker

    t = cast("ScanEkfConfig", scn.tracker)  # the pairing check saw to it
    rates = tuple((e.id, float(np.deg2rad(e.scan_rate_deg_s))) for e in scn.emitters)
    return ScanEkfTracker(t.accel_sigma, t.init_velocity_sigma, t.track_timeout_s,
                          white_s=white_interval(t),
                          bearing_sigma=float(np.deg2rad(_sensor(scn).bearing_sigma_deg)),
                          timing_sigma=_sensor(scn).scan_timing_sigma_s,
                          scan_rates=rates if t.scan_rate_known else (),
                          rate_prior=float(np.deg2rad(t.scan_rate_prior_deg_s)),
                          rate_prior_sigma=float(np.deg2rad(t.scan_rate_prior_sigma_deg_s)),
                          phase_prior_sigma=float(np.deg2rad(t.scan_phase_prior_sigma_deg)),
                          fuse_bearings=t.scan_fuse_bearings,
                          iterations=t.ekf_iterations)


def check(scn: Scenario) -> None:
    """The sensor and its filter go together, and every emitter must scan."""
    require_together(scn, "scan-based", "scan-ekf", "the filter estimates the unknown beam phase")
    if scn.sensor.model == "scan-based":
        for k, e in enumerate(scn.emitters):
            if e.kind != "radar":
                raise ValueError(
                    f"emitters[{k}].kind: {e.kind!r} has no scanning beam; "
                    "sensor.model = 'scan-based' needs radar emitters")


def quality(q: QualityInputs) -> TrackQuality:
    """The beam phase (and rate) are nuisance parameters: the augmented bound."""
    from hmpc.sensors.scan.model import ScanPrior, ScanSensor, track_quality

    assert isinstance(q.sensor, ScanSensor)
    tr = cast("ScanEkfConfig", q.scenario.tracker)  # the pairing check saw to it
    prior = ScanPrior(
        phase_sigma=float(np.deg2rad(tr.scan_phase_prior_sigma_deg)),
        rate_sigma=None if tr.scan_rate_known else float(
            np.deg2rad(tr.scan_rate_prior_sigma_deg_s)),
        fuse_bearings=tr.scan_fuse_bearings)
    e = q.scenario.emitters[q.emitter]
    return track_quality(q.all_tracks, q.all_detections, q.truth_at, q.sensor, q.emitter_id,
                         q=q.q, velocity_sigma=tr.init_velocity_sigma,
                         omega=float(np.deg2rad(e.scan_rate_deg_s)), prior=prior)


def crossing_fix(sensor: MeasurementModel, t: float, uav_pos: FloatArray, bearing: float,
                 range: float | None, fields: Mapping[str, Any],
                 track_range: Callable[[], float | None]) -> OnlineFix:
    """An online bearing whose time ``t`` is the reported beam-crossing time; a range given
    is ignored (the simulated sensor reports none).
    """
    from hmpc.sensors.scan.model import ScanSensor

    assert isinstance(sensor, ScanSensor)
    z, r = sensor.bearings.fix(uav_pos, bearing)
    return OnlineFix(z=z, R=r, range=float("nan"), payload={"crossing_time": t})


SCAN_BASED = register(SensorKind(
    name="scan-based", build=build, filters={"scan-ekf": build_filter}, check=check,
    quality=quality, online=crossing_fix))
