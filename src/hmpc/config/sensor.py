"""The ``[sensor]`` table: one configuration class per sensor kind, chosen by ``model``.

Each built-in kind's class lives beside the kind (``hmpc.sensors.<kind>.config``); a plug-in
kind's table is :class:`PluginSensorConfig`, its ``options`` validated by the kind's own
model (:attr:`hmpc.sensors.registry.SensorKind.options`).
"""

from __future__ import annotations

from typing import Annotated

from pydantic import (
    BeforeValidator,
    Discriminator,
    Field,
    Tag,
    ValidationError,
    field_validator,
    model_validator,
)

from hmpc.core.schema import ModelChoice, format_validation_error, one_of, plugin_choices
from hmpc.sensors.bearing.config import BearingOnlyConfig
from hmpc.sensors.config import SensorConfig
from hmpc.sensors.es.config import EsConfig
from hmpc.sensors.power.config import ReceivedPowerConfig
from hmpc.sensors.registry import BUILTIN, kind, sensor_models
from hmpc.sensors.scan.config import ScanBasedConfig
from hmpc.sensors.tdoa.config import TdoaConfig

__all__ = ["BUILTIN_CONFIGS", "CHOICE", "PluginSensorConfig", "Sensor"]


class PluginSensorConfig(SensorConfig):
    """A plug-in sensor kind (hmpc.sensors.registry): its ``model`` is the name it
    registered, ``options`` its own parameters (validated by its ``options`` model).
    """

    _drop_none = ("options",)

    model: str = Field(
        description="a sensor kind registered by a plug-in",
        json_schema_extra=lambda s: plugin_choices(s, BUILTIN, sensor_models()))

    options: dict[str, float | int | bool | str] | None = Field(
        None,
        description=(
            "parameters of a plug-in sensor kind (one registered with "
            "hmpc.sensors.registry.register; its check validates them); the built-in kinds "
            "take none"
        ),
    )

    @field_validator("model")
    @classmethod
    def _registered(cls, v: str) -> str:
        return one_of(v, sensor_models())

    @model_validator(mode="after")
    def _options(self) -> PluginSensorConfig:
        model = kind(self.model).options
        if model is None and self.options is not None:
            raise ValueError(f"options: sensor.model {self.model!r} takes no options")
        if model is not None:
            try:
                model.model_validate(self.options or {})
            except ValidationError as err:
                raise ValueError("; ".join(format_validation_error(err, "options")
                                           .splitlines())) from None
        return self


#: ``sensor.model`` -> its configuration class, for the built-in kinds.
BUILTIN_CONFIGS: dict[str, type[SensorConfig]] = {
    "es": EsConfig, "bearing-only": BearingOnlyConfig, "received-power": ReceivedPowerConfig,
    "scan-based": ScanBasedConfig, "tdoa": TdoaConfig,
}

CHOICE = ModelChoice(BUILTIN_CONFIGS, PluginSensorConfig, default="es")

#: The ``[sensor]`` table: one configuration class per sensor kind, chosen by ``model``.
Sensor = Annotated[
    Annotated[EsConfig, Tag("es")] | Annotated[BearingOnlyConfig, Tag("bearing-only")]
    | Annotated[ReceivedPowerConfig, Tag("received-power")]
    | Annotated[ScanBasedConfig, Tag("scan-based")] | Annotated[TdoaConfig, Tag("tdoa")]
    | Annotated[PluginSensorConfig, Tag("plugin")],
    Discriminator(CHOICE.tag), BeforeValidator(CHOICE.migrate),
]
