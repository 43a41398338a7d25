"""Scenario options shared by the commands: ``SCENARIO``, ``--set KEY=VALUE`` and flags.

``hmpc run``, ``hmpc plan`` and ``hmpc serve`` resolve their scenario here, so that an
override means the same and fails with the same message (naming the flag) in each.
"""

from __future__ import annotations

import argparse
import tomllib
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from hmpc.core.errors import ScenarioError

if TYPE_CHECKING:
    from hmpc.config.scenario import Scenario


def resolve_scenario(spec: str | None, items: Sequence[tuple[str, str]],
                     flags: dict[str, Any] | None = None) -> Scenario:
    """Scenario ``spec`` with the ``--set`` ``items`` (KEY, VALUE text), then ``flags``
    (dotted key to value; None: not given), applied; errors name the flag.
    """
    from hmpc.config.load import load_scenario

    scn = load_scenario(spec)
    sets = set_overrides(scn, items)
    flags = flags or {}
    merged = {k: v for ov in sets.values() for k, v in ov.items()}
    merged.update((k, v) for k, v in flags.items() if v is not None)
    try:
        return scn.with_overrides(**merged)
    except ScenarioError as err:
        if not sets:
            raise
        scn.with_overrides(**flags)  # an error of the flags alone: reported as without --set
        raise ScenarioError(_name_sets(str(err), scn.name, sets)) from None


# -- --set KEY=VALUE --------------------------------------------------------------------------

def key_value(text: str) -> tuple[str, str]:
    """An argparse type: ``KEY=VALUE`` -> (KEY, VALUE), split at the first ``=``."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(
            f"expected KEY=VALUE (e.g. controller.k_d=0.002), got {text!r}")
    return key.strip(), value


def parse_set_value(text: str) -> Any:
    """A ``--set`` value: a TOML value (what a sweep file's overrides hold), else a string.

    ``600`` is an int, ``1e-3`` a float, ``true`` a bool, ``"x"`` a string, ``[1, 2]`` a
    list, ``{k_d = 1.0}`` a table; a bare word (``rollout``) is the string itself.

    Raises
    ------
    ValueError
        A value that starts like a string, list or table but is not valid TOML.
    """
    v = text.strip()
    if "\n" in v or "\r" in v:
        return text
    try:
        return tomllib.loads(f"v = {v}")["v"]
    except tomllib.TOMLDecodeError as err:
        if v[:1] in ("[", "{", '"', "'"):
            raise ValueError(f"not a valid TOML value ({err})") from None
        return text


def set_overrides(scn: Scenario, items: Sequence[tuple[str, str]]) -> dict[str, dict[str, Any]]:
    """The ``--set`` items as dotted overrides (as in a sweep), keyed by the flag's text.

    A table value is flattened into its dotted keys (it changes those fields of the
    section, the rest stay); every path must name a field of ``scn``'s sections.

    Raises
    ------
    ScenarioError
        A bad value or path; the message starts with the flag (``--set KEY=VALUE: ...``).
    """
    from hmpc.analysis.campaign import flatten_overrides
    from hmpc.config import sensor, tracker
    from hmpc.core.schema import KEEP_ALL

    dump = scn.model_dump(mode="json", context=KEEP_ALL)
    # A section of one class per model: a field of any of its classes may be set (with its
    # model, or ignored by this one).
    for name, choice in (("sensor", sensor.CHOICE), ("tracker", tracker.CHOICE)):
        dump[name] = {**dict.fromkeys(choice.any_field()), **dump[name]}
    out: dict[str, dict[str, Any]] = {}
    for key, raw in items:
        flag = f"--set {key}={raw}"
        try:
            value = parse_set_value(raw)
        except ValueError as err:
            raise ScenarioError(f"{flag}: {err}") from None
        ov = flatten_overrides({key: value}) if isinstance(value, dict) else {key: value}
        for path in ov:
            problem = _path_problem(dump, path)
            if problem:
                raise ScenarioError(f"{flag}: {path}: {problem}")
        out.setdefault(flag, {}).update(ov)
    return out


def _path_problem(dump: dict[str, Any], path: str) -> str | None:
    """Why the dotted ``path`` names no field of the scenario ``dump``, or None."""
    import difflib

    node: Any = dump
    parts = path.split(".")
    for k, part in enumerate(parts):
        here = ".".join(parts[:k])
        if isinstance(node, list):
            return (f"{here!r} is a list, set whole (e.g. --set '{here}=[...]'); its items "
                    "cannot be addressed")
        if not isinstance(node, dict):
            return f"{here!r} is not a section"
        if part not in node:
            what = "unknown field" if k == len(parts) - 1 else "unknown section"
            near = difflib.get_close_matches(part, [str(n) for n in node], n=1)
            hint = f" (did you mean {'.'.join([*parts[:k], near[0]])}?)" if near else ""
            return f"{what}{hint}"
        node = node[part]
    return None


#: Validation messages of a field that takes no string (scenario models are strict: "600"
#: is not a number).
_NOT_A_STRING = ("Input should be a valid number", "Input should be a valid integer",
                 "Input should be a valid boolean")


def _name_sets(message: str, source: str, sets: dict[str, dict[str, Any]]) -> str:
    """Prefix each line of a validation error with the ``--set`` flag(s) it concerns: the
    flag whose path is the line's field (or contains it), else every flag.
    """
    lines = []
    for line in message.splitlines():
        rest = line.removeprefix(f"{source}: ")
        loc = rest.split(": ", 1)[0] if ": " in rest else ""
        mine = [flag for flag, ov in sets.items()
                if loc and any(loc == k or loc.startswith(k + ".") for k in ov)]
        if line.endswith("Input should be a valid string") and any(
                not isinstance(sets[f].get(loc, ""), str) for f in mine):
            line += " (quote it to pass a string: --set 'KEY=\"VALUE\"')"
        elif line.endswith(_NOT_A_STRING) and any(isinstance(sets[f].get(loc), str) for f in mine):
            line += " (VALUE was read as a string: give a number or true/false without quotes)"
        lines.append(f"{' '.join(mine or sets)}: {line}")
    return "\n".join(lines)
