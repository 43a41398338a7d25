"""The bearing-only sensor's ``[sensor]`` class and its EKF's ``[tracker]`` class."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from hmpc.sensors.config import SENSOR_MODEL_DOC, SensorConfig
from hmpc.tracking.config import TRACKER_MODEL_DOC, EkfConfig


class BearingOnlyConfig(SensorConfig):
    """``sensor.model = "bearing-only"`` (hmpc.sensors.bearing)."""

    model: Literal["bearing-only"] = Field(description=SENSOR_MODEL_DOC)


class BearingEkfConfig(EkfConfig):
    """``tracker.model = "bearing-ekf"`` (hmpc.sensors.bearing.filter)."""

    model: Literal["bearing-ekf"] = Field(description=TRACKER_MODEL_DOC)
