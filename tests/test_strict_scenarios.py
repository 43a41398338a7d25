"""Strict scenarios (issue 30, item 3, and item 7's planner grids): no type coercion, no
duplicate keys, physical limits on every size, named zones, a warning for GeoJSON zones far
from the field, and a memory estimate that covers the planners' steps and headings.

Each bad input is refused at validation with exit code 2 and a message naming the field.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hmpc.app.cli import main
from hmpc.app.overrides import resolve_scenario
from hmpc.config.geozones import far_zones
from hmpc.config.load import builtin_names, load_scenario, schema
from hmpc.config.scenario import parse_scenario, scenario_warnings
from hmpc.core import limits
from hmpc.core.schema import ScenarioError

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "geodetic"


def _err(data: dict[str, Any]) -> str:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, "scn")
    return str(info.value)


def _set(data: dict[str, Any], path: tuple[Any, ...], value: Any) -> None:
    target: Any = data
    for p in path[:-1]:
        target = target.setdefault(p, {}) if isinstance(p, str) else target[p]
    target[path[-1]] = value


def _cli_refuses(path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
                 *args: str) -> str:
    """``hmpc run`` of ``path``: exit 2, no traceback, no output folder; its stderr."""
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--quiet", "--no-plots", *args]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.startswith("hmpc: error: ")
    assert not out.exists()
    return err


# -- 1. no type coercion ----------------------------------------------------------------------

@pytest.mark.parametrize(("path", "value", "needle"), [
    (("seed",), "1", "seed: Input should be a valid integer"),
    (("duration_s",), "600", "duration_s: Input should be a valid number"),
    (("sensor", "detection_range_m"), "40000", "sensor.detection_range_m: Input should be a "
                                               "valid number"),
    (("uavs", 0, "x"), "100", "uavs.0.x: Input should be a valid number"),
    (("uavs", 0, "id"), True, "uavs.0.id: Input should be a valid integer"),
    (("uavs", 0, "id"), 1.0, "uavs.0.id: Input should be a valid integer"),
    (("emitters", 0, "vx"), True, "emitters.0.vx: Input should be a valid number"),
    (("dynamics", "allow_stop"), 1, "dynamics.allow_stop: Input should be a valid boolean"),
    (("dynamics", "allow_stop"), "true", "dynamics.allow_stop: Input should be a valid boolean"),
    (("controller", "lookahead_steps"), "7", "controller.lookahead_steps: Input should be a "
                                             "valid integer"),
    (("emitters", 0, "windows"), [["0", 100.0]], "emitters.0.windows.0.0: Input should be a "
                                                 "valid number"),
    (("no_fly_zones", 0, "name"), 7, "no_fly_zones.0.name: Input should be a valid string"),
])
def test_no_type_coercion(minimal: dict[str, Any], path: tuple[Any, ...], value: Any,
                          needle: str) -> None:
    _set(minimal, path, value)
    assert needle in _err(minimal)


def test_numeric_string_in_a_json_file_exit_2(write_json: Any, minimal: dict[str, Any],
                                              tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    minimal["seed"] = "1"
    err = _cli_refuses(write_json(minimal), tmp_path, capsys)
    assert "seed: Input should be a valid integer" in err


def test_quoted_number_in_set_exit_2(write_json: Any, minimal: dict[str, Any], tmp_path: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    err = _cli_refuses(write_json(minimal), tmp_path, capsys,
                       "--set", 'sensor.detection_range_m="40000"')
    assert ('--set sensor.detection_range_m="40000": minimal: sensor.detection_range_m: Input '
            "should be a valid number (VALUE was read as a string") in err


def test_what_must_keep_working(write_json: Any, minimal: dict[str, Any], tmp_path: Path) -> None:
    """A bare --set number is a number, an int is a float, literals are strings, a numpy
    integer is an id, a TOML int is a float."""
    path = write_json(minimal)
    scn = resolve_scenario(str(path), [("duration_s", "600"), ("seed", "3"),
                                       ("planner.name", "rollout"), ("planner.step_m", "1000")])
    assert (scn.duration_s, scn.seed, scn.planner.name, scn.planner.step_m) == (
        600.0, 3, "rollout", 1000.0)
    assert isinstance(scn.duration_s, float) and isinstance(scn.planner.step_m, float)
    minimal["uavs"][0]["id"] = np.int64(7)
    minimal["emitters"][0]["x"] = np.float64(10.0)
    scn = parse_scenario(minimal)
    assert scn.uavs[0].id == 7 and type(scn.uavs[0].id) is int
    toml = tmp_path / "ints.toml"
    toml.write_text('[[uavs]]\nid = 1\nx = 0\ny = 0\nspeed = 30\nheading_deg = 90\n'
                    '[[emitters]]\nid = 1\nx = 0\ny = 30000\nwindows = [[0, 600]]\n'
                    '[[no_fly_zones]]\nname = "P"\npolygons = [[[5000, 5000], [6000, 5000], '
                    '[6000, 6000]]]\n')
    scn = load_scenario(toml)
    assert isinstance(scn.uavs[0].speed, float) and scn.uavs[0].speed == 30.0
    assert scn.emitters[0].windows == [(0.0, 600.0)]
    assert scn.no_fly_zones[0].polygons == [[(5000.0, 5000.0), (6000.0, 5000.0),
                                             (6000.0, 6000.0)]]


def test_every_builtin_round_trips_through_its_json_file(tmp_path: Path) -> None:
    """``hmpc run DIR/scenario.json``: JSON lists for the tuple fields (windows, polygon
    vertices) still load, and give the same scenario."""
    for name in [*builtin_names(), str(EXAMPLE / "scenario.toml")]:
        scn = load_scenario(name)
        path = tmp_path / "scenario.json"
        path.write_text(json.dumps(scn.model_dump(mode="json"), indent=2))
        assert load_scenario(path) == scn, name


# -- 2. duplicate keys ------------------------------------------------------------------------

def test_duplicate_json_keys_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    top = tmp_path / "top.json"
    top.write_text('{"seed": 1, "seed": 2, "uavs": [{"id": 1, "x": 0, "y": 0}], '
                   '"emitters": [{"id": 1, "x": 0, "y": 30000}]}')
    err = _cli_refuses(top, tmp_path, capsys)
    assert "invalid JSON: duplicate key 'seed'" in err
    nested = tmp_path / "nested.json"
    nested.write_text('{"uavs": [{"id": 1, "x": 0, "x": 5, "y": 0}], '
                      '"emitters": [{"id": 1, "x": 0, "y": 30000}]}')
    with pytest.raises(ScenarioError, match="duplicate key 'x'"):
        load_scenario(nested)


def test_duplicate_toml_keys_refused(tmp_path: Path) -> None:
    p = tmp_path / "dup.toml"
    p.write_text("seed = 1\nseed = 2\n")
    with pytest.raises(ScenarioError, match="invalid TOML"):
        load_scenario(p)


def test_duplicate_geojson_keys_refused(tmp_path: Path) -> None:
    shutil.copy(EXAMPLE / "scenario.toml", tmp_path)
    text = (EXAMPLE / "zones.geojson").read_text()
    (tmp_path / "zones.geojson").write_text(
        text.replace('"name": "mast",', '"name": "mast", "name": "other",'))
    with pytest.raises(ScenarioError, match="zones.geojson: invalid JSON: duplicate key 'name'"):
        load_scenario(tmp_path / "scenario.toml")


# -- 3. values of absurd size -----------------------------------------------------------------

#: (path, value, the field the message names): every one was accepted or crashed (exit 1).
ABSURD = [
    (("uavs", 0, "x"), 1e300, "uavs.0.x"),
    (("uavs", 0, "y"), -1e300, "uavs.0.y"),
    (("emitters", 0, "x"), 1e300, "emitters.0.x"),
    (("no_fly_zones", 0, "circles", 0, "radius"), 1e300, "no_fly_zones.0.circles.0.radius"),
    (("no_fly_zones", 0, "circles", 0, "x"), 1e300, "no_fly_zones.0.circles.0.x"),
    (("uavs", 0, "speed"), 1e300, "uavs.0.speed"),
    (("uavs", 0, "heading_deg"), 1e300, "uavs.0.heading_deg"),
    (("emitters", 0, "vx"), 1e300, "emitters.0.vx"),
    (("emitters", 0, "vy"), -1e300, "emitters.0.vy"),
    (("emitters", 0, "scan_rate_deg_s"), 1e-300, "emitters.0.scan_rate_deg_s"),
    (("emitters", 0, "accel_sigma"), 1e300, "emitters.0.accel_sigma"),
    (("emitters", 0, "power_dbm"), 1e300, "emitters.0.power_dbm"),
    (("emitters", 0, "windows"), [[0.0, 1e300]], "emitters.0.windows.0.1"),
    (("uavs", 0, "id"), 2**63, "uavs.0.id"),
    (("emitters", 0, "id"), 2**64, "emitters.0.id"),
    (("uavs", 0, "id"), 2**53, "uavs.0.id"),
    (("seed",), 2**64, "seed"),
    (("sensor", "bearing_sigma_deg"), 1e300, "sensor.bearing_sigma_deg"),
    (("sensor", "bearing_sigma_deg"), 1e-300, "sensor.bearing_sigma_deg"),
    (("sensor", "range_sigma_frac"), 1e300, "sensor.range_sigma_frac"),
    (("sensor", "range_sigma_frac"), 1e-300, "sensor.range_sigma_frac"),
    (("sensor", "detection_range_m"), 1e300, "sensor.detection_range_m"),
    (("tracker", "accel_sigma"), 1e300, "tracker.accel_sigma"),
    (("tracker", "init_velocity_sigma"), 1e300, "tracker.init_velocity_sigma"),
    (("truth_accel_interval_s",), 1e300, "truth_accel_interval_s"),
    (("dynamics", "accelerations"), [0.0, 1e300], "dynamics.accelerations.1"),
    (("controller", "min_range_m"), 1e300, "controller.min_range_m"),
    (("planner", "step_m"), 1e300, "planner.step_m"),
    (("planner", "heading_step_deg"), 1e300, "planner.heading_step_deg"),
]


@pytest.mark.parametrize(("path", "value", "field"), ABSURD)
def test_absurd_sizes_refused(minimal: dict[str, Any], path: tuple[Any, ...], value: Any,
                              field: str) -> None:
    _set(minimal, path, value)
    msg = _err(minimal)
    assert f"scn: {field}: " in msg


@pytest.mark.parametrize(("path", "value", "field"), [
    (("no_fly_zones", 0, "circles", 0, "radius"), 1e300, "radius"),
    (("uavs", 0, "x"), 1e300, "uavs.0.x"),
    (("uavs", 0, "speed"), 1e300, "uavs.0.speed"),
    (("emitters", 0, "scan_rate_deg_s"), 1e-300, "emitters.0.scan_rate_deg_s"),
    (("uavs", 0, "id"), 2**63, "uavs.0.id"),
    (("sensor", "bearing_sigma_deg"), 1e300, "sensor.bearing_sigma_deg"),
])
def test_issue_30_sizes_exit_2(write_json: Any, minimal: dict[str, Any], tmp_path: Path,
                               capsys: pytest.CaptureFixture[str], path: tuple[Any, ...],
                               value: Any, field: str) -> None:
    """The issue's list: exit 1 deep in the run (or a silent run) before, exit 2 now."""
    _set(minimal, path, value)
    err = _cli_refuses(write_json(minimal), tmp_path, capsys)
    assert field in err and ("must be at most" in err or "must be at least" in err)


def test_manoeuvres_imm_and_sensor_kinds_bounded(minimal: dict[str, Any]) -> None:
    em = minimal["emitters"][0]
    em["manoeuvres"] = [{"kind": "turn", "start_s": 10.0, "duration_s": 5.0, "rate_deg_s": 1e300}]
    assert "emitters.0.manoeuvres.0.rate_deg_s: must be at most 360 deg/s" in _err(minimal)
    em["manoeuvres"] = [{"kind": "velocity", "start_s": 10.0, "duration_s": 5.0, "vx": 1e300}]
    assert "emitters.0.manoeuvres.0.vx: must be at most 8000 m/s" in _err(minimal)
    del em["manoeuvres"]
    em["on_s"] = 1e300
    assert "on_s: must be at most 1e+07 s" in _err(minimal)
    del em["on_s"]
    minimal["tracker"] = {"model": "imm", "imm_models": [
        {"kind": "cv", "accel_sigma": 0.1},
        {"kind": "turn", "accel_sigma": 1e300, "rate_deg_s": 3.0}]}
    assert "tracker.imm_models.1.accel_sigma: must be at most 1000 m/s^2" in _err(minimal)
    minimal["sensor"] = {"model": "tdoa", "tdoa_sigma_s": 1e-300}
    minimal["tracker"] = {"model": "tdoa-ekf"}
    assert "sensor.tdoa_sigma_s: must be at least 1e-12 s" in _err(minimal)
    minimal["sensor"] = {"model": "received-power"}
    minimal["tracker"] = {"model": "power-ekf", "power_prior_dbm": 1e300}
    assert "tracker.power_prior_dbm: must be at most 300 dBm" in _err(minimal)


def test_origin_altitude_bounded(tmp_path: Path) -> None:
    text = (EXAMPLE / "scenario.toml").read_text()
    shutil.copy(EXAMPLE / "zones.geojson", tmp_path)
    p = tmp_path / "scenario.toml"
    p.write_text(text.replace("origin = { lat_deg = 51.2, lon_deg = -1.9 }",
                              "origin = { lat_deg = 51.2, lon_deg = -1.9, alt_m = 1e300 }"))
    with pytest.raises(ScenarioError, match=r"origin.alt_m: must be at most 100000 m"):
        load_scenario(p)


def test_limits_are_physical_and_the_builtins_within_them(minimal: dict[str, Any]) -> None:
    """The bounds themselves are accepted; every built-in and the example validate; the
    JSON Schema states them."""
    for path, value in [(("uavs", 0, "speed"), limits.SPEED.hi),
                        (("uavs", 0, "x"), -limits.DISTANCE.hi),
                        (("uavs", 0, "id"), limits.ID.hi),
                        (("emitters", 0, "scan_rate_deg_s"), limits.SCAN_RATE.lo),
                        (("sensor", "bearing_sigma_deg"), limits.BEARING_SIGMA.hi)]:
        data = json.loads(json.dumps(minimal))
        _set(data, path, value)
        parse_scenario(data)
    for name in [*builtin_names(), str(EXAMPLE / "scenario.toml")]:
        load_scenario(name)
    props = schema()["$defs"]["Uav"]["properties"]
    assert props["speed"]["maximum"] == limits.SPEED.hi
    assert props["x"]["minimum"] == limits.DISTANCE.lo


# -- 4. zone names ----------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["", "   "])
def test_empty_zone_name_refused(minimal: dict[str, Any], name: str) -> None:
    minimal["no_fly_zones"][0]["name"] = name
    assert "scn: no_fly_zones.0.name: " in _err(minimal)


# -- 5. GeoJSON zones far from the field ------------------------------------------------------

def _geojson_copy(tmp_path: Path, transform: Any) -> Path:
    """The geodetic example in ``tmp_path``, its zones' positions passed through
    ``transform([lon, lat]) -> [a, b]``."""
    shutil.copy(EXAMPLE / "scenario.toml", tmp_path)
    doc = json.loads((EXAMPLE / "zones.geojson").read_text())

    def walk(c: Any) -> Any:
        return transform(c) if isinstance(c[0], int | float) else [walk(x) for x in c]

    for f in doc["features"]:
        f["geometry"]["coordinates"] = walk(f["geometry"]["coordinates"])
    (tmp_path / "zones.geojson").write_text(json.dumps(doc))
    return tmp_path / "scenario.toml"


def test_geojson_in_lat_lon_order_warns(tmp_path: Path) -> None:
    scn = load_scenario(_geojson_copy(tmp_path, lambda p: [p[1], p[0]]))
    (warning,) = far_zones(scn)
    assert warning.startswith("no_fly_zones_geojson: zones.geojson: zones 'range danger area', "
                              "'mast' lie at least 5,9")
    assert "look like [lat, lon]" in warning and "Swap the two numbers" in warning
    assert scenario_warnings(scn) == [warning]
    # scenario.json of the run (zones resolved, files not read again) warns the same
    again = parse_scenario(json.loads(json.dumps(scn.model_dump(mode="json"))))
    assert far_zones(again) == [warning]


def test_geojson_far_but_not_swapped_warns_without_blaming_the_order(tmp_path: Path) -> None:
    scn = load_scenario(_geojson_copy(tmp_path, lambda p: [p[0] + 120.0, p[1]]))
    (warning,) = far_zones(scn)
    assert "can keep nothing out" in warning and "[lat, lon]" not in warning


def test_geojson_near_the_field_no_warning() -> None:
    assert far_zones(load_scenario(EXAMPLE / "scenario.toml")) == []
    for name in builtin_names():
        assert far_zones(load_scenario(name)) == []


def test_geojson_warning_on_stderr_and_in_summary(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    path = _geojson_copy(tmp_path, lambda p: [p[1], p[0]])
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--quiet", "--no-plots",
                 "--duration", "3"]) == 0
    err = capsys.readouterr().err
    assert "hmpc: warning: no_fly_zones_geojson: zones.geojson: " in err
    warnings = json.loads((out / "summary.json").read_text())["warnings"]
    assert any("look like [lat, lon]" in w for w in warnings)


# -- 6. planner grids -------------------------------------------------------------------------

def test_planner_step_beyond_memory_refused(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    """planner.step_m = 1e-3 failed after 27 s with a MemoryError; now refused at once."""
    err = _cli_refuses(Path("thesis-4.6.1"), tmp_path, capsys, "--set", "planner.step_m=1e-3")
    assert "more than the 2 GiB limit" in err and "planner path steps" in err
    assert err.rstrip().endswith("raise planner.step_m")


def test_planner_headings_beyond_memory_refused(minimal: dict[str, Any]) -> None:
    for value in (1e-6, 5e-324):
        minimal["planner"] = {"heading_step_deg": value}
        msg = _err(minimal)
        assert "planner heading options" in msg and "raise planner.heading_step_deg" in msg


def test_planner_estimate_only_where_a_step_planner_runs(minimal: dict[str, Any]) -> None:
    """The exact planner and the myopic controller take no steps: any step_m fits."""
    minimal["planner"] = {"step_m": 1e-3, "name": "exact"}
    parse_scenario(minimal)
    minimal["planner"] = {"step_m": 1e-3}
    minimal["controller"] = {"name": "myopic"}
    parse_scenario(minimal)


def test_builtin_planner_steps_pass() -> None:
    from hmpc.config.limits import MAX_RUN_BYTES, memory_estimate

    for name in [*builtin_names(), str(EXAMPLE / "scenario.toml")]:
        terms = memory_estimate(load_scenario(name))
        planner = sum(b for b, why, _ in terms if "planner" in why)
        assert 0 < planner < 0.01 * MAX_RUN_BYTES, name
