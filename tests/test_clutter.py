"""Oracle tests of imperfect detection and association (issue 14 item 5): the false-alarm
process and P_d thinning against their parameters, GNN against brute force, M-of-N on
crafted sequences, OSPA against hand-computed cases and its metric properties, default
runs unchanged, and a closed-loop run of the built-in ``clutter``.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from hmpc.config.load import load_scenario
from hmpc.core.schema import ScenarioError
from hmpc.metrics.ospa import ospa, ospa_assignment
from hmpc.sensors.es.model import SensorModel
from hmpc.sim.simulation import simulate
from hmpc.sim.truth import build_truth, stream
from hmpc.tracking.association import GnnTracker, chi2_gate, gnn_assign, m_of_n, mahalanobis2
from hmpc.tracking.tracker import KalmanTracker
from hmpc.world.clutter import detected, draw_false_alarms, merge
from invariants import assert_no_zone_entry


# -- the false-alarm process --------------------------------------------------------------
def test_false_alarm_counts_are_poisson() -> None:
    from scipy import stats  # imported here: scipy.stats is slow to import

    rate, dur = 0.05, 600.0  # mean 30 per run
    counts = np.array([len(draw_false_alarms(stream(s, 5, 0, 0), rate, dur, 40e3)[0])
                       for s in range(400)])
    assert abs(counts.mean() - 30.0) < 4 * math.sqrt(30 / 400)
    assert abs(counts.var(ddof=1) / counts.mean() - 1.0) < 0.25  # dispersion index 1
    # chi-square goodness of fit of the count distribution, bins of equal width
    edges = np.array([0, 22, 26, 29, 32, 35, 39, 200])
    obs = np.histogram(counts, edges)[0]
    exp = np.diff(stats.poisson.cdf(edges - 1, 30.0)) * len(counts)
    assert stats.chisquare(obs, exp * obs.sum() / exp.sum()).pvalue > 1e-3


def test_false_alarm_times_and_positions_are_uniform() -> None:
    from scipy import stats  # imported here: scipy.stats is slow to import

    rd = 40e3
    t, b, r = draw_false_alarms(np.random.default_rng(3), 2.0, 2000.0, rd)
    assert np.all(np.diff(t) >= 0) and t.min() >= 0 and t.max() < 2000.0
    assert stats.kstest(t / 2000.0, "uniform").pvalue > 1e-3
    assert stats.kstest(b / (2 * np.pi), "uniform").pvalue > 1e-3
    # uniform over the disc's area: (r / R_d)^2 ~ U(0, 1), i.e. density 2 r / R_d^2
    assert r.max() < rd
    assert stats.kstest((r / rd) ** 2, "uniform").pvalue > 1e-3
    assert abs(np.mean(r) - 2 * rd / 3) < 0.02 * rd
    # inter-arrival times exponential with the rate
    assert stats.kstest(np.diff(t), "expon", args=(0, 1 / 2.0)).pvalue > 1e-3


def test_merged_false_alarms_are_time_ordered_per_uav() -> None:
    per = [draw_false_alarms(np.random.default_rng(i), 0.1, 500.0, 1e4) for i in range(3)]
    fa = merge(per)
    assert len(fa) == sum(len(p[0]) for p in per)
    assert np.all(np.diff(fa.t) >= 0)
    for i, p in enumerate(per):
        np.testing.assert_array_equal(fa.t[fa.uav == i], p[0])
        np.testing.assert_array_equal(fa.range[fa.uav == i], p[2])
    src = fa.source(0, np.array([100.0, -50.0]))
    assert math.isclose(float(np.hypot(*(src - [100.0, -50.0]))), float(fa.range[0]))


def test_p_detection_thinning_rate() -> None:
    rng = np.random.default_rng(7)
    n = 20000
    kept = sum(detected(rng, 0.8) for _ in range(n))
    assert abs(kept / n - 0.8) < 4 * math.sqrt(0.8 * 0.2 / n)
    assert all(detected(rng, 1.0) for _ in range(100))


def test_truth_draws_only_when_asked() -> None:
    scn = load_scenario("thesis-4.6.1")
    t0 = build_truth(scn)
    assert t0.detect_rng is None and t0.false_alarms is None
    c = build_truth(load_scenario("clutter"))
    assert c.detect_rng is not None and c.false_alarms is not None
    # ~0.05 Hz x 1500 s x 4 UAVs = 300 false alarms
    assert 240 < len(c.false_alarms) < 360


def test_false_alarms_need_gnn() -> None:
    with pytest.raises(ScenarioError, match="false_alarm_rate_hz"):
        load_scenario("thesis-4.6.1").with_overrides(**{"sensor.false_alarm_rate_hz": 0.1})
    with pytest.raises(ScenarioError, match="confirm_m"):
        load_scenario("clutter").with_overrides(**{"tracker.confirm_m": 6})


# -- GNN -----------------------------------------------------------------------------------
def _brute_force(cost: np.ndarray, gate: float) -> float:
    """Least total cost over every partial one-to-one assignment (unassigned: gate)."""
    n_d, n_t = cost.shape
    best = math.inf
    for cols in itertools.product(range(-1, n_t), repeat=n_d):
        used = [c for c in cols if c >= 0]
        if len(used) != len(set(used)):
            continue
        if any(c >= 0 and cost[j, c] > gate for j, c in enumerate(cols)):
            continue
        best = min(best, sum(gate if c < 0 else cost[j, c] for j, c in enumerate(cols)))
    return best


def test_gnn_matches_brute_force() -> None:
    rng = np.random.default_rng(11)
    gate = chi2_gate(0.99)
    for _ in range(200):
        n_d, n_t = rng.integers(1, 5), rng.integers(0, 5)
        cost = rng.exponential(6.0, (n_d, n_t))
        a = gnn_assign(cost, gate)
        used = a[a >= 0]
        assert len(used) == len(set(used.tolist()))
        assert np.all(cost[np.nonzero(a >= 0)[0], used] <= gate)
        total = sum(gate if c < 0 else cost[j, c] for j, c in enumerate(a))
        assert math.isclose(total, _brute_force(cost, gate), rel_tol=1e-12, abs_tol=1e-12)


def test_gate_and_mahalanobis() -> None:
    from scipy import stats  # imported here: scipy.stats is slow to import

    assert math.isclose(chi2_gate(0.99), stats.chi2.ppf(0.99, 2), rel_tol=1e-12)
    z = np.array([[3.0, 4.0]])
    d2 = mahalanobis2(z, np.eye(2)[None] * 1.0, np.zeros((1, 2)), np.eye(2)[None] * 4.0)
    assert math.isclose(float(d2[0, 0]), 25.0 / 5.0)


def _fix(t: float, z: tuple[float, float], emitter: int = -1):  # type: ignore[no-untyped-def]
    from hmpc.core.measurement import Measurement

    return Measurement(t=t, uav=1, emitter=emitter, z=np.array(z, float),
                       R=np.eye(2) * 100.0**2, bearing=0.0, range=1e4)


def test_gnn_tracker_confirms_a_steady_target_and_not_clutter() -> None:
    sensor = SensorModel(40e3, np.deg2rad(5.0), 0.2)
    trk = GnnTracker(KalmanTracker(1.0, 10.0, 60.0), confirm_m=3, confirm_n=5,
                     confirm_slot_s=5.0, timeout_s=30.0, predicted_r=False)
    uav = np.array([0.0, 0.0])
    rng = np.random.default_rng(0)
    far = [(-3e4, 2e4), (2e4, -3e4), (3e4, 3e4)]
    for n in range(6):
        t = 5.0 * n + 1.0
        keys = trk.fuse_batch([_fix(t, (1e4 + 100 * rng.standard_normal(), 5e3), 1)], uav,
                              sensor)
        assert keys == [1]
        if n < 3:  # one far false alarm per slot for the first three slots
            trk.fuse_batch([_fix(t + 2.0, far[n])], uav, sensor)
    assert trk.active(31.0) == [1]  # confirmed at its third slot; the clutter is not
    assert set(trk.ids()) == {1}  # every clutter track was deleted by M-of-N
    assert trk.active(31.0 + 30.5) == []  # deleted after the timeout
    # a simultaneous batch: two targets, two fixes, the crossing-free assignment
    trk2 = GnnTracker(KalmanTracker(1.0, 10.0, 60.0), predicted_r=False)
    for t in (1.0, 6.0, 11.0):
        keys = trk2.fuse_batch([_fix(t, (0.0, 0.0)), _fix(t, (800.0, 0.0))], uav, sensor)
        assert keys == [1, 2]
    keys = trk2.fuse_batch([_fix(16.0, (790.0, 0.0)), _fix(16.0, (-20.0, 0.0))], uav, sensor)
    assert keys == [2, 1]


# -- M-of-N --------------------------------------------------------------------------------
@pytest.mark.parametrize(("hits", "slot", "expected"), [
    ([0], 0, "tentative"),
    ([0, 1, 2], 2, "confirmed"),        # 3 consecutive
    ([0, 2, 4], 4, "confirmed"),        # 3 of 5, the last slot of the window
    ([0, 3], 3, "tentative"),           # one more possible at slot 4
    ([0, 3], 4, "deleted"),             # window over with 2 hits
    ([0], 3, "deleted"),                # can no longer reach 3 (1 + 1 slot left)
    ([0, 1], 2, "tentative"),
    ([0, 5, 6], 6, "deleted"),          # hits after the window do not count
])
def test_m_of_n(hits: list[int], slot: int, expected: str) -> None:
    assert m_of_n(hits, slot, 3, 5) == expected


def test_m_of_n_bounds() -> None:
    assert m_of_n([0], 0, 1, 1) == "confirmed"
    with pytest.raises(ValueError):
        m_of_n([0], 0, 4, 3)


# -- OSPA ----------------------------------------------------------------------------------
def test_ospa_hand_computed() -> None:
    c = 100.0
    x = np.array([[0.0, 0.0], [10.0, 0.0]])
    assert ospa(x, x, c) == 0.0
    assert ospa(np.zeros((0, 2)), np.zeros((0, 2)), c) == 0.0
    assert ospa(x, np.zeros((0, 2)), c) == c
    assert ospa(np.zeros((0, 2)), x, c) == c
    # one point 3-4-5 away, p = 2, plus an extra estimate: sqrt((25 + c^2) / 2)
    y = np.array([[3.0, 4.0], [500.0, 0.0]])
    assert math.isclose(ospa(x[:1], y, c), math.sqrt((25.0 + c**2) / 2))
    # p = 1, two points both 1 m off: mean 1
    assert math.isclose(ospa(x, x + [0.0, 1.0], c, p=1.0), 1.0)
    # the optimal assignment, not the nearest neighbour: crossing pairs
    d, a = ospa_assignment(np.array([[0.0, 0.0], [4.0, 0.0]]),
                           np.array([[3.0, 0.0], [7.0, 0.0]]), c, p=1.0)
    assert a.tolist() == [0, 1] and math.isclose(d, 3.0)
    # a pair beyond the cutoff counts c and is unassigned
    d, a = ospa_assignment(x[:1], np.array([[1000.0, 0.0]]), c)
    assert d == c and a.tolist() == [-1]


def test_ospa_is_a_metric() -> None:
    rng = np.random.default_rng(5)
    c = 50.0

    def rand_set() -> np.ndarray:
        return rng.uniform(0, 100, (int(rng.integers(0, 5)), 2))

    for _ in range(300):
        a, b, d = rand_set(), rand_set(), rand_set()
        p = float(rng.choice([1.0, 2.0, 3.0]))
        ab = ospa(a, b, c, p)
        assert 0.0 <= ab <= c + 1e-12
        assert math.isclose(ab, ospa(b, a, c, p), rel_tol=1e-12, abs_tol=1e-12)
        assert ab <= ospa(a, d, c, p) + ospa(d, b, c, p) + 1e-9
        assert ospa(a, a, c, p) == 0.0


# -- default runs unchanged, and the closed loop -------------------------------------------
def test_defaults_reproduce_todays_results() -> None:
    """P_d = 1 and no clutter draw nothing: a short default run equals one with the same
    scenario whose clutter fields are given explicitly at their defaults.
    """
    scn = load_scenario("thesis-4.6.1").with_overrides(duration_s=60.0)
    same = scn.with_overrides(**{"sensor.p_detection": 1.0,
                                 "sensor.false_alarm_rate_hz": 0.0})
    a, b = simulate(scn).recording, simulate(same).recording
    for name in ("tracks", "detections", "uavs"):
        for k, v in getattr(a, name).items():
            np.testing.assert_array_equal(v, getattr(b, name)[k])


@pytest.mark.slow
def test_p_detection_thins_the_detections() -> None:
    scn = load_scenario("thesis-4.6.1").with_overrides(duration_s=100.0)
    full = simulate(scn).recording.detections
    thin = simulate(scn.with_overrides(**{"sensor.p_detection": 0.5})).recording.detections
    ratio = len(thin["t"]) / len(full["t"])
    assert 0.35 < ratio < 0.65  # ~0.5 (the paths differ once the tracks do)


def test_short_clutter_run_summary() -> None:
    res = simulate(load_scenario("clutter").with_overrides(duration_s=120.0))
    s = res.summary()
    a = s["association"]
    det = res.recording.detections
    assert a["false_alarms"] == int(np.count_nonzero(det["emitter"] == -1)) > 0
    assert 0.0 <= a["ospa_mean_m"] <= a["ospa_cutoff_m"]
    assert a["ospa_order"] == 2.0
    assert "confirmed" in res.recording.tracks
    assert s["nfz_intrusions"] == 0


@pytest.mark.slow
def test_clutter_builtin_closed_loop() -> None:
    """Every emitter localized, no intrusion, at most 2 false tracks.

    Bound: with M = 4 of N = 5 slots of 5 s, a clutter track needs three more false alarms
    in its gate in three of four slots; at 0.05 Hz per UAV and a gate of ~10 % of the disc
    that is ~0.3 % per false alarm, i.e. ~1 of the run's ~300 false alarms.
    """
    res = simulate(load_scenario("clutter"))
    s = res.summary()
    assert s["nfz_intrusions"] == 0
    assert_no_zone_entry(res.scenario.zones(), res.recording.uavs)
    for e in s["emitters"]:
        assert e["time_to_localize_s"] is not None
        assert e["pcrlb_rms_last_300s_m"] is not None
    a = s["association"]
    assert a["false_tracks"] <= 2
    assert a["missed_emitters_end"] == 0
    assert a["ospa_mean_last_300s_m"] < 500.0
