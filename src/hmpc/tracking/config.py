"""What every tracker's ``[tracker]`` class shares, and the classes of the filters of any
Cartesian fix (the Kalman filter, the IMM) and of the EKFs' base; the sensor kinds' own
filters have theirs in sensors/<kind>/config.py (:mod:`hmpc.config.tracker` joins them).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from hmpc.core.schema import (
    AccelSigma,
    Duration,
    NonNegative,
    PositiveAccelSigma,
    Speed,
    TurnRate,
    _DropNone,
)

TRACKER_MODEL_DOC = (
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

    model: str = Field("kalman", description=TRACKER_MODEL_DOC)

    accel_sigma: PositiveAccelSigma = Field(
        1.0, description="filter acceleration noise, m/s^2 (thesis: 1)")
    process_noise: Literal["held", "white"] = Field(
        "held",
        description=(
            "the filter's process noise: held = accel_sigma held over each prediction "
            "interval T (thesis 4.3, position variance T^4/4 sigma^2); white = continuous "
            "white-noise acceleration of density accel_sigma^2 accel_interval_s (T^3/3 q), "
            "what an acceleration of accel_sigma held over intervals of accel_interval_s (the "
            "truth's truth_accel_interval_s) diffuses over long gaps, and what the PCRLB "
            "assumes (issue 31; not in the thesis). Between sparse fixes 'held' over-states "
            "that diffusion by T / accel_interval_s"))
    accel_interval_s: Duration = Field(
        1.0, description=(
            "process_noise = 'white': the acceleration's correlation time, s (q = "
            "accel_sigma^2 x this)"))
    init_velocity_sigma: Speed = Field(
        10.0, description="initial velocity 1-sigma of a new track, m/s (thesis: not given)"
    )
    track_timeout_s: Duration = Field(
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
    fix_covariance: Literal["predicted", "expected"] = Field(
        "predicted",
        description=(
            "R of a fix updating an existing track: predicted = at the predicted geometry "
            "(the default); expected = its expectation over the predicted position, R x (1 + "
            "tr P_pos / r^2) for the ES fix (R grows as r^2), so that a fix after a long coast, "
            "when the predicted range itself is uncertain, cannot shrink the covariance by more "
            "than it informs (issue 31; not in the thesis)"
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
    confirm_slot_s: Duration = Field(
        5.0,
        description=(
            "gnn: length of an M-of-N slot, s (one radar scan period: 5 s at 72 deg/s)"),
    )


def white_interval(t: TrackerConfig) -> float:
    """The trackers' ``white_s`` of ``[tracker]`` (s): ``accel_interval_s`` for
    ``process_noise = "white"``, 0 (held, the thesis's) otherwise.
    """
    return float(t.accel_interval_s) if t.process_noise == "white" else 0.0


class KalmanConfig(TrackerConfig):
    """``tracker.model = "kalman"``: one constant-velocity Kalman filter per emitter (thesis
    4.3; hmpc.tracking.tracker.KalmanTracker).
    """

    model: Literal["kalman"] = Field("kalman", description=TRACKER_MODEL_DOC)


class ImmModel(_DropNone):
    """One mode of the IMM tracker (``tracker.imm_models``, hmpc.tracking.imm; not in the
    thesis).
    """

    _drop_none = ("exit_to",)

    kind: Literal["cv", "stop", "turn"] = Field(
        description=(
            "cv: constant velocity; stop: position held, velocity reset to zero at each "
            "prediction; turn: constant-speed turn at the known rate_deg_s"))
    accel_sigma: AccelSigma = Field(
        description="acceleration noise of the mode's process noise, m/s^2")
    rate_deg_s: TurnRate = Field(
        0.0, description="turn: turn rate, deg/s (positive: counter-clockwise; 0 otherwise)")
    sojourn_s: Duration | None = Field(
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


class ImmConfig(TrackerConfig):
    """``tracker.model = "imm"``: interacting multiple models (hmpc.tracking.imm)."""

    _drop_none = ("imm_models",)

    model: Literal["imm"] = Field(description=TRACKER_MODEL_DOC)

    imm_sigmas: list[AccelSigma] = Field(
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
    imm_sojourn_s: Duration = Field(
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
