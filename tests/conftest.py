from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

MINIMAL: dict[str, Any] = {
    "name": "minimal",
    "duration_s": 60.0,
    "uavs": [{"id": 1, "x": 0.0, "y": 0.0}, {"id": 2, "x": 1000.0, "y": 0.0}],
    "emitters": [{"id": 1, "x": 0.0, "y": 30000.0}],
    "no_fly_zones": [{"name": "Z", "circles": [{"x": 5000.0, "y": 15000.0, "radius": 2000.0}]}],
}


@pytest.fixture
def minimal() -> dict[str, Any]:
    return json.loads(json.dumps(MINIMAL))


@pytest.fixture
def write_json(tmp_path: Path):
    def _write(data: Any, name: str = "scn.json") -> Path:
        p = tmp_path / name
        p.write_text(json.dumps(data))
        return p

    return _write
