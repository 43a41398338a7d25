"""``hmpc serve [SCENARIO]``: the controller as an online component, JSON lines in and out.

One JSON object per line on stdin, ``t`` in seconds from mission start, never decreasing
(README, "The controller online: `hmpc serve`"):

- ``{"type": "uav", "t", "id", "x", "y", "heading_deg", "speed"}``: a UAV's state;
- ``{"type": "detection", "t", "uav", "bearing_deg", "range_m"?, "emitter"?,
  "power_dbm"?}`` (``power_dbm``: received power, for ``sensor.model = "received-power"``);
- ``{"type": "tick", "t"}``: answered by ``{"type": "command", "t", "uavs": [...]}``.

``heading_rad`` and ``bearing_rad`` may replace (and, when both are given, win over) the
degree fields: they replay a simulation's messages exactly.  A line that cannot be used
gets ``{"type": "error", "line": N, "message": ...}`` and changes no state; the end of
input ends the service with exit code 0.  Every output line is flushed.
"""

from __future__ import annotations

import argparse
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
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Serve until the end of stdin; returns the exit code."""
    from hmpc.app.overrides import resolve_scenario
    from hmpc.sim.online import OnlineController

    scn = resolve_scenario(args.scenario, args.set)
    serve(OnlineController(scn), sys.stdin, sys.stdout)
    return 0


def serve(ctrl: Any, lines: IO[str], out: IO[str]) -> None:
    """Answer every line of ``lines`` on ``out`` (commands and errors), flushed."""
    for n, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            reply = handle(ctrl, line)
        except ValueError as err:
            reply = {"type": "error", "line": n, "message": str(err)}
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
    try:
        msg = json.loads(line)
    except json.JSONDecodeError as err:
        raise ValueError(f"bad JSON: {err}") from None
    if not isinstance(msg, dict):
        raise ValueError("a message must be a JSON object")
    kind = msg.get("type")
    if kind == "uav":
        ctrl.observe_uav(_get(msg, "t"), _get(msg, "id"), _get(msg, "x"), _get(msg, "y"),
                         _angle(msg, "heading"), _get(msg, "speed"))
        return None
    if kind == "detection":
        rng = msg.get("range_m")
        ctrl.observe_detection(_get(msg, "t"), _get(msg, "uav"), _angle(msg, "bearing"),
                               rng, msg.get("emitter"), msg.get("power_dbm"))
        return None
    if kind == "tick":
        t = _get(msg, "t")
        return {"type": "command", "t": t, "uavs": ctrl.command(t)}
    raise ValueError(f"unknown type {kind!r}; expected 'uav', 'detection' or 'tick'")


def _get(msg: dict[str, Any], key: str) -> Any:
    if key not in msg:
        raise ValueError(f"{msg.get('type')} message: missing field {key!r}")
    return msg[key]


def _angle(msg: dict[str, Any], name: str) -> float:
    """``<name>_rad`` if given, else ``<name>_deg`` converted, rad."""
    if f"{name}_rad" in msg:
        v = msg[f"{name}_rad"]
        return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else v
    v = _get(msg, f"{name}_deg")
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ValueError(f"{name}_deg must be a number, got {v!r}")
    return math.radians(v)
