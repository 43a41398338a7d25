"""Loading a scenario: from a TOML/JSON file or a built-in name, and its JSON Schema."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any

from hmpc.config.builtins import DEFAULT_SCENARIO, builtin_names, builtin_text
from hmpc.config.scenario import Scenario, parse_scenario
from hmpc.core.checks import unique_keys
from hmpc.core.schema import ScenarioError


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
        # A key given twice is an error in either (TOML refuses it itself).
        data = (json.loads(text, object_pairs_hook=unique_keys) if kind == "json"
                else tomllib.loads(text))
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{source}: invalid TOML: {err}") from None
    except ValueError as err:  # json.JSONDecodeError, or a duplicate key
        raise ScenarioError(f"{source}: invalid JSON: {err}") from None
    except RecursionError:  # json.loads recurses once a level of [ and {
        raise ScenarioError(f"{source}: invalid JSON: nesting too deep") from None
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: the top level must be a table/object")
    refuse_unreproducible(data, source)
    return parse_scenario(data, source, base_dir=base_dir)


def refuse_unreproducible(data: dict[str, Any], source: str) -> None:
    """Refuse the ``scenario.json`` of a run with parts of the user's own (its
    ``provenance`` table, :meth:`hmpc.sim.result.RunResult.scenario_record`): running it
    would run hmpc's own parts under the same name and pretend to reproduce the run.

    Raises
    ------
    ScenarioError
        Naming the parts, and how to run the scenario with hmpc's own parts instead.
    """
    prov = data.get("provenance")
    if prov is None:
        return
    parts = prov.get("user_parts") if isinstance(prov, dict) else None
    named = (", ".join(f"{k}: {v}" for k, v in parts.items()) if isinstance(parts, dict)
             and parts else "unknown parts")
    raise ScenarioError(
        f"{source}: not reproducible: that run used parts of its own ({named}), which no "
        "scenario file describes; to run this scenario with hmpc's parts, delete its "
        "'provenance' table")


def schema() -> dict[str, Any]:
    """The JSON schema of a scenario file."""
    return Scenario.model_json_schema()
