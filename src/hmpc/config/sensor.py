"""The sensor every UAV carries: one configuration class per sensor kind (thesis 4.6.1: ES)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import (
    BeforeValidator,
    Discriminator,
    Field,
    Tag,
    ValidationError,
    field_validator,
    model_validator,
)

from hmpc.config.base import (
    ModelChoice,
    NonNegative,
    Positive,
    _DropNone,
    format_validation_error,
    one_of,
    plugin_choices,
)
from hmpc.sensors.registry import BUILTIN, kind, sensor_models

#: Default ``sensor.tdoa_sigma_s``, s: 30 ns (hmpc.sensors.tdoa.model).
TDOA_SIGMA_DEFAULT_S = 3e-8


_MODEL_DOC = (
            "es: bearing and a coarse range from received power (thesis 4.3); bearing-only: "
            "no range (hmpc.sensors.es.model.BearingOnlySensor, not in the thesis; needs "
            "tracker.model = 'bearing-ekf'); received-power: bearing and the received power "
            "in dBm, log-distance path loss with log-normal shadowing and an unknown "
            "emitters[].power_dbm (hmpc.sensors.power.model, not in the thesis; needs "
            "tracker.model = "
            "'power-ekf'); scan-based: bearing and the time the radar's scanning beam crosses "
            "the UAV (hmpc.sensors.scan.model, scan-based localization, the thesis's reference "
            "[12] / "
            "section 7.2 [23]; needs tracker.model = 'scan-ekf' and radar emitters); tdoa: "
            "bearing and the emission's time of arrival, so UAVs receiving the same comms "
            "burst measure its time difference of arrival (hmpc.sensors.tdoa.model, section 7.2; "
            "needs "
            "tracker.model = 'tdoa-ekf' and a comms emitter)"
)


class SensorConfig(_DropNone):
    """What every sensor kind shares (``[sensor]``; the kind is chosen by ``model``, one
    class per kind; thesis 4.6.1's ES sensor is ``es``).
    """

    model: str = Field("es", description=_MODEL_DOC)

    @model_validator(mode="before")
    @classmethod
    def _no_options(cls, data: Any) -> Any:
        if isinstance(data, dict) and "options" in data and data.get("model", "es") in BUILTIN:
            raise ValueError(f"options: the built-in sensor.model {data.get('model', 'es')!r} "
                             "takes no options (they are for a plug-in kind's own parameters)")
        return data

    detection_range_m: Positive = Field(40000.0, description="detection range, m (thesis: 40 km)")
    bearing_sigma_deg: Positive = Field(5.0, description="bearing error 1-sigma, deg (thesis: 5)")
    range_sigma_frac: Positive = Field(
        0.2,
        description=(
            "1-sigma range error from received power, as a fraction of range (thesis: 'coarse', "
            "'much better accuracy in angle than in range', no value; 0.2 is 2.3 times the "
            "5 deg cross-range error, about a 1.7 dB power uncertainty since range ~ power^-1/2)"
        ),
    )
    p_detection: float = Field(
        1.0, gt=0.0, le=1.0,
        description=(
            "probability that an in-range detection opportunity (a beam crossing, a burst) "
            "is detected, independently each time (hmpc.world.clutter, not in the thesis; 1: "
            "every one, the thesis's)"
        ),
    )
    false_alarm_rate_hz: NonNegative = Field(
        0.0,
        description=(
            "false alarms per second per UAV, a Poisson process, each from a false source "
            "uniform over the area of the UAV's detection disc, measured like an emitter "
            "(hmpc.world.clutter, not in the thesis); > 0 needs tracker.association = 'gnn'"
        ),
    )


class EsConfig(SensorConfig):
    """``sensor.model = "es"``: bearing and a coarse range (thesis 4.3; hmpc.sensors.es)."""

    model: Literal["es"] = Field("es", description=_MODEL_DOC)


class BearingOnlyConfig(SensorConfig):
    """``sensor.model = "bearing-only"`` (hmpc.sensors.bearing)."""

    model: Literal["bearing-only"] = Field(description=_MODEL_DOC)


class ReceivedPowerConfig(SensorConfig):
    """``sensor.model = "received-power"`` (hmpc.sensors.power)."""

    model: Literal["received-power"] = Field(description=_MODEL_DOC)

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


class ScanBasedConfig(SensorConfig):
    """``sensor.model = "scan-based"`` (hmpc.sensors.scan)."""

    model: Literal["scan-based"] = Field(description=_MODEL_DOC)

    scan_timing_sigma_s: float = Field(
        0.01, gt=0.0, le=1.0,
        description=(
            "scan-based: 1-sigma error of a reported beam-crossing time, s, on a time base "
            "common to the UAVs (0.01: a tenth of the ~0.1 s dwell of a 7 deg beam at 72 "
            "deg/s; 0.72 deg of beam angle at 72 deg/s)"
        ),
    )


class TdoaConfig(SensorConfig):
    """``sensor.model = "tdoa"`` (hmpc.sensors.tdoa)."""

    _drop_none = ("tdoa_sigma_s",)

    model: Literal["tdoa"] = Field(description=_MODEL_DOC)

    tdoa_sigma_s: float | None = Field(
        None, gt=0.0, le=1e-3,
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
