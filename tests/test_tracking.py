from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pytest

from hmpc.core.components import Associator, PerfectAssociator
from hmpc.tracking.kalman import H, cv_transition, nees, predict, process_noise, update
from hmpc.tracking.store import TrackTable


def polar_R(theta: float, r: float, sigma_r: float, sigma_theta: float) -> np.ndarray:
    """Cartesian covariance of a polar fix (section 4.3, off-diagonal typo corrected).

    R = Rot(theta) diag(sigma_r^2, r^2 sigma_theta^2) Rot(theta)^T; the thesis prints the
    off-diagonal as (sigma_r^2 - sigma_theta^2) sin(2 theta) / 2, which is dimensionally wrong:
    it must be (sigma_r^2 - r^2 sigma_theta^2) sin(2 theta) / 2.
    """
    c, s = np.cos(theta), np.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    return rot @ np.diag([sigma_r**2, (r * sigma_theta) ** 2]) @ rot.T


def test_polar_R_matches_thesis_diagonal() -> None:
    th, r, sr, st = 0.7, 12e3, 800.0, np.deg2rad(5.0)
    R = polar_R(th, r, sr, st)
    c, s = np.cos(th), np.sin(th)
    assert R[0, 0] == pytest.approx(sr**2 * c**2 + r**2 * st**2 * s**2)
    assert R[1, 1] == pytest.approx(sr**2 * s**2 + r**2 * st**2 * c**2)
    assert R[0, 1] == pytest.approx(0.5 * (sr**2 - r**2 * st**2) * np.sin(2 * th))


# ---------------------------------------------------------------- pure functions


def test_transition_and_process_noise() -> None:
    a, b = 1.7, 0.4
    np.testing.assert_allclose(cv_transition(a) @ cv_transition(b), cv_transition(a + b))
    np.testing.assert_array_equal(cv_transition(0.0), np.eye(4))
    T, sa = 2.5, 1.3
    q1 = sa**2 * np.array([[T**4 / 4, T**3 / 2], [T**3 / 2, T**2]])
    Q = process_noise(T, sa)
    np.testing.assert_allclose(Q[np.ix_([0, 1], [0, 1])], q1)
    np.testing.assert_allclose(Q[np.ix_([2, 3], [2, 3])], q1)
    assert np.all(Q[np.ix_([0, 1], [2, 3])] == 0)
    np.testing.assert_array_equal(process_noise(0.0, sa), np.zeros((4, 4)))
    np.testing.assert_array_equal(H, [[1, 0, 0, 0], [0, 0, 1, 0]])
    with pytest.raises(ValueError, match="dt"):
        cv_transition(-1.0)
    with pytest.raises(ValueError, match="sigma_a"):
        process_noise(1.0, -1.0)


def test_predict_zero_dt_is_identity() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=4)
    A = rng.normal(size=(4, 4))
    P = A @ A.T + np.eye(4)
    xp, pp = predict(x, P, 0.0, 1.0)
    np.testing.assert_array_equal(xp, x)
    np.testing.assert_allclose(pp, P, rtol=1e-15)


def _gamma(T: float) -> np.ndarray:
    return np.array([[T**2 / 2, 0], [T, 0], [0, T**2 / 2], [0, T]])


def _F(T: float) -> np.ndarray:
    return np.array([[1, T, 0, 0], [0, 1, 0, 0], [0, 0, 1, T], [0, 0, 0, 1.0]])


def test_kalman_filter_matches_exact_gaussian_conditioning() -> None:
    """Oracle: the stacked joint Gaussian of (x0, a_1..a_N) and all fixes, conditioned at once."""
    rng = np.random.default_rng(1)
    n, sa = 25, 0.8
    dts = rng.exponential(3.0, n)
    dts[rng.random(n) < 0.25] = 0.0  # simultaneous fixes from two UAVs
    m0 = np.array([12e3, 3.0, -4e3, -2.0])
    P0 = np.diag([400.0**2, 4.0**2, 300.0**2, 4.0**2])
    Rs = [
        polar_R(
            rng.uniform(-np.pi, np.pi),
            rng.uniform(2e3, 40e3),
            rng.uniform(50, 3000),
            np.deg2rad(5.0),
        )
        for _ in range(n)
    ]
    # truth and fixes (any values work for the conditioning identity; use realistic ones)
    x = rng.multivariate_normal(m0, P0)
    zs = []
    for k in range(n):
        x = _F(dts[k]) @ x + _gamma(dts[k]) @ rng.normal(0, sa, 2)
        zs.append(x[[0, 2]] + rng.multivariate_normal(np.zeros(2), Rs[k]))
    # --- filter
    xf, pf = m0.copy(), P0.copy()
    for k in range(n):
        xf, pf = predict(xf, pf, dts[k], sa)
        xf, pf, _, _ = update(xf, pf, zs[k], Rs[k])
    # --- oracle: xi = [x0, a_1, ..., a_n], x_k = L_k xi, Z = M xi + v
    d = 4 + 2 * n
    mean_xi = np.concatenate([m0, np.zeros(2 * n)])
    cov_xi = np.zeros((d, d))
    cov_xi[:4, :4] = P0
    cov_xi[4:, 4:] = sa**2 * np.eye(2 * n)
    L = np.zeros((4, d))
    L[:, :4] = np.eye(4)
    M = np.zeros((2 * n, d))
    for k in range(n):
        L = _F(dts[k]) @ L
        L[:, 4 + 2 * k : 6 + 2 * k] += _gamma(dts[k])
        M[2 * k : 2 * k + 2] = L[[0, 2]]
    Rblk = np.zeros((2 * n, 2 * n))
    for k in range(n):
        Rblk[2 * k : 2 * k + 2, 2 * k : 2 * k + 2] = Rs[k]
    Szz = M @ cov_xi @ M.T + Rblk
    Sxz = L @ cov_xi @ M.T
    gain = np.linalg.solve(Szz, Sxz.T).T
    x_or = L @ mean_xi + gain @ (np.concatenate(zs) - M @ mean_xi)
    P_or = L @ cov_xi @ L.T - gain @ Sxz.T
    err_x = np.linalg.norm(xf - x_or) / np.linalg.norm(x_or)
    err_p = np.linalg.norm(pf - P_or) / np.linalg.norm(P_or)
    assert err_x < 1e-8 and err_p < 1e-8, (err_x, err_p)  # observed ~1e-15 and ~1e-13


def test_track_table_wraps_the_pure_functions() -> None:
    rng = np.random.default_rng(2)
    table = TrackTable(sigma_a=1.0)
    z0, R0 = np.array([5e3, 7e3]), polar_R(0.3, 10e3, 500.0, 0.087)
    table.initiate(3, 10.0, z0, R0, velocity_sigma=5.0)
    x = np.array([z0[0], 0.0, z0[1], 0.0])
    P = np.diag([0.0, 25.0, 0.0, 25.0])
    P[np.ix_([0, 2], [0, 2])] = R0
    t = 10.0
    for _ in range(30):
        dt = float(rng.choice([0.0, rng.exponential(4.0)]))
        z = rng.normal(0, 500, 2) + [5e3, 7e3]
        R = polar_R(rng.uniform(-3, 3), 10e3, 500.0, 0.087)
        t_new = t + dt
        x, P = predict(x, P, t_new - t, 1.0)  # the table also predicts over t_new - t
        x, P, nu_ref, _ = update(x, P, z, R)
        t = t_new
        nu, _ = table.update(3, t, z, R)
        np.testing.assert_array_equal(nu, nu_ref)
    tr = table[3]
    np.testing.assert_array_equal(tr.x, x)
    np.testing.assert_array_equal(tr.P, P)
    assert (tr.n_updates, tr.t_first, tr.t_last_update, tr.t) == (31, 10.0, t, t)
    # predicted() matches predict() and leaves the track alone
    xp, pp = table.predicted(3, t + 7.0)
    xr, pr = predict(x, P, 7.0, 1.0)
    np.testing.assert_array_equal(xp, xr)
    np.testing.assert_array_equal(pp, pr)
    np.testing.assert_array_equal(table[3].x, x)
    assert table[3].t == t
    np.testing.assert_array_equal(tr.position, x[[0, 2]])
    np.testing.assert_array_equal(tr.position_covariance, P[np.ix_([0, 2], [0, 2])])


def test_track_table_rules() -> None:
    table = TrackTable(sigma_a=1.0)
    R = np.eye(2) * 100.0
    table.initiate(0, 5.0, [0.0, 0.0], R, velocity_sigma=5.0)
    table.initiate(1, 6.0, [1e3, 0.0], R, velocity_sigma=5.0)
    with pytest.raises(ValueError, match="already has a track"):
        table.initiate(0, 7.0, [0.0, 0.0], R, velocity_sigma=5.0)
    table.update(0, 5.0, [1.0, 1.0], R)  # same time: allowed
    table.update(0, 20.0, [1.0, 1.0], R)
    with pytest.raises(ValueError, match="time order"):
        table.update(0, 19.0, [1.0, 1.0], R)
    with pytest.raises(ValueError, match="back"):
        table.predicted(0, 19.0)
    with pytest.raises(ValueError, match="no track"):
        table.update(7, 30.0, [1.0, 1.0], R)
    assert table.active(25.0, 10.0) == [0]
    assert table.active(25.0, 30.0) == [0, 1]
    assert 1 in table and 2 not in table and len(table) == 2


@pytest.mark.slow
def test_nees_is_chi_square_on_the_linear_gaussian_model() -> None:
    """Monte Carlo: truth simulated with exactly the filter model, random asynchronous dt."""
    from scipy.stats import chi2  # imported here: scipy.stats is slow to import

    rng = np.random.default_rng(3)
    runs, n, sa, sv = 300, 40, 1.0, 5.0
    sig_th = np.deg2rad(5.0)
    final_nees = np.empty(runs)
    nis_sum, nis_dof = 0.0, 0
    for m in range(runs):
        x = np.array(
            [rng.uniform(-2e4, 2e4), rng.normal(0, sv), rng.uniform(-2e4, 2e4), rng.normal(0, sv)]
        )

        def fix(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            th, r = rng.uniform(-np.pi, np.pi), rng.uniform(2e3, 40e3)
            R = polar_R(th, r, 0.2 * r, sig_th)
            return x[[0, 2]] + np.linalg.cholesky(R) @ rng.standard_normal(2), R

        table = TrackTable(sigma_a=sa)
        z, R = fix(x)
        table.initiate(0, 0.0, z, R, velocity_sigma=sv)  # exactly consistent with the truth
        t = 0.0
        for _ in range(n):
            dt = 0.0 if rng.random() < 0.2 else float(rng.exponential(3.0))
            x = _F(dt) @ x + _gamma(dt) @ rng.normal(0, sa, 2)
            t += dt
            z, R = fix(x)
            nu, S = table.update(0, t, z, R)
            nis_sum += float(nu @ np.linalg.solve(S, nu))
            nis_dof += 2
        final_nees[m] = nees(x, table[0].x, table[0].P)
    lo, hi = chi2.ppf([0.025, 0.975], 4 * runs) / runs  # two-sided 95 %: [3.69, 4.33]
    avg = final_nees.mean()
    assert lo < avg < hi, (avg, lo, hi)
    nlo, nhi = chi2.ppf([0.025, 0.975], nis_dof)
    assert nlo < nis_sum < nhi, (nis_sum / nis_dof * 2, nlo, nhi)


@pytest.mark.slow
def test_covariance_stays_symmetric_positive_definite_with_bad_R() -> None:
    """5000 updates, sigma_r 1000x the cross-range sigma (bearing-only-like fixes)."""
    rng = np.random.default_rng(4)
    x = np.array([0.0, 1.0, 0.0, -1.0])
    P = np.diag([1e8, 25.0, 1e8, 25.0])
    worst = np.inf
    th = 0.0
    for k in range(5000):
        dt = float(rng.choice([0.0, 0.0, 1e-3, 0.5, 5.0, 60.0]))
        th += rng.normal(0, 0.05) if k % 500 else rng.uniform(-np.pi, np.pi)
        r = rng.uniform(1e3, 40e3)
        cross = r * np.deg2rad(rng.choice([0.05, 5.0]))
        R = polar_R(th, r, 1000.0 * cross, cross / r)
        x, P = predict(x, P, dt, 1.0)
        z = x[[0, 2]] + np.linalg.cholesky(R) @ rng.standard_normal(2)
        x, P, _, S = update(x, P, z, R)
        assert np.array_equal(P, P.T)
        ev = np.linalg.eigvalsh(P)
        worst = min(worst, ev[0] / ev[-1])
        assert ev[0] > 0, (k, ev)
        np.linalg.cholesky(P)
        np.linalg.cholesky(S)
    assert np.all(np.isfinite(x))
    assert worst > 0


class _Det(NamedTuple):
    t: float
    emitter: int


def test_perfect_associator_returns_the_true_label() -> None:
    assoc: Associator = PerfectAssociator()
    assert assoc.associate(_Det(1.0, 4)) == 4
