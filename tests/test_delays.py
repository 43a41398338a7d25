"""Delays (hmpc.world.delays, hmpc.tracking.oosm): late detections fused exactly, late commands
applied at
the right time to the state they were decided for, and the invariants with delays.
"""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest

import hmpc
from hmpc.config.load import load_scenario
from hmpc.config.scenario import parse_scenario
from hmpc.core.geometry import segments_intersect
from hmpc.core.measurement import Measurement
from hmpc.core.schema import ScenarioError
from hmpc.sensors.bearing.filter import BearingEkfTracker
from hmpc.sensors.es.model import SensorModel
from hmpc.sim.simulation import _Run
from hmpc.sim.truth import build_truth, stream
from hmpc.tracking.imm import ImmTracker
from hmpc.tracking.oosm import RefilterTracker
from hmpc.tracking.tracker import KalmanTracker
from hmpc.world.delays import draw_latency
from invariants import assert_no_zone_entry

SENSOR = SensorModel(40000.0, np.deg2rad(5.0), 0.2)


def _detections(n: int, seed: int) -> list[tuple[Measurement, np.ndarray]]:
    """n detections of 2 moving emitters by 3 UAVs at random times over 300 s, some at the
    same time (the loop's order within one time: emitter, then UAV)."""
    rng = np.random.default_rng(seed)
    t = np.sort(np.round(rng.uniform(0.0, 300.0, n), 1))
    out = []
    for tk in t:
        e = int(rng.integers(1, 3))
        u = int(rng.integers(1, 4))
        e_pos = np.array([10000.0 * e, 30000.0]) + tk * np.array([3.0, -2.0 * e])
        u_pos = np.array([5000.0 * u + 20.0 * tk, 1000.0 + 25.0 * tk])
        out.append((SENSOR.measure(float(tk), u, e, u_pos, e_pos, rng), u_pos))
    out.sort(key=lambda d: (d[0].t, d[0].emitter, d[0].uav))
    return out


TRACKERS = {
    "kalman": lambda: KalmanTracker(1.0, 15.0, 60.0),
    "imm": lambda: ImmTracker((0.05, 1.0), 120.0, 15.0, 60.0),
    "bearing-ekf": lambda: BearingEkfTracker(1.0, 15.0, 60.0, init_r_scale=1.5,
                                             bearing_sigma=float(np.deg2rad(5.0))),
}


def _state(tr: Any) -> dict[int, tuple[float, np.ndarray, np.ndarray]]:
    return {k: tr.estimate(k) for k in tr.ids()}


@pytest.mark.parametrize(("checkpoint_every", "kind"), [
    pytest.param(c, k, marks=pytest.mark.slow) if (c, k) == (5, "imm") else (c, k)
    for c in (1, 5) for k in sorted(TRACKERS)])
def test_refilter_equals_the_in_sequence_filter_after_every_arrival(
        kind: str, checkpoint_every: int) -> None:
    """After each arrival the re-filtered tracker is the in-sequence filter fed every
    arrived detection in time order: the same bits (tolerance 1e-9 relative as well)."""
    dets = _detections(60, 7)
    delay = np.random.default_rng(3).exponential(20.0, len(dets))
    arrival = np.argsort([d[0].t + x for d, x in zip(dets, delay, strict=True)],
                         kind="stable")
    oosm = RefilterTracker(TRACKERS[kind](), checkpoint_every=checkpoint_every)
    arrived: set[int] = set()
    late = 0
    for j in arrival:
        m, pos = dets[j]
        late += any(i > j for i in arrived)
        oosm.fuse(m.emitter, m, pos, SENSOR)
        arrived.add(int(j))
        ref = TRACKERS[kind]()
        for i in sorted(arrived):
            ref.fuse(dets[i][0].emitter, dets[i][0], dets[i][1], SENSOR)
        got, want = _state(oosm), _state(ref)
        assert got.keys() == want.keys()
        for k in want:
            assert got[k][0] == want[k][0]
            np.testing.assert_allclose(got[k][1], want[k][1], rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(got[k][2], want[k][2], rtol=1e-9, atol=1e-9)
            assert np.array_equal(got[k][1], want[k][1])
    assert late > 10 and oosm.n_refiltered > 5  # many did arrive out of sequence


def test_refilter_forgets_beyond_its_history_and_refuses_older() -> None:
    dets = _detections(80, 11)
    oosm = RefilterTracker(KalmanTracker(1.0, 15.0, 60.0), checkpoint_every=4,
                           history_s=30.0)
    ref = KalmanTracker(1.0, 15.0, 60.0)
    # each detection arrives at most 30 s late: within the history, exact
    order = np.argsort([d[0].t + 30.0 * ((i * 7) % 10) / 10 for i, d in enumerate(dets)],
                       kind="stable")
    for j in order:
        oosm.fuse(dets[j][0].emitter, dets[j][0], dets[j][1], SENSOR)
    for m, pos in dets:
        ref.fuse(m.emitter, m, pos, SENSOR)
    for k in ref.ids():
        assert np.array_equal(oosm.estimate(k)[1], ref.estimate(k)[1])
    assert sum(len(oosm.log(k)) for k in ref.ids()) < len(dets)  # the old part forgotten
    m, pos = dets[0]
    with pytest.raises(ValueError, match="history"):
        oosm.fuse(m.emitter, m, pos, SENSOR)


def test_latency_draws() -> None:
    """Exponential jitter: mean within 5 standard errors; uniform: inside its interval."""
    rng = stream(1, 6, 0, 0)
    x = np.array([draw_latency(rng, 2.0, 3.0, False) for _ in range(20000)])
    assert x.min() >= 2.0
    assert abs(x.mean() - 5.0) < 5 * 3.0 / np.sqrt(len(x))
    assert abs(np.median(x - 2.0) - 3.0 * np.log(2)) < 0.1
    u = np.array([draw_latency(rng, 1.0, 4.0, True) for _ in range(20000)])
    assert u.min() >= 1.0 and u.max() <= 5.0
    assert abs(u.mean() - 3.0) < 5 * 4.0 / np.sqrt(12 * len(u))


def _with(scn: hmpc.Scenario, **delays: float | str) -> hmpc.Scenario:
    data = scn.model_dump(mode="json")
    data["delays"] = delays
    return parse_scenario(data, "scn")


def test_latency_has_its_own_stream() -> None:
    """Turning latency on changes no other random stream (truth, noise, beams)."""
    scn = load_scenario("thesis-4.6.1")
    a, b = build_truth(scn), build_truth(_with(scn, measurement_s=2.0, measurement_jitter_s=3.0))
    assert a.delay_rng is None and b.delay_rng is not None
    assert np.array_equal(a.phase0, b.phase0)
    assert np.array_equal(a.trajectories.positions_at(100.0), b.trajectories.positions_at(100.0))
    assert a.meas_rng[1][0].random() == b.meas_rng[1][0].random()
    assert b.latency(0, 0) >= 2.0


def test_zero_delays_are_todays_loop(minimal: dict[str, Any]) -> None:
    """A [delays] table of zeros runs the undelayed loop: the same tables, bit for bit."""
    base = parse_scenario(minimal, "m")
    zero = _with(base, measurement_s=0.0, command_s=0.0)
    ra, rb = hmpc.simulate(base).recording, hmpc.simulate(zero).recording
    for table in ("uavs", "tracks", "detections"):
        for col, v in getattr(ra, table).items():
            assert np.array_equal(v, getattr(rb, table)[col], equal_nan=True), (table, col)
    assert "delays" not in base.model_dump(mode="json")


@pytest.mark.parametrize("field,value,why", [
    ("measurement_s", -1.0, "greater than or equal"),
    ("measurement_jitter_s", float("nan"), "finite"),
    ("command_s", 1e6, "less than or equal"),
    ("measurement_jitter", "gamma", "exponential"),
])
def test_bad_delays_name_the_field(minimal: dict[str, Any], field: str, value: Any,
                                   why: str) -> None:
    minimal["delays"] = {field: value}
    with pytest.raises(ScenarioError, match=f"delays.{field}") as info:
        parse_scenario(minimal, "m")
    assert why in str(info.value)


@pytest.mark.slow
def test_bad_delay_exits_2(minimal: dict[str, Any], write_json: Any) -> None:
    minimal["delays"] = {"command_s": -3.0}
    done = subprocess.run([sys.executable, "-m", "hmpc", "run", str(write_json(minimal))],
                          capture_output=True, text=True)
    assert done.returncode == 2
    assert "delays.command_s" in done.stderr and "Traceback" not in done.stderr


def test_a_start_that_flies_into_a_zone_before_its_first_command(
        minimal: dict[str, Any]) -> None:
    """The UAV at (5000, 11000) heads north at 30 m/s; the zone's edge is 2 km ahead."""
    minimal["uavs"][0].update(x=5000.0, y=11000.0, heading_deg=90.0)
    minimal["delays"] = {"command_s": 30.0}
    parse_scenario(minimal, "m")  # 900 m: clear
    minimal["delays"] = {"command_s": 70.0}
    with pytest.raises(ScenarioError, match="delays.command_s: uavs.0."):
        parse_scenario(minimal, "m")


@pytest.mark.parametrize("name,d", [("thesis-fig4.1", 2.5),
                                    pytest.param("thesis-5.5", 4.0, marks=pytest.mark.slow)])
def test_commands_take_effect_late_on_the_state_they_were_decided_for(
        name: str, d: float, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every command is applied exactly d after its tick, to the very state the controller
    predicted for that time (up to rounding), and in tick order."""
    scn = _with(load_scenario(name).with_overrides(duration_s=120.0), command_s=d)
    ticks: list[float] = []
    decided: list[tuple[float, np.ndarray]] = []
    applied: list[tuple[float, np.ndarray]] = []
    tick_steps, apply_due = _Run.tick_steps, _Run.apply_due
    from hmpc.sim.mission import Mission

    mtick = Mission.tick

    def spy_tick(self: _Run, t: float) -> Any:  # the loop's tick, a generator
        ticks.append(t)
        yield from tick_steps(self, t)

    def spy_mission(self: Mission, t: float, state: Any) -> Any:
        decided.append((t, state.pos.copy()))
        return mtick(self, t, state)

    def spy_apply(self: _Run, t: float) -> None:
        while self._pending and self._pending[0][0] <= t:
            applied.append((t, self.state.pos.copy()))
            apply_due(self, self._pending[0][0])

    monkeypatch.setattr(_Run, "tick_steps", spy_tick)
    monkeypatch.setattr(_Run, "apply_due", spy_apply)
    monkeypatch.setattr(Mission, "tick", spy_mission)
    hmpc.simulate(scn)
    assert len(applied) >= 20 and len(decided) == len(ticks)
    for t_tick, (t_eff, pos), (t_app, pos_app) in zip(ticks, decided, applied, strict=False):
        assert t_eff == t_tick + d and t_app == t_eff
        np.testing.assert_allclose(pos_app, pos, rtol=0, atol=1e-6)
    assert len(applied) == sum(t + d <= 120.0 for t in ticks)


def _invariants(res: Any) -> None:
    zones = res.scenario.zones()
    u = res.recording.uavs
    assert res.summary()["nfz_intrusions"] == 0 and not np.any(u["in_zone"])
    fixed_wing = res.scenario.dynamics.model == "fixed-wing"
    for uid in np.unique(u["uav"]):
        sel = u["uav"] == uid
        p = np.stack([u["x"][sel], u["y"][sel]], axis=-1)
        speed = np.hypot(u["vx"][sel], u["vy"][sel])
        if fixed_wing:
            assert np.allclose(speed, 30.0)
            # turn rate |heading'| <= a_max / v between samples (1 s apart)
            h = np.unwrap(np.arctan2(u["vy"][sel], u["vx"][sel]))
            rate = np.abs(np.diff(h)) / np.diff(u["t"][sel])
            assert rate.max() <= 5.0 / 30.0 + 1e-9
        else:
            assert not np.any(segments_intersect(zones, p[:-1], p[1:]))
            assert np.all(np.isclose(speed, 30.0) | np.isclose(speed, 0.0))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["thesis-4.6.1", "thesis-5.5"])
def test_invariants_with_delays(name: str) -> None:
    """0 intrusions and the turn-rate limit with 10 s late detections (exponential jitter
    of 10 s) and 6 s late commands (two fixed-wing updates)."""
    scn = _with(load_scenario(name).with_overrides(duration_s=400.0), measurement_s=10.0,
                measurement_jitter_s=10.0, command_s=6.0)
    _invariants(hmpc.simulate(scn))


@pytest.mark.slow
def test_delays_scenario_end_to_end(tmp_path: Any) -> None:
    """`hmpc run delays`: every emitter localized, 0 intrusions, the PCRLB in summary.json."""
    done = subprocess.run([sys.executable, "-m", "hmpc", "run", "delays", "--out",
                           str(tmp_path)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    summary = json.loads(next(tmp_path.rglob("summary.json")).read_text())
    assert summary["nfz_intrusions"] == 0
    uavs = pq.read_table(next(tmp_path.rglob("uavs.parquet"))).to_pydict()
    assert_no_zone_entry(load_scenario("delays").zones(), uavs)
    for e in summary["emitters"]:
        assert e["time_to_localize_s"] is not None
        assert e["pcrlb_rms_last_300s_m"] > 0
        assert e["rms_error_last_300s_m"] < 500.0


def test_refilter_in_a_run_fuses_every_detection(minimal: dict[str, Any]) -> None:
    """With late detections, every recorded detection reaches the tracker exactly once,
    some out of sequence."""
    scn = _with(parse_scenario(minimal, "m").with_overrides(duration_s=120.0),
                measurement_s=1.0, measurement_jitter_s=8.0)
    from hmpc.sim.assembly import assemble

    parts = assemble(scn)
    assert isinstance(parts.tracker, RefilterTracker)
    truth = build_truth(scn)
    run = _Run(scn, parts, truth)
    run.run()
    tracker = run.mission.tracker
    det = run.rec.finish().detections
    in_transit = len(run._transit)
    log = tracker.log(1)
    assert len(log) + in_transit == len(det["t"])
    assert [e.m.t for e in log] == sorted(e.m.t for e in log)
    assert tracker.n_refiltered > 0
    # the same detections fused in time order by the bare tracker give the same track
    ref = copy.deepcopy(parts.tracker.prototype)
    for e in log:
        ref.fuse(e.emitter, e.m, e.uav_pos, e.sensor)
    assert np.array_equal(ref.estimate(1)[1], tracker.estimate(1)[1])
    assert np.array_equal(ref.estimate(1)[2], tracker.estimate(1)[2])
