"""``hmpc serve [SCENARIO]``: the controller as an online component, JSON lines in and out.

One JSON object per line on stdin, ``t`` in seconds from mission start, never decreasing
(README, "The controller online: `hmpc serve`"):

- ``{"type": "uav", "t", "id", "x", "y", "heading_deg", "speed"}``: a UAV's state;
- ``{"type": "detection", "t", "uav", "bearing_deg", "range_m"?, "emitter"?,
  "power_dbm"?, "arrival_time_s"?}`` (``power_dbm``: received power, for ``sensor.model =
  "received-power"``; ``arrival_time_s``: the emission's time of arrival, s, for
  ``sensor.model = "tdoa"``, every receiver's report of one emission with the same ``t``);
- ``{"type": "tick", "t"}``: answered by ``{"type": "command", "t", "uavs": [...]}``, each
  UAV's command with its safety ``status`` (:mod:`hmpc.control.status`: ``ok``,
  ``no_safe_continuation``, ``inside_zone``, ``stale``, ``emergency_stop``) and ``reason``.

``heading_rad`` and ``bearing_rad`` may replace (and, when both are given, win over) the
degree fields: they replay a simulation's messages exactly.  With a geodetic scenario (an
``origin``) a UAV line may instead give ``lat_deg``, ``lon_deg`` and ``course_deg`` (deg
from true north, clockwise), and a detection ``azimuth_deg`` (the same convention, at the
UAV); that UAV's commands then answer with ``course_deg`` in place of ``heading_deg`` and
``heading_rad``.  A line that cannot be used
gets ``{"type": "error", "line": N, "message": ...}`` and changes no state; the end of
input ends the service with exit code 0.  Every output line is flushed.

No line ends the service: a field it does not know, a duplicate key, a line longer than
:data:`MAX_LINE_CHARS`, nesting deeper than Python's recursion limit, a number beyond the
scenario's physical limits (:class:`hmpc.sim.online.InputLimits`) or a time jump beyond
``--max-time-jump`` is an error line, and so is any other exception a line raises.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys
from typing import IO, Any

from hmpc.config.builtins import DEFAULT_SCENARIO


def register(subparsers: Any) -> None:
    """Add the ``serve`` subcommand."""
    p = subparsers.add_parser(
        "serve", help="run the controller online: JSON lines of UAV states and detections "
                      "on stdin, commands on stdout",
        description=__doc__.split("\n\n")[1] if __doc__ else None,
        epilog="exit codes: 0 end of input; 2 bad scenario or argument",
    )
    p.add_argument("scenario", nargs="?", default=None,
                   help=f"a scenario file or built-in name (default: {DEFAULT_SCENARIO})")
    from hmpc.app.overrides import key_value

    p.add_argument("--set", action="append", default=[], type=key_value, metavar="KEY=VALUE",
                   help="set a scenario field, as hmpc run --set")
    # hmpc.sim.online.MAX_TIME_JUMP_S, written out: importing it here would import numpy
    # for `hmpc --help` (tests/test_serve_hardening.py checks they agree)
    p.add_argument("--max-time-jump", type=float, default=3600.0, metavar="S",
                   help="the largest step of t between two lines, s (default 3600): a later "
                        "t is an error line, so that one wrong clock cannot stop the service")
    # hmpc.sim.online.MAX_STATE_AGE_S, written out for the same reason
    p.add_argument("--max-state-age", type=float, default=10.0, metavar="S",
                   help="a UAV whose last state is older than this, s (default 10), is "
                        "dead-reckoned and its commands carry status 'stale'")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Serve until the end of stdin; returns the exit code."""
    from hmpc.app.overrides import resolve_scenario
    from hmpc.core.errors import ScenarioError
    from hmpc.sim.online import OnlineController

    jump, age = args.max_time_jump, args.max_state_age
    for option, v in (("--max-time-jump", jump), ("--max-state-age", age)):
        if not (math.isfinite(v) and v > 0):
            raise ScenarioError(f"{option}: must be a positive number of seconds, got {v}")
    scn = resolve_scenario(args.scenario, args.set)
    serve(OnlineController(scn, max_time_jump_s=jump, max_state_age_s=age), sys.stdin,
          sys.stdout)
    return 0


#: The longest input line, in characters (longer: an error line, not parsed).
MAX_LINE_CHARS = 1_000_000
#: The fields of each message type (README); any other is an error naming it.
FIELDS: dict[str, frozenset[str]] = {
    "uav": frozenset({"type", "t", "id", "x", "y", "heading_deg", "heading_rad", "speed",
                      "lat_deg", "lon_deg", "course_deg"}),
    "detection": frozenset({"type", "t", "uav", "bearing_deg", "bearing_rad", "azimuth_deg",
                            "range_m", "emitter"}),  # and the sensor kind's own fields
    "tick": frozenset({"type", "t"}),
}


def serve(ctrl: Any, lines: IO[str], out: IO[str]) -> None:
    """Answer every line of ``lines`` on ``out`` (commands and errors), flushed."""
    for n, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            reply = handle(ctrl, line)
        except ValueError as err:
            reply = {"type": "error", "line": n, "message": str(err)}
        except Exception as err:  # noqa: BLE001 - no line may end the service
            reply = {"type": "error", "line": n,
                     "message": f"unexpected {type(err).__name__}: {err}"[:500]}
        if reply is not None:
            out.write(json.dumps(reply) + "\n")
            out.flush()


def handle(ctrl: Any, line: str) -> dict[str, Any] | None:
    """One input line: its reply (a command for a tick), or None.

    Raises
    ------
    ValueError
        The line cannot be used (bad JSON, unknown type, a missing or bad field, time going
        backwards); nothing has changed.
    """
    if len(line) > MAX_LINE_CHARS:
        raise ValueError(f"line too long: {len(line)} characters (at most {MAX_LINE_CHARS})")
    try:
        msg = json.loads(line)
        if isinstance(msg, dict) and line.count('":') > len(msg):
            # a key given twice, or only '":' inside a string: parse again to tell
            from hmpc.core.checks import unique_keys  # numpy: not for `hmpc --help`

            msg = json.loads(line, object_pairs_hook=unique_keys)
    except json.JSONDecodeError as err:
        raise ValueError(f"bad JSON: {err}") from None
    except RecursionError:  # json.loads recurses once a level of [ and {
        raise ValueError("nesting too deep") from None
    if not isinstance(msg, dict):
        raise ValueError("a message must be a JSON object")
    kind = msg.get("type")
    if isinstance(kind, str) and kind in FIELDS:
        known = FIELDS[kind] if kind != "detection" else _known_fields(ctrl.report_fields)
        if not msg.keys() <= known:
            unknown = sorted(set(msg) - known)
            raise ValueError(f"{kind} message: unknown field{'s' if len(unknown) > 1 else ''} "
                             f"{', '.join(repr(k) for k in unknown)}; its fields are "
                             f"{', '.join(sorted(known))}")
    if kind == "uav":
        if _form(msg, GEODETIC_UAV, LOCAL_UAV):
            ctrl.observe_uav_geodetic(_get(msg, "t"), _get(msg, "id"), _get(msg, "lat_deg"),
                                      _get(msg, "lon_deg"), _get(msg, "course_deg"),
                                      _get(msg, "speed"))
        else:
            ctrl.observe_uav(_get(msg, "t"), _get(msg, "id"), _get(msg, "x"), _get(msg, "y"),
                             _angle(msg, "heading"), _get(msg, "speed"))
        return None
    if kind == "detection":
        rng = msg.get("range_m")
        if _form(msg, GEODETIC_DETECTION, LOCAL_DETECTION):
            bearing = ctrl.bearing_from_azimuth(_get(msg, "t"), _get(msg, "uav"),
                                                msg["azimuth_deg"])
        else:
            bearing = _angle(msg, "bearing")
        ctrl.observe_detection(_get(msg, "t"), _get(msg, "uav"), bearing,
                               rng, msg.get("emitter"), msg.get("power_dbm"),
                               msg.get("arrival_time_s"))
        return None
    if kind == "tick":
        t = _get(msg, "t")
        return {"type": "command", "t": t, "uavs": ctrl.command(t)}
    raise ValueError(f"unknown type {kind!r}; expected 'uav', 'detection' or 'tick'")


#: The geodetic and the local form of a UAV state and of a detection's direction.
GEODETIC_UAV = frozenset({"lat_deg", "lon_deg", "course_deg"})
LOCAL_UAV = frozenset({"x", "y", "heading_deg", "heading_rad"})
GEODETIC_DETECTION = frozenset({"azimuth_deg"})
LOCAL_DETECTION = frozenset({"bearing_deg", "bearing_rad"})


def _form(msg: dict[str, Any], geodetic: frozenset[str], local: frozenset[str]) -> bool:
    """Whether ``msg`` is in the geodetic form (True) or the local one (False); a field of
    each is an error.
    """
    if geodetic.isdisjoint(msg):  # the local form: the common case, fast
        return False
    g, l_ = msg.keys() & geodetic, msg.keys() & local
    if l_:
        raise ValueError(f"{msg.get('type')} message: {', '.join(sorted(g))} (geodetic) and "
                         f"{', '.join(sorted(l_))} (local) together; give one form")
    return bool(g)


@functools.cache
def _known_fields(report_fields: tuple[str, ...]) -> frozenset[str]:
    """The fields of a detection message: :data:`FIELDS`' and the sensor kind's own
    (``power_dbm``).
    """
    return FIELDS["detection"] | frozenset(report_fields)


def _get(msg: dict[str, Any], key: str) -> Any:
    if key not in msg:
        raise ValueError(f"{msg.get('type')} message: missing field {key!r}")
    return msg[key]


def _angle(msg: dict[str, Any], name: str) -> float:
    """``<name>_rad`` if given, else ``<name>_deg`` converted, rad.  A degree field given
    beside the radian one must still be a finite number within +-360,000 degrees.
    """
    deg_key, rad_key = _ANGLE_KEYS[name]
    if deg_key in msg:
        from hmpc.core.checks import require_degrees  # numpy: not for `hmpc --help`

        deg = msg[deg_key]
        require_degrees(deg_key, deg, 360_000.0)
        if rad_key not in msg:
            return math.radians(deg)
    v = _get(msg, rad_key) if rad_key in msg else _get(msg, deg_key)
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else v


#: The degree and radian field of each angle.
_ANGLE_KEYS = {n: (f"{n}_deg", f"{n}_rad") for n in ("heading", "bearing")}
