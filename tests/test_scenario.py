"""Scenario validation: each kind of bad input gets a message naming the field (exit code 2)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from hmpc.cli import main
from hmpc.scenario import ScenarioError, builtin_names, load_scenario, parse_scenario, schema


def _err(data: dict[str, Any]) -> str:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, "scn")
    return str(info.value)


def test_builtins_load_and_round_trip() -> None:
    names = builtin_names()
    assert {"thesis-fig4.1", "thesis-4.4.4", "thesis-4.6.1", "thesis-4.6.2"} <= set(names)
    for n in names:
        scn = load_scenario(n)
        again = parse_scenario(json.loads(json.dumps(scn.model_dump(mode="json"))))
        assert again == scn


def test_thesis_444_coordinates() -> None:
    scn = load_scenario("thesis-4.4.4")
    assert [(u.x, u.y) for u in scn.uavs] == [(16000, 5000), (17000, 5000), (18000, 5000),
                                             (19000, 5000)]
    assert [(e.x, e.y) for e in scn.emitters] == [(10000, 45000), (35000, 45000)]
    assert scn.sensor.detection_range_m == 40000 and scn.sensor.bearing_sigma_deg == 5
    assert scn.emitters[0].beamwidth_deg == 4 and scn.emitters[0].scan_rate_deg_s == 72


def test_reconstructed_marked() -> None:
    for n in ("thesis-4.6.1", "thesis-4.6.2"):
        assert load_scenario(n).reconstructed


def test_unknown_field(minimal: dict[str, Any]) -> None:
    minimal["uavs"][0]["colour"] = "red"
    assert "uavs.0.colour: unknown field" in _err(minimal)


def test_wrong_type(minimal: dict[str, Any]) -> None:
    minimal["uavs"][0]["x"] = "far"
    assert "uavs.0.x" in _err(minimal)


@pytest.mark.parametrize(
    ("path", "value"),
    [
        (("uavs", 0, "speed"), 0.0),
        (("sensor", "detection_range_m"), -1.0),
        (("no_fly_zones", 0, "circles", 0, "radius"), 0.0),
        (("emitters", 0, "beamwidth_deg"), -4.0),
    ],
)
def test_non_positive(minimal: dict[str, Any], path: tuple[Any, ...], value: float) -> None:
    target: Any = minimal
    for p in path[:-1]:
        target = target.setdefault(p, {}) if isinstance(p, str) else target[p]
    target[path[-1]] = value
    msg = _err(minimal)
    assert ".".join(str(p) for p in path) in msg and "greater than 0" in msg


def test_self_intersecting_polygon(minimal: dict[str, Any]) -> None:
    bowtie = [[0, 10000], [2000, 12000], [2000, 10000], [0, 12000]]
    minimal["no_fly_zones"].append({"name": "P", "polygons": [bowtie]})
    msg = _err(minimal)
    assert "no_fly_zones.1.polygons" in msg and "not a simple polygon" in msg


def test_uav_inside_zone(minimal: dict[str, Any]) -> None:
    minimal["uavs"][1].update(x=5000.0, y=15500.0)
    msg = _err(minimal)
    assert "uavs[1] (id 2) starts inside no-fly zone 'Z'" in msg


def test_uav_inside_polygon_zone(minimal: dict[str, Any]) -> None:
    minimal["no_fly_zones"] = [{"name": "P", "polygons": [[[-10, -10], [10, -10], [0, 10]]]}]
    assert "starts inside no-fly zone 'P'" in _err(minimal)


def test_duplicate_ids(minimal: dict[str, Any]) -> None:
    minimal["uavs"][1]["id"] = 1
    assert "uavs: duplicate id 1" in _err(minimal)
    minimal["uavs"][1]["id"] = 2
    minimal["emitters"].append({"id": 1, "x": 0, "y": 1})
    assert "emitters: duplicate id 1" in _err(minimal)


def test_no_uavs(minimal: dict[str, Any]) -> None:
    minimal["uavs"] = []
    assert "uavs: at least one UAV" in _err(minimal)


def test_missing_required(minimal: dict[str, Any]) -> None:
    del minimal["uavs"]
    assert "uavs: Field required" in _err(minimal)


def test_emitter_off_before_on(minimal: dict[str, Any]) -> None:
    minimal["emitters"][0].update(on_s=100.0, off_s=50.0)
    assert "emitters.0" in _err(minimal)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="no such file"):
        load_scenario(tmp_path / "nope.toml")


def test_invalid_toml(tmp_path: Path) -> None:
    p = tmp_path / "bad.toml"
    p.write_text("name = \n[[uavs]\n")
    with pytest.raises(ScenarioError, match="invalid TOML"):
        load_scenario(p)


def test_unreadable_file(tmp_path: Path) -> None:
    p = tmp_path / "bin.toml"
    p.write_bytes(b"\xff\xfe\x00bad")
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(p)


def test_json_accepted(write_json: Any, minimal: dict[str, Any]) -> None:
    scn = load_scenario(write_json(minimal))
    assert scn.name == "minimal" and scn.controller.k_d == 0.001


def test_schema_has_fields() -> None:
    s = schema()
    assert "uavs" in s["properties"] and "Uav" in s["$defs"]


@pytest.mark.parametrize(
    ("mutate", "needle"),
    [
        (lambda d: d["uavs"][0].update(colour=1), "unknown field"),
        (lambda d: d["uavs"][0].update(speed=-30), "uavs.0.speed"),
        (lambda d: d.update(uavs=[]), "at least one UAV"),
    ],
)
def test_cli_bad_scenario_exit_2(
    write_json: Any, minimal: dict[str, Any], capsys: pytest.CaptureFixture[str], mutate: Any,
    needle: str, tmp_path: Path,
) -> None:
    mutate(minimal)
    code = main(["run", str(write_json(minimal)), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err and "Traceback" not in err


def test_cli_missing_file_exit_2_in_subprocess(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "hmpc.cli", "run", str(tmp_path / "missing.toml")],
        capture_output=True, text=True, check=False,
    )
    assert proc.returncode == 2
    assert "missing.toml: no such file" in proc.stderr and "Traceback" not in proc.stderr


def test_cli_bad_override_exit_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code = main(["run", "thesis-4.6.1", "--controller", "greedy", "--out", str(tmp_path)])
    assert code == 2
    assert "controller.name" in capsys.readouterr().err


def test_cli_bad_argument_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["run", "--seed", "abc"])
    assert info.value.code == 2


def test_cli_scenarios_lists_builtins(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    assert "thesis-4.6.1" in out and "thesis-4.4.4" in out
