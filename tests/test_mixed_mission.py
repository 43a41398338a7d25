"""The mixed-platforms mission end to end (issue 33, "Done when"): the built-in runs,
localizes the threat to the strike accuracy with no intrusion, and the aircraft never
breaks its lethal-range rule, checked here from the run directory's tables alone, with the
radar equation written out again (not through hmpc.world.threat); the ES-only team on the
same seed is the baseline.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest

from hmpc.config.load import load_scenario
from hmpc.sim.simulation import simulate
from invariants import assert_no_zone_entry

pytestmark = pytest.mark.slow


def _run(tmp: Path, team: str) -> tuple[Any, dict[str, Any], dict[str, dict[str, Any]]]:
    scn = load_scenario("mixed-platforms")
    assert scn.mixed is not None
    scn = scn.model_copy(update={"mixed": scn.mixed.model_copy(update={"team": team})})
    out = simulate(scn).write(tmp / team, plots=False)
    summary = json.loads((out / "summary.json").read_text())
    tables = {n: pq.read_table(out / f"{n}.parquet").to_pydict()
              for n in ("uavs", "tracks", "platforms", "looks", "emitters")}
    return scn, summary, {n: {k: np.asarray(v) for k, v in t.items()} for n, t in tables.items()}


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    tmp = tmp_path_factory.mktemp("mixed")
    return {team: _run(tmp, team) for team in ("mixed", "es-only")}


def _semi_major_95(pxx: np.ndarray, pyy: np.ndarray, pxy: np.ndarray) -> np.ndarray:
    lam = 0.5 * (pxx + pyy + np.sqrt((pxx - pyy) ** 2 + 4 * pxy**2))
    return np.sqrt(-2 * math.log(0.05) * lam)


def _js_db(mx: Any, radar: np.ndarray, aircraft: np.ndarray, jammer: np.ndarray) -> float:
    """J/S along the aircraft's line of sight, the radar equation written out again."""
    rt = math.hypot(*(aircraft - radar))
    rj = math.hypot(*(jammer - radar))
    a = math.atan2(*(aircraft - radar)[::-1]) - math.atan2(*(jammer - radar)[::-1])
    off = abs((a + math.pi) % (2 * math.pi) - math.pi)
    gain_db = 0.0 if off <= math.radians(mx.threat.beamwidth_deg) / 2 else mx.threat.sidelobe_db
    jnr_db = mx.threat.jnr_ref_db + 20 * math.log10(mx.threat.ref_range_m / rj) + gain_db
    snr_db = mx.threat.snr_ref_db + 40 * math.log10(mx.threat.ref_range_m / rt)
    return jnr_db - snr_db


def test_the_mixed_team_localizes_the_threat_and_strikes_by_the_rule(runs: dict) -> None:
    scn, summary, tab = runs["mixed"]
    mx = scn.mixed
    m = summary["mixed"]
    # localized to the strike accuracy, and the estimate then truly within it
    assert m["time_to_strike_accuracy_s"] is not None
    assert m["error_at_strike_accuracy_m"] <= mx.strike_accuracy_m
    assert m["t_release_s"] is not None and m["t_release_s"] > m["time_to_strike_accuracy_s"]
    # no intrusion by any platform of any kind, at or between samples
    zones = scn.zones()
    assert m["intrusions"] == 0
    assert_no_zone_entry(zones, tab["uavs"])
    plat = tab["platforms"]
    for kind in (0, 1, 2):
        sel = plat["kind"] == kind
        assert sel.any(), kind
        assert_no_zone_entry(zones, {"uav": plat["platform"][sel], "x": plat["x"][sel],
                                     "y": plat["y"][sel], "in_zone": plat["in_zone"][sel]})
    # the lethal-range rule, from the tables: every aircraft row inside the true lethal
    # range has the threat localized (the latest track row at or before it) and jammed
    threat = next(e for e in scn.emitters if e.id == mx.threat_emitter)
    radar = np.array([threat.x, threat.y])  # stationary (accel_sigma = 0)
    trk = tab["tracks"]
    ts = trk["emitter"] == mx.threat_emitter
    t_trk, a95 = trk["t"][ts], _semi_major_95(trk["pxx"][ts], trk["pyy"][ts], trk["pxy"][ts])
    air = plat["kind"] == 2
    inside = 0
    for k in np.flatnonzero(air):
        p = np.array([plat["x"][k], plat["y"][k]])
        if math.hypot(*(p - radar)) >= mx.lethal_range_m:
            continue
        inside += 1
        t = plat["t"][k]
        before = np.flatnonzero(t_trk <= t)
        latest = before[t_trk[before] == t_trk[before].max()][-1]  # the last row at that time
        assert a95[latest] <= mx.strike_accuracy_m, t
        jam = (plat["kind"] == 1) & (plat["t"] == t) & plat["jamming"]
        assert jam.any(), t
        js = max(_js_db(mx, radar, p, np.array([plat["x"][j], plat["y"][j]]))
                 for j in np.flatnonzero(jam))
        assert js >= mx.js_required_db, (t, js)
    assert inside > 10  # the rule was exercised: the aircraft went in
    assert inside == m["lethal_rule"]["rows_inside"]
    assert m["lethal_rule"]["breaches"] == 0
    # the aircraft reached the release range (release within 500 m of it), then turned
    # back: it overshoots by at most its turn's diameter, 2 v^2 / a_max
    g = next(g for g in mx.platforms if g.kind == "aircraft")
    d = np.hypot(plat["x"][air] - radar[0], plat["y"][air] - radar[1])
    overshoot = 2 * g.speed**2 / g.max_accel
    assert mx.release_range_m - 500.0 - overshoot <= d.min() <= mx.release_range_m + 500.0
    # the threat's track is consistent: 2-dof NEES in its 95 % band >= 90 % after 100 s
    nees = trk["nees"][ts][t_trk > 100]
    assert np.mean((nees > 0.0506) & (nees < 7.378)) >= 0.90


def test_the_es_only_team_keeps_the_aircraft_out(runs: dict) -> None:
    scn, summary, tab = runs["es-only"]
    mx = scn.mixed
    plat = tab["platforms"]
    assert set(np.unique(plat["kind"])) == {2}  # only the aircraft flies
    assert len(tab["looks"]["t"]) == 0  # its radar stays off
    threat = next(e for e in scn.emitters if e.id == mx.threat_emitter)
    d = np.hypot(plat["x"] - threat.x, plat["y"] - threat.y)
    assert d.min() > mx.lethal_range_m  # never jammed, so never in
    assert summary["mixed"]["t_release_s"] is None
    assert summary["mixed"]["intrusions"] == 0


def test_exposure_is_the_hazard_integral(runs: dict) -> None:
    """The hazard column is the radar equation's, recomputed here from the aircraft's and
    the jammers' rows and the threat's truth (Swerling I, one look per 5 s scan); the
    exposure column is its trapezoid integral (every platform is recorded at every step);
    ``p_detected = 1 - exp(-exposure)``.
    """
    for team in ("mixed", "es-only"):
        scn, summary, tab = runs[team]
        mx = scn.mixed
        threat = next(e for e in scn.emitters if e.id == mx.threat_emitter)
        th = mx.threat
        plat = tab["platforms"]
        air = plat["kind"] == 2
        t, lam, e = plat["t"][air], plat["hazard"][air], plat["exposure"][air]
        ax, ay = plat["x"][air], plat["y"][air]
        rt = np.hypot(ax - threat.x, ay - threat.y)
        snr = 10 ** (th.snr_ref_db / 10) * (th.ref_range_m / rt) ** 4
        jnr = np.zeros(len(t))
        for k in range(len(t)):
            jam = (plat["kind"] == 1) & (plat["t"] == t[k]) & plat["jamming"]
            for j in np.flatnonzero(jam):
                db_ = _js_db(mx, np.array([threat.x, threat.y]), np.array([ax[k], ay[k]]),
                             np.array([plat["x"][j], plat["y"][j]]))
                jnr[k] += snr[k] * 10 ** (db_ / 10)
        pd = th.p_fa ** (1 / (1 + snr / (1 + jnr)))
        expect = -np.log1p(-pd) / (360.0 / threat.scan_rate_deg_s)
        np.testing.assert_allclose(lam, expect, rtol=1e-9)
        assert e[0] == 0.0 and np.all(np.diff(e) >= 0)
        trapezoid = np.concatenate([[0.0], np.cumsum(0.5 * (lam[1:] + lam[:-1]) * np.diff(t))])
        np.testing.assert_allclose(e, trapezoid, rtol=1e-9, atol=1e-12)
        assert summary["mixed"]["exposure"] == pytest.approx(e[-1], rel=1e-12)
        assert summary["mixed"]["p_detected"] == pytest.approx(
            1 - math.exp(-summary["mixed"]["exposure"]), rel=1e-12)


def test_two_threats_two_optical_groups_and_a_lapsing_clearance(tmp_path: Path) -> None:
    """A second emitter, a second optical UAV in its own group, and an aircraft radar that
    revisits only at 300 m (so the track can lose its strike accuracy during the ingress):
    the lethal-range rule holds (0 breaches, from the tables), no two optical UAVs watch
    one emitter at the same time, the threat is watched (the priority), and every platform
    stays out of the zones.
    """
    scn = load_scenario("mixed-platforms")
    d = scn.model_dump(mode="json")
    second = dict(d["emitters"][0], id=2, x=34000.0, y=20000.0)
    d["emitters"].append(second)
    d["mixed"]["platforms"][2]["radar"]["revisit_threshold_m"] = 300.0
    extra = json.loads(json.dumps(d["mixed"]["platforms"][0]))
    extra["members"][0].update(id=12, x=6000.0)
    d["mixed"]["platforms"].append(extra)
    from hmpc.config.scenario import parse_scenario

    res = simulate(parse_scenario(d))
    m = res.summary()["mixed"]
    assert m["lethal_rule"]["breaches"] == 0 and m["intrusions"] == 0
    looks = res.platforms.looks
    opt = looks["kind"] == 0
    pairs = {(float(t), int(e)) for t, e in zip(looks["t"][opt], looks["emitter"][opt],
                                                strict=True)}
    assert len(pairs) == int(opt.sum())  # one optical look per emitter and time
    assert (looks["emitter"][opt] == scn.mixed.threat_emitter).any()
    plat = res.platforms.table
    for pid in np.unique(plat["platform"]):
        sel = plat["platform"] == pid
        assert_no_zone_entry(res.scenario.zones(), {"uav": plat["platform"][sel],
                                                    "x": plat["x"][sel], "y": plat["y"][sel],
                                                    "in_zone": plat["in_zone"][sel]})
