"""The idealized controller's and tracker's fast paths against their references (issue 13).

Bit identity throughout: the fused decision (:func:`hmpc.control.fused._fused_costs`)
against ``idealized_options`` + ``evaluate_options``, the short-axis sums, the closed-form
process noise, the tracker's remembered predictions, the option table and velocities.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hmpc.config.load import load_scenario
from hmpc.control.fused import _sum_last_axis
from hmpc.control.one_step import TargetPrediction, decide
from hmpc.core.components import Command, Context
from hmpc.core.geometry import make_zones
from hmpc.core.linalg import matmul, sandwich
from hmpc.sensors.es.model import information_matrix
from hmpc.sim.assembly import assemble
from hmpc.sim.simulation import simulate
from hmpc.tracking.kalman import predict, process_noise
from hmpc.tracking.store import TrackTable
from hmpc.world.dynamics import UavState, velocity
from reference.backend import load_reference


def _same(a: object, b: object) -> bool:
    return bool(np.asarray(a).tobytes() == np.asarray(b).tobytes())


def _check(ctrl: object, state: UavState, ctx: Context) -> np.ndarray:
    """Assert the fused decision is the reference's; return its cost table."""
    c = ctrl  # an OneStepController
    args = (state, c.dynamics.options(state), ctx.targets, ctx.assignment,  # type: ignore[attr-defined]
            ctx.legs, c.dynamics.cruise_speed, c.zones, c.sensor, c.params)  # type: ignore[attr-defined]
    fast = decide(*args, fused=True)
    ref = decide(*args, fused=False)
    assert _same(fast.cost, ref.cost)
    assert _same(fast.heading, ref.heading) and _same(fast.speed, ref.speed)
    assert np.array_equal(fast.choice, ref.choice)
    return np.asarray(fast.cost)


class _Check:
    """A controller that checks every tick of a run against the reference."""

    def __init__(self, inner: object) -> None:
        self.inner = inner
        self.n = 0

    def __getattr__(self, name: str) -> object:
        return getattr(self.inner, name)

    def __deepcopy__(self, memo: dict[int, object]) -> _Check:
        return self

    def decide(self, state: UavState, context: Context) -> Command:
        _check(self.inner, state, context)
        self.n += 1
        return self.inner.decide(state, context)  # type: ignore[attr-defined,no-any-return]


@pytest.mark.parametrize("overrides", [
    {},
    pytest.param({"controller.name": "myopic"}, marks=pytest.mark.slow),
    pytest.param({"controller.terminal_range_m": 5000.0, "controller.min_range_mode": "cost"},
                 marks=pytest.mark.slow),
])
def test_fused_decision_is_the_reference_on_a_run(overrides: dict[str, object]) -> None:
    scn = load_reference("thesis-4.6.1").with_overrides(duration_s=120.0, **overrides)
    parts = assemble(scn)
    chk = _Check(parts.controller)
    simulate(scn, parts=replace(parts, controller=chk))  # type: ignore[arg-type]
    assert chk.n > 40


def test_fused_decision_is_the_reference_near_zones_and_odd_cases() -> None:
    """UAVs on and near circles and a polygon, stopped UAVs, NaN and zero-length legs,
    1 to 9 targets (the short-sum path and numpy's own), some out of range."""
    scn = load_reference("thesis-4.6.1")
    base = assemble(scn).controller
    zones = make_zones([("c", [(0.0, 0.0, 1000.0), (3000.0, 0.0, 500.0)], []),
                        ("p", [], [[(-2000.0, 2000.0), (2000.0, 2000.0), (0.0, 3000.0)]])])
    rng = np.random.default_rng(3)
    excluded = 0
    for trial in range(24):
        n_u = int(rng.integers(1, 7))
        n_j = int(rng.integers(0, 10))
        pos = rng.uniform(-2500, 4000, (n_u, 2))
        pos[0] = (1000.0 + rng.uniform(0, 90), 0.0)  # at the circle's edge
        heading = rng.uniform(-np.pi, np.pi, n_u)
        speed = np.where(rng.random(n_u) < 0.2, 0.0, 30.0)
        state = UavState(pos=pos, heading=heading, speed=speed)
        tpos = rng.uniform(-60000, 60000, (n_j, 2))
        a = rng.uniform(100, 3000, (n_j, 2, 2))
        cov = a @ np.swapaxes(a, -1, -2) + np.eye(2) * 1e4
        assignment = rng.integers(-1, max(n_j, 1), n_u) if n_j else np.full(n_u, -1)
        legs = np.stack([pos, rng.uniform(-5000, 5000, (n_u, 2))], axis=1)
        legs[rng.random(n_u) < 0.3] = np.nan
        legs[rng.random(n_u) < 0.2, 1] = legs[0, 0]
        targets = TargetPrediction(pos=tpos.reshape(-1, 2), pos_cov=cov.reshape(-1, 2, 2))
        ctx = Context(t=0.0, track_ids=tuple(range(n_j)), targets=targets,
                      assignment=assignment.astype(np.int64), legs=legs)
        params = replace(base.params, guided=bool(trial % 3),
                         range_cost_k=100000.0 if trial % 4 == 0 else 0.0,
                         terminal_range=3000.0 if trial % 5 == 0 else 0.0)
        ctrl = replace(base, zones=zones, params=params,
                       dynamics=replace(base.dynamics, cruise_speed=np.full(n_u, 30.0)))
        excluded += int(np.sum(np.isinf(_check(ctrl, state, ctx)[0])))
    assert excluded > 0  # zones and the minimum range do exclude options


def test_short_sums_are_numpy_sums() -> None:
    rng = np.random.default_rng(1)
    for j in range(1, 11):
        x = rng.standard_normal((4, 73, j)) * 10.0 ** rng.integers(-6, 6, (4, 73, j))
        assert _same(_sum_last_axis(x), np.sum(x, axis=-1))


def test_information_matrix_is_the_closed_form_verbatim() -> None:
    d = np.random.default_rng(2).normal(size=(500, 2)) * 1e4
    r = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1.0)
    c, s = d[:, 0] / r, d[:, 1] / r
    inv_r, inv_t = 1.0 / (0.2 * r) ** 2, 1.0 / (r * 0.087) ** 2
    info = information_matrix(d, 0.087, 0.2)
    assert _same(info[:, 0, 0], inv_r * c * c + inv_t * s * s)
    assert _same(info[:, 1, 1], inv_r * s * s + inv_t * c * c)
    assert _same(info[:, 0, 1], (inv_r - inv_t) * c * s) and _same(info[:, 1, 0], info[:, 0, 1])


def test_predict_is_the_matrix_form() -> None:
    rng = np.random.default_rng(4)
    for dt in [0.0, 1e-9, 0.3, 1.0, 2.5, 7.77, 123.4]:
        x = rng.normal(size=4) * 1e3
        a = rng.normal(size=(4, 4))
        p = a @ a.T
        f = np.eye(4)
        f[0, 1] = f[2, 3] = dt
        # bit for bit the kernel-independent matrix form (hmpc.core.linalg) ...
        pp = sandwich(f, p) + process_noise(dt, 1.3)
        xp, pq = predict(x, p, dt, 1.3)
        assert _same(xp, matmul(f, x)) and _same(pq, 0.5 * (pp + pp.T))
        # ... and numpy's BLAS product to rounding: each entry of F P F^T sums at most 4
        # products of 4, so |error| <= 2 * 4 * eps * (|F| |P| |F|^T) plus Q's and the mean's
        pb = f @ p @ f.T + process_noise(dt, 1.3)
        tol = 8 * np.finfo(float).eps * (np.abs(f) @ np.abs(p) @ np.abs(f).T + np.abs(pb))
        assert np.all(np.abs(pq - 0.5 * (pb + pb.T)) <= tol)
        assert np.all(np.abs(xp - f @ x) <= 4 * np.finfo(float).eps * (np.abs(f) @ np.abs(x)))


def test_remembered_prediction_is_a_fresh_one() -> None:
    table = TrackTable(sigma_a=1.0)
    table.initiate(7, 0.0, [100.0, 200.0], np.diag([400.0, 900.0]), 10.0)
    fresh = TrackTable(sigma_a=1.0)
    fresh.initiate(7, 0.0, [100.0, 200.0], np.diag([400.0, 900.0]), 10.0)
    for k, t in enumerate([1.0, 2.5, 2.5, 6.0]):
        x, p = table.predicted(7, t)
        x[:] = 0.0  # a caller's copy: must not reach the remembered prediction
        table.predicted_position(7, t)
        z, r = np.array([110.0 + k, 190.0]), np.diag([300.0, 500.0])
        assert _same(table.update(7, t, z, r)[1], fresh.update(7, t, z, r)[1])
        assert _same(table[7].x, fresh[7].x) and _same(table[7].P, fresh[7].P)


def test_options_and_velocity_are_the_reference() -> None:
    dyn = assemble(load_scenario("thesis-4.6.1")).controller.dynamics  # type: ignore[attr-defined]
    state = UavState(pos=np.zeros((4, 2)), heading=np.array([0.1, -0.0, 3.0, -2.0]),
                     speed=np.full(4, 30.0))
    opts = dyn.options(state)
    dh = dyn.heading_changes
    ref_h = np.concatenate([state.heading[:, None] + dh[None, :], state.heading[:, None]], 1)
    ref_s = np.concatenate([np.broadcast_to(dyn.cruise_speed[:, None], (4, len(dh))),
                            np.zeros((4, 1))], 1)
    assert _same(opts.heading, ref_h) and _same(opts.speed, ref_s)
    v = velocity(opts.heading, opts.speed)
    assert _same(v, np.stack([opts.speed * np.cos(opts.heading),
                              opts.speed * np.sin(opts.heading)], axis=-1))
