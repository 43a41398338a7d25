"""The README's scenario-format example is a valid scenario, and says what it claims."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from hmpc.config.scenario import parse_scenario

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_scenario_example_parses() -> None:
    section = README.read_text().split("## Scenario format", 1)[1]
    match = re.search(r"```toml\n(.*?)```", section, re.S)
    assert match is not None
    scn = parse_scenario(tomllib.loads(match.group(1)))
    assert scn.name == "example" and scn.duration_s == 1500.0
    assert scn.numerics.backend == "compiled" and scn.numerics.kernels is None
    parts = scn.numerics.parts
    assert parts.kernels == "numba" and parts.uav_positions == "closed-form"
    assert parts.crossings == "incremental" and parts.lookahead_table
