"""Scenario validation: each kind of bad input gets a message naming the field (exit code 2)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from hmpc.app.cli import main
from hmpc.config.load import builtin_names, load_scenario, schema
from hmpc.config.scenario import parse_scenario
from hmpc.core.schema import ScenarioError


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
    assert scn.emitters[0].scan_rate_deg_s == 72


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
        (("emitters", 0, "scan_rate_deg_s"), -72.0),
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


@pytest.mark.slow
def test_cli_missing_file_exit_2_in_subprocess(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "hmpc.app.cli", "run", str(tmp_path / "missing.toml")],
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


def _set(data: dict[str, Any], path: tuple[Any, ...], value: Any) -> None:
    target: Any = data
    for p in path[:-1]:
        target = target.setdefault(p, {}) if isinstance(p, str) else target[p]
    target[path[-1]] = value


NON_FINITE_FIELDS = [
    ("uavs", 0, "x"),
    ("uavs", 1, "y"),
    ("uavs", 0, "heading_deg"),
    ("uavs", 0, "speed"),
    ("emitters", 0, "vx"),
    ("emitters", 0, "y"),
    ("emitters", 0, "accel_sigma"),
    ("duration_s",),
    ("record_interval_s",),
    ("controller", "k_v"),
    ("sensor", "detection_range_m"),
    ("no_fly_zones", 0, "circles", 0, "radius"),
]


@pytest.mark.parametrize("value", [float("nan"), float("inf"), float("-inf")])
@pytest.mark.parametrize("path", NON_FINITE_FIELDS)
def test_non_finite_rejected(minimal: dict[str, Any], path: tuple[Any, ...],
                             value: float) -> None:
    _set(minimal, path, value)
    msg = _err(minimal)
    assert f"{'.'.join(str(p) for p in path)}: Input should be a finite number" in msg


@pytest.mark.parametrize(
    ("mutate", "needle"),
    [
        (lambda d: _set(d, ("dynamics", "accelerations"), [0.0, float("nan")]),
         "dynamics.accelerations.1: Input should be a finite number"),
        (lambda d: d["no_fly_zones"].append(
            {"name": "P", "polygons": [[[0, 9000], [10, 9000], [5, float("inf")]]]}),
         "no_fly_zones.1.polygons.0.2.1: Input should be a finite number"),
        (lambda d: d["emitters"][0].update(windows=[[0.0, float("nan")]]),
         "emitters.0.windows.0.1: Input should be a finite number"),
        (lambda d: d["emitters"][0].update(off_s=float("nan")),
         "emitters.0: off_s: must be a finite"),
        (lambda d: d["emitters"][0].update(on_s=float("inf")),
         "emitters.0: on_s: must be a finite"),
    ],
)
def test_non_finite_in_lists_and_shorthands(minimal: dict[str, Any], mutate: Any,
                                            needle: str) -> None:
    mutate(minimal)
    assert needle in _err(minimal)


def test_toml_inf_and_nan_literals(tmp_path: Path) -> None:
    p = tmp_path / "s.toml"
    p.write_text(
        "duration_s = inf\n[[uavs]]\nid = 1\nx = nan\ny = 0\n"
        "[[emitters]]\nid = 1\nx = 0\ny = 3e4\noff_s = nan\n"
    )
    with pytest.raises(ScenarioError) as info:
        load_scenario(p)
    msg = str(info.value)
    assert "duration_s: Input should be a finite number" in msg
    assert "uavs.0.x: Input should be a finite number" in msg
    assert "emitters.0: off_s: must be a finite number" in msg


@pytest.mark.parametrize(
    ("changes", "needles"),
    [
        # (1e12 s is beyond the physical limit of a time now, hmpc.core.limits.TIME)
        ({"duration_s": 1e7}, ("recorder samples", "record_interval_s", "GiB")),
        ({"truth_accel_interval_s": 1e-9}, ("emitter truth steps", "truth_accel_interval_s")),
        ({"duration_s": 1e5, "record_interval_s": 1e-4},
         ("1e+09 recorder samples", "lengthen record_interval_s")),
        ({"controller": {"max_interval_s": 1e-6}}, ("controller.max_interval_s",)),
        ({"dynamics": {"heading_increment_deg": 1e-6}},
         ("heading options", "raise dynamics.heading_increment_deg")),
        # issue 30: with GNN this hung at 2 GB; the estimate ignored false alarms
        ({"sensor": {"false_alarm_rate_hz": 1e6}, "tracker": {"association": "gnn"}},
         ("false alarms", "lower sensor.false_alarm_rate_hz")),
    ],
)
def test_sizes_that_exhaust_memory_rejected(minimal: dict[str, Any], changes: dict[str, Any],
                                            needles: tuple[str, ...]) -> None:
    minimal.update(changes)
    msg = _err(minimal)
    assert "more than the 2 GiB limit" in msg
    for n in needles:
        assert n in msg


def test_memory_estimate_accepts_long_realistic_runs(minimal: dict[str, Any]) -> None:
    from hmpc.config.limits import MAX_RUN_BYTES, memory_estimate

    for n in builtin_names():
        assert sum(b for b, *_ in memory_estimate(load_scenario(n))) < 50e6
    minimal["duration_s"] = 86400.0  # a day, recorded every second
    scn = parse_scenario(minimal)
    assert sum(b for b, *_ in memory_estimate(scn)) < MAX_RUN_BYTES


def test_duration_override_inf_rejected() -> None:
    scn = load_scenario("thesis-4.6.1")
    with pytest.raises(ScenarioError, match="duration_s: Input should be a finite number"):
        scn.with_overrides(duration_s=float("inf"))


@pytest.mark.parametrize(
    ("mutate", "needle"),
    [
        (lambda d: _set(d, ("uavs", 0, "x"), float("nan")), "uavs.0.x"),
        (lambda d: _set(d, ("uavs", 0, "heading_deg"), float("inf")), "uavs.0.heading_deg"),
        (lambda d: _set(d, ("uavs", 1, "speed"), float("nan")), "uavs.1.speed"),
        (lambda d: _set(d, ("emitters", 0, "vx"), float("inf")), "emitters.0.vx"),
        (lambda d: _set(d, ("emitters", 0, "y"), float("nan")), "emitters.0.y"),
        (lambda d: _set(d, ("dynamics", "accelerations"), [0.0, float("inf")]),
         "dynamics.accelerations.1"),
        (lambda d: _set(d, ("duration_s",), float("inf")), "duration_s"),
        (lambda d: _set(d, ("duration_s",), 1e12), "duration_s"),
        (lambda d: _set(d, ("truth_accel_interval_s",), 1e-9), "truth_accel_interval_s"),
        (lambda d: d["emitters"][0].update(off_s=float("nan")), "off_s"),
    ],
)
def test_cli_crash_list_exit_2_no_output(
    write_json: Any, minimal: dict[str, Any], capsys: pytest.CaptureFixture[str], mutate: Any,
    needle: str, tmp_path: Path,
) -> None:
    """Each input of issue 9's crash list: exit 2 naming the field, no traceback, no DIR."""
    mutate(minimal)
    out = tmp_path / "o"
    code = main(["run", str(write_json(minimal)), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err and "Traceback" not in err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["scn.json"]


@pytest.mark.parametrize("value", ["inf", "nan", "-inf", "1e12"])
def test_cli_duration_override_exit_2(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                      value: str) -> None:
    out = tmp_path / "o"
    code = main(["run", "thesis-4.6.1", f"--duration={value}", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "duration_s" in err and "Traceback" not in err
    assert not out.exists()


def test_older_files_load_lookahead_moves_to_the_controller(minimal: dict[str, Any]) -> None:
    """Files written before the look-ahead settings became the controller's still load the
    same scenario; ``beamwidth_deg`` (read by no model) is accepted and dropped."""
    new = dict(minimal, dynamics={"model": "fixed-wing"},
               controller={"lookahead": "hard-turns", "lookahead_steps": 5, "terminal": "none"})
    old = dict(minimal, dynamics={"model": "fixed-wing", "lookahead": "hard-turns",
                                  "lookahead_steps": 5, "terminal": "none"})
    old["emitters"] = [dict(e, beamwidth_deg=4.0) for e in minimal["emitters"]]
    assert parse_scenario(old) == parse_scenario(new)
    c = parse_scenario(old).controller
    assert (c.lookahead, c.lookahead_steps, c.terminal) == ("hard-turns", 5, "none")
    both = dict(new, dynamics={"model": "fixed-wing", "lookahead_steps": 6})
    with pytest.raises(ScenarioError, match="dynamics.lookahead_steps: .*controller"):
        parse_scenario(both)


def test_lookahead_controls_must_be_first_step_options(minimal: dict[str, Any]) -> None:
    bad = dict(minimal, dynamics={"model": "fixed-wing", "accelerations": [0.0, 2.5, -2.5]})
    msg = _err(bad)
    assert "controller.lookahead_accelerations: [-5.0, 5.0] not among dynamics.accelerations" \
        in msg
