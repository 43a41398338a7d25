"""Scenario configuration: validated models, loading from TOML/JSON, built-in scenarios.

A scenario file is TOML (JSON is accepted too).  It is validated with pydantic into a
:class:`Scenario` in which every default is resolved, so ``scenario.json`` written next to
a run reproduces it exactly.  Fields in degrees end in ``_deg``; everything else is SI.

Where the thesis gives no value the default is a documented choice (see the field
descriptions, which also appear in ``hmpc schema``).
"""

from __future__ import annotations

import json
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    SerializationInfo,
    SerializerFunctionWrapHandler,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_serializer,
    model_validator,
)

from hmpc.core.geometry import Zones, make_zones

Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]


class ScenarioError(ValueError):
    """A scenario that cannot be loaded or is invalid; the message names the field."""


class _Model(BaseModel):
    # allow_inf_nan=False: every float field, nested ones (lists, polygon vertices) included,
    # rejects NaN and +-inf as "Input should be a finite number", naming the field.
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


#: ``model_dump(context=KEEP_ALL)``: every field, the ones a dump leaves out at their default
#: included (what ``--set`` and sweep overrides may name).
KEEP_ALL: dict[str, bool] = {"keep_all": True}


def _keep_all(info: SerializationInfo) -> bool:
    ctx = info.context
    return isinstance(ctx, dict) and bool(ctx.get("keep_all"))


class _DropNone(_Model):
    """A model whose optional fields in :attr:`_drop_none` are left out of its dump while None.

    New optional fields (the geodetic inputs) so leave the ``scenario.json`` of every older
    scenario, and the run ids hashed from it, as they were.
    """

    _drop_none: ClassVar[tuple[str, ...]] = ()

    @model_serializer(mode="wrap")
    def _without_none(self, handler: SerializerFunctionWrapHandler,
                      info: SerializationInfo) -> Any:
        out = handler(self)
        if isinstance(out, dict) and not _keep_all(info):
            for k in self._drop_none:
                if out.get(k, 0) is None:
                    del out[k]
        return out


#: Largest disagreement between a position's x/y and its lat_deg/lon_deg, m.
GEODETIC_TOLERANCE_M = 1e-3


class Origin(_Model):
    """The tangent point of a geodetic scenario (hmpc.core.geodesy; not in the thesis)."""

    lat_deg: float = Field(ge=-90, le=90, description="latitude, deg (WGS84)")
    lon_deg: float = Field(ge=-180, le=180, description="longitude, deg (WGS84)")
    alt_m: float = Field(0.0, description="height of the tangent point above the ellipsoid, m")


class Circle(_Model):
    """A circular part of a no-fly zone."""

    x: float = Field(description="centre x, m")
    y: float = Field(description="centre y, m")
    radius: Positive = Field(description="radius, m")


class NoFlyZone(_DropNone):
    """A no-fly zone: the union of its circles and simple polygons (thesis 4.4.1, 4.4.4)."""

    _drop_none = ("source",)

    name: str
    circles: list[Circle] = Field(default_factory=list)
    polygons: list[list[tuple[float, float]]] = Field(
        default_factory=list, description="simple polygons, each a list of [x, y] vertices, m"
    )
    source: str | None = Field(
        None,
        description=(
            "set by hmpc for a zone resolved from no_fly_zones_geojson: 'geojson:FILE#K,...' "
            "(the file as given, its feature indexes); while any zone has a source the "
            "GeoJSON files are not read again, so scenario.json reproduces the run without "
            "them; none: given here"
        ),
    )

    @field_validator("polygons")
    @classmethod
    def _simple_polygons(
        cls, v: list[list[tuple[float, float]]]
    ) -> list[list[tuple[float, float]]]:
        from shapely.geometry import Polygon  # only where polygons are given (start-up time)
        from shapely.validation import explain_validity

        for k, verts in enumerate(v):
            if len(verts) < 3:
                raise ValueError(f"polygon {k} has {len(verts)} vertices, at least 3 needed")
            poly = Polygon(verts)
            if not poly.is_valid or poly.area <= 0:
                raise ValueError(f"polygon {k} is not a simple polygon ({explain_validity(poly)})")
        return v

    @model_validator(mode="after")
    def _not_empty(self) -> NoFlyZone:
        if not self.circles and not self.polygons:
            raise ValueError(f"no-fly zone {self.name!r} has neither circles nor polygons")
        return self


class Uav(_DropNone):
    """One UAV with its ES sensor."""

    _drop_none = ("lat_deg", "lon_deg")

    id: int = Field(ge=0)
    x: float = Field(description="start x, m (east of origin in a geodetic scenario)")
    y: float = Field(description="start y, m (north of origin in a geodetic scenario)")
    lat_deg: float | None = Field(
        None, ge=-90, le=90,
        description="start latitude, deg (WGS84), with lon_deg instead of x/y; needs origin")
    lon_deg: float | None = Field(
        None, ge=-180, le=180,
        description="start longitude, deg (WGS84), with lat_deg instead of x/y; needs origin")
    heading_deg: float = Field(90.0, description="start heading, deg from +x (east) CCW")
    speed: Positive = Field(30.0, description="cruise speed v_M, m/s (thesis: 30)")


class Manoeuvre(_Model):
    """A planned change of an emitter's nominal velocity (hmpc.world.manoeuvres; not in the
    thesis).
    """

    kind: Literal["turn", "velocity"] = Field(
        description="turn: rotate the velocity at rate_deg_s; velocity: ramp to (vx, vy)")
    start_s: NonNegative = Field(description="start time, s")
    duration_s: Positive = Field(description="length, s")
    rate_deg_s: float = Field(
        0.0, description="turn: turn rate, deg/s (positive: counter-clockwise)")
    vx: float = Field(0.0, description="velocity: target velocity x, m/s (0 and 0: stop)")
    vy: float = Field(0.0, description="velocity: target velocity y, m/s")

    @model_validator(mode="after")
    def _finite(self) -> Manoeuvre:
        for name in ("start_s", "duration_s", "rate_deg_s", "vx", "vy"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite")
        if self.kind == "turn" and self.rate_deg_s == 0:
            raise ValueError("a turn needs a non-zero rate_deg_s")
        return self


class Emitter(_DropNone):
    """One emitter (truth): a scanning radar, or a bursty omnidirectional comms transmitter."""

    _drop_none = ("lat_deg", "lon_deg")

    id: int = Field(ge=0)
    kind: Literal["radar", "comms"] = Field(
        "radar",
        description=(
            "radar: a mechanically scanned radar, detected when its main beam sweeps over a "
            "UAV (thesis 4.1); comms: an omnidirectional transmitter radiating in random "
            "bursts, detected by every UAV in range during a burst (hmpc.world.bursts, not in the "
            "thesis; scan_rate_deg_s unused)"
        ),
    )
    x: float = Field(description="start x, m (east of origin in a geodetic scenario)")
    y: float = Field(description="start y, m (north of origin in a geodetic scenario)")
    lat_deg: float | None = Field(
        None, ge=-90, le=90,
        description="start latitude, deg (WGS84), with lon_deg instead of x/y; needs origin")
    lon_deg: float | None = Field(
        None, ge=-180, le=180,
        description="start longitude, deg (WGS84), with lat_deg instead of x/y; needs origin")
    vx: float = Field(0.0, description="initial velocity x, m/s")
    vy: float = Field(0.0, description="initial velocity y, m/s")
    accel_sigma: NonNegative = Field(
        0.01,
        description=(
            "truth piecewise-constant white-noise acceleration, m/s^2 per axis (thesis: not "
            "given; 0.01 keeps a 5 m/s emitter 'slowly moving': ~0.4 m/s drift in 25 min)"
        ),
    )
    scan_rate_deg_s: Positive = Field(72.0, description="mechanical scan rate, deg/s (thesis: 72)")
    power_dbm: float = Field(
        80.0,
        description=(
            "sensor.model = 'received-power': the emitter's power P_t, dBm, as received at the "
            "1 m reference distance (EIRP less the 1 m path loss, with the receiver's gain; "
            "truth, unknown to the tracker; 80 dBm: a 1 MW, 32 dBi radar's main beam, 122 dBm "
            "EIRP less the 42 dB free-space loss of the first metre at 3 GHz; "
            "hmpc.sensors.power.model)"
        ),
    )
    windows: list[tuple[NonNegative, float | None]] = Field(
        default_factory=lambda: _ALWAYS_ON.copy(),
        min_length=1,
        description=(
            "times the emitter radiates, s: sorted, non-overlapping [start, end) pairs, e.g. "
            "[[0, 600], [900, 1800]]; the last end may be omitted ([900]) or null: on until "
            "the end of the run (default [[0, null]]: always on)"
        ),
    )
    burst_interval_s: Positive = Field(
        30.0,
        description=(
            "comms: mean time between burst starts, s (a Poisson process: exponential gaps)"
        ),
    )
    burst_length_s: Positive = Field(
        3.0, description="comms: mean burst length, s (exponential, independent of the gaps)"
    )
    dwell_s: Positive | None = Field(
        1.0,
        description=(
            "comms: a UAV in range gets a bearing at a burst's start and then every dwell_s "
            "while the burst lasts, s (the receiver's integration time; null: only at the "
            "start)"
        ),
    )
    on_s: NonNegative | None = Field(
        None, exclude=True,
        description="shorthand for windows = [[on_s, off_s]]: switch-on time, s (default 0)",
    )
    off_s: float | None = Field(
        None, exclude=True,
        description="shorthand for windows = [[on_s, off_s]]: switch-off time, s (none: never)",
    )

    manoeuvres: list[Manoeuvre] = Field(
        default_factory=list,
        description=(
            "planned turns and velocity changes on top of the noise, sorted and not "
            "overlapping, e.g. [{kind = 'turn', start_s = 600, duration_s = 30, rate_deg_s = 3}]"
        ),
    )

    @field_validator("manoeuvres")
    @classmethod
    def _manoeuvres_ordered(cls, v: list[Manoeuvre]) -> list[Manoeuvre]:
        for k in range(1, len(v)):
            end = v[k - 1].start_s + v[k - 1].duration_s
            if v[k].start_s < end:
                raise ValueError(f"manoeuvre {k} starts at {v[k].start_s} s, before manoeuvre "
                                 f"{k - 1} ends ({end} s): sorted, not overlapping")
        return v

    @model_validator(mode="before")
    @classmethod
    def _resolve_windows(cls, data: Any) -> Any:
        """Resolve the shorthand on_s/off_s, and ``[start]``, into ``windows``.

        scenario.json keeps only ``windows``, so it reproduces the run.
        """
        if not isinstance(data, dict):
            return data
        data = dict(data)
        on, off = data.pop("on_s", None), data.pop("off_s", None)
        if on is not None or off is not None:
            if data.get("windows") is not None:
                raise ValueError(
                    "give either windows or on_s/off_s (the one-window shorthand), not both"
                )
            start = 0.0 if on is None else _finite_seconds("on_s", on)
            end = None if off is None else _finite_seconds("off_s", off)
            if end is not None and end <= start:
                raise ValueError(f"off_s ({end}) must be after on_s ({start})")
            data["windows"] = [[start, end]]
        elif isinstance(data.get("windows"), list):
            data["windows"] = [
                [*w, None] if isinstance(w, list | tuple) and len(w) == 1 else w
                for w in data["windows"]
            ]
        return data

    @field_validator("windows")
    @classmethod
    def _windows_ordered(
        cls, v: list[tuple[float, float | None]]
    ) -> list[tuple[float, float | None]]:
        for k, (start, end) in enumerate(v):
            if end is None and k < len(v) - 1:
                raise ValueError(f"window {k} has no end, only the last one may be open")
            if end is not None and end <= start:
                raise ValueError(f"window {k}: end ({end}) must be after start ({start})")
            prev_end = v[k - 1][1] if k else None
            if prev_end is not None and start < prev_end:
                raise ValueError(
                    f"window {k} starts at {start}, before window {k - 1} ends ({prev_end}): "
                    "windows must be sorted and must not overlap"
                )
        return v


#: Default ``sensor.tdoa_sigma_s``, s: 30 ns (hmpc.sensors.tdoa.model).
TDOA_SIGMA_DEFAULT_S = 3e-8


class Sensor(_DropNone):
    """The ES sensor carried by every UAV (thesis 4.6.1)."""

    _drop_none = ("tdoa_sigma_s",)

    model: Literal["es", "bearing-only", "received-power", "scan-based", "tdoa"] = Field(
        "es",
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

    @property
    def tdoa_sigma(self) -> float:
        """``tdoa_sigma_s`` with its default resolved, s."""
        return TDOA_SIGMA_DEFAULT_S if self.tdoa_sigma_s is None else self.tdoa_sigma_s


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


class Tracker(_DropNone):
    """The centralized tracker: one Kalman filter per emitter (thesis 4.3), or an IMM."""

    _drop_none = ("imm_models",)

    model: Literal["kalman", "imm", "bearing-ekf", "power-ekf", "scan-ekf", "tdoa-ekf"] = Field(
        "kalman",
        description=(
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
        ),
    )
    ekf_iterations: int = Field(
        1, ge=1, le=50,
        description=(
            "bearing-ekf, power-ekf, scan-ekf, tdoa-ekf: 1 = the extended Kalman filter; "
            "more = the iterated "
            "EKF, relinearised this many times per detection (hmpc.sensors.bearing.filter)"
        ),
    )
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
    init_range_sigmas: NonNegative = Field(
        0.0,
        description=(
            "a new track's fix covariance is R at the measured range divided by "
            "(1 - k sensor.range_sigma_frac), k this value: 0 = at the measured range (thesis; "
            "overconfident when the range came out short, mean NEES ~3-4 at the first fix), "
            "2 = at the two-sigma upper range (conservative in ~98 % of starts)"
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

    @model_validator(mode="after")
    def _exit_to(self) -> Tracker:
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


class Planner(_Model):
    """The planner, run every interval_s (thesis 4.4)."""

    name: Literal["heuristic", "rollout", "exact"] = Field(
        "heuristic",
        description=(
            "shortest-path algorithm: heuristic (Algorithm 4.1), rollout (section 4.4.3, "
            "Algorithm 4.1 as base policy), exact (tangent visibility graph, not in the thesis)"
        ),
    )
    interval_s: Positive = Field(60.0, description="planner update interval T_P, s (thesis: 60)")
    step_m: Positive = Field(2000.0, description="path step, m (thesis: 2000)")
    heading_step_deg: Positive = Field(5.0, description="heading increment, deg (thesis: 5)")
    team_size: int = Field(2, ge=1, le=3, description="UAVs per emitter (thesis: 2)")
    rollout_variant: Literal["best", "all", "assigned"] = Field(
        "best",
        description=(
            "rollout on the best heuristic path per UAV-emitter pair (the thesis's choice), on "
            "every heuristic branch, or only on the paths of the final assignment"
        ),
    )
    variable_last_step: bool = Field(
        False,
        description=(
            "the thesis's untested remedy for rollout 'kinks': the last step before a zone "
            "just reaches it instead of changing heading"
        ),
    )
    assignment: Literal["exhaustive", "milp"] = Field(
        "exhaustive",
        description="team assignment: exhaustive enumeration (section 4.4.1) or integer program",
    )
    assignment_gap: float = Field(
        0.0,
        ge=0.0,
        description=(
            "integer-program assignment (milp, and exhaustive beyond its enumeration limit): 0 "
            "solves it exactly; > 0 first rounds its LP relaxation (plus a local search) and "
            "takes that assignment when its cost is within (1 + gap) of the LP bound, else "
            "solves exactly; changes the assignment (cost <= (1 + gap) optimum) when used"
        ),
    )
    fallback: Literal["exact", "none"] = Field(
        "exact",
        description=(
            "where the heuristic or rollout finds no path although UAV and emitter are outside "
            "every zone (or runs out of time_budget_s): exact takes the exact planner's path "
            "(not in the thesis; counted as planner_fallbacks in the summary), none leaves the "
            "pair without a path as the thesis does"
        ),
    )
    time_budget_s: Positive | None = Field(
        20.0,
        description=(
            "wall-clock budget of one planner step's heuristic or rollout paths, s; when spent "
            "each pair keeps the best complete path found so far (then the fallback). Not in "
            "the thesis; it binds only on pathological fields (results then depend on the "
            "machine's speed); null: no budget"
        ),
    )
    rollout_max_evaluations: int | None = Field(
        60000, ge=1,
        description=(
            "deterministic budget of one rollout step, in base-policy evaluations (not in the "
            "thesis): about 10 s on the 2-core development machine, so it binds before "
            "time_budget_s and results stay reproducible unless a machine is twice as slow; "
            "thesis-5.5 needs up to 3,007 (variant best) or 31,870 (all) in a step; null: none"
        ),
    )


class Dynamics(_Model):
    """UAV dynamics model and its parameters."""

    model: Literal["idealized", "fixed-wing"] = Field(
        "idealized",
        description="idealized (chapter 4) or fixed-wing coordinated-turn UAV (chapter 5)",
    )
    heading_increment_deg: Positive = Field(
        5.0,
        description=(
            "idealized UAV: heading-change options are multiples of this over the full circle "
            "(thesis: 'fixed increments', not given; 5 deg as the planner's)"
        ),
    )
    allow_stop: bool = Field(True, description="idealized UAV: zero speed is an option")
    accelerations: list[float] = Field(
        default_factory=lambda: [-5.0, -2.5, -1.25, -0.625, -0.3125, 0.0, 0.3125, 0.625, 1.25,
                                 2.5, 5.0],
        min_length=1,
        description="fixed-wing: transverse-acceleration options, m/s^2 (section 5.1)",
    )
    update_interval_s: Positive = Field(
        3.0, description="fixed-wing: controller update interval T, s (section 5.2: 3)"
    )
    @model_validator(mode="after")
    def _accelerations_bounded(self) -> Dynamics:
        if self.model == "fixed-wing" and 0.0 not in self.accelerations:
            raise ValueError("accelerations: a fixed-wing UAV needs the zero-turn option 0.0")
        return self

    @field_validator("heading_increment_deg")
    @classmethod
    def _divides_circle(cls, v: float) -> float:
        if v > 180:
            raise ValueError("must be at most 180 deg")
        return v


#: Controller fields that older scenario files held under ``dynamics``.
LOOKAHEAD_FIELDS = ("lookahead", "lookahead_steps", "lookahead_accelerations", "terminal")


class Controller(_Model):
    """The one-step-ahead controller (thesis 4.5)."""

    name: Literal["hierarchical", "myopic"] = Field(
        "hierarchical", description="hierarchical (planner-guided) or myopic (H = 0, no planner)"
    )
    horizon_s: Positive = Field(2.5, description="prediction time, s (thesis: 2.5)")
    max_interval_s: Positive = Field(
        2.5,
        description=(
            "the controller runs at every measurement and at least this often (so UAVs avoid "
            "zones before any emitter is detected), s"
        ),
    )
    k_lambda: Positive = Field(
        1e-3,
        description=(
            "C_E weight per m^2 of lambda_max (thesis: not given; 1e-3 keeps C_E below C_P in "
            "transit, so planner guidance holds, while still shaping the terminal geometry)"
        ),
    )
    k_d: Positive = Field(0.001, description="C_d weight, 1/m^2 (thesis ch. 6: 0.001)")
    k_v: Positive = Field(3.6, description="C_v weight, s^2/m^2 (thesis ch. 6: 3.6)")
    p_e: float = Field(
        0.95, gt=0, lt=1,
        description=(
            "P_e of the error ellipse whose major axis summary.json reports per emitter "
            "(final_ellipse_major_axis_m; section 4.5; thesis: not given)"
        ),
    )
    min_range_m: Positive = Field(
        2000.0, description="UAVs keep at least this range from estimated emitters, m"
    )
    nfz_margin_m: NonNegative = Field(
        10.0, description="safety buffer around no-fly zones for the controller, m"
    )
    min_range_mode: Literal["auto", "exclude", "cost"] = Field(
        "auto",
        description=(
            "exclude options inside min_range (section 4.5) or add the range cost C_R "
            "(section 5.4); auto: exclude for idealized, cost for fixed-wing UAVs"
        ),
    )
    k_r: Positive = Field(
        1e5,
        description=(
            "K_R of C_R = K_R (R_min - R)/R_min (thesis: 'sufficiently large'; 1e5 makes 10 % "
            "inside R_min cost as much as reversing course, k_v (2 v_M)^2 = 13 000)"
        ),
    )
    approximation: Literal["auto", "hold", "extrapolate"] = Field(
        "auto",
        description=(
            "other UAVs during one UAV's option evaluation: held at their current states "
            "(chapter 4) or extrapolated with zero turn and replaced by each UAV's choice in "
            "turn (Algorithm 5.2); auto: hold for idealized, Algorithm 5.2 for fixed-wing"
        ),
    )
    terminal_range_m: NonNegative = Field(
        0.0,
        description=(
            "inside this range of its assigned emitter's estimate a UAV drops the path cost "
            "C_P and optimizes C_E (+ C_R) alone (not in the thesis; 0: never)"
        ),
    )
    lookahead: Literal["dfs", "hard-turns", "none"] = Field(
        "dfs",
        description=(
            "fixed-wing UAVs, no-fly-zone look-ahead: Algorithm 5.1 depth-first search, its simple "
            "variant (hard left or hard right only), or none (first step only)"
        ),
    )
    lookahead_steps: int = Field(
        7, ge=1, le=12, description="N_s, updates looked ahead including the first (thesis: 7)"
    )
    lookahead_accelerations: list[float] = Field(
        default_factory=lambda: [0.0, 5.0, -5.0],
        min_length=1,
        description="Algorithm 5.1's subset of controls for steps 2..N_s, m/s^2",
    )
    terminal: Literal["loiter", "none"] = Field(
        "loiter",
        description=(
            "fixed-wing: safe terminal set of the look-ahead. loiter: a continuation counts "
            "only if it ends on a hardest-turn loiter circle clear of every zone, which makes "
            "the look-ahead recursively feasible (never entering a zone is guaranteed, "
            "docs/safety.md); none: Algorithm 5.1 as written (N_s updates of clearance only)"
        ),
    )


class Numerics(_Model):
    """Speed options that change results, if at all, only by floating-point rounding or by a
    measured approximation (issue 13, docs/performance.md).

    Every default reproduces the stored regression digests bit for bit; each option says what
    it changes and by how much.  Options in :attr:`_drop_default` are left out of a dump
    while at their default (so older scenario dumps, and run ids, stay as they were).
    """

    _drop_default: ClassVar[dict[str, Any]] = {"kernels": "numpy", "uav_positions": "advance"}

    @model_serializer(mode="wrap")
    def _without_defaults(self, handler: SerializerFunctionWrapHandler,
                          info: SerializationInfo) -> Any:
        out = handler(self)
        if isinstance(out, dict) and not _keep_all(info):
            for k, default in self._drop_default.items():
                if out.get(k) == default:
                    del out[k]
        return out

    lookahead_table: bool = Field(
        False,
        description=(
            "fixed-wing look-ahead: prove 'straight, then hardest turn' continuations from a "
            "manoeuvre table flown once per speed and rotated/translated to each state, "
            "tested with 1e-6 m extra clearance (the exact search decides what it does not "
            "prove); admissibility differs from the reference only for an arc within 1e-6 m "
            "of an inflated zone, and never admits what the reference rejects"
        ),
    )
    crossings: Literal["all", "incremental"] = Field(
        "all",
        description=(
            "beam crossings of the event loop. all: whenever one (emitter, UAV) pair's "
            "crossing has passed, every pair is solved again from the current time (the "
            "reference); incremental: only the passed pairs are solved again, and the same "
            "solver call also finds the following crossing of every other pair, used when "
            "that one passes (both valid until the next controller tick changes the motion). "
            "Same crossings to about 1e-10 s (solver rounding and tolerance), so runs differ "
            "only by rounding that the closed loop may amplify; fewer solver calls"
        ),
    )
    uav_positions: Literal["advance", "closed-form"] = Field(
        "advance",
        description=(
            "UAV positions in the event loop. advance: every UAV is advanced to every "
            "event's time, chaining the motion event to event (the reference); closed-form: "
            "the state at the last motion change (a controller tick or a delayed command "
            "taking effect) is kept and a position is evaluated from it and the elapsed time "
            "(dynamics.motion, the arc of eq. (5.1) or the straight line), only for the "
            "detecting UAV at a detection and for all UAVs at ticks, samples and logs.  "
            "Applies to every configuration.  Same positions to rounding (measured: same "
            "detections, times within 5e-13 s, UAVs within 1.5e-9 m, final errors within "
            "6e-11 m and the same times to localize on thesis-5.5 and the 64/32 field), so "
            "runs differ only by rounding that the closed loop may amplify; no per-event "
            "advance of every UAV"
        ),
    )
    planner_warm_start: bool = Field(
        False,
        description=(
            "heuristic and rollout planners: a UAV-target pair with a clear line gets the "
            "straight path (waypoints every step_m); otherwise each planner step reuses the "
            "previous step's path of the pair, shifted to the UAV's new position (waypoints "
            "passed dropped, the new target estimate as its end), when the UAV is within "
            "step_m/2 of that path, the target moved less than step_m/2 and every segment "
            "clears the "
            "zones with the planner's margin; the other pairs are computed afresh.  Paths "
            "differ from the reference's (at most 2 (UAV offset + target move) longer than "
            "the previous path's remainder), first legs can be shorter than step_m; never a "
            "path cutting a zone, never no path where the reference finds one"
        ),
    )
    kernels: Literal["numpy", "numba"] = Field(
        "numpy",
        description=(
            "hot loops in numpy (the reference) or compiled by numba (pip install "
            "hmpc[fast]): the rollout planner's circle walk (hmpc.kernels.numba.circle_walk)"
            ", the beam crossings' Newton solve (hmpc.kernels.numba.crossings), the fixed-wing "
            "look-ahead's admissibility, Algorithm 5.1's depth-first search "
            "(hmpc.kernels.numba.lookahead; lookahead_table is then unused), Algorithm 5.2's "
            "cost evaluation and pick of the fixed-wing decision (hmpc.control."
            "sequential_numba, ES sensor only; 0 of 8,400 choices differ on thesis-5.5 and 2 "
            "random fields, costs within 1.1e-15 relative), the idealized "
            "one-step decision of section 4.5 (hmpc.kernels.numba.one_step: the costs, the "
            "zone exclusion and the choice; 0 of 48,672 decisions differ on thesis-4.6.1 and "
            "two random fields, costs within 1.1e-15 relative), and the per-detection path "
            "(hmpc.kernels.numba.detection: the ES measurement after the same "
            "normal draws, the Kalman predict and Joseph-form update, and with uav_positions "
            "= 'closed-form' the detecting UAV's position alone). The same decisions; the C "
            "library's atan2/hypot/asin/acos/sin/cos can differ from numpy's in the last bit, "
            "so path lengths differ by rounding (measured < 1e-15 relative), crossing times "
            "by solver rounding (measured < 2e-14 s, asserted 1e-9 s) and track covariances "
            "by a few ulp (asserted within the entrywise product bounds), which the closed "
            "loop may amplify (docs/performance.md; thesis-5.5 200 s: same detections, final "
            "errors within 1e-12 m); the look-ahead tests every clearance 1e-6 m more "
            "strictly than the reference, so it never admits an option the reference rejects "
            "(measured: 0 of 110,550 admissibility decisions differ on thesis-5.5 and 4 "
            "random fields); the first run compiles (cached on disk)"
        ),
    )


#: Largest measurement or command delay a scenario accepts, s (10 minutes: longer is no
#: longer a delay but a lost message; the re-filter keeps that much history).
MAX_DELAY_S = 600.0


class Delays(_Model):
    """Measurement and command latencies (hmpc.world.delays; thesis section 7.2, not in the thesis).

    A detection made at t reaches the fusion centre at t + measurement_s + J, J >= 0 drawn
    per detection from its own random stream (exponential with mean measurement_jitter_s, or
    uniform on [0, measurement_jitter_s]); a command computed at a tick takes effect
    command_s later.  Every field 0 (the default): today's instantaneous loop.
    """

    measurement_s: float = Field(
        0.0, ge=0.0, le=MAX_DELAY_S,
        description="fixed part of every detection's latency to the fusion centre, s")
    measurement_jitter_s: float = Field(
        0.0, ge=0.0, le=MAX_DELAY_S,
        description=(
            "random part of the latency, s: the mean of an exponential or the width of a "
            "uniform jitter (measurement_jitter), independent per detection; > 0 lets "
            "detections arrive out of sequence"))
    measurement_jitter: Literal["exponential", "uniform"] = Field(
        "exponential", description="distribution of the random part of the latency")
    command_s: float = Field(
        0.0, ge=0.0, le=MAX_DELAY_S,
        description=(
            "a command computed at a tick takes effect this much later, s; the controller "
            "decides from the UAVs' state predicted to that time (the commands still pending "
            "applied), which keeps the no-fly-zone guarantee (docs/delays.md)"))
    @property
    def measurement_delayed(self) -> bool:
        """Whether detections reach the fusion centre late."""
        return self.measurement_s > 0 or self.measurement_jitter_s > 0


class Scenario(_DropNone):
    """A complete, validated scenario."""

    _drop_none = ("origin", "no_fly_zones_geojson", "delays")

    name: str = "custom"
    description: str = ""
    reconstructed: list[str] = Field(
        default_factory=list,
        description="fields whose values the thesis does not give and that were reconstructed",
    )
    duration_s: Positive = Field(1500.0, description="simulated time, s")
    seed: int = Field(1, ge=0, description="master random seed")
    localize_threshold_m: Positive = Field(
        500.0, description="an emitter is localized once its position error stays below this, m"
    )
    record_interval_s: Positive = Field(1.0, description="recorder sampling interval, s")
    truth_accel_interval_s: Positive = Field(
        1.0, description="emitters' truth acceleration is constant over intervals of this, s"
    )
    ospa_cutoff_m: Positive = Field(
        2000.0, description="OSPA cutoff c, m (summary.json with tracker.association = 'gnn')")
    ospa_order: float = Field(
        2.0, ge=1.0, le=10.0,
        description="OSPA order p (summary.json with tracker.association = 'gnn')")
    sensor: Sensor = Field(default_factory=Sensor)
    tracker: Tracker = Field(default_factory=Tracker)
    planner: Planner = Field(default_factory=Planner)
    dynamics: Dynamics = Field(default_factory=Dynamics)
    controller: Controller = Field(default_factory=Controller)
    numerics: Numerics = Field(default_factory=Numerics)
    uavs: list[Uav]
    emitters: list[Emitter]
    no_fly_zones: list[NoFlyZone] = Field(default_factory=list)
    delays: Delays | None = Field(
        None,
        description=(
            "measurement and command latencies (hmpc.world.delays, not in the thesis); absent: "
            "none, detections fused and commands applied at once"),
    )
    origin: Origin | None = Field(
        None,
        description=(
            "geodetic scenario: the tangent point of the local plane (x east, y north, m; "
            "hmpc.core.geodesy, WGS84 via pymap3d), e.g. {lat_deg = 47.0, lon_deg = 8.0}; then "
            "uavs and emitters may give lat_deg/lon_deg instead of x/y (scenario.json keeps "
            "both), and no_fly_zones_geojson may be used"
        ),
    )
    no_fly_zones_geojson: str | list[str] | None = Field(
        None,
        description=(
            "GeoJSON file(s) of further no-fly zones, relative to the scenario file (needs "
            "origin): Polygon and MultiPolygon features (outer rings; holes are refused) and "
            "Point features with a radius_m property (circles, m), named by their name "
            "property (features sharing a name form one zone; unnamed: geojson-K); resolved "
            "into no_fly_zones, marked with their source"
        ),
    )

    @model_validator(mode="before")
    @classmethod
    def _legacy_fields(cls, data: Any) -> Any:
        """Older files: the look-ahead settings under ``dynamics`` (now ``controller``'s),
        and ``emitters[].beamwidth_deg``, which no model reads (accepted, dropped).
        """
        if not isinstance(data, dict):
            return data
        data = dict(data)
        dyn = data.get("dynamics")
        if isinstance(dyn, dict) and any(k in dyn for k in LOOKAHEAD_FIELDS):
            dyn = dict(dyn)
            ctl = dict(data.get("controller") or {})
            for k in LOOKAHEAD_FIELDS:
                if k in dyn:
                    v = dyn.pop(k)
                    if k in ctl and ctl[k] != v:
                        raise ValueError(
                            f"dynamics.{k}: the look-ahead settings are controller.{k} now; "
                            "given in both places with different values")
                    ctl[k] = v
            data["dynamics"], data["controller"] = dyn, ctl
        ems = data.get("emitters")
        if isinstance(ems, list):
            data["emitters"] = [{k: v for k, v in e.items() if k != "beamwidth_deg"}
                                if isinstance(e, dict) else e for e in ems]
        return data

    @model_validator(mode="before")
    @classmethod
    def _geodetic(cls, data: Any, info: ValidationInfo) -> Any:
        """Resolve lat_deg/lon_deg positions and ``no_fly_zones_geojson`` onto the local plane.

        The validation context's ``base_dir`` (the scenario file's directory; default the
        working directory) locates the GeoJSON files.
        """
        if not isinstance(data, dict):
            return data
        return _resolve_geodetic(data, (info.context or {}).get("base_dir"))

    @model_validator(mode="after")
    def _sensor_tracker(self) -> Scenario:
        if self.sensor.model == "bearing-only" and self.tracker.model != "bearing-ekf":
            raise ValueError(
                f"tracker.model: {self.tracker.model!r} needs a position fix with range; with "
                "sensor.model = 'bearing-only' use tracker.model = 'bearing-ekf'")
        if (self.sensor.model == "received-power") != (self.tracker.model == "power-ekf"):
            raise ValueError(
                f"tracker.model: {self.tracker.model!r} with sensor.model = "
                f"{self.sensor.model!r}: sensor.model = 'received-power' and tracker.model = "
                "'power-ekf' go together (the filter estimates the unknown power)")
        if (self.sensor.model == "scan-based") != (self.tracker.model == "scan-ekf"):
            raise ValueError(
                f"tracker.model: {self.tracker.model!r} with sensor.model = "
                f"{self.sensor.model!r}: sensor.model = 'scan-based' and tracker.model = "
                "'scan-ekf' go together (the filter estimates the unknown beam phase)")
        if self.sensor.model == "scan-based":
            for k, e in enumerate(self.emitters):
                if e.kind != "radar":
                    raise ValueError(
                        f"emitters[{k}].kind: {e.kind!r} has no scanning beam; "
                        "sensor.model = 'scan-based' needs radar emitters")
        if (self.sensor.model == "tdoa") != (self.tracker.model == "tdoa-ekf"):
            raise ValueError(
                f"tracker.model: {self.tracker.model!r} with sensor.model = "
                f"{self.sensor.model!r}: sensor.model = 'tdoa' and tracker.model = "
                "'tdoa-ekf' go together (the filter fuses the time differences of arrival)")
        if self.sensor.model == "tdoa" and not any(e.kind == "comms" for e in self.emitters):
            raise ValueError(
                "emitters: sensor.model = 'tdoa' needs a comms emitter (kind = 'comms'): only "
                "an omnidirectional emission reaches two UAVs at once")
        return self

    @model_validator(mode="after")
    def _association(self) -> Scenario:
        t = self.tracker
        if self.sensor.false_alarm_rate_hz > 0 and t.association != "gnn":
            raise ValueError(
                "sensor.false_alarm_rate_hz: false alarms carry no emitter label; with "
                f"false_alarm_rate_hz > 0 use tracker.association = 'gnn' (got "
                f"{t.association!r})")
        if t.association == "gnn" and (self.sensor.model != "es"
                                      or t.model not in ("kalman", "imm")):
            raise ValueError(
                f"tracker.association: 'gnn' needs sensor.model = 'es' and tracker.model = "
                f"'kalman' or 'imm' (got {self.sensor.model!r} and {t.model!r}): it gates position "
                "fixes")
        if t.confirm_m > t.confirm_n:
            raise ValueError(
                f"tracker.confirm_m: {t.confirm_m} must not exceed tracker.confirm_n "
                f"({t.confirm_n})")
        return self

    @model_validator(mode="after")
    def _delays(self) -> Scenario:
        d = self.delays
        if d is None:
            return self
        if d.measurement_delayed and self.tracker.association == "gnn":
            raise ValueError(
                "delays.measurement_s: late detections need labelled detections; "
                "tracker.association = 'gnn' re-associates, which the re-filter does not "
                "replay (use tracker.association = 'perfect')")
        return self

    @model_validator(mode="after")
    def _init_range(self) -> Scenario:
        k, f = self.tracker.init_range_sigmas, self.sensor.range_sigma_frac
        if k * f >= 1:
            raise ValueError(
                f"tracker.init_range_sigmas: {k} x sensor.range_sigma_frac ({f}) must be below "
                "1 (the upper range r / (1 - k f) must be finite)")
        return self

    @model_validator(mode="after")
    def _lookahead_consistent(self) -> Scenario:
        c = self.controller
        if self.dynamics.model == "fixed-wing" and c.terminal == "loiter":
            missing = sorted(set(c.lookahead_accelerations) - set(self.dynamics.accelerations))
            if missing:
                raise ValueError(
                    f"controller.lookahead_accelerations: {missing} not among "
                    "dynamics.accelerations; with controller.terminal = 'loiter' every "
                    "look-ahead control must also be a first-step option (the shifted plan of "
                    "the safety argument flies it next tick)"
                )
            if max(abs(a) for a in c.lookahead_accelerations) <= 0:
                raise ValueError(
                    "controller.lookahead_accelerations: with controller.terminal = 'loiter' "
                    "a turning control is needed (the loiter circle is flown at the hardest of "
                    "them)"
                )
        return self

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        if not self.uavs:
            raise ValueError("uavs: at least one UAV is needed")
        if not self.emitters:
            raise ValueError("emitters: at least one emitter is needed")
        for label, items in (("uavs", self.uavs), ("emitters", self.emitters)):
            ids = [it.id for it in items]
            dup = sorted({i for i in ids if ids.count(i) > 1})
            if dup:
                raise ValueError(f"{label}: duplicate id {dup[0]}")
        names = [z.name for z in self.no_fly_zones]
        dupz = sorted({n for n in names if names.count(n) > 1})
        if dupz:
            raise ValueError(f"no_fly_zones: duplicate name {dupz[0]!r}")
        for k, u in enumerate(self.uavs):
            for z in self.no_fly_zones:
                if _zone_contains(z, u.x, u.y):
                    raise ValueError(
                        f"uavs[{k}] (id {u.id}) starts inside no-fly zone {z.name!r} at "
                        f"({u.x}, {u.y})"
                    )
        from hmpc.control.safety import start_problems  # the controllers' own admissibility test

        problems = start_problems(self)
        if problems:
            raise ValueError("\n".join(problems))
        return self

    @model_validator(mode="after")
    def _fits_in_memory(self) -> Scenario:
        from hmpc.config.limits import MAX_RUN_BYTES, memory_estimate

        terms = memory_estimate(self)
        total = sum(b for b, *_ in terms)
        if total > MAX_RUN_BYTES:
            nbytes, why, fix = max(terms)
            raise ValueError(
                f"the run would need about {total / 2**30:.3g} GiB of memory, more than the "
                f"{MAX_RUN_BYTES / 2**30:.0f} GiB limit; the largest part, "
                f"{nbytes / 2**30:.3g} GiB, is {why}: {fix}"
            )
        return self

    def zones(self) -> Zones:
        """The no-fly zones compiled for the vectorized geometry tests."""
        return make_zones(
            [
                (z.name, [(c.x, c.y, c.radius) for c in z.circles], z.polygons)
                for z in self.no_fly_zones
            ]
        )

    def with_overrides(self, **changes: Any) -> Scenario:
        """A re-validated copy with top-level or dotted (``controller.name``) fields replaced.

        ``None`` values change nothing; with no other change the (frozen, already validated)
        scenario itself is returned, so its checks (the start look-ahead among them) do not
        run again.
        """
        if all(value is None for value in changes.values()):
            return self
        data = self.model_dump(mode="json")
        for key, value in changes.items():
            if value is None:
                continue
            target = data
            *parents, leaf = key.split(".")
            for p in parents:
                target = target[p]
            target[leaf] = value
        return parse_scenario(data, source=self.name)


#: The default on windows of an emitter: from 0 to the end of the run, s.
_ALWAYS_ON: list[tuple[float, float | None]] = [(0.0, None)]

def _resolve_geodetic(data: dict[str, Any], base_dir: Path | str | None) -> dict[str, Any]:
    """``data`` with geodetic positions given x/y and GeoJSON zones added (see Scenario)."""
    origin = _origin_of(data.get("origin"))
    out = dict(data)
    for label in ("uavs", "emitters"):
        items = data.get(label)
        if isinstance(items, list) and any(
                isinstance(it, dict) and ("lat_deg" in it or "lon_deg" in it) for it in items):
            out[label] = [_resolve_position(it, origin, f"{label}[{k}]")
                          if isinstance(it, dict) else it for k, it in enumerate(items)]
    files = data.get("no_fly_zones_geojson")
    zones = data.get("no_fly_zones", [])
    resolved = isinstance(zones, list) and any(
        isinstance(z, dict) and z.get("source") is not None for z in zones)
    if files is not None and not resolved:
        if isinstance(files, str):
            files = [files]
        if not (isinstance(files, list) and files and all(isinstance(f, str) for f in files)):
            raise ValueError("no_fly_zones_geojson: a file name or a non-empty list of them")
        if origin is None:
            raise ValueError("no_fly_zones_geojson: needs origin = {lat_deg, lon_deg} (the "
                             "tangent point of the local plane)")
        from hmpc.config.geozones import read_zones

        base = Path.cwd() if base_dir is None else Path(base_dir)
        extra = read_zones(files, base, origin)
        out["no_fly_zones"] = [*(zones if isinstance(zones, list) else []), *extra]
    return out


def _origin_of(raw: Any) -> tuple[float, float, float] | None:
    """The origin's (lat_deg, lon_deg, alt_m), or None; a bad one raises naming its field."""
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise ValueError("origin: must be a table {lat_deg, lon_deg[, alt_m]}")
    lat = _degrees("origin.lat_deg", raw.get("lat_deg"), 90)
    lon = _degrees("origin.lon_deg", raw.get("lon_deg"), 180)
    alt = raw.get("alt_m", 0.0)
    if isinstance(alt, bool) or not isinstance(alt, int | float) or not math.isfinite(alt):
        raise ValueError(f"origin.alt_m: must be a finite number, m (got {alt!r})")
    return lat, lon, float(alt)


def _degrees(field: str, v: Any, limit: float) -> float:
    if v is None:
        raise ValueError(f"{field}: required")
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ValueError(f"{field}: must be a finite number of degrees (got {v!r})")
    if not -limit <= v <= limit:
        raise ValueError(f"{field}: {v} outside [-{limit:g}, {limit:g}]")
    return float(v)


def _resolve_position(item: dict[str, Any], origin: tuple[float, float, float] | None,
                      where: str) -> dict[str, Any]:
    """A UAV or emitter with lat_deg/lon_deg given its local x/y (kept if given and agreeing)."""
    if "lat_deg" not in item and "lon_deg" not in item:
        return item
    for a, b in (("lat_deg", "lon_deg"), ("lon_deg", "lat_deg")):
        if a in item and b not in item:
            raise ValueError(f"{where}.{b}: required with {a}")
    if origin is None:
        raise ValueError(f"{where}.lat_deg: a geodetic position needs origin = "
                         "{lat_deg, lon_deg} (the tangent point of the local plane)")
    lat = _degrees(f"{where}.lat_deg", item["lat_deg"], 90)
    lon = _degrees(f"{where}.lon_deg", item["lon_deg"], 180)
    from hmpc.core.geodesy import to_local

    ex, ny = (float(v) for v in to_local(lat, lon, *origin))
    out = dict(item)
    for key, local in (("x", ex), ("y", ny)):
        given = item.get(key)
        if given is None:
            out[key] = local
        elif (isinstance(given, int | float) and not isinstance(given, bool)
              and abs(given - local) > GEODETIC_TOLERANCE_M):
            raise ValueError(
                f"{where}.{key}: {given} m disagrees with lat_deg/lon_deg ({lat}, {lon}), "
                f"which give {local:.3f} m at the origin; give one or the other")
    return out


def _finite_seconds(field: str, v: Any) -> float:
    """A time given by a shorthand field: a finite number >= 0, s."""
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ValueError(f"{field}: must be a finite number of seconds (got {v!r})")
    if v < 0:
        raise ValueError(f"{field}: must be >= 0 (got {v})")
    return float(v)


def _zone_contains(z: NoFlyZone, x: float, y: float) -> bool:
    if any((x - c.x) ** 2 + (y - c.y) ** 2 < c.radius**2 for c in z.circles):
        return True
    if not z.polygons:
        return False
    from shapely.geometry import Point, Polygon  # only where polygons are given (start-up time)

    p = Point(x, y)
    return any(Polygon(pg).contains(p) for pg in z.polygons)


def format_validation_error(err: ValidationError, source: str) -> str:
    """One line per problem: ``source: field.path: message``."""
    lines = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"])
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            msg = "unknown field"
        msg = msg.removeprefix("Value error, ")
        # Cross-field checks name their field(s) in the message itself.
        lines.append(f"{source}: {loc}: {msg}" if loc else f"{source}: {msg}")
    return "\n".join(lines)


def parse_scenario(data: dict[str, Any], source: str = "scenario",
                   base_dir: Path | str | None = None) -> Scenario:
    """Validate a mapping into a :class:`Scenario`; raise :class:`ScenarioError` on failure.

    ``base_dir``: where relative ``no_fly_zones_geojson`` files are (the scenario file's
    directory; default the working directory).
    """
    try:
        return Scenario.model_validate(data, context={"base_dir": base_dir})
    except ValidationError as err:
        raise ScenarioError(format_validation_error(err, source)) from None


def builtin_names() -> list[str]:
    """Names of the built-in scenarios."""
    root = resources.files("hmpc") / "scenarios"
    return sorted(p.name.removesuffix(".toml") for p in root.iterdir() if p.name.endswith(".toml"))


def builtin_text(name: str) -> str:
    """The TOML text of a built-in scenario."""
    return (resources.files("hmpc") / "scenarios" / f"{name}.toml").read_text(encoding="utf-8")


DEFAULT_SCENARIO = "thesis-5.5"


def load_scenario(spec: str | Path | None = None) -> Scenario:
    """Load a scenario from a file path, a built-in name, or (None) the default built-in.

    Raises
    ------
    ScenarioError
        Missing or unreadable file, invalid TOML/JSON, or a field that fails validation.
    """
    if spec is None:
        spec = DEFAULT_SCENARIO
    spec_s = str(spec)
    if spec_s in builtin_names():
        return _parse_text(builtin_text(spec_s), "toml", spec_s)
    path = Path(spec_s)
    if not path.exists():
        raise ScenarioError(
            f"{spec_s}: no such file, and not a built-in scenario "
            f"(built-ins: {', '.join(builtin_names())})"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ScenarioError(f"{spec_s}: cannot read file ({err})") from None
    kind = "json" if path.suffix.lower() == ".json" else "toml"
    return _parse_text(text, kind, spec_s, base_dir=path.parent)


def _parse_text(text: str, kind: str, source: str,
                base_dir: Path | str | None = None) -> Scenario:
    try:
        data = json.loads(text) if kind == "json" else tomllib.loads(text)
    except json.JSONDecodeError as err:
        raise ScenarioError(f"{source}: invalid JSON: {err}") from None
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{source}: invalid TOML: {err}") from None
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: the top level must be a table/object")
    return parse_scenario(data, source, base_dir=base_dir)


def schema() -> dict[str, Any]:
    """The JSON schema of a scenario file."""
    return Scenario.model_json_schema()
