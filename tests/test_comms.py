"""Bursty comms emitters (hmpc.world.bursts): schedules, detection times, the built-in scenario."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import hmpc
from hmpc.config.scenario import parse_scenario
from hmpc.core.schema import ScenarioError
from hmpc.sim.truth import STREAM_COMMS_BURSTS, build_truth, stream
from hmpc.world.bursts import detection_instants, draw_bursts, in_burst, next_detections
from hmpc.world.emitters import in_windows
from invariants import assert_no_zone_entry
from serve_check import assert_serve_reproduces

RANGE = 10000.0


def _scenario(**emitter: Any) -> dict[str, Any]:
    """Three UAVs near one comms emitter and a radar; detection range 10 km."""
    e = {"id": 1, "kind": "comms", "x": 0.0, "y": 0.0, "vx": 2.0, "vy": -1.0,
         "burst_interval_s": 20.0, "burst_length_s": 4.0, "dwell_s": 1.5}
    e.update(emitter)
    return {
        "name": "comms-test",
        "duration_s": 600.0,
        "seed": 7,
        "sensor": {"detection_range_m": RANGE},
        "uavs": [{"id": 1, "x": -14000.0, "y": 2000.0}, {"id": 2, "x": 3000.0, "y": 4000.0},
                 {"id": 3, "x": 30000.0, "y": 0.0}],
        "emitters": [e, {"id": 2, "x": 2000.0, "y": 20000.0}],
    }


def _straight(p0: np.ndarray, v: np.ndarray, t0: float):
    """UAVs flying straight from ``p0`` (U, 2) at ``v`` (U, 2) from ``t0``: a MotionFn."""
    def f(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dt = np.asarray(t, dtype=float) - t0
        pos = p0 + v * dt[..., None]
        return pos, np.broadcast_to(v, pos.shape)
    return f


def test_burst_starts_are_poisson_and_lengths_exponential() -> None:
    from scipy import stats  # imported here: scipy.stats is slow to import

    interval, length, horizon = 30.0, 3.0, 300_000.0
    b = draw_bursts(np.random.default_rng(11), interval, length, horizon)
    n = len(b.starts)
    mean_n = horizon / interval  # 10000 bursts, Poisson: sd 100
    assert abs(n - mean_n) < 4 * math.sqrt(mean_n)
    assert np.all(np.diff(b.starts) > 0) and 0 < b.starts[0] and b.starts[-1] <= horizon
    gaps = np.diff(np.concatenate([[0.0], b.starts]))
    # Exponential means: the standard error is mean / sqrt(n).
    assert abs(gaps.mean() - interval) < 4 * interval / math.sqrt(n)
    assert abs(b.lengths.mean() - length) < 4 * length / math.sqrt(n)
    # The exponential's shape (not just its mean), and gaps and lengths independent.
    assert stats.kstest(gaps / interval, "expon").pvalue > 1e-3
    assert stats.kstest(b.lengths / length, "expon").pvalue > 1e-3
    assert abs(np.corrcoef(gaps, b.lengths)[0, 1]) < 4 / math.sqrt(n)
    # Counts in 1000 disjoint 300-s windows: Poisson, variance = mean.  The dispersion index
    # (m - 1) var / mean is chi-square with m - 1 dof, so it lies within 4 sqrt(2 / (m - 1)).
    counts = np.bincount((b.starts // 300.0).astype(int), minlength=1000)[:1000]
    assert abs(counts.var(ddof=1) / counts.mean() - 1) < 4 * math.sqrt(2 / 999)


def test_schedule_prefix_does_not_depend_on_the_horizon() -> None:
    short = draw_bursts(np.random.default_rng(3), 30.0, 3.0, 1500.0)
    long = draw_bursts(np.random.default_rng(3), 30.0, 3.0, 60_000.0)
    m = len(short.starts)
    assert m > 30
    assert np.array_equal(long.starts[:m], short.starts)
    assert np.array_equal(long.lengths[:m], short.lengths)
    assert long.starts[m] > 1500.0


def test_detection_instants_follow_the_dwell_and_the_windows() -> None:
    b = draw_bursts(np.random.default_rng(5), 20.0, 4.0, 2000.0)
    ws, we = np.array([0.0, 1200.0]), np.array([800.0, np.inf])
    t = detection_instants(b, 1.5, ws, we)
    # Brute force: every burst's start + j dwell while j dwell < its length, when on.
    want = sorted(s + j * 1.5 for s, ln in zip(b.starts, b.lengths, strict=True)
                  for j in range(100) if j * 1.5 < ln and (s + j * 1.5 < 800 or s + j * 1.5
                                                           >= 1200))
    assert np.array_equal(t, np.array(want))
    assert in_burst(t, b).all()
    assert not ((t >= 800) & (t < 1200)).any()
    starts_on = b.starts[in_windows(b.starts, ws, we)]
    assert np.isin(starts_on, t).all()  # every burst that starts on is detected at its start
    # dwell None: the starts only.
    assert np.array_equal(detection_instants(b, None, ws, we), starts_on)


def test_detection_times_match_a_brute_force_scan_for_a_moving_uav() -> None:
    scn = parse_scenario(_scenario())
    truth = build_truth(scn)
    sched = truth.bursts[0]
    assert truth.comms is not None and sched is not None
    # UAV 1 flies east through the emitter's 10 km disc, UAV 2 stays in it, UAV 3 outside.
    p0 = np.array([[-14000.0, 2000.0], [3000.0, 4000.0], [30000.0, 0.0]])
    v = np.array([[60.0, 0.0], [0.0, 0.0], [0.0, 10.0]])
    motion = _straight(p0, v, 0.0)
    found: list[list[float]] = [[], [], []]
    t = np.zeros((2, 3))
    for _ in range(2000):
        tc, valid = truth.crossings(t, motion, RANGE)
        assert np.array_equal(tc[0], valid[0])  # a comms "crossing" is always a detection
        nxt = valid[0]
        if not np.isfinite(nxt).any():
            break
        for u in np.flatnonzero(np.isfinite(nxt)):
            found[u].append(float(nxt[u]))
        t = np.where(np.isfinite(valid), valid, 1e9)
        t[1] = 0.0
    instants = truth.instants[0][np.isfinite(truth.instants[0])]

    def in_range(u: int, tau: float) -> bool:
        e = truth.trajectories.state(np.full((2, 1), tau))[0][0, 0]
        return math.hypot(*(p0[u] + v[u] * tau - e)) <= RANGE

    for u in range(3):
        # Brute force over the whole schedule, scalar arithmetic.
        assert found[u] == [float(tau) for tau in instants if in_range(u, float(tau))]
    assert len(found[1]) == len(instants) and not found[2]
    assert 0 < len(found[0]) < len(instants)
    # A fine grid: UAV 1 is in range and the emitter in a burst on a set of intervals;
    # every detection lies in one, and every such interval longer than the dwell holds one.
    grid = np.arange(0.0, 600.0, 0.01)
    e = truth.trajectories.state(np.broadcast_to(grid, (2, len(grid))))[0][0]
    live = (np.hypot(*(p0[0] + v[0] * grid[:, None] - e).T) <= RANGE) & in_burst(grid, sched)
    d = np.diff(np.concatenate([[0], live.astype(int), [0]]))
    runs = list(zip(grid[d[:-1] == 1], grid[np.flatnonzero(d == -1) - 1], strict=True))
    assert len(runs) > 5
    det = np.array(found[0])
    for tau in det:
        k = int(np.searchsorted(grid, tau))
        assert live[k - 1] or live[k]
    for a, b in runs:
        if b - a > 1.5 + 0.02:
            assert ((det >= a - 0.01) & (det <= b + 0.01)).any(), (a, b)


def test_next_detections_starts_strictly_after_the_search_start() -> None:
    instants = np.array([[1.0, 2.0, 3.0, np.inf], [np.inf] * 4])
    uav = _straight(np.array([[100.0, 0.0]]), np.array([[0.0, 0.0]]), 0.0)
    rows = np.array([True, False])

    def em_state(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # at the origin
        p = np.zeros(t.shape + (2,))
        return p, p

    t_from = np.array([[2.0], [0.0]])
    out = next_detections(t_from, instants, rows, em_state, uav, 1000.0, block=1)
    assert out.tolist() == [[3.0], [math.inf]]
    out = next_detections(t_from - 2.0, instants, rows, em_state, uav, 50.0)
    assert out.tolist() == [[math.inf], [math.inf]]  # out of range


def test_every_uav_in_range_detects_every_burst() -> None:
    data = _scenario()
    data["duration_s"] = 150.0
    data["sensor"] = {"detection_range_m": 40000.0}
    data["uavs"].append({"id": 4, "x": 0.0, "y": -48000.0})  # 48 km away: never in range
    scn = parse_scenario(data)
    res = hmpc.simulate(scn)
    det = res.recording.detections
    comms = det["emitter"] == 1
    truth = build_truth(scn)
    instants = truth.instants[0][truth.instants[0] <= 150.0]
    assert len(instants) > 10
    t, u = det["t"][comms], det["uav"][comms]
    for uav in (1, 2, 3):
        assert np.array_equal(np.sort(t[u == uav]), instants)
    assert not (u == 4).any()
    # The radar is still detected by its beam crossings, about one per 5-s scan and UAV.
    radar = det["emitter"] == 2
    assert 25 < np.count_nonzero(radar & (det["uav"] == 2)) <= 31


def test_schedules_are_reproducible_and_independent_of_the_controller() -> None:
    scn = parse_scenario(_scenario())
    a = build_truth(scn)
    b = build_truth(scn.with_overrides(**{"controller.name": "myopic",
                                           "duration_s": 3000.0}))
    n = int(np.isfinite(a.instants[0]).sum())
    assert n > 50
    assert np.array_equal(a.instants[0][:n], b.instants[0][:n])
    assert a.bursts[1] is None and np.isinf(a.instants[1]).all()
    # The schedule comes from its own stream (subsystem 3, emitter index 0).
    want = draw_bursts(stream(7, STREAM_COMMS_BURSTS, 0), 20.0, 4.0, 600.0)
    assert np.array_equal(a.bursts[0].starts, want.starts)
    c = build_truth(scn.with_overrides(seed=8))
    assert not np.array_equal(c.bursts[0].starts[:5], a.bursts[0].starts[:5])
    # The other streams are untouched: the radar's beam phase and both trajectories are the
    # ones of the same scenario with the first emitter a radar.
    radar = _scenario(kind="radar")
    r = build_truth(parse_scenario(radar))
    assert r.comms is None
    assert np.array_equal(r.phase0, a.phase0)
    assert np.array_equal(r.trajectories.positions, a.trajectories.positions)


def test_radar_rows_are_the_radar_crossings() -> None:
    a = build_truth(parse_scenario(_scenario()))
    r = build_truth(parse_scenario(_scenario(kind="radar")))
    motion = _straight(np.array([[-14000.0, 2000.0], [3000.0, 4000.0], [30000.0, 0.0]]),
                       np.array([[30.0, 0.0], [0.0, 0.0], [0.0, 10.0]]), 0.0)
    tc_a, va = a.crossings(12.0, motion, RANGE)
    tc_r, vr = r.crossings(12.0, motion, RANGE)
    assert np.allclose(tc_a[1], tc_r[1], rtol=0, atol=1e-9)
    assert np.array_equal(np.isinf(va[1]), np.isinf(vr[1]))
    assert a.max_step_s == r.max_step_s == 2.5  # half the radar's 5-s scan
    only = _scenario()
    only["emitters"] = only["emitters"][:1]
    assert build_truth(parse_scenario(only)).max_step_s == math.inf


@pytest.mark.parametrize(("field", "value", "words"), [
    ("kind", "sonar", "emitters.0.kind"),
    ("burst_interval_s", 0.0, "emitters.0.burst_interval_s"),
    ("burst_length_s", -1.0, "emitters.0.burst_length_s"),
    ("dwell_s", 0.0, "emitters.0.dwell_s"),
    ("dwell_s", 1e-7, "dwell_s"),  # memory limit: far too many detections
])
def test_bad_comms_fields_name_the_field(field: str, value: Any, words: str) -> None:
    with pytest.raises(ScenarioError, match=words.replace(".", r"\.")):
        parse_scenario(_scenario(**{field: value}))


def test_builtin_is_comms_only_with_a_timeout_over_its_silences() -> None:
    scn = hmpc.load_scenario("comms-emitters")
    kinds = [e.kind for e in scn.emitters]
    assert kinds.count("comms") >= 3 and 4 <= len(scn.uavs) <= 6
    assert scn.no_fly_zones
    # A silence longer than the timeout, per gap: exp(-timeout / interval) < 1e-3.
    worst = max(e.burst_interval_s for e in scn.emitters if e.kind == "comms")
    assert math.exp(-scn.tracker.track_timeout_s / worst) < 1e-3


@pytest.mark.slow
def test_builtin_localizes_every_emitter_with_no_intrusion() -> None:
    res = hmpc.simulate(hmpc.load_scenario("comms-emitters"))
    s = res.summary()
    assert s["nfz_intrusions"] == 0
    assert_no_zone_entry(res.scenario.zones(), res.recording.uavs)
    for e in s["emitters"]:
        assert e["time_to_localize_s"] is not None, e
        assert 0 < e["pcrlb_rms_last_300s_m"] and 0 < e["rms_error_last_300s_m"] < 500.0
        assert 0.5 < e["nees_mean"] < 3.0
    # At the bound (issue 31: the truth's noise as white noise): pooled over 30 emitter-runs
    # of evaluation seeds 2001-2010 the ratio is 0.99 [0.84, 1.15]; one run's three emitters,
    # each a 300-s window of a few dozen bursts, spread wider (seed 1: 0.5, 0.98, 0.9), and
    # a single window may fall below the bound, which holds for the mean square only.
    rms = np.array([e["rms_error_last_300s_m"] for e in s["emitters"]])
    bound = np.array([e["pcrlb_rms_last_300s_m"] for e in s["emitters"]])
    assert 0.5 < np.sqrt(np.mean(rms**2) / np.mean(bound**2)) < 1.5


@pytest.mark.slow
def test_serve_reproduces_a_comms_run(tmp_path: Path) -> None:
    scn = hmpc.load_scenario("comms-emitters").with_overrides(duration_s=300.0)
    msgs = hmpc.simulate(scn, messages=True).messages
    assert msgs is not None
    assert len(assert_serve_reproduces(scn, msgs, tmp_path)) > 100
