"""Controller cost terms (section 4.5) against the closed forms of chapter 6."""

from __future__ import annotations

import numpy as np

from hmpc.control.costs import (
    ellipse_major_axis,
    leg_distance,
    max_eigenvalue_2x2,
    path_cost,
    posterior_lambda_max,
    speed_deficit,
)

K_D, K_V, V_M = 0.001, 3.6, 30.0


def test_cp_equals_equation_6_7_on_x_axis() -> None:
    leg = np.array([[0.0, 0.0], [1000.0, 0.0]])
    theta = np.linspace(-np.pi, np.pi, 181)
    y = np.linspace(-3600, 3600, 181)
    th, yy = np.meshgrid(theta, y)
    q = np.stack([np.zeros_like(yy), yy], axis=-1)
    v = np.stack([V_M * np.cos(th), V_M * np.sin(th)], axis=-1)
    cp = path_cost(q, v, leg, V_M, K_D, K_V)
    expected = K_D * yy**2 + K_V * V_M**2 * (1 - np.cos(th)) ** 2
    np.testing.assert_allclose(cp, expected, rtol=1e-12, atol=1e-9)
    assert np.all(cp[(th != 0) | (yy != 0)] > 0)


def test_rotation_invariance() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        a, b = rng.uniform(-5000, 5000, 2), rng.uniform(-5000, 5000, 2)
        leg = np.array([a, b])
        q, v = rng.uniform(-5000, 5000, 2), rng.normal(0, 20, 2)
        u = (b - a) / np.linalg.norm(b - a)
        d = abs(u[0] * (q - a)[1] - u[1] * (q - a)[0])
        assert np.isclose(leg_distance(q, leg), d)
        assert np.isclose(speed_deficit(v, leg, V_M), V_M - v @ u)


def test_zero_leg_costs_nothing() -> None:
    leg = np.array([[5.0, 5.0], [5.0, 5.0]])
    assert path_cost(np.array([100.0, 0.0]), np.array([30.0, 0.0]), leg, V_M, K_D, K_V) == 0


def test_lambda_closed_form_and_posterior() -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        a = rng.normal(size=(2, 2))
        p = a @ a.T + 0.1 * np.eye(2)
        assert np.isclose(max_eigenvalue_2x2(p), np.linalg.eigvalsh(p).max())
        assert np.isclose(posterior_lambda_max(np.linalg.inv(p)), np.linalg.eigvalsh(p).max())


def test_ellipse_axis() -> None:
    # P_e = 1 - exp(-kappa/2): kappa = -2 ln(0.05) = 5.991 for 95 %.
    assert np.isclose(ellipse_major_axis(np.array(1.0), 0.95), 2 * np.sqrt(5.991464547))
