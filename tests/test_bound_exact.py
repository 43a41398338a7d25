"""The exact PCRLB of a fix whose R depends on the range (issue 31, item 1): the Gaussian
Fisher information R^-1 plus the Slepian-Bangs term of dR/dx, against a central-difference
Fisher information and a Monte Carlo of the score function."""

from __future__ import annotations

import math

import numpy as np
import pytest

import hmpc
from hmpc.sensors.es.model import fisher_information, information_matrix, measurement_covariance

SIGMA_B = math.radians(5.0)  # the thesis's bearing error
FRAC = 0.2
GEOMETRIES = [np.array([30000.0, 0.0]), np.array([-12000.0, 7000.0]),
              np.array([2500.0, -4000.0])]


def _numeric_fisher(delta: np.ndarray, h: float = 1e-3) -> np.ndarray:
    """Slepian-Bangs with dR/dx by central differences (relative step h of the range):
    J_ij = d_i mu^T R^-1 d_j mu + 1/2 tr(R^-1 d_i R R^-1 d_j R), mu = x."""
    r = float(np.hypot(*delta))
    step = h * r
    rinv = np.linalg.inv(measurement_covariance(delta, SIGMA_B, FRAC))
    d_r = []
    for i in range(2):
        e = np.zeros(2)
        e[i] = step
        d_r.append((measurement_covariance(delta + e, SIGMA_B, FRAC)
                    - measurement_covariance(delta - e, SIGMA_B, FRAC)) / (2 * step))
    j = rinv.copy()
    for i in range(2):
        for k in range(2):
            j[i, k] += 0.5 * np.trace(rinv @ d_r[i] @ rinv @ d_r[k])
    return j


@pytest.mark.parametrize("delta", GEOMETRIES, ids=lambda d: f"{d[0]:.0f},{d[1]:.0f}")
def test_closed_form_is_the_central_difference_fisher_information(delta: np.ndarray) -> None:
    """Central differences of R are exact to O(h^2) = 1e-6 relative; the closed form agrees
    to 1e-5 relative, and its extra term is 4/r^2 along the line of sight and
    (a - b)^2 / (a b r^2) across it."""
    got = fisher_information(delta, SIGMA_B, FRAC)
    assert np.allclose(got, _numeric_fisher(delta), rtol=1e-5, atol=0.0)
    extra = got - information_matrix(delta, SIGMA_B, FRAC)
    r = float(np.hypot(*delta))
    u = delta / r
    v = np.array([-u[1], u[0]])
    a, b = FRAC**2, SIGMA_B**2
    assert u @ extra @ u == pytest.approx(4.0 / r**2, rel=1e-9)
    assert v @ extra @ v == pytest.approx((a - b) ** 2 / (a * b * r**2), rel=1e-9)
    assert u @ extra @ v == pytest.approx(0.0, abs=1e-12 / r**2)


def test_monte_carlo_of_the_score_gives_the_same_information() -> None:
    """z ~ N(x, R(x)) at a static emitter 20 km from the sensor; the score
    s = d/dx log N(z; x, R(x)) by central differences; E[s s^T] over 200,000 draws equals
    the closed form to 2 % (the Monte Carlo's relative error on E[s s^T] is about
    sqrt(2 / N) = 0.3 % per entry, times a few for the heavy tails of s s^T)."""
    rng = np.random.default_rng(31)
    x = np.array([20000.0, 0.0])
    r_x = measurement_covariance(x, SIGMA_B, FRAC)
    z = rng.multivariate_normal(x, r_x, size=200_000)

    def logp(xx: np.ndarray) -> np.ndarray:
        rr = measurement_covariance(xx, SIGMA_B, FRAC)
        e = z - xx
        quad = np.einsum("ni,ij,nj->n", e, np.linalg.inv(rr), e)
        return -0.5 * quad - 0.5 * math.log(np.linalg.det(rr))

    h = 0.5  # m
    score = np.stack([(logp(x + h * ei) - logp(x - h * ei)) / (2 * h) for ei in np.eye(2)], -1)
    mc = score.T @ score / len(score)
    exact = fisher_information(x, SIGMA_B, FRAC)
    assert np.allclose(np.diag(mc), np.diag(exact), rtol=0.02)
    assert abs(mc[0, 1]) < 0.02 * math.sqrt(mc[0, 0] * mc[1, 1])
    # And the mean term alone misses the difference: 4/r^2 along the line of sight is
    # 4 / (1/a) = 16 % of R^-1's 1/(a r^2) at a = 0.04.
    mean = information_matrix(x, SIGMA_B, FRAC)
    assert mc[0, 0] > 1.1 * mean[0, 0]


def test_the_run_reports_the_exact_bound_and_can_keep_the_mean_one() -> None:
    """pcrlb = "exact" (default) lowers the bound of every emitter (it adds information);
    "mean" is the bound before issue 31; the errors are the same run's."""
    scn = hmpc.load_scenario("thesis-4.6.1").with_overrides(duration_s=600.0)
    assert scn.pcrlb == "exact"
    res = hmpc.simulate(scn)
    exact = res.summary()["emitters"]
    mean = hmpc.simulate(scn.with_overrides(pcrlb="mean")).summary()["emitters"]
    for e, m in zip(exact, mean, strict=True):
        assert e["rms_error_last_300s_m"] == m["rms_error_last_300s_m"]
        assert 0.90 * m["pcrlb_rms_last_300s_m"] < e["pcrlb_rms_last_300s_m"] \
            < m["pcrlb_rms_last_300s_m"]
    pc = res.tables()["tracks"]["pcrlb_m"].to_numpy()
    assert np.all(np.isnan(pc) | (pc > 0))
