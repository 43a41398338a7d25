"""``[tracker]`` and ``[sensor]`` as one configuration class per filter or sensor kind
(issue 28): the discriminated unions, the migration of the old flat forms, the schema."""

from __future__ import annotations

import json
from typing import Any

import pytest

import hmpc
from hmpc.config.load import schema
from hmpc.config.tracker import BUILTIN_CONFIGS, CHOICE
from hmpc.core.schema import ScenarioError
from hmpc.sensors.power.config import PowerEkfConfig
from hmpc.sensors.scan.config import ScanEkfConfig
from hmpc.tracking.config import ImmConfig, KalmanConfig

#: The old flat form: every filter's fields in one table (before issue 28).
OLD_FLAT = {
    "ekf_iterations": 3, "power_prior_dbm": 70.0, "power_prior_sigma_db": 6.0,
    "scan_rate_known": False, "scan_rate_prior_deg_s": 60.0, "scan_rate_prior_sigma_deg_s": 2.0,
    "scan_phase_prior_sigma_deg": 90.0, "scan_fuse_bearings": False, "accel_sigma": 0.5,
    "imm_sigmas": [0.1, 1.0], "imm_sojourn_s": 100.0,
}


def _with_tracker(name: str, tracker: dict[str, Any]) -> hmpc.Scenario:
    data = hmpc.load_scenario(name).model_dump(mode="json")
    data["tracker"] = tracker
    return hmpc.parse_scenario(data, "test")


@pytest.mark.parametrize(("model", "cls", "kept"), [
    ("kalman", KalmanConfig, {"accel_sigma"}),
    ("imm", ImmConfig, {"accel_sigma", "imm_sigmas", "imm_sojourn_s"}),
    ("power-ekf", PowerEkfConfig, {"accel_sigma", "ekf_iterations", "power_prior_dbm",
                                   "power_prior_sigma_db"}),
])
def test_an_old_flat_table_loads_as_its_filters_class(model: str, cls: type, kept: set[str]
                                                      ) -> None:
    name = "received-power" if model == "power-ekf" else "thesis-4.6.1"
    scn = _with_tracker(name, {"model": model, **OLD_FLAT})
    assert type(scn.tracker) is cls
    dumped = scn.model_dump(mode="json")["tracker"]
    # the other filters' fields, which the old form took and ignored, are gone; its own kept
    assert set(dumped) <= set(cls.model_fields)
    assert all(dumped[k] == OLD_FLAT[k] for k in kept)
    # and the run is the run of the same table without them
    lean = _with_tracker(name, {"model": model, **{k: OLD_FLAT[k] for k in kept}})
    assert lean == scn


def test_a_field_no_filter_has_is_still_an_error() -> None:
    with pytest.raises(ScenarioError, match=r"tracker\.acel_sigma: unknown field"):
        _with_tracker("thesis-4.6.1", {"model": "kalman", "acel_sigma": 1.0})


def test_errors_name_the_field_without_the_union_tag() -> None:
    with pytest.raises(ScenarioError) as err:
        _with_tracker("scan-based", {"model": "scan-ekf", "scan_rate_prior_deg_s": -1.0})
    assert "tracker.scan_rate_prior_deg_s: Input should be greater than 0" in str(err.value)
    assert "scan-ekf." not in str(err.value)


def test_every_builtin_dumps_and_reloads_as_the_same_class() -> None:
    for name in ("thesis-4.6.1", "thesis-5.5", "manoeuvring-emitters", "received-power",
                 "scan-based", "tdoa", "clutter"):
        scn = hmpc.load_scenario(name)
        assert type(scn.tracker) is BUILTIN_CONFIGS[scn.tracker.model]
        again = hmpc.parse_scenario(json.loads(json.dumps(scn.model_dump(mode="json"))), name)
        assert again == scn
    assert type(hmpc.load_scenario("scan-based").tracker) is ScanEkfConfig


def test_switching_filters_by_override_keeps_the_shared_fields() -> None:
    base = hmpc.load_scenario("manoeuvring-emitters")  # an IMM with its own modes
    assert isinstance(base.tracker, ImmConfig)
    k = base.with_overrides(**{"tracker.model": "kalman", "tracker.accel_sigma": 0.01})
    assert isinstance(k.tracker, KalmanConfig) and k.tracker.accel_sigma == 0.01
    assert k.tracker.track_timeout_s == base.tracker.track_timeout_s


def test_the_schema_picks_exactly_one_class_per_model() -> None:
    s = schema()
    refs = [r["$ref"].rsplit("/", 1)[1] for r in s["properties"]["tracker"]["oneOf"]]
    assert refs[:6] == [c.__name__ for c in BUILTIN_CONFIGS.values()]
    consts = []
    for r in refs:
        m = s["$defs"][r]["properties"]["model"]
        consts.append(m.get("const", m.get("enum", m.get("not"))))
    builtin = [c[0] if isinstance(c, list) else c for c in consts[:6]]
    assert builtin == list(BUILTIN_CONFIGS)
    assert set(consts[6]["enum"]) == set(BUILTIN_CONFIGS)  # a plug-in's is none of them
    # (with no plug-in registered: "not" one of the built-ins)
    assert {f for c in BUILTIN_CONFIGS.values() for f in c.model_fields} == CHOICE.every_field()


def test_an_old_flat_sensor_table_loads_as_its_kinds_class() -> None:
    from hmpc.sensors.es.config import EsConfig
    from hmpc.sensors.power.config import ReceivedPowerConfig

    old = {"detection_range_m": 30000.0, "path_loss_exponent": 3.0, "shadowing_db": 4.0,
           "scan_timing_sigma_s": 0.02, "tdoa_sigma_s": 5e-8}
    data = hmpc.load_scenario("thesis-4.6.1").model_dump(mode="json")
    data["sensor"] = {"model": "es", **old}
    es = hmpc.parse_scenario(data, "old")
    assert type(es.sensor) is EsConfig and es.sensor.detection_range_m == 30000.0
    assert set(es.model_dump(mode="json")["sensor"]) <= set(EsConfig.model_fields)
    data = hmpc.load_scenario("received-power").model_dump(mode="json")
    data["sensor"] = {"model": "received-power", **old}
    rp = hmpc.parse_scenario(data, "old")
    assert isinstance(rp.sensor, ReceivedPowerConfig)
    assert (rp.sensor.path_loss_exponent, rp.sensor.shadowing_db) == (3.0, 4.0)
    with pytest.raises(ScenarioError, match="sensor.detection_rang: unknown field"):
        data["sensor"] = {"model": "es", "detection_rang": 1.0}
        hmpc.parse_scenario(data, "old")


def test_set_may_name_a_field_of_any_class_of_a_section() -> None:
    """``--set`` checks paths against every class of a section chosen by ``model``."""
    from hmpc.app.overrides import resolve_scenario

    scn = resolve_scenario("thesis-4.6.1", [("sensor.model", "received-power"),
                                            ("sensor.path_loss_exponent", "3.0"),
                                            ("tracker.model", "power-ekf"),
                                            ("tracker.power_prior_dbm", "70.0")])
    assert scn.sensor.model == "received-power"
    assert getattr(scn.sensor, "path_loss_exponent") == 3.0  # noqa: B009
    assert getattr(scn.tracker, "power_prior_dbm") == 70.0  # noqa: B009
    with pytest.raises(ScenarioError, match=r"sensor\.path_los: unknown field \(did you mean "
                       r"sensor\.path_loss_exponent\?\)"):
        resolve_scenario("thesis-4.6.1", [("sensor.path_los", "3")])
