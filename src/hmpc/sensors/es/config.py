"""``sensor.model = "es"``: the ES sensor's configuration (thesis 4.3)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from hmpc.sensors.config import SENSOR_MODEL_DOC, SensorConfig


class EsConfig(SensorConfig):
    """``sensor.model = "es"``: bearing and a coarse range (thesis 4.3; hmpc.sensors.es)."""

    model: Literal["es"] = Field("es", description=SENSOR_MODEL_DOC)
