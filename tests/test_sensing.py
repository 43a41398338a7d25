"""ES measurement model of section 4.3."""

from __future__ import annotations

import numpy as np
import pytest

from hmpc.sensors.es.model import SensorModel, information_matrix, measure, measurement_covariance


def test_covariance_is_polar_jacobian_form() -> None:
    # R = J diag(sr^2, st^2) J^T with J the polar-to-Cartesian Jacobian at (r, theta).
    rng = np.random.default_rng(0)
    for _ in range(50):
        r, th = rng.uniform(100, 40000), rng.uniform(-np.pi, np.pi)
        bs, rf = np.deg2rad(5.0), 0.35
        jac = np.array([[np.cos(th), -r * np.sin(th)], [np.sin(th), r * np.cos(th)]])
        expected = jac @ np.diag([(rf * r) ** 2, bs**2]) @ jac.T
        got = measurement_covariance(np.array([r * np.cos(th), r * np.sin(th)]), bs, rf)
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-9)


def test_information_is_inverse() -> None:
    rng = np.random.default_rng(1)
    d = rng.uniform(-30000, 30000, size=(100, 2))
    r = measurement_covariance(d, 0.087, 0.35)
    i = information_matrix(d, 0.087, 0.35)
    np.testing.assert_allclose(i @ r, np.broadcast_to(np.eye(2), r.shape), atol=1e-9)


def test_cross_range_grows_linearly_with_range() -> None:
    bs = np.deg2rad(5.0)
    for r in (1000.0, 10000.0, 40000.0):
        cov = measurement_covariance(np.array([0.0, r]), bs, 0.35)
        assert np.isclose(np.sqrt(cov[0, 0]), r * bs)  # cross-range along x
        assert np.isclose(np.sqrt(cov[1, 1]), 0.35 * r)


@pytest.mark.slow
def test_measurement_noise_statistics() -> None:
    model = SensorModel(40000.0, np.deg2rad(5.0), 0.35)
    rng = np.random.default_rng(2)
    uav, emi = np.array([0.0, 0.0]), np.array([12000.0, 9000.0])
    z = np.array([measure(0.0, 0, 0, uav, emi, model, rng).z for _ in range(20000)])
    cov = np.cov((z - emi).T)
    expected = measurement_covariance(emi - uav, model.bearing_sigma, model.range_sigma_frac)
    # Sample covariance of 20000 draws: relative standard error ~ sqrt(2/20000) = 1 %.
    np.testing.assert_allclose(np.diag(cov), np.diag(expected), rtol=0.05)
    assert np.all(np.abs(z.mean(axis=0) - emi) < 4 * np.sqrt(np.diag(expected) / 20000))
    m = measure(0.0, 0, 0, uav, emi, model, np.random.default_rng(3))
    assert np.isclose(m.range, np.hypot(*(m.z - uav)))
    assert np.isclose(m.bearing, np.arctan2(m.z[1] - uav[1], m.z[0] - uav[0]))


def test_coincident_points_give_a_positive_definite_covariance() -> None:
    """A UAV exactly over the emitter: bearing 0 (atan2's convention) at the 1 m range floor,
    so R = diag(var_r, var_t) and its inverse, not the zero matrix (whose Cholesky factor
    does not exist); a detection there is simulated, not a crash."""
    bs, rf = 0.087, 0.35
    want = np.diag([rf**2, bs**2])  # at r = 1 m
    for d in (np.zeros(2), np.zeros((3, 2))):
        r_mat = measurement_covariance(d, bs, rf)
        assert np.array_equal(r_mat, np.broadcast_to(want, r_mat.shape))
        assert np.allclose(information_matrix(d, bs, rf), np.linalg.inv(r_mat), rtol=1e-12)
    model = SensorModel(detection_range=4e4, bearing_sigma=bs, range_sigma_frac=rf)
    m = measure(0.0, 1, 1, np.array([5.0, 7.0]), np.array([5.0, 7.0]), model,
                np.random.default_rng(1))
    assert np.all(np.isfinite(m.z)) and np.all(np.linalg.eigvalsh(m.R) > 0)
