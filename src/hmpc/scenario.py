"""Scenario configuration: validated models, loading from TOML/JSON, built-in scenarios.

A scenario file is TOML (JSON is accepted too).  It is validated with pydantic into a
:class:`Scenario` in which every default is resolved, so ``scenario.json`` written next to
a run reproduces it exactly.  Fields in degrees end in ``_deg``; everything else is SI.

Where the thesis gives no value the default is a documented choice (see the field
descriptions, which also appear in ``hmpc schema``).
"""

from __future__ import annotations

import json
import tomllib
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator
from shapely.geometry import Point, Polygon
from shapely.validation import explain_validity

from hmpc.geometry import Zones, make_zones

Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]


class ScenarioError(ValueError):
    """A scenario that cannot be loaded or is invalid; the message names the field."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Circle(_Model):
    """A circular part of a no-fly zone."""

    x: float = Field(description="centre x, m")
    y: float = Field(description="centre y, m")
    radius: Positive = Field(description="radius, m")


class NoFlyZone(_Model):
    """A no-fly zone: the union of its circles and simple polygons (thesis 4.4.1, 4.4.4)."""

    name: str
    circles: list[Circle] = Field(default_factory=list)
    polygons: list[list[tuple[float, float]]] = Field(
        default_factory=list, description="simple polygons, each a list of [x, y] vertices, m"
    )

    @field_validator("polygons")
    @classmethod
    def _simple_polygons(
        cls, v: list[list[tuple[float, float]]]
    ) -> list[list[tuple[float, float]]]:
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


class Uav(_Model):
    """One UAV with its ES sensor."""

    id: int = Field(ge=0)
    x: float = Field(description="start x, m")
    y: float = Field(description="start y, m")
    heading_deg: float = Field(90.0, description="start heading, deg from +x (east) CCW")
    speed: Positive = Field(30.0, description="cruise speed v_M, m/s (thesis: 30)")


class Emitter(_Model):
    """One scanning radar emitter (truth)."""

    id: int = Field(ge=0)
    x: float = Field(description="start x, m")
    y: float = Field(description="start y, m")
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
    beamwidth_deg: Positive = Field(4.0, description="main-beam width, deg (thesis: 4)")
    on_s: NonNegative = Field(0.0, description="time the emitter switches on, s")
    off_s: float | None = Field(None, description="time the emitter switches off, s (none: never)")

    @model_validator(mode="after")
    def _on_before_off(self) -> Emitter:
        if self.off_s is not None and self.off_s <= self.on_s:
            raise ValueError(f"off_s ({self.off_s}) must be after on_s ({self.on_s})")
        return self


class Sensor(_Model):
    """The ES sensor carried by every UAV (thesis 4.6.1)."""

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


class Tracker(_Model):
    """The centralized tracker: one Kalman filter per emitter (thesis 4.3)."""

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
    lookahead: Literal["dfs", "hard-turns", "none"] = Field(
        "dfs",
        description=(
            "fixed-wing no-fly-zone look-ahead: Algorithm 5.1 depth-first search, its simple "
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
        description="probability of the error ellipse whose major axis is reported (thesis: P_e)",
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


class Scenario(_Model):
    """A complete, validated scenario."""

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
    sensor: Sensor = Field(default_factory=Sensor)
    tracker: Tracker = Field(default_factory=Tracker)
    planner: Planner = Field(default_factory=Planner)
    dynamics: Dynamics = Field(default_factory=Dynamics)
    controller: Controller = Field(default_factory=Controller)
    uavs: list[Uav]
    emitters: list[Emitter]
    no_fly_zones: list[NoFlyZone] = Field(default_factory=list)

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
        """A re-validated copy with top-level or dotted (``controller.name``) fields replaced."""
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


def _zone_contains(z: NoFlyZone, x: float, y: float) -> bool:
    p = Point(x, y)
    return any((x - c.x) ** 2 + (y - c.y) ** 2 < c.radius**2 for c in z.circles) or any(
        Polygon(pg).contains(p) for pg in z.polygons
    )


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


def parse_scenario(data: dict[str, Any], source: str = "scenario") -> Scenario:
    """Validate a mapping into a :class:`Scenario`; raise :class:`ScenarioError` on failure."""
    try:
        return Scenario.model_validate(data)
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
    return _parse_text(text, kind, spec_s)


def _parse_text(text: str, kind: str, source: str) -> Scenario:
    try:
        data = json.loads(text) if kind == "json" else tomllib.loads(text)
    except json.JSONDecodeError as err:
        raise ScenarioError(f"{source}: invalid JSON: {err}") from None
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{source}: invalid TOML: {err}") from None
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: the top level must be a table/object")
    return parse_scenario(data, source)


def schema() -> dict[str, Any]:
    """The JSON schema of a scenario file."""
    return Scenario.model_json_schema()
