"""The controller as an online component: what a real system delivers in, commands out.

:class:`OnlineController` runs the same :class:`~hmpc.sim.mission.Mission` as the simulation
(tracker, planner every T_P, controller per tick) on UAV states and ES detections that
arrive from outside, in time order.  ``hmpc serve`` (:mod:`hmpc.app.commands.serve`) exposes
it as JSON lines (README, "The controller online").

Fed the UAV states and detections of a simulated run (``simulate(..., messages=True)``),
it returns that run's commands bit for bit.  For that, the messages may carry angles in
radians (``heading_rad``, ``bearing_rad``) beside or instead of the degree fields: a
degree value does not convert back to the same radian float in every case.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hmpc.config.scenario import Scenario
from hmpc.control import status
from hmpc.core.arrays import FloatArray
from hmpc.core.checks import is_integer, require_degrees, require_finite
from hmpc.core.components import Command
from hmpc.core.geodesy import course_at, heading_at, to_local
from hmpc.core.geometry import Zones, contains
from hmpc.core.linalg import matmul, solve
from hmpc.core.measurement import Measurement
from hmpc.sensors.es.kind import range_fix
from hmpc.sensors.es.model import fix
from hmpc.sensors.registry import kind
from hmpc.sim.assembly import Components, assemble
from hmpc.sim.mission import Mission
from hmpc.world.dynamics import UavState, heading_of

#: Chi-square gate (2 degrees of freedom, 99 %) of the nearest-track association used for
#: detections that arrive without an emitter label.
GATE_CHI2 = 9.21


#: The default largest step of ``t`` between two calls, s (``hmpc serve --max-time-jump``).
MAX_TIME_JUMP_S = 3600.0
#: The default longest time without a UAV's state before its commands are ``stale``, s
#: (``hmpc serve --max-state-age``): a few seconds of a 1-10 Hz telemetry stream lost,
#: beyond which dead reckoning at 30 m/s is off by hundreds of metres.
MAX_STATE_AGE_S = 10.0


class OnlineController:
    """Commands for a scenario's UAVs from observed states and detections.

    Parameters
    ----------
    scenario : Scenario
        UAVs (ids, speeds, start states), zones, sensor, planner and controller settings.
    parts : Components, optional
        Default :func:`hmpc.sim.assembly.assemble` of ``scenario``.

    max_time_jump_s : float, s
        The largest step of ``t`` from one call to the next (a clock that jumps to 1e300
        would make every later call "going backwards"); default :data:`MAX_TIME_JUMP_S`.
    max_state_age_s : float, s
        A UAV whose last state (:meth:`observe_uav`; the scenario's start at t = 0) is older
        than this gets its commands with status ``stale``; default :data:`MAX_STATE_AGE_S`.

    Notes
    -----
    Every method takes ``t`` in seconds from mission start, never decreasing; a call that
    cannot be used raises ValueError and changes nothing.  Inputs are bounded by
    :class:`InputLimits` (from the scenario): ids are integers (never booleans) of the
    scenario's UAVs or, for emitters, in [0, 2^63); positions, speeds and ranges within
    physical limits.
    """

    def __init__(self, scenario: Scenario, parts: Components | None = None,
                 max_time_jump_s: float = MAX_TIME_JUMP_S,
                 max_state_age_s: float = MAX_STATE_AGE_S) -> None:
        if not (math.isfinite(max_state_age_s) and max_state_age_s > 0):
            raise ValueError(f"max_state_age_s must be a positive number, got {max_state_age_s}")
        if scenario.mixed is not None:
            from hmpc.core.errors import ScenarioError

            raise ScenarioError(
                "mixed: the online controller (hmpc serve) steers the ES UAVs of a scenario "
                "without [mixed]; a mixed team's platforms run in simulation only "
                "(docs/mixed-platforms.md)")
        self.scenario = scenario
        self.limits = InputLimits.of(scenario, max_time_jump_s)
        self.max_state_age_s = float(max_state_age_s)
        self.parts = assemble(scenario) if parts is None else parts
        self.mission = Mission(self.parts)
        self._kind = kind(scenario.sensor.model)
        #: The sensor kind's own fields of a detection report (``power_dbm``: received
        #: power, dBm) besides bearing and range (``SensorKind.fields``).
        self.report_fields: tuple[str, ...] = tuple(self._kind.fields)
        self.state = self.parts.initial_state
        self.index = {int(u): i for i, u in enumerate(self.parts.uav_ids)}
        self.observed_t = np.zeros(len(self.index))
        #: when each UAV's state was last reported (s; the start state counts at t = 0):
        #: unlike ``observed_t``, a tick does not renew it
        #: (plain lists, as the next two: a few items, read and written per line and tick)
        self.heard_t = [0.0] * len(self.index)
        #: the status codes of the last command (:mod:`hmpc.control.status`)
        self.status = [status.OK] * len(self.index)
        #: whether each UAV's last state came in geodetic terms (:meth:`observe_uav_geodetic`):
        #: its commands then answer with ``course_deg``
        self.geodetic = [False] * len(self.index)
        self.t = 0.0
        self._next_track_id = 1 + max([e.id for e in scenario.emitters], default=0)

    # -- inputs ---------------------------------------------------------------------------
    def observe_uav(self, t: float, id: int, x: float, y: float, heading: float,
                    speed: float) -> None:
        """The state of UAV ``id`` at ``t``: position (m), heading (rad), speed (m/s)."""
        i = self._uav(id)
        self._time(t)
        require_finite(x=x, y=y, heading=heading, speed=speed)
        lim = self.limits
        if abs(x) > lim.coordinate_m or abs(y) > lim.coordinate_m:
            name, v = ("x", x) if abs(x) > lim.coordinate_m else ("y", y)
            raise ValueError(f"{name} must be within +-{lim.coordinate_m:g} m of the origin "
                             f"(ten times the scenario's extent), got {v}")
        if abs(heading) > lim.angle_rad:
            raise ValueError(f"heading must be within +-{lim.angle_rad:g} rad, got {heading}")
        if not lim.min_speed <= speed <= lim.speed:
            raise ValueError(f"speed must be in [{lim.min_speed:g}, {lim.speed:g}] m/s "
                             f"({lim.speed_why}), got {speed}")
        pos = self.state.pos.copy()
        head, spd = self.state.heading.copy(), self.state.speed.copy()
        pos[i], head[i], spd[i] = (x, y), heading, speed
        self.state = replace(self.state, pos=pos, heading=head, speed=spd)
        self.observed_t[i] = t
        self.heard_t[i] = t
        self.geodetic[i] = False
        self.t = t

    def observe_uav_geodetic(self, t: float, id: int, lat_deg: float, lon_deg: float,
                             course_deg: float, speed: float) -> None:
        """The state of UAV ``id`` at ``t`` in geodetic terms (a scenario with an
        ``origin``): latitude and longitude (deg, WGS84), course over ground (deg from true
        north, clockwise) and speed (m/s).  Its commands then answer with ``course_deg``.
        """
        x, y, heading = self._local_state(id, lat_deg, lon_deg, course_deg)
        self.observe_uav(t, id, x, y, heading, speed)
        self.geodetic[self._uav(id)] = True

    def bearing_from_azimuth(self, t: float, uav: int, azimuth_deg: float) -> float:
        """The local bearing (rad from +x, anticlockwise) of an azimuth measured by UAV
        ``uav`` at ``t`` (deg from true north, clockwise), at its position then: for
        :meth:`observe_detection` in a geodetic scenario.
        """
        origin = self._origin("azimuth_deg")
        i = self._uav(uav)
        self._time(t)
        require_degrees("azimuth_deg", azimuth_deg, 360_000.0)
        x, y = self._positions(t)[i]
        return float(heading_at(azimuth_deg, x, y, *origin))

    def _origin(self, field: str) -> tuple[float, float, float]:
        o = self.scenario.origin
        if o is None:
            raise ValueError(f"{field} needs a scenario with an origin (a geodetic scenario); "
                             "this one is in local x/y metres")
        return o.lat_deg, o.lon_deg, o.alt_m

    def _local_state(self, id: int, lat_deg: float, lon_deg: float,
                     course_deg: float) -> tuple[float, float, float]:
        """Local x, y (m) and heading (rad) of a geodetic state, checked."""
        origin = self._origin("lat_deg")
        self._uav(id)
        require_degrees("lat_deg", lat_deg, 90.0)
        require_degrees("lon_deg", lon_deg, 180.0)
        require_degrees("course_deg", course_deg, 360_000.0)
        x, y = to_local(lat_deg, lon_deg, *origin)
        heading = heading_at(course_deg, x, y, *origin)
        return float(x), float(y), float(heading)

    def observe_detection(self, t: float, uav: int, bearing: float,
                          range: float | None = None, emitter: int | None = None,
                          power_dbm: float | None = None,
                          arrival_time_s: float | None = None) -> int:
        """An ES detection by UAV ``uav`` at ``t``: bearing (rad, from +x anticlockwise) and,
        when the sensor gives one, range (m).

        Without ``emitter`` the detection goes to the nearest track inside a 99 % gate,
        else it starts a new track.  Without ``range`` the range of that track's predicted
        position is used (a new track: half the detection range), with the sensor's range
        error.  A bearing-only sensor (``sensor.model = "bearing-only"``) ignores ``range``:
        the bearing is fused as the simulation fuses it.  A received-power sensor
        (``sensor.model = "received-power"``) needs ``power_dbm`` (dBm) and ignores
        ``range``.  A scan-based sensor (``sensor.model = "scan-based"``) ignores ``range``
        and takes ``t`` as the reported beam-crossing time.  A TDOA sensor (``sensor.model =
        "tdoa"``) needs ``arrival_time_s`` (s, the emission's time of arrival at the UAV, on
        the receivers' common time base, within 1 s of ``t``) and ignores ``range``; the
        reports of one emission by several UAVs carry the same ``t``, and their arrival-time
        differences are fused together.  Returns the id of the track it updated or started.
        """
        i = self._uav(uav)
        self._time(t)
        require_finite(bearing=bearing)
        lim = self.limits
        if abs(bearing) > lim.angle_rad:
            raise ValueError(f"bearing must be within +-{lim.angle_rad:g} rad, got {bearing}")
        if range is not None:
            require_finite(range=range)
            if not 0 < range <= lim.range_m:
                raise ValueError(f"range must be in (0, {lim.range_m:g}] m (ten times the "
                                 f"detection range), got {range}")
        fields = {"power_dbm": power_dbm, "arrival_time_s": arrival_time_s}
        for name in self.report_fields:  # the kind's own report fields: required numbers
            if fields.get(name) is None:
                raise ValueError(f"{name} is required with sensor.model = {self._kind.name!r}")
            require_finite(**{name: fields[name]})
            value = float(fields[name])  # type: ignore[arg-type]  # a number: checked
            # a time (name ending in _s) is checked by its kind against t instead
            if not name.endswith("_s") and abs(value) > lim.report_value:
                raise ValueError(f"{name} must be within +-{lim.report_value:g}, got {value}")
        if emitter is not None and not (is_integer(emitter) and 0 <= int(emitter) < 2**63):
            raise ValueError(f"emitter must be an integer id in [0, 2^63), got {emitter!r}")
        uav_pos = self._positions(t)[i]
        if emitter is None:
            emitter = self._gate(t, uav_pos, bearing, range)
        track = int(emitter)

        def track_range() -> float | None:
            if track not in self.mission.tracker:
                return None
            return float(np.linalg.norm(self.mission.tracker.position(track, t)[0] - uav_pos,
                                        axis=-1))

        online = self._kind.online or range_fix
        got = online(self.parts.sensor, t, uav_pos, bearing, range, fields, track_range)
        m = Measurement(t=t, uav=int(uav), emitter=track, z=got.z, R=got.R,
                        bearing=bearing, range=got.range, payload=got.payload)
        key = self.mission.detection(m, uav_pos)
        self.t = t
        if key is not None and key >= self._next_track_id:
            self._next_track_id = key + 1
        return int(emitter if key is None else key)

    def command(self, t: float) -> list[dict[str, Any]]:
        """Planner (when due) and controller at ``t``: one command per UAV (see
        :func:`command_message`), each with its safety ``status`` (:mod:`hmpc.control.status`)
        and, where not ``ok``, the ``reason``.
        """
        self._time(t)
        state = self._state_at(t)
        cmd, _ = self.mission.tick(t, state)
        age = [t - h for h in self.heard_t]
        oldest = self.max_state_age_s
        safe = [True] * len(age) if cmd.safe is None else cmd.safe.tolist()
        codes = list(map(status.code, cmd.choice.tolist(), safe,
                         contains(self.parts.zones, state.pos).tolist(),
                         [a > oldest for a in age]))
        self.state = self.parts.dynamics.apply(state, cmd)
        self.observed_t[:] = t
        self.t = t
        self.status = codes
        why = reasons(codes, self.parts.zones, state.pos, cmd,
                      self.scenario.controller.nfz_margin_m, age, self.max_state_age_s)
        out = command_message(t, self.parts.uav_ids, cmd, self.mission.assigned_ids(),
                              codes, why)["uavs"]
        if any(self.geodetic):
            # answer in the terms of each UAV's last state: course from true north there
            o = self.scenario.origin
            assert o is not None  # geodetic states need one
            rows = np.flatnonzero(self.geodetic)  # a list of bools: as an array
            course = course_at(cmd.heading[rows], state.pos[rows, 0], state.pos[rows, 1],
                               o.lat_deg, o.lon_deg, o.alt_m)
            for k, c in zip(rows, np.atleast_1d(course), strict=True):
                msg = out[k]
                del msg["heading_deg"], msg["heading_rad"]
                out[k] = {"id": msg.pop("id"), "course_deg": float(c), **msg}
        return out

    # -- internals ------------------------------------------------------------------------
    def _uav(self, id: Any) -> int:
        if not is_integer(id) or int(id) not in self.index:
            raise ValueError(f"unknown UAV id {id!r}; the scenario's are {sorted(self.index)}")
        return self.index[int(id)]

    def _time(self, t: float) -> None:
        require_finite(t=t)
        if t < self.t:
            raise ValueError(f"time goes backwards: t = {t} s after t = {self.t} s")
        if t - self.t > self.limits.time_jump_s:
            raise ValueError(f"time jumps {t - self.t:g} s (t = {t} s after t = {self.t} s); "
                             f"the largest step is {self.limits.time_jump_s:g} s "
                             "(hmpc serve --max-time-jump)")

    def _positions(self, t: float) -> FloatArray:
        return self._state_at(t).pos

    def _state_at(self, t: float) -> UavState:
        """Every UAV's state at ``t``: observed ones as they are, older ones flown on."""
        old = self.observed_t < t
        if not np.any(old):
            return self.state
        pos, vel = self.parts.dynamics.motion(self.state, 0.0)(
            np.where(old, t - self.observed_t, 0.0))
        keep = ~old
        return replace(
            self.state,
            pos=np.where(old[:, None], pos, self.state.pos),
            heading=np.where(keep, self.state.heading, heading_of(vel)),
        )

    def _gate(self, t: float, uav_pos: FloatArray, bearing: float,
              range: float | None) -> int:
        """Nearest track (Mahalanobis) inside :data:`GATE_CHI2`, else a new id."""
        best, best_d2 = None, GATE_CHI2
        for k in self.mission.tracker.active(t):
            p, c = self.mission.tracker.position(k, t)
            rng = float(np.linalg.norm(p - uav_pos, axis=-1)) if range is None else range
            z, r = fix(uav_pos, bearing, rng, self.parts.sensor)
            nu = z - p
            d2 = float(matmul(nu, solve(c + r, nu)))
            if d2 <= best_d2:
                best, best_d2 = k, d2
        if best is not None:
            return best
        new = self._next_track_id
        self._next_track_id += 1
        return new


@dataclass(frozen=True)
class InputLimits:
    """Physical bounds of an online input, from the scenario (:meth:`of`): larger values
    are an error, not a state.  Unbounded numbers passed the finite-number check and then
    overflowed deep in the tracker (a range of 1e300), or stored an id no array can hold.

    Attributes
    ----------
    coordinate_m : float, m
        |x|, |y| at most ten times the scenario's extent (every UAV, emitter and zone, plus
        the detection range), and at least 1,000 km.
    speed : float, m/s
        Ten times the fastest cruise speed.
    min_speed : float, m/s
        0 for the idealized UAV (it may stop); a fixed-wing UAV's speed must be positive
        (1e-3 m/s: it cannot hover).
    range_m : float, m
        Ten times the detection range.
    angle_rad : float, rad
        |heading|, |bearing| at most 1,000 turns (any angle, unwrapped).
    report_value : float
        A sensor kind's own report field (``power_dbm``, dBm): |value| at most 1e6.
    time_jump_s : float, s
        The largest step of ``t`` between calls.
    """

    coordinate_m: float
    speed: float
    min_speed: float
    speed_why: str
    range_m: float
    angle_rad: float
    report_value: float
    time_jump_s: float

    @classmethod
    def of(cls, scn: Scenario, time_jump_s: float) -> InputLimits:
        """The limits of ``scn``'s inputs."""
        if not (math.isfinite(time_jump_s) and time_jump_s > 0):
            raise ValueError(f"max_time_jump_s must be a positive number, got {time_jump_s}")
        points = [abs(v) for u in scn.uavs for v in (u.x, u.y)]
        points += [abs(v) for e in scn.emitters for v in (e.x, e.y)]
        zones = scn.zones()
        for c in zones.circles:
            points += [abs(c[0]) + c[2], abs(c[1]) + c[2]]
        for poly in zones.polygons:
            points += [float(np.max(np.abs(poly)))]
        reach = scn.sensor.detection_range_m
        extent = max(points, default=0.0) + reach
        fixed = scn.dynamics.model == "fixed-wing"
        return cls(coordinate_m=max(10.0 * extent, 1e6),
                   speed=10.0 * max(u.speed for u in scn.uavs),
                   min_speed=1e-3 if fixed else 0.0,
                   speed_why=("ten times the fastest cruise speed; a fixed-wing UAV cannot "
                              "hover" if fixed else "ten times the fastest cruise speed"),
                   range_m=10.0 * reach, angle_rad=2000.0 * math.pi, report_value=1e6,
                   time_jump_s=float(time_jump_s))


# -- the JSON-lines messages (README) ----------------------------------------------------

def uav_messages(t: float, uav_ids: NDArray[np.int64], state: UavState) -> list[dict[str, Any]]:
    """``{"type": "uav", ...}`` of every UAV at ``t``."""
    return [
        {"type": "uav", "t": t, "id": int(u), "x": float(state.pos[i, 0]),
         "y": float(state.pos[i, 1]), "heading_deg": math.degrees(state.heading[i]),
         "heading_rad": float(state.heading[i]), "speed": float(state.speed[i])}
        for i, u in enumerate(uav_ids)
    ]


def detection_message(m: Measurement, fields: Sequence[str] = ()) -> dict[str, Any]:
    """``{"type": "detection", ...}`` of one detection; ``fields``: the payload entries its
    sensor kind reports (:attr:`hmpc.sensors.registry.SensorKind.fields`), where finite.
    """
    return {"type": "detection", "t": m.t, "uav": int(m.uav),
            "bearing_deg": math.degrees(m.bearing), "bearing_rad": float(m.bearing),
            **({"range_m": float(m.range)} if math.isfinite(m.range) else {}),
            **{f: float(m.payload[f]) for f in fields
               if math.isfinite(m.payload.get(f, math.nan))},
            "emitter": int(m.emitter)}


def reasons(codes: Sequence[int], zones: Zones, pos: FloatArray, cmd: Command,
            margin_m: float, age: Sequence[float] | None = None,
            max_age_s: float = MAX_STATE_AGE_S) -> list[str | None]:
    """Per UAV, why its command has status ``codes[i]`` and what it commands (None where
    ``ok``): the ``reason`` of :func:`command_message`.

    ``pos`` (U, 2), m: the positions the command was decided at; ``margin_m``: the zones'
    inflation (``controller.nfz_margin_m``); ``age`` (U,), s: the time since each UAV's
    last state (for ``stale``).
    """
    out: list[str | None] = [None] * len(codes)
    if not any(codes):
        return out
    for i, c in enumerate(codes):
        what = (f"commanding {float(cmd.accel[i]):+g} m/s^2" if cmd.accel is not None else
                f"commanding heading {math.degrees(cmd.heading[i]):.1f} deg at "
                f"{float(cmd.speed[i]):g} m/s")
        if c == status.OK:
            continue
        if c == status.INSIDE_ZONE:
            name = next((zones.names[k] for k in range(zones.n_zones)
                         if contains(zones.subset(k), pos[i])), "a zone")
            out[i] = (f"the position is inside {name}: the no-fly-zone guarantee does not "
                      f"hold; {what} (the controller's choice, not checked against the zones)")
        elif c == status.STALE:
            a = math.nan if age is None else float(age[i])
            out[i] = (f"no state for {a:g} s (more than {max_age_s:g} s): the position is "
                      f"dead-reckoned at the last heading and speed, unchecked; {what}")
        elif c == status.EMERGENCY_STOP:
            out[i] = ("no option is zone-admissible (every segment meets a zone inflated by "
                      f"{margin_m:g} m): stopped, heading kept")
        else:
            out[i] = ("no acceleration passes the look-ahead (every continuation meets a "
                      f"zone inflated by {margin_m:g} m); {what}, the option ending "
                      "farthest from every zone")
    return out


def command_message(t: float, uav_ids: NDArray[np.int64], cmd: Command,
                    assigned: NDArray[np.int64], codes: Sequence[int] | None = None,
                    reasons: Sequence[str | None] | None = None) -> dict[str, Any]:
    """``{"type": "command", "t": t, "uavs": [...]}``: per UAV its id, heading (deg and rad),
    speed (m/s), transverse acceleration (m/s^2; null for the idealized UAV), the emitter
    its plan assigns (null: none), the safety ``status`` (:mod:`hmpc.control.status`; from
    ``codes``, default :func:`~hmpc.control.status.command_status`) and its ``reason``
    (null where ``ok``).
    """
    names = status.names(status.command_status(cmd) if codes is None else codes)
    heading, speed = cmd.heading.tolist(), cmd.speed.tolist()
    accel = None if cmd.accel is None else cmd.accel.tolist()
    target = assigned.tolist()
    return {"type": "command", "t": t, "uavs": [
        {"id": u, "heading_deg": math.degrees(heading[i]), "heading_rad": heading[i],
         "speed": speed[i], "accel": None if accel is None else accel[i],
         "assigned_emitter": None if target[i] < 0 else target[i],
         "status": names[i], "reason": None if reasons is None else reasons[i]}
        for i, u in enumerate(uav_ids.tolist())
    ]}
