"""The root of the scenario configuration: the :class:`Scenario` model, its cross-field
checks, and :func:`parse_scenario`.

A scenario file is TOML (JSON is accepted too).  It is validated with pydantic into a
:class:`Scenario` in which every default is resolved, so ``scenario.json`` written next to
a run reproduces it exactly.  Fields in degrees end in ``_deg``; everything else is SI.

Where the thesis gives no value the default is a documented choice (see the field
descriptions, which also appear in ``hmpc schema``).  The sections are in their own
modules: hmpc.config.world (origin, zones, UAVs, emitters), .sensor, .tracker, .planner,
.control (dynamics, controller), .numerics, .delays; hmpc.config.geodetic resolves
lat/lon inputs, hmpc.config.load reads files and built-ins.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, ValidationError, ValidationInfo, model_validator

from hmpc.config.control import LOOKAHEAD_FIELDS, Controller, Dynamics
from hmpc.config.delays import Delays
from hmpc.config.geodetic import resolve_geodetic
from hmpc.config.numerics import Numerics
from hmpc.config.planner import Planner
from hmpc.config.platforms import Mixed
from hmpc.config.sensor import Sensor
from hmpc.config.tracker import Tracker
from hmpc.config.world import Emitter, NoFlyZone, Origin, Uav
from hmpc.core.geometry import Zones, make_zones
from hmpc.core.schema import (
    Duration,
    Length,
    ScenarioError,
    Seed,
    _DropNone,
    format_validation_error,
)
from hmpc.sensors.es.config import EsConfig
from hmpc.sensors.registry import kinds
from hmpc.tracking.config import KalmanConfig


class Scenario(_DropNone):
    """A complete, validated scenario."""

    _drop_none = ("origin", "no_fly_zones_geojson", "delays", "epoch", "mixed")

    name: str = "custom"
    description: str = ""
    reconstructed: list[str] = Field(
        default_factory=list,
        description="fields whose values the thesis does not give and that were reconstructed",
    )
    duration_s: Duration = Field(1500.0, description="simulated time, s")
    seed: Seed = Field(1, description="master random seed")
    localize_threshold_m: Length = Field(
        500.0, description="an emitter is localized once its position error stays below this, m"
    )
    record_interval_s: Duration = Field(1.0, description="recorder sampling interval, s")
    record_commands: bool = Field(
        True,
        description=(
            "write commands.parquet: each controller tick's command, option, status and the "
            "cost terms C_E, C_d, C_v, C_R of the chosen option (not in the thesis; false: "
            "leave it out)"))
    truth_accel_interval_s: Duration = Field(
        1.0, description="emitters' truth acceleration is constant over intervals of this, s"
    )
    ospa_cutoff_m: Length = Field(
        2000.0, description="OSPA cutoff c, m (summary.json with tracker.association = 'gnn')")
    ospa_order: float = Field(
        2.0, ge=1.0, le=10.0,
        description="OSPA order p (summary.json with tracker.association = 'gnn')")
    pcrlb: Literal["exact", "mean"] = Field(
        "exact",
        description=(
            "the PCRLB of summary.json and tracks.parquet (not in the thesis): exact adds, "
            "for a fix whose R depends on the range (the ES sensor), the Gaussian "
            "Slepian-Bangs information of that dependence to R^-1; mean keeps R^-1 alone "
            "(the bound before issue 31, 2-3 % higher)"))
    sensor: Sensor = Field(default_factory=EsConfig)
    tracker: Tracker = Field(default_factory=KalmanConfig)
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
    mixed: Mixed | None = Field(
        None,
        description=(
            "a mixed team (issue 33, thesis 7.2 c; hmpc.config.platforms): optical, jammer and "
            "manned-aircraft groups beside the ES UAVs, and the threat; absent: the ES team "
            "alone"),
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
    epoch: str | None = Field(
        None,
        description=(
            "the UTC time of t = 0, ISO 8601 (e.g. 2026-06-01T12:00:00Z), for time-tagged "
            "exports (CZML); absent: hmpc export czml needs --epoch or says it uses a "
            "placeholder"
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

    @model_validator(mode="after")
    def _epoch_is_iso(self) -> Scenario:
        if self.epoch is not None:
            from hmpc.core.checks import parse_utc

            parse_utc(self.epoch, "epoch", require_zone=True)
        return self

    @model_validator(mode="before")
    @classmethod
    def _legacy_fields(cls, data: Any) -> Any:
        """Older files: the look-ahead settings under ``dynamics`` (now ``controller``'s),
        and ``emitters[].beamwidth_deg``, which no model reads (accepted, dropped).
        """
        if not isinstance(data, dict):
            return data
        data = dict(data)
        _lookahead_to_controller(data)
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
        return resolve_geodetic(data, (info.context or {}).get("base_dir"))

    @model_validator(mode="after")
    def _sensor_tracker(self) -> Scenario:
        # every sensor kind checks its pairing (hmpc.sensors.registry), in kind order
        for k in kinds():
            if k.check is not None:
                k.check(self)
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
    def _mixed(self) -> Scenario:
        mx = self.mixed
        if mx is None:
            return self
        radars = {e.id for e in self.emitters if e.kind == "radar"}
        if mx.threat_emitter not in radars:
            raise ValueError(
                f"mixed.threat_emitter: {mx.threat_emitter} is not the id of a radar emitter "
                f"(radars: {sorted(radars)})")
        clash = {u.id for u in self.uavs} & {m.id for g in mx.platforms for m in g.members}
        if clash:
            raise ValueError(f"mixed.platforms: member ids {sorted(clash)} are also uavs ids")
        if self.delays is not None:
            raise ValueError("mixed: not with [delays] (the platforms act at once)")
        zones = self.zones()
        if not zones.empty:
            from hmpc.core.geometry import contains

            margin = self.controller.nfz_margin_m
            for gi, g in enumerate(mx.platforms):
                for mi, m in enumerate(g.members):
                    if bool(contains(zones, (m.x, m.y), margin)):
                        raise ValueError(
                            f"mixed.platforms[{gi}].members[{mi}]: platform {m.id} starts "
                            f"inside a no-fly zone or within controller.nfz_margin_m of one")
        threat = next(e for e in self.emitters if e.id == mx.threat_emitter)
        hold = mx.lethal_range_m + mx.hold_margin_m
        for gi, g in enumerate(mx.platforms):
            for mi, m in enumerate(g.members):
                if g.kind == "aircraft" and math.hypot(m.x - threat.x, m.y - threat.y) < hold:
                    raise ValueError(
                        f"mixed.platforms[{gi}].members[{mi}]: the aircraft starts "
                        f"{math.hypot(m.x - threat.x, m.y - threat.y):.0f} m from the threat, "
                        f"within mixed.lethal_range_m + mixed.hold_margin_m ({hold:.0f} m)")
        if self.tracker.model != "kalman" or self.tracker.association != "perfect":
            raise ValueError(
                "mixed: needs tracker.model = 'kalman' and tracker.association = 'perfect' "
                f"(got {self.tracker.model!r}, {self.tracker.association!r}): the platforms' "
                "bearings and fixes update the threat's Kalman track")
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
        _check_unique(self)
        _check_starts_outside_zones(self)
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


def _lookahead_to_controller(data: dict[str, Any]) -> None:
    """Move the look-ahead settings an older file gives under ``dynamics`` to ``controller``."""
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


def _check_unique(scn: Scenario) -> None:
    """At least one UAV and one emitter; ids and zone names unique."""
    if not scn.uavs:
        raise ValueError("uavs: at least one UAV is needed")
    if not scn.emitters:
        raise ValueError("emitters: at least one emitter is needed")
    for label, items in (("uavs", scn.uavs), ("emitters", scn.emitters)):
        ids = [it.id for it in items]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise ValueError(f"{label}: duplicate id {dup[0]}")
    names = [z.name for z in scn.no_fly_zones]
    dupz = sorted({n for n in names if names.count(n) > 1})
    if dupz:
        raise ValueError(f"no_fly_zones: duplicate name {dupz[0]!r}")


def _check_starts_outside_zones(scn: Scenario) -> None:
    """Every UAV starts outside every no-fly zone."""
    for k, u in enumerate(scn.uavs):
        for z in scn.no_fly_zones:
            if _zone_contains(z, u.x, u.y):
                raise ValueError(
                    f"uavs[{k}] (id {u.id}) starts inside no-fly zone {z.name!r} at "
                    f"({u.x}, {u.y})"
                )


def _zone_contains(z: NoFlyZone, x: float, y: float) -> bool:
    if any((x - c.x) ** 2 + (y - c.y) ** 2 < c.radius**2 for c in z.circles):
        return True
    if not z.polygons:
        return False
    from shapely.geometry import Point, Polygon  # only where polygons are given (start-up time)

    p = Point(x, y)
    return any(Polygon(pg).contains(p) for pg in z.polygons)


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


def scenario_warnings(scn: Scenario) -> list[str]:
    """Every warning about a valid scenario (stderr of ``hmpc run``, ``summary.json``'s
    ``warnings``): GeoJSON zones far from the field, likely in [lat, lon] order
    (:func:`hmpc.config.geozones.far_zones`), then passages narrower than a fixed-wing turn
    (:func:`hmpc.control.safety.narrow_passages`).
    """
    from hmpc.config.geozones import far_zones
    from hmpc.control.safety import narrow_passages

    return [*far_zones(scn), *narrow_passages(scn)]
