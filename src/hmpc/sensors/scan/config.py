"""The scan-based sensor's ``[sensor]`` class and its EKF's ``[tracker]`` class."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from hmpc.core.schema import ScanRate, TimingSigma
from hmpc.sensors.config import SENSOR_MODEL_DOC, SensorConfig
from hmpc.tracking.config import TRACKER_MODEL_DOC, EkfConfig


class ScanBasedConfig(SensorConfig):
    """``sensor.model = "scan-based"`` (hmpc.sensors.scan)."""

    model: Literal["scan-based"] = Field(description=SENSOR_MODEL_DOC)

    scan_timing_sigma_s: TimingSigma = Field(
        0.01,
        description=(
            "scan-based: 1-sigma error of a reported beam-crossing time, s, on a time base "
            "common to the UAVs (0.01: a tenth of the ~0.1 s dwell of a 7 deg beam at 72 "
            "deg/s; 0.72 deg of beam angle at 72 deg/s)"
        ),
    )


class ScanEkfConfig(EkfConfig):
    """``tracker.model = "scan-ekf"`` (hmpc.sensors.scan.filter)."""

    model: Literal["scan-ekf"] = Field(description=TRACKER_MODEL_DOC)

    scan_rate_known: bool = Field(
        True,
        description=(
            "scan-ekf: true = each emitter's scan rate is known (emitters[].scan_rate_deg_s, "
            "as from an ELINT library; state [x, x', y, y', phi]); false = estimated, state "
            "[.., phi, omega] with the prior scan_rate_prior_deg_s"
        ),
    )
    scan_rate_prior_deg_s: ScanRate = Field(
        72.0,
        description="scan-ekf with scan_rate_known = false: prior mean of the scan rate, deg/s")
    scan_rate_prior_sigma_deg_s: float = Field(
        1.0, gt=0.0, le=30.0,
        description=(
            "scan-ekf with scan_rate_known = false: prior 1-sigma of the scan rate, deg/s "
            "(the phase prediction error over a 5 s scan must stay well below 180 deg)"
        ),
    )
    scan_phase_prior_sigma_deg: float = Field(
        180.0, gt=0.0, le=1000.0,
        description=(
            "scan-ekf: prior 1-sigma of a new track's beam phase about the angle the first "
            "bearing implies, deg (180: no prior knowledge; the first crossing time sets it)"
        ),
    )
    scan_fuse_bearings: bool = Field(
        True,
        description=(
            "scan-ekf: fuse the ES bearing of every detection; false = the bearing starts "
            "a track and later detections fuse the crossing times only"
        ),
    )
