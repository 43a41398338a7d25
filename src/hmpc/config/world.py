"""The scenario's world: the geodetic origin, no-fly zones, UAVs and emitters (truth).

Positions are local metres (x east, y north of the origin in a geodetic scenario, whose
lat/lon inputs hmpc.config.geodetic resolves before these models validate).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator

from hmpc.core.limits import TIME
from hmpc.core.schema import (
    AccelSigma,
    Altitude,
    Angle,
    Coordinate,
    Duration,
    Id,
    Length,
    NonNegative,
    Power,
    ScanRate,
    Speed,
    Time,
    TurnRate,
    Velocity,
    _DropNone,
    _Model,
)

#: A polygon vertex [x, y], m (a list in TOML and JSON).
Vertex = Annotated[tuple[Coordinate, Coordinate], Field(strict=False)]
#: An emitter's on window [start, end), s; end None: on until the end of the run.
Window = Annotated[tuple[Time, Time | None], Field(strict=False)]


class Origin(_Model):
    """The tangent point of a geodetic scenario (hmpc.core.geodesy; not in the thesis)."""

    lat_deg: float = Field(ge=-90, le=90, description="latitude, deg (WGS84)")
    lon_deg: float = Field(ge=-180, le=180, description="longitude, deg (WGS84)")
    alt_m: Altitude = Field(0.0, description="height of the tangent point above the ellipsoid, m")


class Circle(_Model):
    """A circular part of a no-fly zone."""

    x: Coordinate = Field(description="centre x, m")
    y: Coordinate = Field(description="centre y, m")
    radius: Length = Field(description="radius, m")


class NoFlyZone(_DropNone):
    """A no-fly zone: the union of its circles and simple polygons (thesis 4.4.1, 4.4.4)."""

    _drop_none = ("source",)

    name: str = Field(min_length=1, description="the zone's name: unique, not blank")
    circles: list[Circle] = Field(default_factory=list)
    polygons: list[list[Vertex]] = Field(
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

    @field_validator("name")
    @classmethod
    def _named(cls, v: str) -> str:
        if not v.strip():
            raise ValueError("a zone needs a name (messages, tables and plots name it)")
        return v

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

    _drop_none = ("lat_deg", "lon_deg", "course_deg", "altitude_m")

    id: Id
    x: Coordinate = Field(description="start x, m (east of origin in a geodetic scenario)")
    y: Coordinate = Field(description="start y, m (north of origin in a geodetic scenario)")
    lat_deg: float | None = Field(
        None, ge=-90, le=90,
        description="start latitude, deg (WGS84), with lon_deg instead of x/y; needs origin")
    lon_deg: float | None = Field(
        None, ge=-180, le=180,
        description="start longitude, deg (WGS84), with lat_deg instead of x/y; needs origin")
    heading_deg: Angle = Field(90.0, description="start heading, deg from +x (east) CCW")
    course_deg: Angle | None = Field(
        None, description="start course, deg from true north clockwise (aviation's), "
                          "instead of heading_deg; needs origin")
    speed: Speed = Field(30.0, description="cruise speed v_M, m/s (thesis: 30)")
    altitude_m: Altitude | None = Field(
        None, description=("flight height above the ellipsoid for the CZML export, m (the "
                           "simulation is planar; absent: 1000 m)"))


class Manoeuvre(_Model):
    """A planned change of an emitter's nominal velocity (hmpc.world.manoeuvres; not in the
    thesis).
    """

    kind: Literal["turn", "velocity"] = Field(
        description="turn: rotate the velocity at rate_deg_s; velocity: ramp to (vx, vy)")
    start_s: Time = Field(description="start time, s")
    duration_s: Duration = Field(description="length, s")
    rate_deg_s: TurnRate = Field(
        0.0, description="turn: turn rate, deg/s (positive: counter-clockwise)")
    vx: Velocity = Field(0.0, description="velocity: target velocity x, m/s (0 and 0: stop)")
    vy: Velocity = Field(0.0, description="velocity: target velocity y, m/s")

    @model_validator(mode="after")
    def _finite(self) -> Manoeuvre:
        for name in ("start_s", "duration_s", "rate_deg_s", "vx", "vy"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite")
        if self.kind == "turn" and self.rate_deg_s == 0:
            raise ValueError("a turn needs a non-zero rate_deg_s")
        return self


#: The default on windows of an emitter: from 0 to the end of the run, s.
_ALWAYS_ON: list[tuple[float, float | None]] = [(0.0, None)]


def _finite_seconds(field: str, v: Any) -> float:
    """A time given by a shorthand field: a finite number >= 0, s."""
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ValueError(f"{field}: must be a finite number of seconds (got {v!r})")
    if v < 0:
        raise ValueError(f"{field}: must be >= 0 (got {v})")
    problem = TIME.problem(v)
    if problem is not None:
        raise ValueError(f"{field}: {problem}")
    return float(v)


class Emitter(_DropNone):
    """One emitter (truth): a scanning radar, or a bursty omnidirectional comms transmitter."""

    _drop_none = ("lat_deg", "lon_deg", "course_deg")

    id: Id
    kind: Literal["radar", "comms"] = Field(
        "radar",
        description=(
            "radar: a mechanically scanned radar, detected when its main beam sweeps over a "
            "UAV (thesis 4.1); comms: an omnidirectional transmitter radiating in random "
            "bursts, detected by every UAV in range during a burst (hmpc.world.bursts, not in the "
            "thesis; scan_rate_deg_s unused)"
        ),
    )
    x: Coordinate = Field(description="start x, m (east of origin in a geodetic scenario)")
    y: Coordinate = Field(description="start y, m (north of origin in a geodetic scenario)")
    lat_deg: float | None = Field(
        None, ge=-90, le=90,
        description="start latitude, deg (WGS84), with lon_deg instead of x/y; needs origin")
    lon_deg: float | None = Field(
        None, ge=-180, le=180,
        description="start longitude, deg (WGS84), with lat_deg instead of x/y; needs origin")
    vx: Velocity = Field(0.0, description="initial velocity x, m/s")
    vy: Velocity = Field(0.0, description="initial velocity y, m/s")
    accel_sigma: AccelSigma = Field(
        0.01,
        description=(
            "truth piecewise-constant white-noise acceleration, m/s^2 per axis (thesis: not "
            "given; 0.01 keeps a 5 m/s emitter 'slowly moving': ~0.4 m/s drift in 25 min)"
        ),
    )
    scan_rate_deg_s: ScanRate = Field(
        72.0, description="mechanical scan rate, deg/s (thesis: 72)")
    power_dbm: Power = Field(
        80.0,
        description=(
            "sensor.model = 'received-power': the emitter's power P_t, dBm, as received at the "
            "1 m reference distance (EIRP less the 1 m path loss, with the receiver's gain; "
            "truth, unknown to the tracker; 80 dBm: a 1 MW, 32 dBi radar's main beam, 122 dBm "
            "EIRP less the 42 dB free-space loss of the first metre at 3 GHz; "
            "hmpc.sensors.power.model)"
        ),
    )
    windows: list[Window] = Field(
        default_factory=lambda: _ALWAYS_ON.copy(),
        min_length=1,
        description=(
            "times the emitter radiates, s: sorted, non-overlapping [start, end) pairs, e.g. "
            "[[0, 600], [900, 1800]]; the last end may be omitted ([900]) or null: on until "
            "the end of the run (default [[0, null]]: always on)"
        ),
    )
    burst_interval_s: Duration = Field(
        30.0,
        description=(
            "comms: mean time between burst starts, s (a Poisson process: exponential gaps)"
        ),
    )
    burst_length_s: Duration = Field(
        3.0, description="comms: mean burst length, s (exponential, independent of the gaps)"
    )
    dwell_s: Duration | None = Field(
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
