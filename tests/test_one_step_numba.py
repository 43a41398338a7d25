"""``numerics.kernels = "numba"`` for the idealized one-step decision
(:mod:`hmpc.kernels.numba.one_step`) against the numpy reference (:func:`decide`, fused).

Tolerance.  The kernel evaluates the reference's formulas in its order; its inputs differ
from the reference's only by the C library's ``sin``, ``cos`` and ``hypot`` (the last bit)
and the closed-form 2x2 prior inverse (a few ulp against LAPACK's).  Every cost term is a
sum of positive terms, except lambda_min(Y) = (a + c - sqrt((a - c)^2 + 4 b^2)) / 2, whose
cancellation multiplies a relative input error e by at most cond(Y) = lambda_max /
lambda_min.  Here Y is a prior information plus ES fixes whose R^-1 anisotropy is
(range_sigma_frac / bearing_sigma)^2 < 1e3 (the fields below), so with e of about 10 ulp
the costs agree within 1e4 * 10 * 2.2e-16 ~ 2e-11 relative: asserted 1e-10 (measured:
1e-15).  Choices are then asserted equal wherever the reference's best option beats the
second by more than that.  Admissibility: the compiled zone test adds 1e-6 m to every
clearance, so it never admits what the reference rejects (asserted everywhere) and rejects
more only within 1e-6 m of an inflated zone (a constructed case; random states: none).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import hmpc
from hmpc.control.fused import _fused_costs
from hmpc.control.one_step import ControllerParams, TargetPrediction, decide
from hmpc.core.geometry import make_zones, segments_intersect
from hmpc.kernels.numba import one_step as kn  # noqa: E402
from hmpc.sensors.es.model import SensorModel
from hmpc.world.dynamics import IdealizedDynamics, UavState
from reference.backend import load_reference

SRC = str(Path(__file__).resolve().parents[1] / "src")
REL = 1e-10
TOL = kn.KERNEL_TOLERANCE_M
SENSOR = SensorModel(detection_range=20000.0, bearing_sigma=np.deg2rad(1.0),
                     range_sigma_frac=0.1)


def _zones():  # type: ignore[no-untyped-def]
    circles = [(0.0, 0.0, 3000.0), (4000.0, 500.0, 2500.0)]
    polys = [[(9000.0, -3000.0), (13000.0, -2500.0), (12000.0, 1500.0), (9500.0, 800.0)],
             [(-9000.0, 6000.0), (-4000.0, 6000.0), (-4000.0, 10000.0), (-5000.0, 10000.0),
              (-5000.0, 7000.0), (-8000.0, 7000.0), (-8000.0, 10000.0), (-9000.0, 10000.0)]]
    return make_zones([("A", circles, []), ("B", [(2000.0, 9000.0, 1500.0)], polys)])


def _case(rng: np.random.Generator, n_u: int = 5, n_j: int = 3, *, guided: bool = True,
          margin: float = 200.0, range_cost_k: float = 0.0, terminal: float = 0.0
          ) -> tuple:  # type: ignore[type-arg]
    """Random UAVs (some unassigned, some without a leg), targets and covariances."""
    pos = rng.uniform(-15000.0, 15000.0, (n_u, 2))
    heading = rng.uniform(-np.pi, np.pi, n_u)
    cruise = rng.uniform(40.0, 80.0, n_u)
    dyn = IdealizedDynamics(cruise_speed=cruise, heading_increment=np.deg2rad(5.0),
                            allow_stop=True)
    state = UavState(pos=pos, heading=heading, speed=cruise.copy(), accel=np.zeros(n_u))
    m = pos[rng.integers(0, n_u, n_j)] + rng.normal(0.0, 8000.0, (n_j, 2))
    a = rng.normal(0.0, 300.0, (n_j, 2, 2))
    cov = a @ a.transpose(0, 2, 1) + 100.0 * np.eye(2)
    assignment = rng.integers(-1, n_j, n_u)
    legs = np.where(rng.random((n_u, 1, 1)) < 0.2, np.nan,
                    pos[:, None, :] + rng.normal(0.0, 5000.0, (n_u, 2, 2)))
    params = ControllerParams(horizon=2.5, k_lambda=1e-2, k_d=1e-4, k_v=1e-2,
                              min_range=2000.0, nfz_margin=margin, guided=guided,
                              range_cost_k=range_cost_k, terminal_range=terminal,
                              nfz_check_time=10.0)
    return (state, dyn.options(state), TargetPrediction(m, cov), assignment, legs, cruise,
            _zones(), SENSOR), params


@pytest.mark.parametrize("variant", [
    {}, {"guided": False}, {"range_cost_k": 5.0}, {"terminal": 6000.0}, {"margin": 0.0},
    {"n_j": 0}, {"n_j": 12},
])
def test_kernel_matches_reference(variant: dict) -> None:  # type: ignore[type-arg]
    rng = np.random.default_rng(13)
    for _ in range(20):
        args, params = _case(rng, **variant)
        ref = decide(*args, params)
        cost_ref, zone_ref, _ = _fused_costs(*args, params)
        new = decide(*args, replace(params, kernels="numba"))
        fin = np.isfinite(ref.cost)
        assert np.array_equal(fin, np.isfinite(new.cost))
        assert np.all(np.abs(new.cost[fin] - ref.cost[fin]) <= REL * np.abs(ref.cost[fin]))
        # Same choices except on ties to the tolerance.
        srt = np.sort(np.where(fin, ref.cost, np.inf), axis=1)
        with np.errstate(invalid="ignore"):  # inf - inf where a UAV has one option left
            gap = srt[:, 1] - srt[:, 0]
        clear = ~np.isfinite(srt[:, 1]) | (gap > 2 * REL * np.abs(srt[:, 1]))
        assert np.array_equal(new.choice[clear], ref.choice[clear])
        assert np.array_equal(new.heading[clear], ref.heading[clear])
        assert np.array_equal(new.speed[clear], ref.speed[clear])
        _, zone_new, *_ = kn.decide_numba(  # type: ignore[misc]
            args[0].pos, args[0].heading, args[1].heading, args[1].speed, args[2].pos,
            args[2].pos_cov, args[3], args[4], args[5], args[6], SENSOR.detection_range,
            SENSOR.bearing_sigma, SENSOR.range_sigma_frac, params.horizon, 10.0,
            params.nfz_margin, params.k_lambda, params.k_d, params.k_v, params.min_range,
            params.range_cost_k, params.terminal_range, params.guided, 1.0)
        assert not np.any(zone_new & ~zone_ref)  # never admits what the reference rejects
        assert np.array_equal(zone_new, zone_ref)  # random states: none within 1e-6 m


@pytest.mark.parametrize("margin", [0.0, 300.0])
def test_near_zones_never_admits_more(margin: float) -> None:
    """UAVs started within 400 m of the inflated zones (many options blocked)."""
    rng = np.random.default_rng(7)
    zones = _zones()
    blocked = 0
    for _ in range(40):
        args, params = _case(rng, n_u=6, margin=margin)
        state = args[0]
        # Pull each UAV towards circle A or a polygon vertex, just outside the inflation.
        anchor = np.array([[0.0, 0.0], [9000.0, -3000.0], [-4000.0, 6000.0]])[
            rng.integers(0, 3, len(state.pos))]
        ang = rng.uniform(-np.pi, np.pi, len(state.pos))
        dist = np.where((anchor == 0.0).all(axis=1), 3000.0, 0.0) + margin + \
            rng.uniform(1.0, 400.0, len(state.pos))
        pos = anchor + dist[:, None] * np.c_[np.cos(ang), np.sin(ang)]
        state = replace(state, pos=pos)
        opts = IdealizedDynamics(cruise_speed=args[5], heading_increment=np.deg2rad(5.0),
                                 allow_stop=True).options(state)
        args = (state, opts) + args[2:]
        ref_ok = ~segments_intersect(zones, pos[:, None, :],
                                     pos[:, None, :] + opts.vel * 10.0, margin)
        out = kn.decide_numba(pos, state.heading, opts.heading, opts.speed, args[2].pos,
                              args[2].pos_cov, args[3], args[4], args[5], zones,
                              SENSOR.detection_range, SENSOR.bearing_sigma,
                              SENSOR.range_sigma_frac, 2.5, 10.0, margin, 1e-2, 1e-4, 1e-2,
                              2000.0, 0.0, 0.0, True, 1.0)
        assert out is not None
        zone_new = out[1]
        assert not np.any(zone_new & ~ref_ok)
        assert np.array_equal(zone_new, ref_ok)
        blocked += int((~ref_ok).sum())
        new = decide(*args, replace(params, kernels="numba"))
        ok = new.choice >= 0
        assert np.all(ref_ok[np.flatnonzero(ok), new.choice[ok]])
    assert blocked > 100  # the states do test the zone exclusion


def test_tolerance_direction() -> None:
    """A segment passing 0.5e-6 m outside an inflated circle: the reference admits it,
    the kernel rejects it; 2e-6 m outside: both admit it.
    """
    zones = make_zones([("A", [(0.0, 0.0, 1000.0)], [])])
    for gap, expect in ((0.5e-6, False), (2e-6, True)):
        y = -(1000.0 + 100.0 + gap)
        pos = np.array([[-500.0, y]])
        h, sp = np.array([[0.0]]), np.array([[100.0]])
        ref = ~segments_intersect(zones, pos[:, None, :], pos[:, None, :] + [[[1000.0, 0.0]]],
                                  100.0)
        assert ref[0, 0]
        out = kn.decide_numba(pos, np.zeros(1), h, sp, np.zeros((0, 2)),
                              np.zeros((0, 2, 2)), np.array([-1]), np.full((1, 2, 2), np.nan),
                              np.array([100.0]), zones, 2e4, 0.01, 0.1, 2.5, 10.0, 100.0,
                              1.0, 1.0, 1.0, 1.0, 0.0, 0.0, True, 1.0)
        assert out is not None
        assert bool(out[1][0, 0]) is expect


def test_singular_prior_left_to_reference() -> None:
    rng = np.random.default_rng(3)
    args, params = _case(rng)
    cov = args[2].pos_cov.copy()
    cov[0] = 0.0
    args = args[:2] + (TargetPrediction(args[2].pos, cov),) + args[3:]
    with pytest.raises(np.linalg.LinAlgError):
        decide(*args, replace(params, kernels="numba"))



def test_assembly_wires_kernels() -> None:
    scn = load_reference("thesis-4.6.1")
    assert hmpc.assemble(scn).controller.params.kernels == "numpy"  # type: ignore[attr-defined]
    fast = scn.with_overrides(**{"numerics.kernels": "numba"})
    assert hmpc.assemble(fast).controller.params.kernels == "numba"  # type: ignore[attr-defined]


@pytest.mark.slow
def test_closed_loop_thesis_4_6_1() -> None:
    base = load_reference("thesis-4.6.1").with_overrides(duration_s=300.0)
    a = hmpc.simulate(base).summary()
    b = hmpc.simulate(base.with_overrides(**{"numerics.kernels": "numba"})).summary()
    assert b["nfz_intrusions"] == 0
    for ea, eb in zip(a["emitters"], b["emitters"], strict=True):
        assert ea["first_detection_s"] == pytest.approx(eb["first_detection_s"], abs=1e-6)
        assert ea["time_to_localize_s"] == pytest.approx(eb["time_to_localize_s"], abs=1e-6)
        assert ea["final_error_m"] == pytest.approx(eb["final_error_m"], rel=1e-6)
    for ua, ub in zip(a["uavs"], b["uavs"], strict=True):  # the same choices: the same flight
        assert ua["path_length_m"] == pytest.approx(ub["path_length_m"], rel=1e-9)
        assert ua["min_emitter_range_m"] == pytest.approx(ub["min_emitter_range_m"], rel=1e-9)


def test_reach_prefilter_keeps_the_segment_tests_booleans() -> None:
    """UAVs placed around the prefilter's threshold (reach + margin + 1 m from a circle or
    a polygon's box, +- 20 m): the kernel's admissibility equals the segment test
    (``_chord_hits``) of every option, run without the prefilter."""
    from hmpc.kernels.numba.lookahead import _chord_hits, _zone_data

    rng = np.random.default_rng(17)
    zones = _zones()
    circles, edges, start, box = _zone_data(zones)
    margin, t_check, n_clear = 200.0, 10.0, 0
    for _ in range(40):
        args, params = _case(rng, n_u=8, margin=margin)
        state = args[0]
        opts = IdealizedDynamics(cruise_speed=args[5], heading_increment=np.deg2rad(5.0),
                                 allow_stop=True).options(state)
        reach = np.max(np.abs(opts.speed), axis=1) * t_check + margin + TOL + 1.0
        ang = rng.uniform(-np.pi, np.pi, 8)
        off = reach + rng.uniform(-20.0, 20.0, 8)
        pos = np.where((np.arange(8) % 2 == 0)[:, None],  # circle A, or box B's west side
                       (3000.0 + off)[:, None] * np.c_[np.cos(ang), np.sin(ang)],
                       np.c_[box[0, 0] - off, rng.uniform(box[0, 1], box[0, 3], 8)])
        out = kn.decide_numba(pos, state.heading, opts.heading, opts.speed, args[2].pos,
                              args[2].pos_cov, args[3], args[4], args[5], zones,
                              SENSOR.detection_range, SENSOR.bearing_sigma,
                              SENSOR.range_sigma_frac, 2.5, t_check, margin, 1e-2, 1e-4,
                              1e-2, 2000.0, 0.0, 0.0, True, 1.0)
        assert out is not None
        vel = opts.vel
        hits = np.array([[_chord_hits(pos[i, 0], pos[i, 1],
                                      pos[i, 0] + np.cos(opts.heading[i, p]) * opts.speed[i, p]
                                      * t_check,
                                      pos[i, 1] + np.sin(opts.heading[i, p]) * opts.speed[i, p]
                                      * t_check, circles, edges, start, box, margin + TOL)
                          for p in range(vel.shape[1])] for i in range(8)])
        assert np.array_equal(out[1], ~hits)
        n_clear += int(np.all(~hits, axis=1).sum())
    assert 0 < n_clear < 40 * 8  # both: some UAVs fully clear, some with options blocked


@pytest.mark.parametrize("variant", [
    {}, {"guided": False}, {"range_cost_k": 5.0}, {"terminal": 6000.0}, {"margin": 0.0},
    {"n_j": 0}, {"n_j": 12},
])
@pytest.mark.parametrize("allow_stop", [True, False])
def test_controller_options_built_in_the_kernel_are_decide_bit_for_bit(
        variant: dict, allow_stop: bool) -> None:  # type: ignore[type-arg]
    """OneStepController with kernels = "numba" builds the idealized options inside the
    compiled decision (decide_idealized_numba): the same commands, bit for bit, as decide()
    on IdealizedDynamics.options with the compiled kernel."""
    from hmpc.control.one_step import OneStepController
    from hmpc.core.components import Context

    rng = np.random.default_rng(17)
    for _ in range(15):
        args, params = _case(rng, **variant)
        state, _, targets, assignment, legs, cruise, zones, sensor = args
        dyn = IdealizedDynamics(cruise_speed=cruise, heading_increment=np.deg2rad(5.0),
                                allow_stop=allow_stop)
        fast = replace(params, kernels="numba")
        ref = decide(state, dyn.options(state), targets, assignment, legs, cruise, zones,
                     sensor, fast)
        ctrl = OneStepController(fast, dyn, sensor, zones, 10.0)
        ctx = Context(t=0.0, track_ids=tuple(range(len(targets.pos))), targets=targets,
                      assignment=assignment, legs=legs)
        got = ctrl._decide_idealized(state, ctx)
        assert got is not None
        for cmd in (got, ctrl.decide(state, ctx)):
            assert np.array_equal(cmd.heading, ref.heading)
            assert np.array_equal(cmd.speed, ref.speed)
            assert np.array_equal(cmd.choice, ref.choice) and cmd.choice.dtype == np.int64
    # a singular prior: left to decide(), which raises as the reference does
    cov = targets.pos_cov.copy()
    if len(cov):
        cov[0] = 0.0
        ctx = Context(t=0.0, track_ids=tuple(range(len(cov))),
                      targets=TargetPrediction(targets.pos, cov), assignment=assignment,
                      legs=legs)
        assert ctrl._decide_idealized(state, ctx) is None
        with pytest.raises(np.linalg.LinAlgError):
            ctrl.decide(state, ctx)
