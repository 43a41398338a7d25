"""``numerics.kernels = "numba"``: the compiled beam-crossing solver
(:mod:`hmpc.kernels.numba.crossings`) against :func:`hmpc.world.emitters.next_crossings`.

Tolerance.  Both solvers find the same root of ``g(t) = 2 pi n``.  A Newton root is
accepted when the last step is below ``tol`` = 1e-9 s; Newton converges quadratically, so
each iterate is then within about ``step^2 |g''| / |g'|`` (far below 1e-12 s) of the root.
What differs otherwise is rounding: numba's C-library ``atan2``, ``sin``, ``cos`` against
numpy's (last bit, ~1e-16 rad, i.e. ~1e-16 s at the beam's relative rate of ~1.3 rad/s)
and the ulp of ``t`` itself (~5e-13 s at 2000 s).  We assert the solver's own tolerance,
1e-9 s, and that both find a crossing for the same pairs.
"""

from __future__ import annotations

import numpy as np
import pytest

import hmpc
from hmpc.kernels.numba.crossings import crossing_solver, next_crossings_numba  # noqa: E402
from hmpc.sim.truth import build_truth
from hmpc.world.dynamics import UavMotion
from hmpc.world.emitters import next_crossings, simulate_trajectories
from reference.backend import load_reference

TOL_S = 1e-9


def _emitters(rng: np.random.Generator, n: int, sigma: float = 0.05):  # type: ignore[no-untyped-def]
    return simulate_trajectories(rng.uniform(0, 4e4, (n, 2)), rng.normal(0, 5, (n, 2)),
                                 np.full(n, sigma), 3000.0, 10.0,
                                 [np.random.default_rng(i) for i in range(n)])


def _motion(rng: np.random.Generator, p0: np.ndarray, turning: bool) -> UavMotion:
    hd = rng.uniform(0, 2 * np.pi, len(p0))
    v0 = 30.0 * np.column_stack([np.cos(hd), np.sin(hd)])
    om = rng.choice([0.0, 5 / 30, -5 / 30, 5 / 480], len(p0)) if turning else None
    return UavMotion(p0, v0, float(rng.uniform(0, 100)), om)


def _agree(a: np.ndarray, b: np.ndarray) -> None:
    assert np.array_equal(np.isinf(a), np.isinf(b))
    fin = np.isfinite(a)
    assert np.all(np.abs(a[fin] - b[fin]) <= TOL_S)


@pytest.mark.parametrize("turning", [False, True])
def test_far_pairs_match_numpy(turning: bool) -> None:
    rng = np.random.default_rng(3 + turning)
    traj = _emitters(rng, 3)
    for _ in range(40):
        m = _motion(rng, rng.uniform(0, 4e4, (5, 2)), turning)
        tn = m.t0 + rng.uniform(0, 20, (3, 5))
        ph = rng.uniform(0, 2 * np.pi, 3)
        w = np.deg2rad(rng.choice([72.0, -72.0, 36.0], 3))
        ref = next_crossings(tn, ph, w, traj.state, m)
        _agree(ref, next_crossings_numba(tn, ph, w, traj, m))
        assert np.all(ref > tn)


@pytest.mark.parametrize("turning", [False, True])
def test_near_pairs_take_the_same_fallback(turning: bool) -> None:
    """UAVs within a few hundred metres of an emitter (Newton unsafe: the marching
    fallback), the UAV circling close around it included."""
    rng = np.random.default_rng(7)
    traj = _emitters(rng, 2, sigma=0.0)
    for _ in range(20):
        centre = traj.positions_at(50.0)[0]
        p0 = centre + rng.uniform(-400, 400, (4, 2))
        m = _motion(rng, p0, turning)
        tn = np.full((2, 4), m.t0)
        ph = rng.uniform(0, 2 * np.pi, 2)
        w = np.deg2rad([72.0, -72.0])
        _agree(next_crossings(tn, ph, w, traj.state, m),
               next_crossings_numba(tn, ph, w, traj, m))


def test_scalar_start_and_passing_the_crossing_back() -> None:
    """A scalar ``t_now`` (with ``n_uavs``), and a returned crossing passed back gives the
    following one, about a scan period (5 s at 72 deg/s) later, as with numpy."""
    rng = np.random.default_rng(11)
    traj = _emitters(rng, 2)
    m = _motion(rng, rng.uniform(0, 4e4, (3, 2)), True)
    ph, w = np.zeros(2), np.deg2rad([72.0, 72.0])
    first = next_crossings_numba(m.t0, ph, w, traj, m, n_uavs=3)
    _agree(next_crossings(m.t0, ph, w, traj.state, m, n_uavs=3), first)
    again = next_crossings_numba(first, ph, w, traj, m)
    _agree(next_crossings(first, ph, w, traj.state, m), again)
    assert np.all(np.abs(again - first - 5.0) < 0.5)


def test_other_motions_use_the_numpy_solver_bit_for_bit() -> None:
    """A motion that is not a UavMotion (a user's own dynamics) goes to next_crossings."""
    rng = np.random.default_rng(5)
    traj = _emitters(rng, 2)
    m = _motion(rng, rng.uniform(0, 4e4, (3, 2)), True)

    def mine(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return m(t)

    ph, w = np.zeros(2), np.deg2rad([72.0, 72.0])
    solve = crossing_solver(traj)
    tn = np.full((2, 3), 1.0)
    assert np.array_equal(solve(tn, ph, w, traj.state, mine), next_crossings(
        tn, ph, w, traj.state, mine))
    _agree(solve(tn, ph, w, traj.state, m), next_crossings(tn, ph, w, traj.state, m))


def test_truth_gets_the_compiled_solver_only_when_asked() -> None:
    scn = load_reference("thesis-4.6.1")
    assert build_truth(scn).solver is next_crossings
    assert build_truth(scn.with_overrides(**{"numerics.kernels": "numba"})).solver \
        is not next_crossings


@pytest.mark.slow
@pytest.mark.parametrize("name", ["thesis-4.6.1", "thesis-5.5"])
def test_closed_loop_same_detections(name: str) -> None:
    """Short closed-loop runs (idealized and fixed wing): the same detections to within
    rounding that the loop has not yet amplified, no intrusions."""
    base = load_reference(name).with_overrides(duration_s=200.0)
    ref = hmpc.simulate(base).recording.detections
    res = hmpc.simulate(base.with_overrides(**{"numerics.kernels": "numba"}))
    new = res.recording.detections
    assert res.summary()["nfz_intrusions"] == 0
    assert len(new["t"]) == len(ref["t"])
    assert np.array_equal(new["uav"], ref["uav"]) and np.array_equal(new["emitter"],
                                                                     ref["emitter"])
    assert np.max(np.abs(np.asarray(new["t"]) - np.asarray(ref["t"]))) <= 1e-6


def _truth(traj, ph, w, n_u, solver, rng):  # type: ignore[no-untyped-def]
    from hmpc.sim.truth import Truth

    n_e = len(ph)
    # two on windows per emitter, random; the last emitter's second is padding
    start = np.sort(rng.uniform(0, 200, (n_e, 2)), axis=1)
    end = start + rng.uniform(5, 60, (n_e, 2))
    start[-1, 1] = end[-1, 1] = np.inf
    end[0, 1] = np.inf  # an open end
    return Truth(trajectories=traj, phase0=ph, omega=w, win_start=start, win_end=end,
                 emitter_ids=np.arange(n_e), uav_ids=np.arange(n_u), meas_rng=[],
                 solver=solver)


@pytest.mark.parametrize("turning", [False, True])
def test_compiled_validity_gives_numpys_booleans(turning: bool) -> None:
    """``with_valid`` (range and on-window tests compiled) against the numpy tests after
    the same compiled solve: the same crossing times and the same ``valid``, bit for bit
    (the emitter and straight-leg positions are the same IEEE arithmetic; a turn's range
    within ``RANGE_GUARD_M`` of the detection range is left to numpy)."""
    rng = np.random.default_rng(11 + turning)
    traj = _emitters(rng, 3)
    ph = rng.uniform(0, 2 * np.pi, 3)
    w = np.deg2rad([72.0, -36.0, 50.0])
    solve = crossing_solver(traj)
    both = _truth(traj, ph, w, 5, solve, np.random.default_rng(1))
    ref = _truth(traj, ph, w, 5, lambda *a, **k: solve(*a, **k), np.random.default_rng(1))
    n_valid = 0
    for k in range(60):
        p0 = rng.uniform(0, 4e4, (5, 2))
        if k % 4 == 0:  # some near their emitter: the marching fallback
            p0[:2] = traj.positions_at(50.0)[0] + rng.uniform(-300, 300, (2, 2))
        m = _motion(rng, p0, turning)
        t = float(rng.uniform(0, 200)) if k % 2 else m.t0 + rng.uniform(0, 20, (3, 5))
        r = float(rng.uniform(5e3, 3e4))
        tc, valid = both.crossings(t, m, r)
        tc_ref, valid_ref = ref.crossings(t, m, r)
        assert np.array_equal(tc, tc_ref)
        assert np.array_equal(valid, valid_ref)
        n_valid += int(np.isfinite(valid).sum())
        # a range exactly at the detection range (the guard band): numpy's answer
        e_pos, _ = traj.state(tc)
        d = e_pos[0, 0] - m(np.array(tc[0, 0]))[0][0]
        edge = float(np.sqrt(d[0] * d[0] + d[1] * d[1]))
        for r_edge in (edge, np.nextafter(edge, 0.0)):
            assert np.array_equal(both.crossings(t, m, r_edge)[1],
                                  ref.crossings(t, m, r_edge)[1])
    assert 0 < n_valid < 60 * 15  # both outcomes occur
