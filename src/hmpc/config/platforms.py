"""The ``[mixed]`` section: a mixed team's platforms and the threat (issue 33; thesis
section 7.2 c names the platforms; every model here is hmpc's, docs/mixed-platforms.md).

The ES UAVs stay the scenario's ``uavs`` (the thesis's hierarchical team, one sensor and
one dynamics model).  ``mixed.platforms`` adds groups, each of one kind (``optical``,
``jammer``, ``aircraft``) with its own dynamics (``idealized``: chapter 4's heading options
and stop; ``fixed-wing``: chapter 5's coordinated turns with the Algorithm 5.1 look-ahead
and the loiter terminal set) and its own controller options; the arrays over a group's
members are vectorized.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, model_validator

from hmpc.core.schema import Angle, Coordinate, Duration, Id, Length, Positive, Speed, _Model
from hmpc.sensors.optical.model import OpticalSensor
from hmpc.sensors.radar.model import ActiveRadar
from hmpc.world.threat import ThreatRadar

__all__ = ["KIND_CODES", "PHASES", "Costs", "Member", "Mixed", "OpticalConfig",
           "PlatformGroup", "RadarConfig", "ThreatConfig"]

#: ``platforms.parquet``'s and ``looks.parquet``'s ``kind`` codes.
KIND_CODES = {"optical": 0, "jammer": 1, "aircraft": 2}
#: The aircraft's phases (``platforms.parquet``'s ``phase``), by code.
PHASES = ("hold", "ingress", "egress")


class Member(_Model):
    """One platform of a group: its id and start state."""

    id: Id
    x: Coordinate = Field(description="start x, m")
    y: Coordinate = Field(description="start y, m")
    heading_deg: Angle = Field(90.0, description="start heading, deg from +x (east) CCW")


class OpticalConfig(_Model):
    """The optical sensor of kind ``optical`` (hmpc.sensors.optical.model)."""

    bearing_sigma_mrad: Positive = Field(
        1.0, le=100.0, description="1-sigma bearing error, mrad")
    fov_deg: Positive = Field(4.0, lt=180.0, description="full field of view, deg")
    max_range_m: Length = Field(20000.0, description="line-of-sight range, m")
    frame_interval_s: Duration = Field(
        1.0, description="time between reported bearings while the track is in view, s")
    intended_range_m: Length = Field(
        12000.0,
        description=("the range it is cued to observe from, m: the planner cues it to a track "
                     "once that track's 95 % ellipse fits the field of view there"))

    def model(self) -> OpticalSensor:
        """The sensor (SI units)."""
        return OpticalSensor(bearing_sigma=self.bearing_sigma_mrad * 1e-3,
                             half_fov=math.radians(self.fov_deg) / 2,
                             max_range=self.max_range_m, frame_interval=self.frame_interval_s)


class RadarConfig(_Model):
    """The aircraft's active radar (hmpc.sensors.radar.model)."""

    range_sigma_m: Length = Field(30.0, description="1-sigma range error, m")
    bearing_sigma_deg: Positive = Field(0.2, le=10.0, description="1-sigma bearing error, deg")
    max_range_m: Length = Field(150000.0, description="range against the threat, m")
    min_revisit_s: Duration = Field(2.0, description="shortest time between looks, s")
    revisit_threshold_m: Length = Field(
        40.0,
        description=("adaptive revisit: look again once the track's predicted 95 % "
                     "semi-major axis exceeds this, m"))

    def model(self) -> ActiveRadar:
        """The radar (SI units)."""
        return ActiveRadar(range_sigma=self.range_sigma_m,
                           bearing_sigma=math.radians(self.bearing_sigma_deg),
                           max_range=self.max_range_m, min_revisit=self.min_revisit_s,
                           revisit_threshold=self.revisit_threshold_m)


class PlatformGroup(_Model):
    """One group of platforms of one kind, dynamics and controller options."""

    kind: Literal["optical", "jammer", "aircraft"] = Field(
        description=("optical: a UAV with an optical bearing sensor; jammer: a UAV with a noise "
                     "jammer; aircraft: the manned aircraft with its active radar"))
    dynamics: Literal["idealized", "fixed-wing"] = Field(
        "idealized",
        description=("idealized: chapter 4's heading options (and stop), straight segments "
                     "checked against the zones; fixed-wing: chapter 5's coordinated turns with "
                     "the Algorithm 5.1 look-ahead and the loiter terminal set"))
    speed: Speed = Field(30.0, description="cruise speed, m/s")
    update_interval_s: Duration = Field(
        1.0, description="the group's controller interval T, s (fixed-wing: thesis 3 s)")
    heading_increment_deg: Positive = Field(
        15.0, le=180.0, description="idealized: heading-change options every this, deg")
    max_accel: Positive = Field(
        5.0, le=100.0, description="fixed-wing: largest transverse acceleration, m/s^2")
    members: list[Member] = Field(min_length=1, description="the group's platforms")
    optical: OpticalConfig = Field(default_factory=OpticalConfig,
                                   description="kind optical: the sensor")
    radar: RadarConfig = Field(default_factory=RadarConfig,
                               description="kind aircraft: its radar")


class ThreatConfig(_Model):
    """The threat radar against the aircraft (hmpc.world.threat)."""

    snr_ref_db: float = Field(
        12.77, ge=-50.0, le=100.0,
        description=("the aircraft's single-look SNR at ref_range_m, dB (12.77: P_d = 0.5 at "
                     "P_fa = 1e-6)"))
    ref_range_m: Length = Field(80000.0, description="reference range of the radar equation, m")
    jnr_ref_db: float = Field(
        30.0, ge=-50.0, le=100.0,
        description="the jammer's JNR at the radar from ref_range_m in its main beam, dB")
    sidelobe_db: float = Field(-30.0, ge=-80.0, lt=0.0,
                               description="sidelobe gain relative to the main beam, dB")
    beamwidth_deg: Positive = Field(3.0, le=90.0, description="main beam width, deg")
    p_fa: float = Field(1e-6, gt=0.0, lt=1.0, description="false-alarm probability per look")


class Costs(_Model):
    """Weights of the platform controllers' one-step costs (hmpc.control.platforms)."""

    k_lambda: Positive = Field(
        1.0, description="optical: C_E = k_lambda lambda_max, 1/m^2")
    k_d: float = Field(1e-4, ge=0.0, description="path: C_d = k_d d^2 from the leg, 1/m^2")
    k_v: float = Field(1.0, ge=0.0, description="path: C_v = k_v v_diff^2, s^2/m^2")
    k_js: float = Field(
        50.0, ge=0.0, description="jammer: C_J = -k_js (J/S in dB, floored at -30 dB)")
    k_align: float = Field(
        500.0, ge=0.0,
        description=("jammer: C_A = k_align (theta / half beamwidth)^2, theta the angle at the "
                     "threat between the jammer and the aircraft (a pull to the beam's centre)"))
    k_mask: float = Field(
        2000.0, ge=0.0, description="jammer: C_M = k_mask per ES UAV it would mask")
    k_exposure: float = Field(
        1e5, ge=0.0, description="aircraft: C_X = k_exposure times the hazard rate, s")


class Mixed(_Model):
    """A mixed team (issue 33): platform groups beside the ES UAVs, and the threat."""

    threat_emitter: Id = Field(description="the emitter (a radar) that is the threat, by id")
    team: Literal["mixed", "es-only"] = Field(
        "mixed",
        description=("mixed: every group; es-only: the same scenario with the ES UAVs alone "
                     "informing the track, the aircraft passive (radar off) and no optical or "
                     "jammer group (the campaign's baseline)"))
    strike_accuracy_m: Length = Field(
        60.0, description="localized: the track's 95 % semi-major axis at most this, m")
    lethal_range_m: Length = Field(
        30000.0, description="the threat's lethal range against the aircraft, m")
    release_range_m: Length = Field(
        20000.0, description="the aircraft's weapon-release range from the threat, m")
    js_required_db: float = Field(
        3.0, ge=-30.0, le=60.0,
        description="jammed: J/S along the aircraft's line of sight at least this, dB")
    release_tolerance_m: Length = Field(
        500.0, description="released: the aircraft within this of the release range, m")
    jam_standoff_m: Length = Field(
        2000.0, description="the jammer's station at least this far from the threat, m")
    hold_margin_m: Length = Field(
        3000.0,
        description=("the aircraft holds this far outside the lethal range inflated by the "
                     "track's 3-sigma semi-major axis, m, until cleared"))
    mask_deg: Positive = Field(
        3.0, le=90.0,
        description=("a radiating jammer within this of the threat's bearing, as an ES UAV sees "
                     "them, masks the threat from that UAV, deg"))
    threat: ThreatConfig = Field(default_factory=ThreatConfig)
    costs: Costs = Field(default_factory=Costs)
    platforms: list[PlatformGroup] = Field(default_factory=list)

    @model_validator(mode="after")
    def _groups(self) -> Mixed:
        ids = [m.id for g in self.platforms for m in g.members]
        if len(set(ids)) != len(ids):
            raise ValueError("mixed.platforms: member ids must be unique")
        n_air = sum(len(g.members) for g in self.platforms if g.kind == "aircraft")
        if n_air > 1:
            raise ValueError(f"mixed.platforms: at most one aircraft (got {n_air})")
        if self.release_range_m >= self.lethal_range_m:
            raise ValueError(
                f"mixed.release_range_m ({self.release_range_m}) must be below "
                f"mixed.lethal_range_m ({self.lethal_range_m}): else the rule never binds")
        for g in self.platforms:
            if g.kind == "optical" and g.optical.intended_range_m > g.optical.max_range_m:
                raise ValueError("mixed.platforms: optical.intended_range_m exceeds "
                                 "optical.max_range_m")
        return self

    def groups(self) -> list[PlatformGroup]:
        """The groups this team flies: all (``mixed``), or the aircraft alone
        (``es-only``).
        """
        if self.team == "mixed":
            return list(self.platforms)
        return [g for g in self.platforms if g.kind == "aircraft"]

    @property
    def half_beamwidth(self) -> float:
        """Half the threat's main beam, rad."""
        return math.radians(self.threat.beamwidth_deg) / 2

    def threat_radar(self, scan_rate_deg_s: float) -> ThreatRadar:
        """The threat radar of :attr:`threat` (dB to linear), one look per scan of the
        threat emitter's ``scan_rate_deg_s``.
        """
        th = self.threat
        return ThreatRadar(snr_ref=10 ** (th.snr_ref_db / 10),
                           jnr_ref=10 ** (th.jnr_ref_db / 10), ref_range=th.ref_range_m,
                           sidelobe=10 ** (th.sidelobe_db / 10),
                           half_beamwidth=self.half_beamwidth, p_fa=th.p_fa,
                           scan_period=360.0 / scan_rate_deg_s)
