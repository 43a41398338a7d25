"""Run metrics: the trapped-UAV definition on synthetic recordings and on real runs."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest

from hmpc.config.load import load_scenario
from hmpc.config.scenario import parse_scenario
from hmpc.core.geometry import Zones, distance_to_zones, make_zones, segments_intersect
from hmpc.io.recorder import Recording
from hmpc.metrics.metrics import trapped_uavs
from hmpc.sim.simulation import simulate

#: The zone of thesis-4.6.1: two circles overlapping at x = 20 km, notches at y = 15 +- 0.995 km.
NOTCH = make_zones([("NFZ1", [(15100.0, 15000.0, 5000.0), (24900.0, 15000.0, 5000.0)], [])])


def _recording(
    t: np.ndarray,
    uavs: dict[int, tuple[np.ndarray, int]],
    emitters: dict[int, np.ndarray],
) -> Recording:
    """A recording from per-UAV paths ((N, 2) m, assigned emitter id or -1) and per-emitter
    truth ((N, 2) m), all sampled at ``t`` (N,) s."""
    n = len(t)
    cols: dict[str, list[np.ndarray]] = {k: [] for k in ("t", "uav", "x", "y", "a")}
    for uid, (p, assigned) in uavs.items():
        cols["t"].append(t)
        cols["uav"].append(np.full(n, uid))
        cols["x"].append(p[:, 0])
        cols["y"].append(p[:, 1])
        cols["a"].append(np.full(n, assigned))
    x, y = np.concatenate(cols["x"]), np.concatenate(cols["y"])
    tu = np.concatenate(cols["t"])
    u = {
        "t": tu, "uav": np.concatenate(cols["uav"]).astype(np.int64), "x": x, "y": y,
        "vx": np.zeros_like(x), "vy": np.zeros_like(x), "heading": np.zeros_like(x),
        "assigned_emitter": np.concatenate(cols["a"]).astype(np.int64),
        "in_zone": np.zeros(len(x), dtype=bool),
    }
    e = {
        "t": np.concatenate([t for _ in emitters]),
        "emitter": np.concatenate([np.full(n, k) for k in emitters]).astype(np.int64),
        "x": np.concatenate([q[:, 0] for q in emitters.values()]),
        "y": np.concatenate([q[:, 1] for q in emitters.values()]),
    }
    return Recording(uavs=u, emitters=e, tracks={}, detections={})


def _old_definition(rec: Recording, zones: Zones, end: float) -> list[int]:
    """The definition before issue 9 (within 2 km of a zone, line to the nearest emitter
    blocked, at every sample of the last 300 s): the false positives must fire here."""
    out = []
    for uid in np.unique(rec.uavs["uav"]):
        sel = (rec.uavs["uav"] == uid) & (rec.uavs["t"] >= end - 300.0)
        p = np.stack([rec.uavs["x"][sel], rec.uavs["y"][sel]], axis=-1)
        tt = rec.uavs["t"][sel]
        e = np.stack([np.stack([rec.emitters["x"][rec.emitters["emitter"] == k],
                                rec.emitters["y"][rec.emitters["emitter"] == k]], axis=-1)
                      for k in np.unique(rec.emitters["emitter"])])
        e = e[:, np.searchsorted(rec.emitters["t"][rec.emitters["emitter"] == 1], tt)]
        near = e[np.argmin(np.linalg.norm(e - p[None], axis=-1), axis=0), np.arange(len(tt))]
        if np.all(segments_intersect(zones, p, near) & (distance_to_zones(zones, p) <= 2000)):
            out.append(int(uid))
    return out


def _dither(centre: tuple[float, float], n: int, amplitude: float = 20.0) -> np.ndarray:
    """A UAV held in place, oscillating +-``amplitude`` m in x (as a trapped UAV does)."""
    k = np.arange(n)
    return np.column_stack([centre[0] + amplitude * np.sin(k / 5.0), np.full(n, centre[1])])


def test_uav_held_in_a_notch_is_trapped_a_moving_one_is_not() -> None:
    """The true positive (thesis 4.6.1, myopic): pressed into the south notch, emitters far
    north behind the zone, no assignment; a UAV in the open closing on them is not."""
    t = np.arange(0.0, 601.0)
    stuck = _dither((20000.0, 13990.0), len(t))
    free = np.column_stack([np.full(len(t), 35000.0), 10000.0 + 30.0 * t])
    em = {1: np.column_stack([np.full(len(t), 17000.0), 34000.0 + 5 * t]),
          2: np.column_stack([np.full(len(t), 23000.0), 34000.0 + 5 * t])}
    rec = _recording(t, {1: (stuck, -1), 2: (free, -1)}, em)
    assert trapped_uavs(rec, NOTCH, 600.0) == [1]
    # Assigned (hierarchical) and held: trapped too.
    rec = _recording(t, {1: (stuck, 2), 2: (free, 1)}, em)
    assert trapped_uavs(rec, NOTCH, 600.0) == [1]
    # Left out by the planner, which assigned the other UAV: idle, seeking nothing.
    rec = _recording(t, {1: (stuck, -1), 2: (free, 1)}, em)
    assert trapped_uavs(rec, NOTCH, 600.0) == []


def test_no_verdict_before_the_window_is_covered() -> None:
    t = np.arange(0.0, 201.0)
    rec = _recording(t, {1: (_dither((20000.0, 13990.0), len(t)), -1)},
                     {1: np.tile([17000.0, 34000.0], (len(t), 1))})
    assert trapped_uavs(rec, NOTCH, 200.0) == []
    assert trapped_uavs(rec, NOTCH, 200.0, window=150.0) == [1]


@pytest.mark.parametrize("zone_kind", ["circle", "polygon"])
def test_pair_holding_at_a_zone_that_contains_its_emitter_is_not_trapped(zone_kind: str) -> None:
    """False positive (a): the emitter is inside a zone, so the pair can get no closer than
    its edge; holding there (with the line to the emitter blocked) is not being trapped."""
    if zone_kind == "circle":
        zones = make_zones([("Z", [(0.0, 0.0, 3000.0)], [])])
    else:
        zones = make_zones([("Z", [], [[(-3000.0, -3000.0), (3000.0, -3000.0),
                                         (3000.0, 3000.0), (-3000.0, 3000.0)]])])
    t = np.arange(0.0, 901.0)
    em = {1: np.zeros((len(t), 2))}
    pair = {1: (_dither((3100.0, 0.0), len(t)), 1), 2: (_dither((0.0, -3100.0), len(t)), 1)}
    rec = _recording(t, pair, em)
    assert _old_definition(rec, zones, 900.0) == [1, 2]
    assert trapped_uavs(rec, zones, 900.0) == []
    # The same pair held 12 km away behind the zone's far side is short of what it can reach.
    far = {1: (_dither((16000.0, 0.0), len(t)), 1)}
    wide = make_zones([("Z", [(0.0, 0.0, 3000.0), (9000.0, 0.0, 6500.0)], [])])
    assert trapped_uavs(_recording(t, far, em), wide, 900.0) == [1]


def test_uav_skirting_a_large_zone_is_not_trapped() -> None:
    """False positive (b): a UAV flying around a 10 km zone toward an emitter behind it when
    the run ends, 500 m off the boundary, line of sight blocked throughout."""
    zones = make_zones([("Z", [(0.0, 0.0, 10000.0)], [])])
    t = np.arange(0.0, 427.0)
    ang = np.pi / 2 + 30.0 * t / 10500.0  # counter-clockwise from north, 30 m/s
    uav = np.column_stack([10500.0 * np.cos(ang), 10500.0 * np.sin(ang)])
    em = {1: np.tile([0.0, -16000.0], (len(t), 1))}
    rec = _recording(t, {1: (uav, 1)}, em)
    assert _old_definition(rec, zones, 426.0) == [1]
    assert trapped_uavs(rec, zones, 426.0) == []
    # Stopped at the same place instead, it is trapped.
    held = {1: (_dither(tuple(uav[-1]), len(t)), 1)}
    assert trapped_uavs(_recording(t, held, em), zones, 426.0) == [1]


def test_no_zones_no_trap() -> None:
    t = np.arange(0.0, 400.0)
    rec = _recording(t, {1: (_dither((0.0, 0.0), len(t)), -1)},
                     {1: np.tile([0.0, 30000.0], (len(t), 1))})
    assert trapped_uavs(rec, Zones(), 399.0) == []


@pytest.mark.slow
def test_thesis_55_short_run_reports_no_trapped_uav() -> None:
    """Issue 9: thesis-5.5 cut at 426 s used to report 3 of 4 UAVs trapped while they were
    still flying around the concave zone."""
    scn = load_scenario("thesis-5.5").with_overrides(duration_s=426.0)
    res = simulate(scn)
    assert _old_definition(res.recording, scn.zones(), res.sim_time_s) != []
    assert trapped_uavs(res.recording, scn.zones(), res.sim_time_s) == []


@pytest.mark.slow
def test_simulated_pair_at_the_edge_of_the_zone_around_its_emitter(
    minimal: dict[str, Any],
) -> None:
    """End to end: an emitter inside a 3 km circle; the pair flies to the zone and holds at
    its edge for the last 300 s; the old definition called both trapped."""
    data: dict[str, Any] = json.loads(json.dumps(minimal))
    data.update(
        duration_s=700.0,
        uavs=[{"id": 1, "x": -6000.0, "y": -3000.0}, {"id": 2, "x": 6000.0, "y": -3000.0}],
        emitters=[{"id": 1, "x": 0.0, "y": 0.0}],
        no_fly_zones=[{"name": "Z", "circles": [{"x": 0.0, "y": 0.0, "radius": 3000.0}]}],
    )
    scn = parse_scenario(data)
    res = simulate(scn)
    rec, zones = res.recording, scn.zones()
    last = rec.uavs["t"] >= res.sim_time_s - 300.0
    assert np.all(distance_to_zones(zones, np.column_stack(
        [rec.uavs["x"][last], rec.uavs["y"][last]])) < 2000.0)
    assert _old_definition(rec, zones, res.sim_time_s) == [1, 2]
    assert trapped_uavs(rec, zones, res.sim_time_s) == []


def test_final_ellipse_major_axis_is_the_p_e_ellipse_of_the_last_estimate() -> None:
    from scipy.stats import chi2

    from hmpc.metrics.metrics import final_ellipse_major_axis

    rot = np.array([[np.cos(0.3), -np.sin(0.3)], [np.sin(0.3), np.cos(0.3)]])
    cov = rot @ np.diag([400.0**2, 100.0**2]) @ rot.T  # sigma_major = 400 m
    tracks = {"t": np.array([1.0, 2.0, 2.0]), "emitter": np.array([1, 2, 1]),
              "pxx": np.array([1.0, 1.0, cov[0, 0]]), "pxy": np.array([0.0, 0.0, cov[0, 1]]),
              "pyy": np.array([1.0, 1.0, cov[1, 1]])}
    rec = Recording(uavs={}, emitters={}, tracks=tracks, detections={})
    for p_e in (0.5, 0.95):
        # The P_e ellipse x^T P^-1 x = chi2_2(P_e) has semi-major axis sqrt(chi2 lambda_max).
        want = 2 * np.sqrt(chi2.ppf(p_e, 2)) * 400.0
        assert np.isclose(final_ellipse_major_axis(rec, 1, p_e), want, rtol=1e-12)
    assert final_ellipse_major_axis(rec, 3, 0.95) is None


def test_longest_run_above_the_band() -> None:
    """Issue 31: the longest stretch of consecutive flagged samples, first to last sample."""
    from hmpc.metrics.metrics import longest_run

    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 10.0, 11.0, 12.0, 30.0])
    assert longest_run(t, np.array([0, 1, 1, 1, 0, 1, 1, 1, 1], bool)) == 20.0  # 10..30
    assert longest_run(t, np.array([1, 1, 0, 0, 0, 0, 0, 0, 0], bool)) == 1.0
    assert longest_run(t, np.zeros(9, bool)) == 0.0
    assert longest_run(t, np.array([0, 0, 0, 0, 1, 0, 0, 0, 0], bool)) == 0.0


def test_summary_reports_the_longest_stretch_above_the_band() -> None:
    """On a run's own NEES: the stretch is no longer than the track's span, and 0 exactly
    when no sample lies above the band."""
    import hmpc
    from hmpc.bounds.pcrlb import NEES_BAND_95

    res = hmpc.simulate(hmpc.load_scenario("thesis-4.6.1").with_overrides(duration_s=400.0))
    trk = res.track_columns()
    for e in res.summary()["emitters"]:
        sel = (trk["emitter"] == e["id"]) & ~trk["update"]
        t, nees = trk["t"][sel], trk["nees"][sel]
        above = np.isfinite(nees) & (nees > NEES_BAND_95[1]) & (t > t.min())
        assert 0.0 <= e["nees_above_band_max_s"] <= t.max() - t.min()
        assert (e["nees_above_band_max_s"] > 0.0) <= (np.count_nonzero(above) > 1)
