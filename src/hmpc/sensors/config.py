"""What every sensor kind's ``[sensor]`` class shares (the kinds' own classes live in
sensors/<kind>/config.py; :mod:`hmpc.config.sensor` joins them into one union).
"""

from __future__ import annotations

from typing import Any

from pydantic import Field, model_validator

from hmpc.core.schema import BearingSigma, Length, NonNegative, RangeSigmaFrac, _DropNone
from hmpc.sensors.registry import BUILTIN

SENSOR_MODEL_DOC = (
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

    model: str = Field("es", description=SENSOR_MODEL_DOC)

    @model_validator(mode="before")
    @classmethod
    def _no_options(cls, data: Any) -> Any:
        if isinstance(data, dict) and "options" in data and data.get("model", "es") in BUILTIN:
            raise ValueError(f"options: the built-in sensor.model {data.get('model', 'es')!r} "
                             "takes no options (they are for a plug-in kind's own parameters)")
        return data

    detection_range_m: Length = Field(40000.0, description="detection range, m (thesis: 40 km)")
    bearing_sigma_deg: BearingSigma = Field(
        5.0, description="bearing error 1-sigma, deg (thesis: 5)")
    range_sigma_frac: RangeSigmaFrac = Field(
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
