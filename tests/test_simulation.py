"""End-to-end behaviour of the closed loop (truth, sensing, tracking, planning, control)."""

from __future__ import annotations

import json
from functools import cache
from typing import Any

import numpy as np
import pytest

from hmpc.config.load import builtin_names, load_scenario
from hmpc.config.scenario import Scenario, parse_scenario
from hmpc.core.geometry import segments_intersect
from hmpc.metrics.metrics import error_curves, trapped_uavs
from hmpc.sim.simulation import RunResult, simulate
from invariants import assert_no_zone_entry


@cache
def run_builtin(name: str, controller: str = "hierarchical", seed: int = 1) -> RunResult:
    scn = load_scenario(name).with_overrides(seed=seed, **{"controller.name": controller})
    return simulate(scn)


def _scenario(data: dict[str, Any], **over: Any) -> Scenario:
    d = json.loads(json.dumps(data))
    d.update(over)
    return parse_scenario(d)


@pytest.mark.slow
def test_thesis_461_myopic_traps_a_uav_hierarchical_does_not() -> None:
    """Section 4.6.1: the myopic controller leaves a UAV trapped by the zone (held against
    it for the last 5 minutes with its nearest emitter behind it); the hierarchical one brings
    every UAV around (none trapped, each ends with a clear line to its assigned emitter and
    within 5 km of it)."""
    scn = load_scenario("thesis-4.6.1")
    zones = scn.zones()
    myo = run_builtin("thesis-4.6.1", "myopic")
    hier = run_builtin("thesis-4.6.1", "hierarchical")
    assert trapped_uavs(myo.recording, zones, scn.duration_s) != []
    assert trapped_uavs(hier.recording, zones, scn.duration_s) == []
    u, e = hier.recording.uavs, hier.recording.emitters
    t_end = u["t"].max()
    for uid in np.unique(u["uav"]):
        sel = (u["uav"] == uid) & (u["t"] == t_end)
        eid = int(u["assigned_emitter"][sel][0])
        assert eid >= 0
        p = np.array([u["x"][sel][0], u["y"][sel][0]])
        es = (e["emitter"] == eid) & (e["t"] == t_end)
        q = np.array([e["x"][es][0], e["y"][es][0]])
        assert not segments_intersect(zones, p, q)
        assert np.linalg.norm(p - q) < 5000.0


#: Built-ins whose full default run another end-to-end test already flies and checks with
#: :func:`invariants.assert_no_zone_entry` (so it is not flown twice in ``make test``).
CHECKED_ELSEWHERE = {
    "thesis-5.5": "test_fixed_wing.py::test_thesis_55_invariants[heuristic]",
    "clutter": "test_clutter.py::test_clutter_builtin_closed_loop",
    "comms-emitters": "test_comms.py::test_builtin_localizes_every_emitter_with_no_intrusion",
    "received-power": "test_received_power.py::"
                      "test_received_power_run_localizes_every_emitter_near_the_bound",
    "scan-based": "test_scan_based.py::"
                  "test_scan_based_run_localizes_every_emitter_near_the_bound[True]",
    "delays": "test_delays.py::test_delays_scenario_end_to_end",
}


def test_builtins_checked_elsewhere_exist() -> None:
    assert set(CHECKED_ELSEWHERE) <= set(builtin_names())


def test_zone_entry_check_sees_a_sample_and_a_crossing_segment() -> None:
    """The shared check fails on a sample inside a zone and on two samples either side of
    one (a straight flight through it), and passes a track that goes round."""
    from hmpc.core.geometry import make_zones

    zones = make_zones([("Z", [(0.0, 0.0, 1000.0)], [])])
    through = {"uav": [1, 1], "x": [-2000.0, 2000.0], "y": [0.0, 0.0], "in_zone": [0, 0]}
    inside = {"uav": [1], "x": [0.0], "y": [500.0], "in_zone": [0]}
    around = {"uav": [1, 1, 1], "x": [-2000.0, 0.0, 2000.0], "y": [0.0, 1500.0, 0.0],
              "in_zone": [0, 0, 0]}
    for bad in (through, inside):
        with pytest.raises(AssertionError):
            assert_no_zone_entry(zones, bad)
    assert_no_zone_entry(zones, around)


@pytest.mark.slow
@pytest.mark.parametrize(
    "name", [n for n in builtin_names() if n not in CHECKED_ELSEWHERE])
def test_no_intrusion_in_builtins(name: str) -> None:
    """Zero intrusions: no recorded sample inside a zone, and no straight flight between two
    consecutive samples (the UAV flies straight between them) crossing one."""
    res = run_builtin(name)
    u = res.recording.uavs
    assert_no_zone_entry(res.scenario.zones(), u)
    for uid in np.unique(u["uav"]):
        sel = u["uav"] == uid
        # Idealized UAV: cruise speed or stopped, nothing else.
        speed = np.hypot(u["vx"][sel], u["vy"][sel])
        assert np.all(np.isclose(speed, 30.0) | np.isclose(speed, 0.0))


def test_detections_are_beam_crossings_within_range(minimal: dict[str, Any]) -> None:
    """Every detection happens when the beam centre points at the UAV, within range, about
    one scan period after the previous one of the same pair."""
    scn = _scenario(minimal, duration_s=200.0, seed=3)
    res = simulate(scn)
    d, u = res.recording.detections, res.recording.uavs
    traj = res.trajectories
    from hmpc.sim.simulation import STREAM_BEAM_PHASE, stream

    phase0 = stream(scn.seed, STREAM_BEAM_PHASE, 0).uniform(0, 2 * np.pi)
    omega = np.deg2rad(72.0)
    assert len(d["t"]) > 60
    for k in range(len(d["t"])):
        t = d["t"][k]
        sel = (u["uav"] == d["uav"][k]) & (u["t"] == t)
        if not np.any(sel):
            continue  # detections are ticks, so the UAV is sampled then; guard anyway
        p = np.array([u["x"][sel][0], u["y"][sel][0]])
        ep = traj.positions_at(t)[0]
        bearing = np.arctan2(p[1] - ep[1], p[0] - ep[0])
        miss = np.angle(np.exp(1j * (phase0 + omega * t - bearing)))
        assert abs(miss) < 1e-6
        assert np.linalg.norm(p - ep) <= scn.sensor.detection_range_m
    for uid in (1, 2):
        gaps = np.diff(d["t"][d["uav"] == uid])
        assert np.all(np.abs(gaps - 5.0) < 0.2)


@pytest.mark.slow
def test_stationary_emitter_error_shrinks() -> None:
    """Thesis-4.4.4 (stationary emitters): as measurements accumulate the error falls.  RMS
    errors over three 2-minute windows (right after the first detection, mid-run, the end),
    averaged over 3 seeds, decrease strictly, the last under a fifth of the first; every
    recorded covariance is positive definite and its trace shrinks at least ten-fold."""
    rms = np.zeros((2, 3))
    for seed in (1, 2, 3):
        res = run_builtin("thesis-4.4.4", seed=seed)
        for k, c in enumerate(error_curves(res.recording).values()):
            for w, a in enumerate((c.t[0], 600.0, 1380.0)):
                sel = (c.t >= a) & (c.t < a + 120.0)
                rms[k, w] += np.sqrt(np.mean(c.error[sel] ** 2)) / 3
        tr = res.recording.tracks
        assert np.all(tr["pxx"] > 0) and np.all(tr["pxx"] * tr["pyy"] - tr["pxy"] ** 2 > 0)
        trace = tr["pxx"] + tr["pyy"]
        assert np.mean(trace[tr["t"] > 1380]) < np.mean(trace[tr["t"] < 120]) / 10
    assert np.all(np.diff(rms, axis=1) < 0), rms
    assert np.all(rms[:, -1] < rms[:, 0] / 5), rms


def test_same_seed_same_run_and_common_random_numbers(minimal: dict[str, Any]) -> None:
    scn = _scenario(minimal, duration_s=150.0, seed=7)
    a, b = simulate(scn), simulate(scn)
    for table in ("uavs", "emitters", "tracks", "detections"):
        ta, tb = getattr(a.recording, table), getattr(b.recording, table)
        for col in ta:
            np.testing.assert_array_equal(ta[col], tb[col])
    # Another controller: the emitters' motion is the same (common random numbers).
    myo = simulate(scn.with_overrides(**{"controller.name": "myopic"}))
    np.testing.assert_array_equal(myo.trajectories.positions, a.trajectories.positions)
    other = simulate(scn.with_overrides(seed=8))
    assert not np.array_equal(other.trajectories.positions, a.trajectories.positions)


@pytest.mark.slow
def test_emitter_switching_on_and_off(minimal: dict[str, Any]) -> None:
    """Emitter 2 appears at 200 s; emitter 1 switches off at 400 s.  No detections outside
    their on-times; after emitter 1's track goes stale (60 s) the planner stops assigning UAVs
    to it and both UAVs go to emitter 2."""
    minimal["emitters"] = [
        {"id": 1, "x": 0.0, "y": 30000.0, "off_s": 400.0},
        {"id": 2, "x": 15000.0, "y": 30000.0, "on_s": 200.0},
    ]
    scn = _scenario(minimal, duration_s=700.0, seed=2)
    res = simulate(scn)
    d, u = res.recording.detections, res.recording.uavs
    assert np.all(d["t"][d["emitter"] == 2] >= 200.0)
    assert np.all(d["t"][d["emitter"] == 1] < 400.0)
    assert np.any(d["emitter"] == 2)
    before = u["assigned_emitter"][u["t"] < 190.0]
    assert set(before.tolist()) <= {1, -1}
    late = u["assigned_emitter"][u["t"] > 400.0 + 60.0 + 1.0]
    assert set(late.tolist()) == {2}


@pytest.mark.parametrize(("n_uavs", "expected"), [(1, [1]), (3, [2, 1])])
def test_fewer_uavs_than_two_per_emitter(minimal: dict[str, Any], n_uavs: int,
                                         expected: list[int]) -> None:
    """Fewer than 2 N_T UAVs: full pairs first, then the odd UAV alone on an uncovered emitter."""
    minimal["uavs"] = [{"id": k + 1, "x": 2000.0 * k, "y": 0.0} for k in range(n_uavs)]
    minimal["emitters"] = [{"id": 1, "x": 0.0, "y": 30000.0}, {"id": 2, "x": 8000, "y": 30000}]
    res = simulate(_scenario(minimal, duration_s=60.0))
    u = res.recording.uavs
    final = u["assigned_emitter"][u["t"] == u["t"].max()]
    counts = sorted(np.bincount(final[final >= 0]).tolist(), reverse=True)
    assert [c for c in counts if c] == expected


def test_interrupt_keeps_what_was_simulated(minimal: dict[str, Any]) -> None:
    scn = _scenario(minimal, duration_s=600.0)

    def progress(t: float) -> None:
        if t >= 100.0:
            raise KeyboardInterrupt

    res = simulate(scn, progress)
    assert res.interrupted
    assert 100.0 <= res.sim_time_s < 102.0
    assert res.recording.uavs["t"].max() == pytest.approx(res.sim_time_s)
