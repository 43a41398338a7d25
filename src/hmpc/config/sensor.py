"""The ES sensor carried by every UAV: its measurement model and errors (thesis 4.6.1)."""

from __future__ import annotations

from typing import Any

from pydantic import Field, ValidationError, field_validator, model_validator

from hmpc.config.base import (
    NonNegative,
    Positive,
    _DropNone,
    format_validation_error,
    one_of,
)
from hmpc.sensors.registry import BUILTIN, kind, sensor_models

#: Default ``sensor.tdoa_sigma_s``, s: 30 ns (hmpc.sensors.tdoa.model).
TDOA_SIGMA_DEFAULT_S = 3e-8


def _sensor_models_enum(schema: dict[str, Any]) -> None:
    """The JSON Schema's choices: every registered kind's (built-ins and plug-ins)."""
    schema["enum"] = list(sensor_models())


class Sensor(_DropNone):
    """The ES sensor carried by every UAV (thesis 4.6.1)."""

    _drop_none = ("tdoa_sigma_s", "options")

    model: str = Field(
        "es",
        # the built-in kinds; a registered plug-in kind (hmpc.sensors.registry) adds its own
        json_schema_extra=_sensor_models_enum,
        description=(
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
        ),
    )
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
    scan_timing_sigma_s: float = Field(
        0.01, gt=0.0, le=1.0,
        description=(
            "scan-based: 1-sigma error of a reported beam-crossing time, s, on a time base "
            "common to the UAVs (0.01: a tenth of the ~0.1 s dwell of a 7 deg beam at 72 "
            "deg/s; 0.72 deg of beam angle at 72 deg/s)"
        ),
    )
    tdoa_sigma_s: float | None = Field(
        None, gt=0.0, le=1e-3,
        description=(
            "tdoa: 1-sigma error of one time difference of arrival between two UAVs, s "
            "(default, null: 3e-8 = 30 ns, 9 m of range difference; GPS time transfer "
            "10-20 ns plus a 1 MHz burst's arrival time at 20 dB SNR, ~11 ns per receiver; "
            "hmpc.sensors.tdoa.model)"
        ),
    )

    options: dict[str, float | int | bool | str] | None = Field(
        None,
        description=(
            "parameters of a plug-in sensor kind (one registered with "
            "hmpc.sensors.registry.register; its check validates them); the built-in kinds "
            "take none"
        ),
    )

    @property
    def tdoa_sigma(self) -> float:
        """``tdoa_sigma_s`` with its default resolved, s."""
        return TDOA_SIGMA_DEFAULT_S if self.tdoa_sigma_s is None else self.tdoa_sigma_s

    @field_validator("model")
    @classmethod
    def _registered(cls, v: str) -> str:
        # the built-ins without importing them; a plug-in kind through the registry
        return v if v in BUILTIN else one_of(v, sensor_models())

    @model_validator(mode="after")
    def _options_of_plugins(self) -> Sensor:
        if self.options is not None and self.model in BUILTIN:
            raise ValueError(f"options: the built-in sensor.model {self.model!r} takes no "
                             "options (they are for a plug-in kind's own parameters)")
        if self.model not in BUILTIN:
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
