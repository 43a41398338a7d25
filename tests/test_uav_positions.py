"""``numerics.uav_positions = "closed-form"`` against the reference (chained advances), and
the exact per-detection savings (one emitter's position, bit for bit)."""

from __future__ import annotations

import numpy as np
import pytest

from hmpc.core.schema import ScenarioError
from hmpc.sim.assembly import assemble
from hmpc.sim.simulation import simulate
from hmpc.sim.truth import build_truth
from hmpc.world.dynamics import FixedWingDynamics, IdealizedDynamics, UavState
from reference.backend import load_reference

CLOSED = {"numerics.uav_positions": "closed-form"}
EPS = float(np.finfo(float).eps)


def test_one_emitter_position_is_the_row_of_all() -> None:
    """EmitterTrajectories.position: the same bits as positions_at's row, inside the grid,
    before it and past its end (the extension segments), on manoeuvring emitters."""
    scn = load_reference("manoeuvring-emitters").with_overrides(duration_s=120.0)
    traj = build_truth(scn).trajectories
    rng = np.random.default_rng(5)
    times = np.concatenate([rng.uniform(-5.0, 140.0, 300), traj.times[:5], [0.0, 130.0]])
    for t in times:
        rows = traj.positions_at(float(t))
        for k in range(traj.n_emitters):
            assert traj.position(k, float(t)) == (rows[k, 0], rows[k, 1])


def _dynamics(kind: str, n: int, rng: np.random.Generator
              ) -> tuple[FixedWingDynamics | IdealizedDynamics, UavState]:
    speed = rng.uniform(20.0, 40.0, n)
    state = UavState(pos=rng.uniform(-8e4, 8e4, (n, 2)), heading=rng.uniform(-np.pi, np.pi, n),
                     speed=speed, accel=rng.choice([-5.0, -1.25, 0.0, 0.3125, 5.0], n))
    if kind == "fixed-wing":
        return FixedWingDynamics(speed, np.array([-5.0, 0.0, 5.0]), 3.0), state
    return IdealizedDynamics(speed, np.deg2rad(45.0)), state


@pytest.mark.parametrize("kind", ["fixed-wing", "idealized"])
def test_motion_from_the_anchor_is_advance_from_it(kind: str) -> None:
    """What the loop relies on: one UAV's position from the anchor's motion is, bit for bit,
    the state advanced from the anchor (so a detection's position and the tick's agree)."""
    rng = np.random.default_rng(1)
    dyn, anchor = _dynamics(kind, 64, rng)
    t0 = 123.25
    f = dyn.motion(anchor, t0)
    for t in t0 + np.sort(rng.uniform(0.0, 3.0, 20)):
        np.testing.assert_array_equal(f(np.array(t))[0], dyn.advance(anchor, t - t0).pos)


@pytest.mark.parametrize("kind", ["fixed-wing", "idealized"])
def test_closed_form_differs_from_chained_advances_by_rounding(kind: str) -> None:
    """Over one 3 s tick, N chained advances against one from the anchor: each step rounds
    the position (|p| <= 1.2e5 m) by a few ulp, so the gap is at most ~N * 4 eps |p|."""
    rng = np.random.default_rng(2)
    dyn, anchor = _dynamics(kind, 64, rng)
    steps = np.diff(np.concatenate([[0.0], np.sort(rng.uniform(0.0, 3.0, 500)), [3.0]]))
    chained = anchor
    for dt in steps:
        chained = dyn.advance(chained, float(dt))
    closed = dyn.advance(anchor, 3.0)
    bound = len(steps) * 4 * EPS * float(np.abs(anchor.pos).max() + 100.0)
    gap = float(np.abs(chained.pos - closed.pos).max())
    assert gap <= bound
    np.testing.assert_allclose(np.cos(chained.heading), np.cos(closed.heading), atol=1e-12)
    np.testing.assert_allclose(np.sin(chained.heading), np.sin(closed.heading), atol=1e-12)


@pytest.mark.parametrize("name", [pytest.param("thesis-5.5", marks=pytest.mark.slow),
                                  "thesis-4.6.1"])
def test_closed_form_reproduces_the_run(name: str) -> None:
    """Same detections (pairs, order) and, to rounding the closed loop carries, the same
    times, positions and estimates (measured at 40 s: ~3e-14 s and ~1e-10 m)."""
    scn = load_reference(name).with_overrides(duration_s=40.0)
    ref, new = simulate(scn).recording, simulate(scn.with_overrides(**CLOSED)).recording
    d_ref, d_new = ref.detections, new.detections
    assert len(d_ref["t"]) > 20
    np.testing.assert_array_equal(d_ref["uav"], d_new["uav"])
    np.testing.assert_array_equal(d_ref["emitter"], d_new["emitter"])
    np.testing.assert_allclose(d_new["t"], d_ref["t"], rtol=0, atol=1e-9)
    for key in ("uav_x", "uav_y", "zx", "zy"):
        np.testing.assert_allclose(d_new[key], d_ref[key], rtol=0, atol=1e-6)
    for key in ("x", "y", "vx", "vy"):
        np.testing.assert_allclose(new.uavs[key], ref.uavs[key], rtol=0, atol=1e-6)
    np.testing.assert_allclose(new.tracks["x"], ref.tracks["x"], rtol=0, atol=1e-4)
    np.testing.assert_allclose(new.tracks["pxx"], ref.tracks["pxx"], rtol=1e-9)


@pytest.mark.slow
def test_closed_form_is_deterministic() -> None:
    scn = load_reference("thesis-5.5").with_overrides(duration_s=30.0, **CLOSED)
    a, b = simulate(scn).recording, simulate(scn).recording
    for table in ("uavs", "detections", "tracks"):
        for key, col in getattr(a, table).items():
            np.testing.assert_array_equal(col, getattr(b, table)[key])


@pytest.mark.parametrize("name", ["delays", pytest.param("clutter", marks=pytest.mark.slow)])
def test_closed_form_keeps_delays_and_association_working(name: str) -> None:
    """Delayed commands and detections, and GNN association with clutter: the same run to
    rounding, covariances SPD, no zone entered."""
    scn = load_reference(name).with_overrides(duration_s=60.0)
    ref, new = simulate(scn), simulate(scn.with_overrides(**CLOSED))
    r, n = ref.recording, new.recording
    np.testing.assert_array_equal(r.detections["uav"], n.detections["uav"])
    np.testing.assert_allclose(n.detections["t"], r.detections["t"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(n.uavs["x"], r.uavs["x"], rtol=0, atol=1e-6)
    tr = n.tracks
    det = tr["pxx"] * tr["pyy"] - tr["pxy"] ** 2
    assert np.all(tr["pxx"] > 0) and np.all(det > 0)
    assert new.summary()["nfz_intrusions"] == 0


def test_closed_form_flag_reaches_the_loop_and_is_validated() -> None:
    scn = load_reference("thesis-5.5")
    assert scn.numerics.parts.uav_positions == "advance"
    assert "uav_positions" not in scn.model_dump(mode="json")["numerics"]
    assert assemble(scn).closed_form_positions is False
    on = scn.with_overrides(**CLOSED)
    assert on.model_dump(mode="json")["numerics"]["uav_positions"] == "closed-form"
    assert assemble(on).closed_form_positions is True
    with pytest.raises(ScenarioError, match="uav_positions"):
        scn.with_overrides(**{"numerics.uav_positions": "lazy"})


def _covariance_as_before(d: np.ndarray, sig_b: float, sig_r: float) -> np.ndarray:
    """measurement_covariance as it was before its one-geometry path (numpy scalars)."""
    r = np.maximum(np.hypot(d[..., 0], d[..., 1]), 1.0)
    c, s = d[..., 0] / r, d[..., 1] / r
    # coincident points: bearing 0 (since the zero matrix was found to break the Cholesky)
    c = np.where((d[..., 0] == 0) & (d[..., 1] == 0), 1.0, c)
    var_r, var_t = (sig_r * r) ** 2, (r * sig_b) ** 2
    out = np.empty(d.shape[:-1] + (2, 2))
    out[..., 0, 0] = var_r * c * c + var_t * s * s
    out[..., 1, 1] = var_r * s * s + var_t * c * c
    out[..., 0, 1] = out[..., 1, 0] = (var_r - var_t) * c * s
    return out


@pytest.mark.slow
def test_one_geometry_covariance_is_as_before() -> None:
    """measurement_covariance's scalar path (one (2,) geometry) gives the bits the numpy
    scalar arithmetic gave, over ranges from inside the 1 m floor to 200 km, every bearing."""
    from hmpc.sensors.es.model import measurement_covariance

    rng = np.random.default_rng(7)
    r = np.concatenate([rng.uniform(0.0, 2.0, 200), 10 ** rng.uniform(0, 5.3, 20000)])
    a = rng.uniform(-np.pi, np.pi, len(r))
    d = np.stack([r * np.cos(a), r * np.sin(a)], axis=-1)
    d[:3] = [[0.0, 0.0], [0.5, 0.0], [-0.0, 3.0]]
    for sig_b, sig_r in ((np.deg2rad(5.0), 0.3), (np.deg2rad(1.0), 0.05)):
        for k in range(len(d)):
            np.testing.assert_array_equal(measurement_covariance(d[k], sig_b, sig_r),
                                          _covariance_as_before(d[k], sig_b, sig_r))
