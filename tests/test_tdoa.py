"""The TDOA sensor (hmpc.sensors.tdoa.model), its filter (hmpc.sensors.tdoa.filter), its bound and
its C_E term,
each against an oracle; the built-in ``tdoa`` end to end (slow)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import hmpc
from hmpc.bounds.pcrlb import transition
from hmpc.control.costs import posterior_lambda_max
from hmpc.control.evaluation import _emission_term
from hmpc.core.schema import ScenarioError
from hmpc.sensors.tdoa.filter import TdoaEkfTracker, emission_update
from hmpc.sensors.tdoa.model import (
    C,
    TdoaSensor,
    emission_information,
    range_differences,
    tdoa_pcrlb,
)
from serve_check import assert_serve_reproduces

SIGMA_T = 3e-8
BEARING = math.radians(5.0)
EMITTER = np.array([2000.0, 20000.0])
UAVS = np.array([[-6000.0, 0.0], [3000.0, -1000.0], [9000.0, 3000.0]])


def _sensor() -> TdoaSensor:
    return TdoaSensor(40000.0, BEARING, SIGMA_T)


def test_range_difference_statistics_match_the_model() -> None:
    """c (toa_a - toa_b) - (|p - u_a| - |p - u_b|) over N draws: mean 0 within 4 sd / sqrt N,
    sample variance (c sigma_t)^2 within 4 sd of a sample variance (sqrt(2 / (N - 1)))."""
    n = 4000
    rng = np.random.default_rng(11)
    s = _sensor()
    ra, rb = (float(np.linalg.norm(EMITTER - u)) for u in UAVS[:2])
    err = np.empty(n)
    for k in range(n):
        ma = s.measure(100.0, 1, 1, UAVS[0], EMITTER, rng)
        mb = s.measure(100.0, 2, 1, UAVS[1], EMITTER, rng)
        err[k] = C * (ma.payload["arrival_time_s"] - mb.payload["arrival_time_s"]) - (ra - rb)
    sd = C * SIGMA_T
    assert abs(err.mean()) < 4 * sd / math.sqrt(n)
    assert abs(err.var(ddof=1) / sd**2 - 1) < 4 * math.sqrt(2 / (n - 1))
    assert math.isnan(ma.range) and ma.z.shape == (2,)


def test_fisher_information_equals_the_numerical_one() -> None:
    """J_tdoa of one emission (the Schur complement over the unknown emission time) equals
    G^T R_d^-1 G with G the central-difference Jacobian of the range differences against
    the first receiver and R_d = (sigma_d^2 / 2)(I + 1 1^T)."""
    s = _sensor()
    sd = s.range_difference_sigma
    h = 1e-3
    g = np.empty((len(UAVS) - 1, 2))
    for a in range(2):
        dp = np.zeros(2)
        dp[a] = h
        g[:, a] = (range_differences(EMITTER + dp, UAVS)[0]
                   - range_differences(EMITTER - dp, UAVS)[0]) / (2 * h)
    r_d = 0.5 * sd**2 * (np.eye(len(UAVS) - 1) + 1.0)
    expect = g.T @ np.linalg.solve(r_d, g)
    got = s.emission_information(EMITTER - UAVS, np.ones(len(UAVS), bool))
    assert np.allclose(got, expect, rtol=1e-6)
    # a pair: g g^T / sigma_d^2, |g| = 2 sin(alpha / 2); collinear receivers: nothing
    pair = emission_information(EMITTER - UAVS[:2], np.ones(2, bool), sd)
    e = (EMITTER - UAVS[:2]) / np.linalg.norm(EMITTER - UAVS[:2], axis=1)[:, None]
    assert np.allclose(pair, np.outer(e[0] - e[1], e[0] - e[1]) / sd**2)
    line = np.array([[0.0, 0.0], [0.0, -3000.0]])
    assert np.abs(emission_information(EMITTER * [0, 1] - line, np.ones(2, bool), sd)).max() \
        < 1e-20
    # one receiver, or a receiver masked out: no TDOA information
    assert not emission_information(EMITTER - UAVS, np.array([True, False, False]), sd).any()


def _grid_posterior(prior_mean: np.ndarray, prior_cov: np.ndarray, z_b: np.ndarray,
                    z_d: np.ndarray, r_d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and covariance of the exact posterior of a static position on a fine grid."""
    sig = np.sqrt(np.diag(prior_cov))
    ax = [np.linspace(prior_mean[a] - 4 * sig[a], prior_mean[a] + 4 * sig[a], 801)
          for a in range(2)]
    gx, gy = np.meshgrid(*ax, indexing="ij")
    p = np.stack([gx.ravel(), gy.ravel()], -1)
    dev = p - prior_mean
    logw = -0.5 * np.einsum("ni,ij,nj->n", dev, np.linalg.inv(prior_cov), dev)
    dd = p[:, None, :] - UAVS[None]
    r = np.linalg.norm(dd, axis=-1)
    th = np.arctan2(dd[..., 1], dd[..., 0])
    res_b = np.remainder(z_b - th + math.pi, 2 * math.pi) - math.pi
    logw -= 0.5 * np.sum(res_b**2, axis=1) / BEARING**2
    res_d = z_d - (r[:, 1:] - r[:, :1])
    logw -= 0.5 * np.einsum("ni,ij,nj->n", res_d, np.linalg.inv(r_d), res_d)
    w = np.exp(logw - logw.max())
    w /= w.sum()
    mean = w @ p
    c = p - mean
    return mean, (w[:, None] * c).T @ c


def test_iterated_ekf_matches_a_grid_posterior() -> None:
    """One emission (three bearings, two correlated TDOAs) on a static emitter with a 400 m
    prior: the iterated EKF's posterior mean lies within 0.05 posterior sd of the grid
    posterior's mean, and its covariance is within 5 % (the near-linear regime: the
    prior is small against the 20 km ranges)."""
    rng = np.random.default_rng(5)
    s = _sensor()
    prior_mean = EMITTER + np.array([300.0, -250.0])
    prior_cov = np.diag([400.0**2, 400.0**2])
    ms = [s.measure(10.0, i, 1, u, EMITTER, rng) for i, u in enumerate(UAVS)]
    toa = np.array([m.payload["arrival_time_s"] for m in ms])
    bearings = np.array([m.bearing for m in ms])
    x0 = np.array([prior_mean[0], 0.0, prior_mean[1], 0.0])
    p0 = np.diag([prior_cov[0, 0], 1.0, prior_cov[1, 1], 1.0])
    x, p, _, _ = emission_update(x0, p0, UAVS, bearings, np.arange(3), toa, BEARING, SIGMA_T,
                                 iterations=8, second_order=0.0)
    r_d = 0.5 * (C * SIGMA_T) ** 2 * (np.eye(2) + 1.0)
    z_d = C * (toa[1:] - toa[0])
    mean, cov = _grid_posterior(prior_mean, prior_cov, bearings, z_d, r_d)
    est, pc = x[[0, 2]], p[np.ix_([0, 2], [0, 2])]
    err = est - mean
    assert err @ np.linalg.solve(cov, err) < 0.05**2
    assert np.allclose(np.linalg.eigvalsh(pc), np.linalg.eigvalsh(cov), rtol=0.05)
    # the TDOAs matter: the bearings alone would leave the trace several times larger
    bearings_only = np.linalg.inv(np.linalg.inv(prior_cov)
                                  + s.information(EMITTER - UAVS).sum(axis=0))
    assert np.trace(cov) < 0.25 * np.trace(bearings_only)


def test_tracker_fuses_receivers_one_by_one_as_one_batch() -> None:
    """Three receivers of one burst fused by fuse() one at a time give the same posterior as
    one batch update from the start fix (the correlated differences, not independent ones)."""
    rng = np.random.default_rng(2)
    s = _sensor()
    tr = TdoaEkfTracker(0.01, 10.0, 60.0, bearing_sigma=BEARING, tdoa_sigma=SIGMA_T,
                        iterations=4)
    ms = [s.measure(3.0, i, 7, u, EMITTER, rng) for i, u in enumerate(UAVS)]
    for m, u in zip(ms, UAVS, strict=True):
        tr.fuse(7, m, u, s)
    ref = TdoaEkfTracker(0.01, 10.0, 60.0, bearing_sigma=BEARING, tdoa_sigma=SIGMA_T)
    ref.initiate(7, 3.0, ms[0].z, ms[0].R)
    x0, p0 = ref.predicted(7, 3.0)
    xb, pb, _, _ = emission_update(x0, p0, UAVS, np.array([m.bearing for m in ms]),
                                   np.arange(1, 3),
                                   np.array([m.payload["arrival_time_s"] for m in ms]),
                                   BEARING, SIGMA_T, iterations=4)
    _, x, p = tr.estimate(7)
    assert np.allclose(x, xb) and np.allclose(p, pb)
    # from a 9 km range prior to a fix with a consistent covariance (chi2(2) 99.9 %)
    e = x[[0, 2]] - EMITTER
    assert e @ np.linalg.solve(p[np.ix_([0, 2], [0, 2])], e) < 13.8
    assert np.linalg.norm(e) < 500.0


def _batch_information(groups: list[tuple[float, np.ndarray]], t0: float,
                       start_cov: np.ndarray, v_sigma: float) -> np.ndarray:
    """Fisher information of the initial state [x, x', y, y'] at ``t0`` of a static
    emitter from numerical Jacobians of every emission's stacked bearings and range
    differences (the first receiver's bearing is in the start prior)."""
    s = _sensor()
    info = np.linalg.inv(np.diag([start_cov[0, 0], v_sigma**2, start_cov[1, 1], v_sigma**2])
                         + np.diag([0, 0, 0, 0]))
    info[np.ix_([0, 2], [0, 2])] = np.linalg.inv(start_cov)

    def h(p: np.ndarray, u: np.ndarray, skip_first: bool) -> np.ndarray:
        d = p - u
        th = np.arctan2(d[:, 1], d[:, 0])
        return np.concatenate([th[1:] if skip_first else th, range_differences(p, u)[0]])

    for k, (t, u) in enumerate(groups):
        nb = len(u) - (k == 0)
        r = np.zeros((nb + len(u) - 1,) * 2)
        r[:nb, :nb] = np.eye(nb) * BEARING**2
        r[nb:, nb:] = 0.5 * s.range_difference_sigma**2 * (np.eye(len(u) - 1) + 1)
        g = np.empty((len(r), 2))
        for a in range(2):
            dp = np.zeros(2)
            dp[a] = 1e-2
            g[:, a] = (h(EMITTER + dp, u, k == 0) - h(EMITTER - dp, u, k == 0)) / 2e-2
        hx = np.zeros((len(r), 4))
        hx[:, [0, 2]] = g
        hx = hx @ transition(t - t0)  # the state at t from the state at t0
        info += hx.T @ np.linalg.solve(r, hx)
    return info


def test_bound_equals_the_batch_fisher_information() -> None:
    """On a static emitter with no process noise, tdoa_pcrlb at a later time equals the
    inverse batch Fisher information of the initial state carried forward (constant
    velocity), emissions with 3, 2 and 3 receivers."""
    s = _sensor()
    v_sigma = 10.0
    groups = [(0.0, UAVS), (4.0, UAVS[:2] + [0.0, 300.0]), (9.0, UAVS + [500.0, 500.0])]
    det_t = np.concatenate([[t] * len(u) for t, u in groups])
    delta = np.concatenate([EMITTER - u for _, u in groups])
    start = s.covariance(delta[0])
    bound = tdoa_pcrlb(det_t, delta, np.array([-1.0, 9.0, 12.0]), 0.0, v_sigma, s)
    assert np.isnan(bound[0]).all()
    info = _batch_information(groups, 0.0, start, v_sigma)
    for k, ts in ((1, 9.0), (2, 12.0)):
        f = transition(ts)
        expect = f @ np.linalg.inv(info) @ f.T
        assert np.allclose(bound[k], expect, rtol=1e-5, atol=1e-6)


def test_c_e_term_prefers_a_broadside_baseline() -> None:
    """The controller's emission term is the sensor's J_tdoa with the evaluated UAV at its
    option; a UAV in line with its partner and the emitter gains far more by moving
    sideways (a long baseline seen broadside: a far hyperbola is a fine bearing from the
    baseline's centre) than by closing in along the line (no TDOA information at all)."""
    s = _sensor()
    m = np.array([[0.0, 20000.0]])
    sensor_pos = np.array([[0.0, 0.0], [0.0, -500.0]])
    q = np.array([[[0.0, 4500.0], [5000.0, -500.0]]])  # UAV 1's options: ahead, sideways
    term = _emission_term(s.emission_information, np.array([1]), q, sensor_pos, m,
                          s.detection_range)
    for p in range(2):
        direct = s.emission_information(m[0] - np.stack([sensor_pos[0], q[0, p]]),
                                        np.ones(2, bool))
        assert np.allclose(term[0, p, 0], direct)
    # range already known to 50 m, cross-range to 1 km: lambda_max is the cross-range
    prior = np.linalg.inv(np.diag([1000.0**2, 50.0**2]))
    bearings = s.information(m[0] - sensor_pos).sum(axis=0)
    lam = posterior_lambda_max(prior + bearings + term[0, :, 0])
    assert lam[1] < 0.01 * lam[0]


@pytest.mark.parametrize(("field", "value", "needle"), [
    ("sensor.tdoa_sigma_s", 0.0, r"sensor\.tdoa_sigma_s"),
    ("sensor.tdoa_sigma_s", 1.0, r"sensor\.tdoa_sigma_s"),
    ("tracker.model", "bearing-ekf", r"tracker\.model"),
    ("emitters", [{"id": 1, "x": 12000.0, "y": 32000.0}], r"emitters.*comms"),
])
def test_bad_config_names_the_field(field: str, value: object, needle: str) -> None:
    with pytest.raises(ScenarioError, match=needle):
        hmpc.load_scenario("tdoa").with_overrides(**{field: value})


def test_default_sigma_is_left_out_of_the_dump() -> None:
    """At its default the new field is not in scenario.json (older scenarios' dumps and run
    ids unchanged); set, it is."""
    scn = hmpc.load_scenario("comms-emitters")
    assert "tdoa_sigma_s" not in scn.model_dump(mode="json")["sensor"]
    tdoa = hmpc.load_scenario("tdoa").with_overrides(**{"sensor.tdoa_sigma_s": 1e-8})
    assert tdoa.model_dump(mode="json")["sensor"]["tdoa_sigma_s"] == 1e-8
    assert tdoa.sensor.tdoa_sigma == 1e-8
    assert hmpc.load_scenario("tdoa").sensor.tdoa_sigma == 3e-8


@pytest.mark.slow
def test_tdoa_run_localizes_every_emitter_near_the_bound() -> None:
    """300 s of ``tdoa``: every emitter localized, no intrusion, the PCRLB in the summary,
    the RMS error within 3x the bound and the position NEES consistent (mean in [0.5, 4])."""
    res = hmpc.simulate(hmpc.load_scenario("tdoa").with_overrides(duration_s=300.0))
    s = res.summary()
    assert s["nfz_intrusions"] == 0
    assert len(s["emitters"]) == 3
    for e in s["emitters"]:
        assert e["time_to_localize_s"] is not None
        assert 0 < e["pcrlb_rms_last_300s_m"] < math.inf
        assert e["rms_error_last_300s_m"] < 3.0 * e["pcrlb_rms_last_300s_m"]
        assert 0.5 < e["nees_mean"] < 4.0
    tracks = res.tables()["tracks"].to_pydict()
    assert np.isfinite(np.array(tracks["pcrlb_m"], float)).any()


@pytest.mark.slow
def test_serve_reproduces_a_tdoa_run(tmp_path: Path) -> None:
    """Issue 31: hmpc serve takes arrival times. The simulation's own messages (each
    detection with its ``arrival_time_s``) replayed through ``hmpc serve`` give its commands
    bit for bit: every emission's reports share ``t`` and are fused together as in the run."""
    scn = hmpc.load_scenario("tdoa").with_overrides(duration_s=200.0)
    res = hmpc.simulate(scn, messages=True)
    assert res.messages is not None
    dets = [m for m in res.messages if m["type"] == "detection"]
    assert dets and all("arrival_time_s" in m and "range_m" not in m for m in dets)
    times = [m["t"] for m in dets]
    assert len(times) > len(set(times))  # emissions received by several UAVs at once
    assert_serve_reproduces(scn, res.messages, tmp_path)


def test_online_tdoa_report_needs_its_arrival_time() -> None:
    ctrl = hmpc.OnlineController(hmpc.load_scenario("tdoa"))
    ctrl.observe_uav(0.0, 1, 0.0, 0.0, 0.0, 30.0)
    with pytest.raises(ValueError, match="arrival_time_s is required"):
        ctrl.observe_detection(1.0, 1, 0.5)
    with pytest.raises(ValueError, match="within 1 s of t"):
        ctrl.observe_detection(1.0, 1, 0.5, arrival_time_s=5.0)
    with pytest.raises(ValueError, match="arrival_time_s"):
        ctrl.observe_detection(1.0, 1, 0.5, arrival_time_s=float("nan"))
    assert ctrl.observe_detection(1.0, 1, 0.5, arrival_time_s=1.0 + 1e-4) >= 0


def _fixed_wing_tdoa(duration_s: float) -> Any:
    """The tdoa built-in flown by thesis-5.5's fixed-wing team and controller, no zones."""
    from hmpc.config.scenario import parse_scenario

    d = hmpc.load_scenario("tdoa").model_dump(mode="json")
    fw = hmpc.load_scenario("thesis-5.5").model_dump(mode="json")
    d.update(dynamics=fw["dynamics"], controller=fw["controller"], duration_s=duration_s,
             no_fly_zones=[])
    return parse_scenario(d)


@pytest.mark.slow
def test_fixed_wing_controller_has_the_tdoa_term() -> None:
    """Issue 31: Algorithm 5.2's shared loop (the default) adds the joint emission's TDOA
    information, with the UAVs before it at their chosen options, bit for bit as the
    reference loop of one evaluate_options per UAV; without the term the costs differ."""
    from hmpc.control import fixed_wing
    from hmpc.sim.assembly import assemble
    from hmpc.sim.simulation import _Run
    from hmpc.sim.truth import build_truth

    scn = _fixed_wing_tdoa(240.0)
    run = _Run(scn, assemble(scn), build_truth(scn))
    ctrl = run.mission.controller
    assert isinstance(ctrl, fixed_wing.FixedWingController) and ctrl.extrapolate
    ticks: list[Any] = []
    decide = run.mission.tick

    def tick(t: float, state: Any) -> Any:
        command, context = decide(t, state)
        ticks.append((state, context))
        return command, context

    run.mission.tick = tick  # type: ignore[method-assign]
    run.run()
    bearings_only = type("BearingsOnly", (), {
        "detection_range": ctrl.sensor.detection_range,
        "information": ctrl.sensor.information, "covariance": ctrl.sensor.covariance})()
    with_term = 0
    for state, ctx in ticks:
        args = (state, ctrl.dynamics, ctx.targets, ctx.assignment, ctx.legs, ctrl.zones)
        rest = (ctrl.params, ctrl.lookahead, True)
        shared = fixed_wing.decide_fixed_wing(*args, ctrl.sensor, *rest, shared=True)
        ref = fixed_wing.decide_fixed_wing(*args, ctrl.sensor, *rest, shared=False)
        assert np.array_equal(shared.cost, ref.cost) and np.array_equal(shared.choice,
                                                                        ref.choice)
        plain = fixed_wing.decide_fixed_wing(*args, bearings_only, *rest,  # type: ignore[arg-type]
                                             shared=True)
        fin = np.isfinite(shared.cost)
        if not np.array_equal(plain.cost[fin], shared.cost[fin]):
            with_term += 1
    assert with_term > len(ticks) // 4  # the term matters once tracks have receivers
