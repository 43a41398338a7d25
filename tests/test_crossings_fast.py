"""The fast crossing path against its reference: in-place kernels (bit for bit) and the
``numerics.crossings = "incremental"`` option (to derived tolerances), on real cases."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from hmpc.core.angles import TWO_PI, wrap_angle
from hmpc.core.schema import ScenarioError
from hmpc.sim.assembly import assemble
from hmpc.sim.simulation import simulate
from hmpc.sim.truth import build_truth
from hmpc.world.crossings import _geometry, _march
from hmpc.world.emitters import EmitterTrajectories, next_crossings
from reference.backend import load_reference

StateFn = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def _reference_state(tr: EmitterTrajectories, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """EmitterTrajectories.state as first written (one gather, out-of-place arithmetic)."""
    tt = np.asarray(t, dtype=float)
    t0, inv_dt, n_k = tr._grid
    j = np.minimum(np.maximum(np.floor((tt - t0) * inv_dt), -1.0), n_k).astype(np.intp)
    j += tr._row0.reshape((-1,) + (1,) * (tt.ndim - 1))
    row = tr._columns.T[j]
    tau = (tt - row[..., 0])[..., None]
    out = row[..., 1:5] + tau * row[..., 3:7]
    out[..., :2] += (0.5 * tau * tau) * row[..., 5:7]
    return out[..., :2], out[..., 2:]


def _reference_bearing_rate(t: np.ndarray, em: StateFn, uav: StateFn):
    pe, ve = em(t)
    pu, vu = uav(t)
    r = pu - pe
    v = vu - ve
    rx, ry = r[..., 0], r[..., 1]
    rate = (rx * v[..., 1] - ry * v[..., 0]) / np.maximum(rx * rx + ry * ry, 1e-300)
    return np.arctan2(ry, rx), rate


def _reference_next_crossings(t_now, phase0, omega, em, uav, n_uavs, tol=1e-9):
    """next_crossings as first written (out-of-place Newton), scalar or (E, U) t_now."""
    ph, om = np.asarray(phase0, float), np.asarray(omega, float)
    tn = np.asarray(t_now, dtype=float)
    if tn.ndim == 0:
        tn = np.full((ph.shape[0], n_uavs), float(tn))
    w = np.abs(om)[:, None]
    s = np.sign(om)[:, None]
    beta0, rate0, r0, speed0 = _geometry(tn, em, uav)
    g0 = s * (ph[:, None] + om[:, None] * tn - beta0)
    d0 = TWO_PI * (np.floor((g0 + 100.0 * w * tol + 1e-12) / TWO_PI) + 1.0) - g0
    far = r0 >= 30.0 * speed0 / w
    t = tn + d0 / np.maximum(w - s * rate0, 0.5 * w)
    ok = np.zeros(tn.shape, dtype=bool)
    for _ in range(8):
        beta, rate = _reference_bearing_rate(t, em, uav)
        resid = w * (t - tn) - s * wrap_angle(beta - beta0) - d0
        step = resid / np.maximum(w - s * rate, 0.5 * w)
        t = t - step
        ok = np.abs(step) < tol
        if (ok | ~far).all():
            break
    ok &= far & (t > tn)
    if ok.all():
        return t
    return np.where(ok, t, _march(tn, d0, beta0, w, s, ~ok, em, uav, tol, 20.0))


def _case(name: str, t: float):
    scn = load_reference(name)
    parts = assemble(scn)
    truth = build_truth(scn)
    state = parts.initial_state
    if state.accel is not None:  # turning UAVs, so that the arcs are exercised
        state = type(state)(state.pos, state.heading, state.speed,
                            np.linspace(-5.0, 5.0, len(state.pos)))
    return truth, parts.dynamics.motion(state, t), len(state.pos)


def test_state_is_bit_identical_to_the_reference() -> None:
    truth, _, n_u = _case("thesis-5.5", 0.0)
    tr = truth.trajectories
    rng = np.random.default_rng(0)
    n_e = tr.n_emitters
    for shape in [(n_e,), (n_e, n_u), (n_e, n_u, 5)]:
        t = rng.uniform(-20.0, tr.times[-1] + 20.0, shape)
        t.flat[0] = tr.times[3]  # exactly on a grid time
        for a, b in zip(tr.state(t), _reference_state(tr, t), strict=True):
            assert a.shape == b.shape
            assert a.tobytes() == b.tobytes()


@pytest.mark.parametrize("name", ["thesis-5.5", "thesis-4.6.1"])
def test_next_crossings_are_bit_identical_to_the_reference(name: str) -> None:
    truth, motion, n_u = _case(name, 7.0)
    args = (truth.phase0, truth.omega, truth.trajectories.state, motion)
    t = 7.0
    for _ in range(3):
        fast = next_crossings(t, *args, n_uavs=n_u)
        ref = _reference_next_crossings(t, *args, n_uavs=n_u)
        assert fast.tobytes() == ref.tobytes()
        t = fast  # per-pair starts: the following crossings
    ref = _reference_next_crossings(t, *args, n_uavs=n_u)
    assert next_crossings(t, *args).tobytes() == ref.tobytes()


def test_positions_at_is_cached_and_read_only() -> None:
    truth, _, _ = _case("thesis-4.6.1", 0.0)
    a = truth.positions_at(12.5)
    assert truth.positions_at(12.5) is a
    assert a.tobytes() == truth.trajectories.positions_at(12.5).tobytes()
    assert not a.flags.writeable
    assert truth.positions_at(13.0).tobytes() == truth.trajectories.positions_at(13.0).tobytes()


def test_follow_up_crossings_match_a_fresh_solve() -> None:
    """What "incremental" relies on: the crossing after a pair's pending one, searched from
    that crossing, is the crossing a full re-solve from that time finds (same motion)."""
    truth, motion, n_u = _case("thesis-5.5", 3.0)
    tc, _ = truth.crossings(3.0, motion, 1e9)
    follow, _ = truth.crossings(tc, motion, 1e9)
    for e in range(tc.shape[0]):
        for u in range(n_u):
            fresh, _ = truth.crossings(float(tc[e, u]), motion, 1e9)
            # the solver's tolerance is 1e-9 s; rounding of the different start ~1e-12 s
            assert abs(fresh[e, u] - follow[e, u]) < 1e-9


@pytest.mark.parametrize("name", [pytest.param("thesis-5.5", marks=pytest.mark.slow),
                                  "thesis-4.6.1"])
def test_incremental_crossings_reproduce_the_run(name: str) -> None:
    scn = load_reference(name).with_overrides(duration_s=40.0)
    ref = simulate(scn).recording
    inc = simulate(scn.with_overrides(**{"numerics.crossings": "incremental"})).recording
    d_ref, d_inc = ref.detections, inc.detections
    np.testing.assert_array_equal(d_ref["uav"], d_inc["uav"])
    np.testing.assert_array_equal(d_ref["emitter"], d_inc["emitter"])
    # measured: ~1e-11 s and ~1e-11 m after 100 s; bounds leave room for the closed loop
    np.testing.assert_allclose(d_inc["t"], d_ref["t"], rtol=0, atol=1e-7)
    np.testing.assert_allclose(inc.uavs["x"], ref.uavs["x"], rtol=0, atol=1e-5)
    np.testing.assert_allclose(inc.uavs["y"], ref.uavs["y"], rtol=0, atol=1e-5)


def test_crossings_option_is_validated() -> None:
    scn = load_reference("thesis-5.5")
    assert scn.numerics.parts.crossings == "all"
    with pytest.raises(ScenarioError, match="crossings"):
        scn.with_overrides(**{"numerics.crossings": "some"})
