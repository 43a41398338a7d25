"""The TDOA sensor's ``[sensor]`` class and its iterated EKF's ``[tracker]`` class."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from hmpc.core.schema import TimingSigma
from hmpc.sensors.config import SENSOR_MODEL_DOC, SensorConfig
from hmpc.tracking.config import TRACKER_MODEL_DOC, EkfConfig

#: Default ``sensor.tdoa_sigma_s``, s: 30 ns (hmpc.sensors.tdoa.model).
TDOA_SIGMA_DEFAULT_S = 3e-8


class TdoaConfig(SensorConfig):
    """``sensor.model = "tdoa"`` (hmpc.sensors.tdoa)."""

    _drop_none = ("tdoa_sigma_s",)

    model: Literal["tdoa"] = Field(description=SENSOR_MODEL_DOC)

    tdoa_sigma_s: Annotated[TimingSigma, Field(le=1e-3)] | None = Field(
        None,
        description=(
            "tdoa: 1-sigma error of one time difference of arrival between two UAVs, s "
            "(default, null: 3e-8 = 30 ns, 9 m of range difference; GPS time transfer "
            "10-20 ns plus a 1 MHz burst's arrival time at 20 dB SNR, ~11 ns per receiver; "
            "hmpc.sensors.tdoa.model)"
        ),
    )


    @property
    def tdoa_sigma(self) -> float:
        """``tdoa_sigma_s`` with its default resolved, s."""
        return TDOA_SIGMA_DEFAULT_S if self.tdoa_sigma_s is None else self.tdoa_sigma_s


class TdoaEkfConfig(EkfConfig):
    """``tracker.model = "tdoa-ekf"`` (hmpc.sensors.tdoa.filter)."""

    model: Literal["tdoa-ekf"] = Field(description=TRACKER_MODEL_DOC)
