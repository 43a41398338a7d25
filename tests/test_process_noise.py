"""``tracker.process_noise``: the thesis's acceleration held over each prediction, or the
continuous white noise that matches a truth whose acceleration is redrawn every
``accel_interval_s`` (issue 31)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import hmpc
from hmpc.core.schema import ScenarioError
from hmpc.kernels.numba.detection import predict_nb
from hmpc.sim.assembly import assemble
from hmpc.tracking.kalman import predict, process_noise

SIGMA = 0.01  # m/s^2


@pytest.mark.parametrize("dt", [0.3, 1.0, 7.5, 30.0])
def test_the_two_models_entry_by_entry(dt: float) -> None:
    held = process_noise(dt, SIGMA)
    s2 = SIGMA**2
    assert held[0, 0] == pytest.approx(s2 * dt**4 / 4, rel=1e-15)  # section 4.3
    assert held[0, 1] == pytest.approx(s2 * dt**3 / 2, rel=1e-15)
    assert held[1, 1] == pytest.approx(s2 * dt**2, rel=1e-15)
    white = process_noise(dt, SIGMA, white_s=2.0)
    q = s2 * 2.0
    for i in (0, 2):  # each axis, no cross-axis terms
        assert white[i, i] == pytest.approx(q * dt**3 / 3, rel=1e-15)
        assert white[i, i + 1] == white[i + 1, i] == pytest.approx(q * dt**2 / 2, rel=1e-15)
        assert white[i + 1, i + 1] == pytest.approx(q * dt, rel=1e-15)
    assert np.all(white[:2, 2:] == 0) and np.all(white[2:, :2] == 0)
    assert np.array_equal(process_noise(dt, SIGMA, white_s=0.0), held)


@pytest.mark.parametrize("gap", [5, 30, 120])
def test_white_noise_is_what_a_per_second_acceleration_diffuses(gap: int) -> None:
    """The truth (hmpc.world.emitters): an acceleration of sigma per axis held over each 1-s
    interval, independent.  Over a gap of n whole seconds its velocity variance is exactly
    n sigma^2: the white model's q T; the held model's sigma^2 T^2 is n times more.  Its
    position variance is sigma^2 sum_j (j - 1/2)^2 = sigma^2 (n^3/3 - n/12): the white
    model's q T^3 / 3 to a relative 1 / (4 n^2 - 1)."""
    n = float(gap)
    truth_vv = SIGMA**2 * n
    truth_pp = SIGMA**2 * sum((j - 0.5) ** 2 for j in range(1, gap + 1))
    white = process_noise(n, SIGMA, white_s=1.0)
    held = process_noise(n, SIGMA)
    assert white[1, 1] == pytest.approx(truth_vv, rel=1e-14)
    assert held[1, 1] / truth_vv == pytest.approx(n, rel=1e-14)
    assert white[0, 0] / truth_pp - 1.0 == pytest.approx(1.0 / (4.0 * n * n - 1.0), rel=1e-9)


def test_compiled_prediction_is_the_reference_bit_for_bit() -> None:
    rng = np.random.default_rng(5)
    for _ in range(50):
        x = rng.normal(0, 1000, 4)
        a = rng.normal(0, 30, (4, 4))
        p = a @ a.T + np.eye(4)
        dt = float(rng.uniform(0, 60))
        for white_s in (0.0, 1.0, 3.7):
            want = predict(x, p, dt, SIGMA, white_s)
            got = predict_nb(x, p, dt, SIGMA, white_s)
            assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])


def _white(name: str, **more: Any) -> Any:
    return hmpc.load_scenario(name).with_overrides(
        **{"tracker.process_noise": "white", "tracker.accel_interval_s": 2.5}, **more)


@pytest.mark.parametrize(("name", "more"), [
    ("thesis-4.6.1", {}),                                          # Kalman, compiled
    ("thesis-4.6.1", {"numerics.backend": "reference"}),           # Kalman, reference
    ("manoeuvring-emitters", {}),                                  # IMM
    ("tdoa", {}),                                                  # a sensor kind's EKF
    ("received-power", {}),
    ("scan-based", {}),
])
def test_every_tracker_gets_the_model(name: str, more: dict[str, Any]) -> None:
    tracker = assemble(_white(name, **more)).tracker
    inner = getattr(tracker, "inner", tracker)
    table = getattr(inner, "table", None)
    got = inner.white_s if table is None else table.white_s
    assert got == 2.5
    held = assemble(hmpc.load_scenario("thesis-4.6.1")).tracker
    assert held.table.white_s == 0.0  # type: ignore[attr-defined]


def test_bad_values_name_the_field() -> None:
    with pytest.raises(ScenarioError, match="process_noise"):
        hmpc.load_scenario("thesis-4.6.1").with_overrides(**{"tracker.process_noise": "pink"})
    with pytest.raises(ScenarioError, match="accel_interval_s"):
        hmpc.load_scenario("thesis-4.6.1").with_overrides(**{"tracker.accel_interval_s": 0.0})


def test_the_white_filter_meets_the_pcrlb_on_its_prior() -> None:
    """The PCRLB is a Bayesian bound: with the truth drawn from its own model (velocity
    N(0, 10 m/s) per axis, an acceleration of sigma redrawn every second) the white-noise
    Kalman filter's mean-square position error equals the bound, as the optimal linear
    filter of that model must (to the truth's slightly smaller position noise between
    whole seconds, 1/(4n^2 - 1)).  4,000 trials vectorized: the squared error of a 2-D
    Gaussian has a coefficient of variation at most 1, so each mean is within
    3/sqrt(4000) = 4.7 % with probability 99.7 %.  (One scenario's fixed velocities are not
    draws from that prior: its seeds may sit below the bound, e.g. the comms campaign's
    radars at 0.84x.)"""
    from hmpc.bounds.pcrlb import pcrlb
    from hmpc.tracking.kalman import update

    rng = np.random.default_rng(11)
    n, sigma, vs, gap = 4000, 0.05, 10.0, 5.0
    r = np.array([[100.0**2, 30.0**2], [30.0**2, 50.0**2]])
    det_t = np.arange(0.0, 300.0 + 1e-9, gap)
    low = np.linalg.cholesky(r)
    p = np.zeros((n, 2))
    v = rng.normal(0.0, vs, (n, 2))
    z = p + rng.normal(size=(n, 2)) @ low.T
    x = np.column_stack([z[:, 0], np.zeros(n), z[:, 1], np.zeros(n)])
    cov = np.diag([r[0, 0], vs**2, r[1, 1], vs**2])
    cov[0, 2] = cov[2, 0] = r[0, 1]
    mse = [np.mean(np.sum((x[:, [0, 2]] - p) ** 2, axis=1))]
    for _ in det_t[1:]:
        for _s in range(int(gap)):  # the truth: one acceleration per second, held
            a = rng.normal(0.0, sigma, (n, 2))
            p = p + v + 0.5 * a
            v = v + a
        z = p + rng.normal(size=(n, 2)) @ low.T
        # the filter's covariance and gain do not depend on the data: one for all trials
        xp, cp = predict(np.zeros(4), cov, gap, sigma, 1.0)
        f = np.eye(4)
        f[0, 1] = f[2, 3] = gap
        _, cov, _, _ = update(xp, cp, np.zeros(2), r)
        h = np.zeros((2, 4))
        h[0, 0] = h[1, 2] = 1.0
        gain = cp @ h.T @ np.linalg.inv(h @ cp @ h.T + r)
        xf = x @ f.T
        x = xf + (z - xf[:, [0, 2]]) @ gain.T
        mse.append(np.mean(np.sum((x[:, [0, 2]] - p) ** 2, axis=1)))
    bound = pcrlb(det_t, np.broadcast_to(r, (len(det_t), 2, 2)).copy(), det_t,
                  sigma**2 * 1.0, vs)
    trace = bound[:, 0, 0] + bound[:, 2, 2]
    ratio = np.array(mse) / trace
    for k in (1, 4, 20, 40, 60):
        assert abs(ratio[k] - 1.0) < 3.0 / np.sqrt(n), (det_t[k], ratio[k])
