"""Emitter on/off windows: validation, the one-window shorthand, and detections only inside."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest

from hmpc.app.cli import main
from hmpc.config.load import load_scenario
from hmpc.config.scenario import parse_scenario
from hmpc.core.schema import ScenarioError
from hmpc.sim.simulation import simulate
from hmpc.world.emitters import in_windows


def _emitter(minimal: dict[str, Any], **fields: Any) -> dict[str, Any]:
    minimal["emitters"][0].update(fields)
    return minimal


def _err(data: dict[str, Any]) -> str:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, "scn")
    return str(info.value)


# ---------------------------------------------------------------- validation


def test_default_is_always_on(minimal: dict[str, Any]) -> None:
    scn = parse_scenario(minimal)
    assert scn.emitters[0].windows == [(0.0, None)]
    assert scn.model_dump(mode="json")["emitters"][0]["windows"] == [[0.0, None]]


def test_open_last_window_written_with_one_number(minimal: dict[str, Any]) -> None:
    scn = parse_scenario(_emitter(minimal, windows=[[0, 600], [900]]))
    assert scn.emitters[0].windows == [(0.0, 600.0), (900.0, None)]


def test_toml_windows(tmp_path: Path) -> None:
    p = tmp_path / "w.toml"
    p.write_text("[[uavs]]\nid = 1\nx = 0\ny = 0\n"
                 "[[emitters]]\nid = 1\nx = 0\ny = 3e4\nwindows = [[0, 600], [900, 1800]]\n")
    assert load_scenario(p).emitters[0].windows == [(0.0, 600.0), (900.0, 1800.0)]


@pytest.mark.parametrize(
    ("fields", "expected"),
    [
        ({"on_s": 200.0}, [(200.0, None)]),
        ({"off_s": 400.0}, [(0.0, 400.0)]),
        ({"on_s": 100.0, "off_s": 300.0}, [(100.0, 300.0)]),
        ({"on_s": 0.0, "off_s": None}, [(0.0, None)]),  # what older scenario.json files hold
    ],
)
def test_shorthand_resolves_to_windows(minimal: dict[str, Any], fields: dict[str, Any],
                                       expected: list[Any]) -> None:
    scn = parse_scenario(_emitter(minimal, **fields))
    assert scn.emitters[0].windows == expected
    dumped = scn.model_dump(mode="json")["emitters"][0]
    assert "on_s" not in dumped and "off_s" not in dumped  # scenario.json keeps windows only
    assert parse_scenario(scn.model_dump(mode="json")) == scn


@pytest.mark.parametrize(
    ("fields", "needle"),
    [
        ({"windows": [[0, 600]], "off_s": 300.0},
         "emitters.0: give either windows or on_s/off_s"),
        ({"windows": [[0, 600], [500, 900]]},
         "emitters.0.windows: window 1 starts at 500.0, before window 0 ends (600.0)"),
        ({"windows": [[900, 1000], [0, 600]]}, "must be sorted"),
        ({"windows": [[0, None], [900, 1000]]},
         "window 0 has no end, only the last one may be open"),
        ({"windows": [[600, 600]]}, "window 0: end (600.0) must be after start (600.0)"),
        ({"windows": [[600, 100]]}, "window 0: end (100.0) must be after start (600.0)"),
        ({"windows": [[-5, 100]]}, "emitters.0.windows.0.0: Input should be greater than"),
        ({"windows": [[float("inf"), None]]},
         "emitters.0.windows.0.0: Input should be a finite number"),
        ({"windows": []}, "emitters.0.windows: List should have at least 1 item"),
        ({"windows": [[0, 1, 2]]}, "emitters.0.windows.0"),
        ({"on_s": 100.0, "off_s": 50.0}, "off_s (50.0) must be after on_s (100.0)"),
        ({"on_s": -1.0}, "emitters.0: on_s: must be >= 0"),
    ],
)
def test_bad_windows(minimal: dict[str, Any], fields: dict[str, Any], needle: str) -> None:
    assert needle in _err(_emitter(minimal, **fields))


def test_touching_windows_accepted(minimal: dict[str, Any]) -> None:
    scn = parse_scenario(_emitter(minimal, windows=[[0, 600], [600, 900]]))
    assert len(scn.emitters[0].windows) == 2


# ---------------------------------------------------------------- in_windows


def test_in_windows_against_brute_force() -> None:
    rng = np.random.default_rng(0)
    edges = np.sort(rng.uniform(0, 1000, 8))
    starts, ends = edges[0::2], edges[1::2].copy()
    ends[-1] = np.inf
    t = np.concatenate([rng.uniform(-100, 1100, 500), edges, [np.inf, np.nan]])
    brute = np.array([any(s <= x < e for s, e in zip(starts, ends, strict=True)) for x in t])
    np.testing.assert_array_equal(in_windows(t, starts, ends), brute)
    np.testing.assert_array_equal(in_windows(t.reshape(-1, 2), starts, ends),
                                  brute.reshape(-1, 2))


# ---------------------------------------------------------------- simulation


def _detection_times(minimal: dict[str, Any], windows: list[Any], duration: float
                     ) -> np.ndarray:
    scn = parse_scenario(_emitter(minimal, windows=windows) | {"duration_s": duration})
    d = simulate(scn).recording.detections
    return np.asarray(d["t"][d["emitter"] == 1])


def test_no_detection_while_off_and_resumes_after(minimal: dict[str, Any]) -> None:
    """Off from 100 s to 160 s: detections before and after, none in between."""
    t = _detection_times(minimal, [[0, 100], [160]], 240.0)
    assert np.any(t < 100.0) and np.any(t >= 160.0)
    assert not np.any((t >= 100.0) & (t < 160.0))
    assert t[t >= 160.0].min() < 160.0 + 6.0  # the first scan after switching on (5 s period)


@pytest.mark.slow
def test_off_from_600_to_900_s(minimal: dict[str, Any]) -> None:
    t = _detection_times(minimal, [[0, 600], [900, 1800]], 1000.0)
    assert np.any(t < 600.0) and np.any(t >= 900.0)
    assert not np.any((t >= 600.0) & (t < 900.0))
    assert t[t >= 900.0].min() < 906.0


def test_run_with_shorthand_reproduces_from_scenario_json(
    tmp_path: Path, write_json: Any, minimal: dict[str, Any]
) -> None:
    """The shorthand is resolved in scenario.json, and re-running that file is the same run."""
    src = write_json(_emitter(minimal, on_s=20.0, off_s=40.0))
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["run", str(src), "--out", str(a), "--duration", "60", "--no-plots",
                 "--quiet"]) == 0
    resolved = json.loads((a / "scenario.json").read_text())
    assert resolved["emitters"][0]["windows"] == [[20.0, 40.0]]
    assert "on_s" not in resolved["emitters"][0]
    assert main(["run", str(a / "scenario.json"), "--out", str(b), "--no-plots",
                 "--quiet"]) == 0
    det = pq.read_table(a / "detections.parquet")
    assert det.equals(pq.read_table(b / "detections.parquet"))
    t = det.column("t").to_numpy()
    assert len(t) and np.all((t >= 20.0) & (t < 40.0))
