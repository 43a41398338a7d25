"""The received-power sensor's ``[sensor]`` class and its EKF's ``[tracker]`` class."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from hmpc.core.schema import Power
from hmpc.sensors.config import SENSOR_MODEL_DOC, SensorConfig
from hmpc.tracking.config import TRACKER_MODEL_DOC, EkfConfig


class ReceivedPowerConfig(SensorConfig):
    """``sensor.model = "received-power"`` (hmpc.sensors.power)."""

    model: Literal["received-power"] = Field(description=SENSOR_MODEL_DOC)

    path_loss_exponent: float = Field(
        2.0, gt=0.0, le=10.0,
        description=(
            "received-power: path-loss exponent n of P = P_t - 10 n log10(r / 1 m) + s "
            "(2: free space, the line-of-sight air-to-ground link; 2-4 in Rappaport's table)"
        ),
    )
    shadowing_db: float = Field(
        4.0, gt=0.0, le=30.0,
        description=(
            "received-power: 1-sigma log-normal shadowing s, dB, independent per detection "
            "(4: the upper end of measured air-to-ground line-of-sight channels, 2-4 dB, and "
            "the lower end of Rappaport's terrestrial 4-12 dB)"
        ),
    )


class PowerEkfConfig(EkfConfig):
    """``tracker.model = "power-ekf"`` (hmpc.sensors.power.filter)."""

    model: Literal["power-ekf"] = Field(description=TRACKER_MODEL_DOC)

    power_prior_dbm: Power = Field(
        80.0,
        description=(
            "power-ekf: prior mean of an emitter's P_t (emitters[].power_dbm), dBm: the "
            "middle of 60-100 dBm, i.e. EIRPs of 100-140 dBm (10 kW at 30 dBi to 1 MW at "
            "50 dBi) less the 42 dB 1 m loss at 3 GHz"
        ),
    )
    power_prior_sigma_db: float = Field(
        12.0, gt=0.0, le=100.0,
        description=(
            "power-ekf: prior 1-sigma of P_t, dB (12: about the sd of a uniform 60-100 dBm, "
            "40 / sqrt 12 = 11.5)"
        ),
    )
