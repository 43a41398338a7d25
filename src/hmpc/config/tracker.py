"""The ``[tracker]`` table: one configuration class per filter, chosen by ``model``.

The filters of any fix (Kalman, IMM) have theirs in :mod:`hmpc.tracking.config`, each sensor
kind's own filter beside the kind (``hmpc.sensors.<kind>.config``); a plug-in kind's filter
is :class:`PluginTrackerConfig`.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BeforeValidator, Discriminator, Field, Tag, field_validator

from hmpc.core.schema import ModelChoice, one_of, plugin_choices
from hmpc.sensors.bearing.config import BearingEkfConfig
from hmpc.sensors.power.config import PowerEkfConfig
from hmpc.sensors.registry import BUILTIN_TRACKERS, tracker_models
from hmpc.sensors.scan.config import ScanEkfConfig
from hmpc.sensors.tdoa.config import TdoaEkfConfig
from hmpc.tracking.config import EkfConfig, ImmConfig, ImmModel, KalmanConfig, TrackerConfig

__all__ = ["BUILTIN_CONFIGS", "CHOICE", "ImmModel", "PluginTrackerConfig", "Tracker"]


class PluginTrackerConfig(EkfConfig):
    """The filter of a plug-in sensor kind (hmpc.sensors.registry): its ``tracker.model``
    is one the kind registered; it reads the shared fields (its own parameters belong in
    ``sensor.options``).
    """

    model: str = Field(
        description="a filter a plug-in sensor kind registered",
        json_schema_extra=lambda s: plugin_choices(s, BUILTIN_TRACKERS, tracker_models()))

    @field_validator("model")
    @classmethod
    def _registered(cls, v: str) -> str:
        return one_of(v, tracker_models())


#: ``tracker.model`` -> its configuration class, for the built-in filters.
BUILTIN_CONFIGS: dict[str, type[TrackerConfig]] = {
    "kalman": KalmanConfig, "imm": ImmConfig, "bearing-ekf": BearingEkfConfig,
    "power-ekf": PowerEkfConfig, "scan-ekf": ScanEkfConfig, "tdoa-ekf": TdoaEkfConfig,
}


CHOICE = ModelChoice(BUILTIN_CONFIGS, PluginTrackerConfig, default="kalman")


#: The ``[tracker]`` table: one configuration class per filter, chosen by ``model``.
Tracker = Annotated[
    Annotated[KalmanConfig, Tag("kalman")] | Annotated[ImmConfig, Tag("imm")]
    | Annotated[BearingEkfConfig, Tag("bearing-ekf")]
    | Annotated[PowerEkfConfig, Tag("power-ekf")]
    | Annotated[ScanEkfConfig, Tag("scan-ekf")]
    | Annotated[TdoaEkfConfig, Tag("tdoa-ekf")]
    | Annotated[PluginTrackerConfig, Tag("plugin")],
    Discriminator(CHOICE.tag), BeforeValidator(CHOICE.migrate),
]
