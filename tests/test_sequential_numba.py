"""``numerics.kernels = "numba"`` for Algorithm 5.2's cost evaluation
(:mod:`hmpc.kernels.numba.sequential`) against the numpy reference
(:func:`hmpc.control.evaluation.evaluate_sequential` with :func:`hmpc.control.fixed_wing._pick`).

Tolerance.  The kernel makes the reference's operations in the same order, except the prior
information ``P_j^-1`` (closed-form 2x2 inverse; numpy calls LAPACK's LU) and the C
library's ``hypot`` and ``sqrt``: each entry of ``Y = P^-1 + sum R^-1`` then differs by at
most a few ulp (say 8 eps) of ``||Y||``, so ``lambda_min(Y)``, whose closed form cancels,
moves by at most ~8 eps ``||Y||`` absolute, i.e. ``8 eps kappa(Y)`` relative.  Here the
prior covariances have eigenvalues in [1e4, 1e6] m^2 (``lambda_min(P^-1)`` >= 1e-6 m^-2),
and the ES information of a UAV at r >= 1 km with a 2 deg bearing sigma is at most
1/(r sigma_b)^2 < 1/35^2 m^-2 = 8.2e-4 m^-2; with U = 4 UAVs
``kappa(Y) <= (1e-4 + 4 * 8.2e-4) / 1e-6 < 3.4e3``, so C_E differs by < 8 eps 3.4e3 = 6e-12
relative; C_P and C_R are the same operations (~1 ulp).  We assert 1e-10 relative (x16).
Choices can then differ only where two options' costs tie to 1e-10 relative, which random
real inputs do not produce: they must be equal, and so must the excluded (inf) options.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import hmpc
import hmpc.control.fixed_wing as fw
from hmpc.control.evaluation import OptionSet, evaluate_sequential
from hmpc.control.fixed_wing import FixedWingController, _pick, decide_fixed_wing
from hmpc.control.one_step import ControllerParams, TargetPrediction
from hmpc.core.geometry import Zones, distance_to_zones, make_zones
from hmpc.kernels.numba.sequential import evaluate_sequential_numba  # noqa: E402
from hmpc.sensors.es.model import BearingOnlySensor, SensorModel
from hmpc.sim.assembly import assemble
from hmpc.world.dynamics import UavState
from reference.backend import load_reference

REL_TOL = 1e-10
SRC = str(Path(__file__).resolve().parents[1] / "src")
SENSOR = SensorModel(detection_range=30e3, bearing_sigma=np.deg2rad(2.0),
                     range_sigma_frac=0.3)


def _case(rng: np.random.Generator, n_u: int = 4, n_p: int = 11, n_j: int = 3
          ) -> tuple[OptionSet, np.ndarray, TargetPrediction, np.ndarray, np.ndarray,
                     np.ndarray]:
    """Random options, reference states, targets (>= 1 km from every point), assignment
    (some -1), legs (some NaN) and cruise speeds; some options inadmissible."""
    m = rng.uniform(0, 40e3, (n_j, 2))
    ref = rng.uniform(0, 40e3, (n_u, 2))
    q = ref[:, None, :] + rng.uniform(-300, 300, (n_u, n_p, 2))
    keep = np.linalg.norm(q[:, :, None, :] - m[None, None], axis=-1).min(axis=-1) > 1e3
    q = np.where(keep[..., None], q, q + 2.5e3)
    v = rng.uniform(-40, 40, (n_u, n_p, 2))
    ev = rng.uniform(1e4, 1e6, (n_j, 2))
    ang = rng.uniform(0, np.pi, n_j)
    rot = np.stack([np.stack([np.cos(ang), -np.sin(ang)], -1),
                    np.stack([np.sin(ang), np.cos(ang)], -1)], -2)
    cov = rot @ (ev[:, :, None] * np.eye(2)) @ np.swapaxes(rot, -1, -2)
    cov = 0.5 * (cov + np.swapaxes(cov, -1, -2))
    assignment = rng.integers(-1, n_j, n_u)
    legs = rng.uniform(0, 40e3, (n_u, 2, 2))
    legs[assignment < 0] = np.nan
    deviation = np.broadcast_to(rng.uniform(0, 5, n_p), (n_u, n_p))
    admissible = rng.random((n_u, n_p)) > 0.2
    opts = OptionSet(q=q, v=v, deviation=deviation, admissible=admissible)
    return (opts, ref, TargetPrediction(pos=m, pos_cov=cov), assignment, legs,
            rng.uniform(25, 40, n_u))


def _reference(opts: OptionSet, ref: np.ndarray, targets: TargetPrediction, a: np.ndarray,
               legs: np.ndarray, cruise: np.ndarray, params: ControllerParams, zones: Zones,
               ) -> tuple[np.ndarray, np.ndarray]:
    return evaluate_sequential(opts, ref, targets, a, legs, cruise, SENSOR, params,
                               lambda i, c: _pick(c, opts.admissible[i], opts.q[i], zones,
                                                  targets))


def _fallback(opts: OptionSet, zones: Zones) -> np.ndarray:
    out = np.zeros(len(opts.q), dtype=np.int64)
    for i in np.flatnonzero(~opts.admissible.any(axis=1)):
        out[i] = int(np.argmax(distance_to_zones(zones, opts.q[i])))
    return out


def _assert_close(ref_cost: np.ndarray, new_cost: np.ndarray) -> None:
    fin = np.isfinite(ref_cost)
    assert np.array_equal(fin, np.isfinite(new_cost))
    assert np.all(np.abs(new_cost[fin] - ref_cost[fin]) <= REL_TOL * np.abs(ref_cost[fin]))


PARAMS = [
    ControllerParams(horizon=3.0, k_lambda=1e-3, k_d=1e-6, k_v=1e-3, min_range=2e3,
                     nfz_margin=100.0, guided=True, range_cost_k=1.0),
    ControllerParams(horizon=3.0, k_lambda=1e-3, k_d=1e-6, k_v=1e-3, min_range=2e3,
                     nfz_margin=100.0, guided=True, range_cost_k=0.0, terminal_range=8e3),
    ControllerParams(horizon=3.0, k_lambda=1e-3, k_d=1e-6, k_v=1e-3, min_range=2e3,
                     nfz_margin=100.0, guided=False, range_cost_k=1.0),
]


@pytest.mark.parametrize("params", PARAMS, ids=["range-cost", "exclude+terminal", "myopic"])
def test_random_decisions_against_reference(params: ControllerParams) -> None:
    rng = np.random.default_rng(13)
    zones = make_zones([("Z", [(20e3, 20e3, 3e3)], [])])
    differ = 0
    for _ in range(60):
        opts, ref, targets, a, legs, cruise = _case(rng)
        c0, ch0 = _reference(opts, ref, targets, a, legs, cruise, params, zones)
        c1, ch1 = evaluate_sequential_numba(opts, ref, targets, a, legs, cruise, SENSOR,
                                            params, _fallback(opts, zones))
        _assert_close(c0, c1)
        differ += int(np.count_nonzero(ch0 != ch1))
    assert differ == 0


def test_pick_rules_against_reference() -> None:
    """Every option excluded (all inadmissible: the zone fallback; all within the minimum
    range: the farthest admissible option), no targets, and an idle UAV."""
    rng = np.random.default_rng(5)
    params = PARAMS[1]  # exclude mode
    zones = make_zones([("Z", [(20e3, 20e3, 3e3)], [])])
    for trial in range(30):
        opts, ref, targets, a, legs, cruise = _case(rng)
        adm = opts.admissible.copy()
        adm[0] = False  # UAV 0: nothing admissible
        q = opts.q.copy()
        q[1] = targets.pos[0] + rng.uniform(-500, 500, (q.shape[1], 2))  # UAV 1: all too close
        if trial % 3 == 0:
            targets = TargetPrediction(pos=np.zeros((0, 2)), pos_cov=np.zeros((0, 2, 2)))
        opts = replace(opts, q=q, admissible=adm)
        a = a.copy()
        ref = ref.copy()
        legs = legs.copy()
        a[2], ref[2], legs[2] = -1, (1e6, 1e6), np.nan  # UAV 2: no leg, nothing in range
        c0, ch0 = _reference(opts, ref, targets, a, legs, cruise, params, zones)
        c1, ch1 = evaluate_sequential_numba(opts, ref, targets, a, legs, cruise, SENSOR,
                                            params, _fallback(opts, zones))
        _assert_close(c0, c1)
        assert np.array_equal(ch0, ch1)
        assert ch1[0] == int(np.argmax(distance_to_zones(zones, q[0])))
        fin = np.isfinite(c1[2])  # idle: the heading-keeping deviation where admissible
        assert fin.any() and np.array_equal(c1[2][fin], opts.deviation[2][fin])


def _states(rng: np.random.Generator, n: int) -> UavState:
    return UavState(pos=rng.uniform(0, 40e3, (n, 2)), heading=rng.uniform(-np.pi, np.pi, n),
                    speed=np.full(n, 30.0), accel=rng.choice([-5.0, 0.0, 5.0], n))


def test_thesis_5_5_decisions_same_choices(monkeypatch: pytest.MonkeyPatch) -> None:
    """decide_fixed_wing with the thesis-5.5 controller: numpy against compiled costs (the
    look-ahead numpy in both, so only the cost evaluation differs)."""
    scn = load_reference("thesis-5.5")
    ctl = assemble(scn.with_overrides(**{"numerics.kernels": "numba"})).controller
    assert isinstance(ctl, FixedWingController) and ctl.lookahead.kernels == "numba"
    look_np = replace(ctl.lookahead, kernels="numpy")
    orig = fw.admissible_options
    monkeypatch.setattr(fw, "admissible_options",
                        lambda st, dyn, zones, margin, look, shared=True:
                        orig(st, dyn, zones, margin, look_np, shared))
    rng = np.random.default_rng(21)
    n_u = 4
    for _ in range(20):
        state = _states(rng, n_u)
        m = rng.uniform(0, 40e3, (2, 2))
        targets = TargetPrediction(pos=m, pos_cov=np.tile(np.diag([4e4, 1e5]), (2, 1, 1)))
        a = rng.integers(-1, 2, n_u)
        legs = np.where((a >= 0)[:, None, None], rng.uniform(0, 40e3, (n_u, 2, 2)), np.nan)
        args = (state, ctl.dynamics, targets, a, legs, ctl.zones, ctl.sensor, ctl.params)
        ref = decide_fixed_wing(*args, look_np)
        new = decide_fixed_wing(*args, ctl.lookahead)
        _assert_close(ref.cost, new.cost)
        assert np.array_equal(ref.choice, new.choice)


def test_other_sensors_keep_the_numpy_costs() -> None:
    assert fw._compiled_costs(SENSOR)
    assert not fw._compiled_costs(BearingOnlySensor(detection_range=30e3,
                                                    bearing_sigma=0.03))



@pytest.mark.slow
def test_closed_loop_thesis_5_5_compiled_costs(monkeypatch: pytest.MonkeyPatch) -> None:
    """300 s of thesis-5.5 with every kernel compiled, with and without the compiled costs:
    the same choices to rounding, so the same flight."""
    scn = load_reference("thesis-5.5").with_overrides(
        duration_s=300.0, **{"numerics.kernels": "numba"})
    new = hmpc.simulate(scn)
    monkeypatch.setattr(fw, "_compiled_costs", lambda sensor: None)
    ref = hmpc.simulate(scn)
    a, b = ref.summary(), new.summary()
    assert b["nfz_intrusions"] == 0
    assert len(ref.recording.detections["emitter"]) == len(new.recording.detections["emitter"])
    for ua, ub in zip(a["uavs"], b["uavs"], strict=True):
        assert ub["path_length_m"] == pytest.approx(ua["path_length_m"], rel=1e-9)
