"""Sensor kinds as plug-ins (hmpc.sensors.registry): the built-ins, a kind of one's own
registered from user code (examples/custom_sensor.py), and the errors a user meets."""

from __future__ import annotations

import importlib.util
import math
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

import hmpc
from hmpc.core.schema import ScenarioError
from hmpc.sensors import registry
from hmpc.sensors.registry import SensorKind

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "custom_sensor.py"


def _example() -> ModuleType:
    spec = importlib.util.spec_from_file_location("custom_sensor_example", EXAMPLE)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses resolve their module
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture
def example() -> Iterator[ModuleType]:
    """The example's module with its kind registered, removed again afterwards (so later
    tests in this process see the built-ins only)."""
    mod = _example()
    registry.register(mod.RANGING_BEARING)
    try:
        yield mod
    finally:
        registry.unregister("ranging-bearing")


def test_the_builtin_kinds_in_their_order() -> None:
    assert registry.sensor_models() == ("es", "bearing-only", "received-power",
                                        "scan-based", "tdoa")
    assert registry.tracker_models() == registry.BUILTIN_TRACKERS
    assert registry.filter_kind("power-ekf") is registry.kind("received-power")
    assert registry.filter_kind("kalman") is None and registry.filter_kind("imm") is None


def test_every_builtin_scenario_builds_its_sensor_and_filter_through_its_kind() -> None:
    for name in ("thesis-4.6.1", "received-power", "scan-based", "tdoa"):
        scn = hmpc.load_scenario(name)
        k = registry.kind(scn.sensor.model)
        assert type(hmpc.assemble(scn).sensor) is type(k.build(scn))
        fk = registry.filter_kind(scn.tracker.model)
        assert fk is None or fk is k


def test_an_unknown_kind_names_the_registered_ones() -> None:
    with pytest.raises(KeyError, match="unknown sensor.model 'sonar'; registered: 'es'"):
        registry.kind("sonar")
    with pytest.raises(ScenarioError, match=r"sensor.model: Input should be 'es', "
                       r"'bearing-only', 'received-power', 'scan-based' or 'tdoa'"):
        hmpc.load_scenario("thesis-4.6.1").with_overrides(**{"sensor.model": "sonar"})


def test_a_kind_or_filter_name_cannot_be_taken_twice() -> None:
    es = registry.kind("es")
    with pytest.raises(ValueError, match="'es' is registered already"):
        registry.register(es)
    with pytest.raises(ValueError, match="tracker.model 'power-ekf' is taken"):
        registry.register(SensorKind(name="x", build=es.build,
                                     filters={"power-ekf": lambda s: None}))  # type: ignore
    with pytest.raises(ValueError, match="tracker.model 'kalman' is taken"):
        registry.register(SensorKind(name="x", build=es.build,
                                     filters={"kalman": lambda s: None}))  # type: ignore
    with pytest.raises(KeyError):
        registry.unregister("es")  # a built-in stays


def test_builtin_kinds_take_no_options() -> None:
    with pytest.raises(ScenarioError, match="built-in sensor.model 'es' takes no options"):
        hmpc.load_scenario("thesis-4.6.1").with_overrides(**{"sensor.options": {"a": 1.0}})


def test_a_plugin_kind_is_validated_by_its_own_check(example: ModuleType) -> None:
    scn = hmpc.load_scenario("thesis-4.6.1")
    ok = scn.with_overrides(**{"sensor.model": "ranging-bearing",
                               "tracker.model": "ranging-bearing-ekf",
                               "sensor.options": {"growth_m": 2e4}})
    assert ok.sensor.model == "ranging-bearing"
    with pytest.raises(ScenarioError, match="sensor.model = 'ranging-bearing' and "
                       "tracker.model = 'ranging-bearing-ekf' go together"):
        scn.with_overrides(**{"sensor.model": "ranging-bearing",
                              "sensor.options": {"growth_m": 2e4}})
    with pytest.raises(ScenarioError, match="sensor: options: growth_m: Input should be "
                       "greater than 0"):
        scn.with_overrides(**{"sensor.model": "ranging-bearing",
                              "tracker.model": "ranging-bearing-ekf",
                              "sensor.options": {"growth_m": -1.0}})
    with pytest.raises(ScenarioError, match="options: growth: unknown field"):
        scn.with_overrides(**{"sensor.model": "ranging-bearing",
                              "tracker.model": "ranging-bearing-ekf",
                              "sensor.options": {"growth": 1.0}})
    assert example.RANGING_BEARING.parameters(ok).growth_m == 2e4
    # the JSON Schema lists the plug-in beside the built-ins while it is registered
    from hmpc.config.load import schema

    defs = schema()["$defs"]
    assert defs["PluginSensorConfig"]["properties"]["model"]["enum"] == ["ranging-bearing"]
    assert defs["PluginTrackerConfig"]["properties"]["model"]["enum"] == [
        "ranging-bearing-ekf"]
    assert defs["EsConfig"]["properties"]["model"]["const"] == "es"


def test_the_plugin_sensor_model_by_its_maths(example: ModuleType) -> None:
    s = example.RangingBearingSensor(detection_range=4e4, bearing_sigma=math.radians(5),
                                     growth_m=2e4)
    # sigma doubles at r = growth_m; the information is 1 / (r sigma(r))^2 across the line
    assert float(s.sigma(2e4)) == pytest.approx(2 * math.radians(5), rel=1e-15)
    delta = np.array([3e4, 0.0])
    info = s.information(delta)
    assert info[1, 1] == pytest.approx(1 / (3e4 * float(s.sigma(3e4))) ** 2, rel=1e-12)
    assert info[0, 0] == 0.0 and info[0, 1] == 0.0
    # the simulated bearing's spread is sigma(r): 4000 draws, within 5 %
    rng = np.random.default_rng(11)
    b = np.array([s.measure(0.0, 1, 1, np.zeros(2), delta, rng).bearing for _ in range(4000)])
    assert b.std() == pytest.approx(float(s.sigma(3e4)), rel=0.05)
    assert abs(b.mean()) < 4 * float(s.sigma(3e4)) / math.sqrt(4000)


@pytest.mark.slow
def test_the_custom_sensor_flies_the_thesis_scenario(example: ModuleType) -> None:
    scn = hmpc.load_scenario("thesis-4.6.1").with_overrides(**{
        "duration_s": 400.0, "sensor.model": "ranging-bearing",
        "tracker.model": "ranging-bearing-ekf", "sensor.options": {"growth_m": 2e4}})
    parts = hmpc.assemble(scn)
    assert isinstance(parts.sensor, example.RangingBearingSensor)
    assert isinstance(parts.tracker, example.RangingBearingEkf)
    res = hmpc.simulate(scn)
    s = res.summary()
    det, trk = res.recording.detections, res.recording.tracks
    assert s["nfz_intrusions"] == 0
    assert len(det["t"]) > 300
    assert "range" in det and np.isnan(det["range"]).all()  # a bearing-only sensor
    # its own filter fused every detection: one update row each
    assert int(trk["update"].sum()) == len(det["t"])
    for e in s["emitters"]:
        assert e["first_detection_s"] is not None
        # the filter's covariance is honest: the NEES of most rows inside the 95 % band
        assert e["nees_in_band_frac"] > 0.8
        # and the error is neither below the bound by much nor far above it
        assert 0.5 < e["rms_error_last_300s_m"] / e["pcrlb_rms_last_300s_m"] < 3.0
