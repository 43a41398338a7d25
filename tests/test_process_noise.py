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
