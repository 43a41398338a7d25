"""A mixed team's models and controllers (issue 33): the threat radar's equations, the
optical sensor and the aircraft's radar, the platform controllers' rules, the lethal-range
check, the scenario's validation.  The end-to-end mission: tests/test_mixed_mission.py.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hmpc.config.load import load_scenario
from hmpc.config.scenario import parse_scenario
from hmpc.control.platforms import GroupMotion, jammer_cost
from hmpc.core.errors import ScenarioError
from hmpc.core.geometry import make_zones
from hmpc.metrics.mixed import lethal_rule_breaches
from hmpc.sensors.bearing.filter import bearing_update
from hmpc.sensors.optical.model import OpticalSensor, cue_ready, ellipse_semi_major
from hmpc.sensors.radar.model import ActiveRadar
from hmpc.world.dynamics import UavState
from hmpc.world.threat import (
    ThreatRadar,
    db,
    detection_probability,
    hazard_rate,
    jamming_to_signal,
    masked,
    sinr,
)

RADAR = ThreatRadar(snr_ref=10 ** 1.277, jnr_ref=1e3, ref_range=80e3, sidelobe=1e-3,
                    half_beamwidth=math.radians(1.5), p_fa=1e-6, scan_period=5.0)


# -- the threat radar -------------------------------------------------------------------
def test_signal_falls_as_r4_and_jamming_as_r2() -> None:
    assert float(db(RADAR.snr(40e3)) - db(RADAR.snr(80e3))) == pytest.approx(
        40 * math.log10(2), abs=1e-12)
    radar_pos, aircraft = np.zeros(2), np.array([0.0, 30e3])
    js = [float(db(jamming_to_signal(RADAR, radar_pos, aircraft, np.array([[0.0, rj]]))))
          for rj in (5e3, 10e3)]
    assert js[0] - js[1] == pytest.approx(20 * math.log10(2), abs=1e-12)  # R_j^-2
    js_far = float(db(jamming_to_signal(RADAR, radar_pos, 2 * aircraft,
                                        np.array([[0.0, 5e3]]))))
    assert js_far - js[0] == pytest.approx(40 * math.log10(2), abs=1e-12)  # R_t^4
    # J/S = JNR_ref (R_ref/R_j)^2 / (SNR_ref (R_ref/R_t)^4), in the main beam
    expect = 1e3 * (80e3 / 5e3) ** 2 / (10 ** 1.277 * (80e3 / 30e3) ** 4)
    assert js[0] == pytest.approx(10 * math.log10(expect), abs=1e-12)


def test_main_beam_against_sidelobe() -> None:
    radar_pos, aircraft = np.zeros(2), np.array([0.0, 30e3])
    # jammers 10 km out, 1.4 deg (main beam) and 1.6 deg (sidelobe) off the line of sight
    jam = np.array([[10e3 * math.sin(math.radians(a)), 10e3 * math.cos(math.radians(a))]
                    for a in (1.4, 1.6)])
    js = db(jamming_to_signal(RADAR, radar_pos, aircraft[None], jam[:, None, :]))
    assert float(js[0] - js[1]) == pytest.approx(30.0, abs=1e-9)  # sidelobe -30 dB
    off = jamming_to_signal(RADAR, radar_pos, aircraft, jam[:1], on=False)
    assert float(off) == 0.0


def test_swerling_one_detection_probability_against_monte_carlo() -> None:
    """P_d = P_fa^(1/(1+SINR)): the square-law detector's output for a Swerling I target
    in noise is exponential with mean 1 + SINR, the threshold ln(1/P_fa) (noise power 1).
    """
    rng = np.random.default_rng(3)
    n = 400_000
    p_fa = 1e-2
    radar = ThreatRadar(1.0, 1.0, 1.0, 1e-3, 0.1, p_fa, 5.0)
    threshold = -math.log(p_fa)
    for snr in (0.5, 3.0, 10.0):
        target = math.sqrt(snr / 2) * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
        noise = math.sqrt(0.5) * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
        pd_mc = float(np.mean(np.abs(target + noise) ** 2 > threshold))
        pd = float(detection_probability(radar, snr))
        assert abs(pd_mc - pd) < 4.5 * math.sqrt(pd * (1 - pd) / n)
    # the reference SNR of the built-in, 12.77 dB, is P_d = 0.5 to within 0.001
    assert float(detection_probability(RADAR, RADAR.snr(80e3))) == pytest.approx(0.5, abs=1e-3)


def test_hazard_integral_is_the_probability_of_no_detection_in_any_scan() -> None:
    pd = 0.37
    lam = float(hazard_rate(RADAR, pd))
    for n in (1, 7, 40):
        assert math.exp(-lam * n * RADAR.scan_period) == pytest.approx((1 - pd) ** n,
                                                                       rel=1e-12)


def test_jamming_lowers_the_detection_probability() -> None:
    radar_pos, aircraft = np.zeros(2), np.array([0.0, 30e3])
    jam = np.array([[0.0, 8e3]])
    s_off = float(sinr(RADAR, radar_pos, aircraft, jam, on=False))
    s_on = float(sinr(RADAR, radar_pos, aircraft, jam, on=True))
    jnr = 1e3 * (80e3 / 8e3) ** 2
    assert s_on == pytest.approx(s_off / (1 + jnr), rel=1e-12)
    assert float(detection_probability(RADAR, s_on)) < 1e-5 < 0.9 < float(
        detection_probability(RADAR, s_off))
    # and raises the noise of its angle measurement by sqrt(1 + JNR)
    from hmpc.world.threat import angle_noise

    assert float(angle_noise(RADAR, s_on) / angle_noise(RADAR, s_off)) == pytest.approx(
        math.sqrt(1 + jnr), rel=1e-12)
    assert float(angle_noise(RADAR, 50.0)) == pytest.approx(
        math.radians(3.0) / (1.6 * math.sqrt(100.0)), rel=1e-12)


def test_masking_needs_the_jammer_lined_up_with_the_threat() -> None:
    rx, threat = np.array([0.0, 0.0]), np.array([10e3, 0.0])
    mask = math.radians(3.0)
    for deg, expect in ((2.9, True), (3.1, False), (-2.9, True), (180.0, False)):
        jam = 5e3 * np.array([[math.cos(math.radians(deg)), math.sin(math.radians(deg))]])
        assert bool(masked(rx, threat, jam, True, mask)) is expect, deg
    assert not bool(masked(rx, threat, np.array([[5e3, 0.0]]), False, mask))


# -- the optical sensor and the aircraft's radar ----------------------------------------
OPT = OpticalSensor(bearing_sigma=1e-3, half_fov=math.radians(2.0), max_range=20e3,
                    frame_interval=1.0)


def test_optical_information_is_the_bearings_fisher_information() -> None:
    delta = np.array([[6e3, -2e3], [-1e3, 9e3], [15e3, 15e3]])  # the last is beyond range
    info = OPT.information(delta)
    for d, j in zip(delta, info, strict=True):
        eps = 1e-3
        grad = np.array([(math.atan2(d[1], d[0] + eps) - math.atan2(d[1], d[0] - eps)),
                         (math.atan2(d[1] + eps, d[0]) - math.atan2(d[1] - eps, d[0]))]
                        ) / (2 * eps)
        expect = np.outer(grad, grad) / OPT.bearing_sigma**2
        if np.hypot(*d) > OPT.max_range:
            expect = np.zeros((2, 2))
        np.testing.assert_allclose(j, expect, rtol=1e-6, atol=1e-15)


def test_optical_cone_and_range() -> None:
    s = np.zeros(2)
    for deg, r, expect in ((1.99, 10e3, True), (2.01, 10e3, False), (0.0, 19.9e3, True),
                           (0.0, 20.1e3, False), (-1.99, 5e3, True)):
        p = r * np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg))])
        assert bool(OPT.sees(s, 0.0, p)) is expect, (deg, r)


def test_cue_when_the_95_ellipse_fits_the_field_of_view() -> None:
    r = 12e3
    a_fit = r * math.tan(OPT.half_fov)  # the largest semi-major axis that fits
    lam = a_fit**2 / (-2 * math.log(0.05))
    for scale, expect in ((0.999, True), (1.001, False)):
        p = np.diag([lam * scale**2, lam / 4])
        assert float(ellipse_semi_major(p)) == pytest.approx(a_fit * scale, rel=1e-12)
        assert bool(cue_ready(OPT, p, r)) is expect


def test_a_bearing_adds_its_information_to_the_track() -> None:
    """In the linear regime (an accurate track far away), the EKF posterior's position
    information is the prior's plus the bearing's Fisher information, to 1e-6.
    """
    x = np.array([6e3, 0.0, 2e3, 0.0])
    p = np.diag([30.0**2, 1.0, 20.0**2, 1.0])
    xu, pu, _, _ = bearing_update(x, p, math.atan2(2e3, 6e3), np.zeros(2), OPT.bearing_sigma)
    pos = np.ix_([0, 2], [0, 2])
    got = np.linalg.inv(pu[pos])
    expect = np.linalg.inv(p[pos]) + OPT.information(np.array([6e3, 2e3]))
    np.testing.assert_allclose(got, expect, rtol=1e-6)


def test_active_radar_covariance_along_and_across_the_line_of_sight() -> None:
    rad = ActiveRadar(range_sigma=30.0, bearing_sigma=math.radians(0.2), max_range=150e3,
                      min_revisit=2.0, revisit_threshold=40.0)
    d = np.array([30e3, 40e3])
    r = rad.covariance(d)
    u = d / 50e3
    v = np.array([-u[1], u[0]])
    assert u @ r @ u == pytest.approx(30.0**2, rel=1e-12)
    assert v @ r @ v == pytest.approx((50e3 * math.radians(0.2)) ** 2, rel=1e-12)
    np.testing.assert_allclose(rad.information(d) @ r, np.eye(2), atol=1e-12)
    assert not rad.information(np.array([200e3, 0.0])).any()


# -- the platform controllers -------------------------------------------------------------
def test_jammer_pays_for_each_es_uav_it_would_mask() -> None:
    threat = np.array([0.0, 0.0])
    es = np.array([[0.0, -20e3]])
    # two options: on the ES UAV's line to the threat, and 30 deg off it
    q = np.array([[[0.0, -10e3], [10e3 * math.sin(math.radians(30)),
                                  -10e3 * math.cos(math.radians(30))]]])
    c_masked, _ = jammer_cost(RADAR, q, threat, None, es, q[:, 0], math.radians(3.0), 0.0,
                              2000.0)
    assert c_masked[0, 0] == pytest.approx(2000.0) and c_masked[0, 1] == 0.0


def test_idealized_and_fixed_wing_groups_stay_out_of_a_zone_and_keep_turn_limits() -> None:
    """Each group flies straight at a zone for 300 s, choosing its straightest admissible
    option: no sample or flown segment enters it (the idealized group's straight segments,
    the fixed-wing group's arcs sampled every 0.1 s), and no fixed-wing heading changes
    faster than a_max / v.
    """
    zones = make_zones([("Z", [(0.0, 0.0, 3000.0)], [])])
    for motion, speed in ((GroupMotion.idealized(np.full(3, 40.0), math.radians(15.0), 1.0,
                                                 10.0), 40.0),
                          (GroupMotion.fixed_wing(np.full(3, 150.0), 50.0, 3.0, 10.0), 150.0)):
        pos = np.array([[-9000.0, 0.0], [-9000.0, 2500.0], [-9000.0, -2999.0]])
        state = UavState(pos, np.zeros(3), np.full(3, speed),
                         np.zeros(3) if motion.fixed else None)
        for _ in range(int(300 / motion.interval)):
            opts = motion.options(state)
            q, _ = motion.end_states(state, opts)
            ok = motion.admissible(state, zones, q)
            # "straight on" is the cheapest: the smallest heading change or acceleration
            dev = np.abs(np.asarray(opts.accel)) if motion.fixed else np.abs(
                ((opts.heading - state.heading[:, None] + math.pi) % (2 * math.pi)) - math.pi)
            if not motion.fixed:
                dev[:, -1] = 10.0  # stopping is the last resort
            choice = np.argmin(np.where(ok, dev, np.inf), axis=1)
            heading, spd, acc = motion.command_of(opts, choice)
            state = motion.apply(state, heading, spd, acc)
            before = state.heading.copy()
            for k in range(10):
                sub = motion.advance(state, motion.interval * (k + 1) / 10)
                assert (np.hypot(*sub.pos.T) > 3000.0).all()
            state = motion.advance(state, motion.interval)
            if motion.fixed:
                turn = np.abs(((state.heading - before + math.pi) % (2 * math.pi)) - math.pi)
                assert (turn <= 50.0 / 150.0 * 3.0 + 1e-9).all()
        assert (np.hypot(*state.pos.T) > 3000.0).all()


# -- the lethal-range rule, checked from the tables ---------------------------------------
def _mixed() -> object:
    scn = load_scenario("mixed-platforms")
    assert scn.mixed is not None
    return scn.mixed


def test_the_lethal_range_check_finds_a_breach() -> None:
    """A breach: a row inside the true lethal range, nearer than the row before, while the
    threat is not localized or not jammed; an uncleared row that does not close in is
    counted apart (a lapse being left).
    """
    mx = _mixed()
    threat = np.array([0.0, 0.0])
    # aircraft rows at t = 0, 3, 6, 9: 40 km (outside), 25, 25 and 24 km; the jammer 8 km
    # out on its line of sight, radiating from t = 6
    t = np.array([0.0, 3.0, 6.0, 9.0])
    plat = {"t": np.concatenate([t, t]), "kind": np.array([2] * 4 + [1] * 4),
            "x": np.zeros(8), "y": np.array([-40e3, -25e3, -25e3, -24e3] + [-8e3] * 4),
            "jamming": np.array([False] * 4 + [False, False, True, True])}
    tight = {"t": np.array([0.0]), "emitter": np.array([mx.threat_emitter]),
             "pxx": np.array([10.0**2]), "pyy": np.array([10.0**2]), "pxy": np.array([0.0])}
    loose = dict(tight, pxx=np.array([100.0**2]))
    truth = np.broadcast_to(threat, (4, 2))
    ok = lethal_rule_breaches(mx, RADAR, plat, tight, truth)
    assert (ok["rows_inside"], ok["rows_inside_uncleared"], ok["breaches"],
            ok["breach_times"]) == (3, 1, 1, [3.0])  # entered before the jammer radiated
    bad = lethal_rule_breaches(mx, RADAR, plat, loose, truth)  # never localized
    assert (bad["rows_inside_uncleared"], bad["breaches"], bad["breach_times"]) == (
        3, 2, [3.0, 9.0])


# -- the scenario -------------------------------------------------------------------------
def _data() -> dict:
    return load_scenario("mixed-platforms").model_dump(mode="json")


@pytest.mark.parametrize(("change", "field"), [
    (lambda d: d["mixed"].update(threat_emitter=9), "mixed.threat_emitter"),
    (lambda d: d["mixed"]["platforms"][0]["members"][0].update(id=1), "uavs ids"),
    (lambda d: d["mixed"].update(release_range_m=40000.0), "release_range_m"),
    (lambda d: d["mixed"]["platforms"][2]["members"].append(
        {"id": 32, "x": 0.0, "y": -80000.0}), "at most one aircraft"),
    (lambda d: d["tracker"].update(model="imm"), "tracker.model = 'kalman'"),
    (lambda d: d["mixed"]["platforms"][0]["members"][0].update(x=22000.0, y=40000.0),
     "members[0]: platform 11 starts inside a no-fly zone"),
    (lambda d: d["mixed"]["platforms"][2]["members"][0].update(y=10000.0),
     "the aircraft starts 30000 m from the threat, within mixed.lethal_range_m"),
])
def test_bad_mixed_sections_name_what_is_wrong(change, field: str) -> None:
    data = _data()
    change(data)
    with pytest.raises(ScenarioError, match=re.escape(field)):
        parse_scenario(data)


def test_cli_refuses_a_bad_mixed_section_with_exit_2(tmp_path: Path) -> None:
    text = (Path(__file__).parents[1] / "src/hmpc/scenarios/mixed-platforms.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("threat_emitter = 1", "threat_emitter = 5"))
    out = subprocess.run([sys.executable, "-m", "hmpc", "run", str(bad), "--out",
                          str(tmp_path / "run")], capture_output=True, text=True, check=False)
    assert out.returncode == 2
    assert "mixed.threat_emitter" in out.stderr and "Traceback" not in out.stderr


def test_the_same_seed_gives_the_same_mission() -> None:
    from hmpc.sim.simulation import simulate

    # 800 s: past the cue of the optical UAV and the jammer's first emissions (760 s)
    scn = load_scenario("mixed-platforms").model_copy(update={"duration_s": 800.0})
    a, b = simulate(scn), simulate(scn)
    assert a.platforms is not None and b.platforms is not None
    for k in a.platforms.table:
        np.testing.assert_array_equal(a.platforms.table[k], b.platforms.table[k])
    for k in a.platforms.looks:
        np.testing.assert_array_equal(a.platforms.looks[k], b.platforms.looks[k])
    looks = a.platforms.looks
    assert (looks["kind"] == 0).any() and (looks["kind"] == 2).any()  # both sensors looked
    assert a.platforms.table["jamming"].any()


def test_cue_assignment_is_the_least_total_time() -> None:
    """Two optical UAVs, three cue-ready tracks: the assignment of least total time among
    all six (by enumeration), each track to at most one UAV; a UAV keeps the track it
    holds while that stays ready; the priority track (the threat) goes first.
    """
    import itertools

    from hmpc.planning.roles import assign_cues

    times = np.array([[300.0, 40.0, 700.0], [60.0, 250.0, 90.0]])
    ready = np.ones((2, 3), dtype=bool)
    ids = [7, 8, 9]
    free = np.array([-1, -1])
    got = assign_cues(times, ready, ids, free)
    best = min(itertools.permutations(range(3), 2),
               key=lambda p: times[0, p[0]] + times[1, p[1]])
    assert got.tolist() == [ids[best[0]], ids[best[1]]] == [8, 7]
    # a held track is kept while ready, even where another assignment is quicker
    assert assign_cues(times, ready, ids, np.array([9, -1])).tolist() == [9, 7]
    held_gone = ready.copy()
    held_gone[0, 2] = False  # track 9 no longer ready for UAV 1: it is free again
    assert assign_cues(times, held_gone, ids, np.array([9, -1])).tolist() == [8, 7]
    # the threat (9) first: the UAV that reaches its point soonest (UAV 2, 90 s) takes it
    assert assign_cues(times, ready, ids, free, priority=9).tolist() == [8, 9]
    # one track, two UAVs: one is left without
    assert assign_cues(times[:, 2:], ready[:, 2:], [9], free).tolist() == [-1, 9]
    # not ready: never assigned
    assert assign_cues(times, np.zeros((2, 3), bool), ids, free).tolist() == [-1, -1]


def test_serve_refuses_a_mixed_team_with_exit_2(tmp_path: Path) -> None:
    """The online controller has no platform groups: it says so instead of steering the
    ES UAVs alone as if the rest of the team were not there.
    """
    out = subprocess.run([sys.executable, "-m", "hmpc", "serve", "mixed-platforms"],
                         input="", capture_output=True, text=True, check=False, timeout=120)
    assert out.returncode == 2
    assert "mixed" in out.stderr and "Traceback" not in out.stderr


# -- the runtime's rules ------------------------------------------------------------------
def _platforms() -> object:
    from hmpc.sim.platforms import Platforms
    from hmpc.sim.truth import stream

    scn = load_scenario("mixed-platforms")
    return Platforms(scn, scn.zones(), stream(1, 7))


def test_a_radiating_jammer_masks_the_threat_only_when_lined_up() -> None:
    pl = _platforms()
    jam = next(g for g in pl.groups if g.kind == "jammer")
    threat, es = np.array([22e3, 40e3]), np.array([22e3, 20e3])
    jam.state = UavState(np.array([[22e3, 30e3]]), jam.state.heading, jam.state.speed)
    k = pl.threat_index
    assert not pl.masks(0.0, k, es, threat)  # not radiating yet
    pl.jamming = True
    assert pl.masks(0.0, k, es, threat)
    assert not pl.masks(0.0, k + 1, es, threat)  # another emitter: never masked
    jam.state = UavState(np.array([[24e3, 30e3]]), jam.state.heading, jam.state.speed)
    assert not pl.masks(0.0, k, es, threat)  # 11 deg off the threat's bearing


def test_the_aircraft_rule_forbids_closing_in_uncleared_and_allows_leaving() -> None:
    """25 km from the threat, heading at it: uncleared, every option that ends nearer is
    inadmissible and every one that ends farther admissible; cleared with the jammer in
    the main beam, closing in is admissible too.
    """
    pl = _platforms()
    air = pl.aircraft()
    jam = next(g for g in pl.groups if g.kind == "jammer")
    threat = np.array([22e3, 40e3])
    est = (threat, np.eye(2) * 10.0**2)
    for heading in (math.pi / 2, -math.pi / 2):  # at the threat, away from it
        air.state = UavState(np.array([[22e3, 15e3]]), np.array([heading]),
                             np.array([150.0]), np.zeros(1))
        q, _ = air.motion.end_states(air.state, air.motion.options(air.state))
        nearer = np.hypot(*(q[0] - threat).T) < 25e3
        pl.cleared = False
        rule = pl._aircraft_rule(air.state, q, est, 0.0)
        np.testing.assert_array_equal(rule[0], ~nearer)
    air.state = UavState(np.array([[22e3, 15e3]]), np.array([math.pi / 2]),
                         np.array([150.0]), np.zeros(1))
    q, _ = air.motion.end_states(air.state, air.motion.options(air.state))
    jam.state = UavState(np.array([[22e3, 33e3]]), jam.state.heading, jam.state.speed)
    pl.cleared = pl.jamming = True
    assert pl._aircraft_rule(air.state, q, est, 0.0).all()


def test_the_threat_bound_counts_only_the_threats_looks() -> None:
    """The merged recursion with a look at another emitter equals the ES-only bound; a look
    at the threat lowers the bound after it and not before.
    """
    from hmpc.sim.assembly import build_sensor
    from hmpc.sim.mixed_bound import threat_quality

    scn = load_scenario("mixed-platforms")
    sensor = build_sensor(scn)
    t = np.arange(0.0, 100.0, 5.0)
    dets = {"t": t, "emitter": np.ones(len(t), np.int64), "uav_x": np.full(len(t), 20e3),
            "uav_y": np.full(len(t), 30e3)}
    tracks = {"t": np.array([50.0, 99.0]), "emitter": np.array([1, 1]),
              "x": np.array([22e3, 22e3]), "y": np.array([40e3, 40e3]),
              "pxx": np.ones(2), "pxy": np.zeros(2), "pyy": np.ones(2)}

    def truth_at(tt: np.ndarray) -> np.ndarray:
        return np.broadcast_to(np.array([22e3, 40e3]), (len(tt), 2))

    def looks(emitter: int) -> dict:
        return {"t": np.array([60.0]), "platform": np.array([11]),
                "emitter": np.array([emitter]), "sensor_x": np.array([30e3]),
                "sensor_y": np.array([40e3])}

    none = threat_quality(scn, sensor, tracks, dets, {}, truth_at, 0.0, "numpy")
    other = threat_quality(scn, sensor, tracks, dets, looks(2), truth_at, 0.0, "numpy")
    mine = threat_quality(scn, sensor, tracks, dets, looks(1), truth_at, 0.0, "numpy")
    np.testing.assert_array_equal(other.pcrlb_m, none.pcrlb_m)
    assert mine.pcrlb_m[0] == none.pcrlb_m[0]  # at 50 s, before the look
    assert mine.pcrlb_m[1] < 0.7 * none.pcrlb_m[1]  # a 1 mrad bearing from 8 km


def test_no_exposure_while_the_threat_is_silent() -> None:
    from hmpc.sim.simulation import simulate

    d = load_scenario("mixed-platforms").model_dump(mode="json")
    d["duration_s"] = 700.0
    d["emitters"][0]["windows"] = [[590.0, None]]
    r = simulate(parse_scenario(d))
    assert r.platforms is not None
    p = r.platforms.table
    air = p["kind"] == 2
    t, lam, e = p["t"][air], p["hazard"][air], p["exposure"][air]
    assert (lam[t < 590] == 0).all() and (e[t < 590] == 0).all()
    assert (lam[t > 590] > 0).all() and e[-1] > 0
