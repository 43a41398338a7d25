"""The centralized tracker: its filter, the IMM modes, track management and association."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BeforeValidator, Discriminator, Field, Tag, field_validator, model_validator

from hmpc.config.base import ModelChoice, NonNegative, Positive, _DropNone, one_of, plugin_choices
from hmpc.sensors.registry import BUILTIN_TRACKERS, tracker_models


class ImmModel(_DropNone):
    """One mode of the IMM tracker (``tracker.imm_models``, hmpc.tracking.imm; not in the
    thesis).
    """

    _drop_none = ("exit_to",)

    kind: Literal["cv", "stop", "turn"] = Field(
        description=(
            "cv: constant velocity; stop: position held, velocity reset to zero at each "
            "prediction; turn: constant-speed turn at the known rate_deg_s"))
    accel_sigma: NonNegative = Field(
        description="acceleration noise of the mode's process noise, m/s^2")
    rate_deg_s: float = Field(
        0.0, description="turn: turn rate, deg/s (positive: counter-clockwise; 0 otherwise)")
    sojourn_s: Positive | None = Field(
        None, description="mean time in this mode, s (none: tracker.imm_sojourn_s)")
    exit_to: list[int] | None = Field(
        None, min_length=1,
        description=(
            "the modes (0-based indices into imm_models) this mode moves to when it leaves, "
            "each equally likely (none: every other mode; hmpc.tracking.imm, e.g. a manoeuvre mode "
            "that returns to the quiet modes)"))

    @model_validator(mode="after")
    def _rate(self) -> ImmModel:
        if self.kind == "turn" and self.rate_deg_s == 0:
            raise ValueError("a turn mode needs a non-zero rate_deg_s")
        if self.kind != "turn" and self.rate_deg_s != 0:
            raise ValueError(f"rate_deg_s is for turn modes only (kind {self.kind!r})")
        return self


_MODEL_DOC = (
            "kalman: one constant-velocity Kalman filter per emitter with accel_sigma (thesis "
            "4.3); imm: interacting multiple model of constant-velocity filters with "
            "imm_sigmas (hmpc.tracking.imm, not in the thesis); bearing-ekf: a constant-velocity "
            "extended Kalman filter updated with bearings only (hmpc.sensors.bearing.filter, not "
            "in the "
            "thesis; for sensor.model = 'bearing-only', or an ES sensor's range ignored); "
            "power-ekf: an EKF on [x, x', y, y', P_t] updated with bearing and received power "
            "(hmpc.sensors.power.filter, not in the thesis; for sensor.model = 'received-power'); "
            "scan-ekf: an EKF on [x, x', y, y', phi] (or [.., phi, omega]) updated with "
            "bearing and beam-crossing time (hmpc.sensors.scan.filter; for sensor.model = "
            "'scan-based'); "
            "tdoa-ekf: an iterated EKF updated with each emission's bearings and time "
            "differences of arrival (hmpc.sensors.tdoa.filter; for sensor.model = 'tdoa')"
)


class TrackerConfig(_DropNone):
    """What every tracker shares: the filter's motion model and track management
    (``[tracker]``; the filter itself is chosen by ``model``, one class per filter).
    """

    model: str = Field("kalman", description=_MODEL_DOC)

    accel_sigma: Positive = Field(1.0, description="filter acceleration noise, m/s^2 (thesis: 1)")
    init_velocity_sigma: Positive = Field(
        10.0, description="initial velocity 1-sigma of a new track, m/s (thesis: not given)"
    )
    track_timeout_s: Positive = Field(
        60.0,
        description=(
            "a track without updates for this long (emitter switched off or out of range) is "
            "inactive: not assigned, not in C_E; it resumes on its next detection"
        ),
    )
    init_range_sigmas: NonNegative = Field(
        0.0,
        description=(
            "a new track's fix covariance is R at the measured range divided by "
            "(1 - k sensor.range_sigma_frac), k this value: 0 = at the measured range (thesis; "
            "overconfident when the range came out short, mean NEES ~3-4 at the first fix), "
            "2 = at the two-sigma upper range (conservative in ~98 % of starts)"
        ),
    )
    association: Literal["perfect", "gnn"] = Field(
        "perfect",
        description=(
            "perfect: each detection's true emitter labels its track (thesis 4.3); gnn: "
            "unlabelled detections, global nearest neighbour over chi-square-gated "
            "Mahalanobis costs, M-of-N confirmation, deletion after track_timeout_s "
            "(hmpc.tracking.association, not in the thesis; the planner and controller see "
            "confirmed "
            "tracks only)"
        ),
    )
    gate_probability: float = Field(
        0.99, gt=0.0, lt=1.0,
        description="gnn: probability P_G of the chi-square (2 dof) gate")
    confirm_m: int = Field(3, ge=1, description="gnn: M of the M-of-N confirmation")
    confirm_n: int = Field(5, ge=1, description="gnn: N of the M-of-N confirmation")
    confirm_slot_s: Positive = Field(
        5.0,
        description=(
            "gnn: length of an M-of-N slot, s (one radar scan period: 5 s at 72 deg/s)"),
    )




class KalmanConfig(TrackerConfig):
    """``tracker.model = "kalman"``: one constant-velocity Kalman filter per emitter (thesis
    4.3; hmpc.tracking.tracker.KalmanTracker).
    """

    model: Literal["kalman"] = Field("kalman", description=_MODEL_DOC)


class ImmConfig(TrackerConfig):
    """``tracker.model = "imm"``: interacting multiple models (hmpc.tracking.imm)."""

    _drop_none = ("imm_models",)

    model: Literal["imm"] = Field(description=_MODEL_DOC)

    imm_sigmas: list[NonNegative] = Field(
        default_factory=lambda: [0.01, 0.1, 1.0],
        min_length=1,
        description=(
            "imm: acceleration noise of each constant-velocity model, m/s^2 (quiet, drifting, "
            "manoeuvring; the built-in emitters' truth is 0.01)"
        ),
    )
    imm_models: list[ImmModel] | None = Field(
        None, min_length=1,
        description=(
            "imm: the modes, each a table {kind = 'cv' | 'stop' | 'turn', accel_sigma, "
            "rate_deg_s (turn), sojourn_s (optional)}, all on the state [x, x', y, y'] "
            "(hmpc.tracking.imm); none: one cv mode per imm_sigmas"
        ),
    )
    imm_sojourn_s: Positive = Field(
        20000.0,
        description=(
            "imm: mean time an emitter stays in one mode, s (not in the thesis; 20000 s: "
            "re-filtering 40 thesis-4.6.1 runs gave RMSE/PCRLB 1.19 at 1800 s, 1.09 at "
            "7200 s, 1.065 at 20000 s, 1.055 at 1e5 s, benchmarks/refilter.py; a scenario of "
            "manoeuvring emitters wants it short, e.g. manoeuvring-emitters' 300 s)"
        ),
    )

    @model_validator(mode="after")
    def _exit_to(self) -> ImmConfig:
        models = self.imm_models or []
        for i, md in enumerate(models):
            if md.exit_to is None:
                continue
            bad = [j for j in md.exit_to if not 0 <= j < len(models) or j == i]
            if bad or len(set(md.exit_to)) != len(md.exit_to):
                raise ValueError(
                    f"imm_models[{i}].exit_to must list distinct other modes among 0.."
                    f"{len(models) - 1}, got {md.exit_to}")
        return self


class EkfConfig(TrackerConfig):
    """What the EKF trackers of the sensor kinds share (hmpc.tracking.iekf)."""

    ekf_iterations: int = Field(
        1, ge=1, le=50,
        description=(
            "bearing-ekf, power-ekf, scan-ekf, tdoa-ekf: 1 = the extended Kalman filter; "
            "more = the iterated "
            "EKF, relinearised this many times per detection (hmpc.sensors.bearing.filter)"
        ),
    )


class BearingEkfConfig(EkfConfig):
    """``tracker.model = "bearing-ekf"`` (hmpc.sensors.bearing.filter)."""

    model: Literal["bearing-ekf"] = Field(description=_MODEL_DOC)


class PowerEkfConfig(EkfConfig):
    """``tracker.model = "power-ekf"`` (hmpc.sensors.power.filter)."""

    model: Literal["power-ekf"] = Field(description=_MODEL_DOC)

    power_prior_dbm: float = Field(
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


class ScanEkfConfig(EkfConfig):
    """``tracker.model = "scan-ekf"`` (hmpc.sensors.scan.filter)."""

    model: Literal["scan-ekf"] = Field(description=_MODEL_DOC)

    scan_rate_known: bool = Field(
        True,
        description=(
            "scan-ekf: true = each emitter's scan rate is known (emitters[].scan_rate_deg_s, "
            "as from an ELINT library; state [x, x', y, y', phi]); false = estimated, state "
            "[.., phi, omega] with the prior scan_rate_prior_deg_s"
        ),
    )
    scan_rate_prior_deg_s: float = Field(
        72.0, gt=0.0,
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



class TdoaEkfConfig(EkfConfig):
    """``tracker.model = "tdoa-ekf"`` (hmpc.sensors.tdoa.filter)."""

    model: Literal["tdoa-ekf"] = Field(description=_MODEL_DOC)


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


def every_field() -> set[str]:
    """The field names of every built-in filter's configuration."""
    return CHOICE.every_field()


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
