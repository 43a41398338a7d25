"""Chapter 6's stability test with a command delay (hmpc.analysis.delay_stability)."""

from __future__ import annotations

import numpy as np
import pytest

from hmpc.analysis.delay_stability import (
    arc,
    converged_fraction,
    delay_margin,
    follow_delayed,
    start_grid,
)
from hmpc.analysis.stability import StabilityParams, follow, turn_table
from hmpc.world.dynamics import FIXED_WING_ACCELERATIONS

P = StabilityParams()
TABLE = turn_table(np.asarray(FIXED_WING_ACCELERATIONS), P)
TH0 = np.deg2rad([-150.0, -30.0, 30.0, 90.0, 150.0, 10.0])
Y0 = np.array([3000.0, -1800.0, 600.0, -600.0, 0.0, 2.0])


def test_no_delay_is_the_chapter_6_loop() -> None:
    got = follow_delayed(TH0, Y0, TABLE, P, 120, 0.0, predictive=False)
    want = follow(TH0, Y0, TABLE, P, 120)
    assert np.array_equal(got.theta, want.theta) and np.array_equal(got.y, want.y)
    assert np.array_equal(got.theta_eff[:-1], want.theta[:-1])


@pytest.mark.parametrize("d", [1.3, 3.0, 7.5])
def test_predictive_controller_is_the_undelayed_loop_shifted(d: float) -> None:
    """Sampled when its choices take effect, the predictive loop is the undelayed loop
    started from where the UAV is at d (it flew straight until then)."""
    run = follow_delayed(TH0, Y0, TABLE, P, 150, d, predictive=True)
    th_d, y_d = arc(TH0, Y0, np.zeros(len(Y0)), d, P)
    ref = follow(th_d, y_d, TABLE, P, 150)
    k = int(150 - np.ceil(d / P.dt_fixed_wing))  # choices that took effect in the horizon
    np.testing.assert_allclose(run.y_eff[:k], ref.y[:k], rtol=0, atol=1e-6)
    dth = np.angle(np.exp(1j * (run.theta_eff[:k] - ref.theta[:k])))
    assert np.max(np.abs(dth)) < 1e-9


def test_naive_delay_of_one_step_loses_convergence() -> None:
    """The heading loop is nearly dead-beat (a step's choice undoes the heading error), so
    one step of delay turns it into a growing oscillation; prediction restores it."""
    th, y = start_grid(6, 7)
    assert converged_fraction(follow_delayed(th, y, TABLE, P, 300, 0.0, False)) == 1.0
    naive = follow_delayed(th, y, TABLE, P, 300, 3.0, False)
    assert converged_fraction(naive) < 0.2
    assert np.nanmax(np.abs(naive.y[-50:])) > 20.0  # a limit cycle tens of metres wide
    assert converged_fraction(follow_delayed(th, y, TABLE, P, 300, 3.0, True)) == 1.0


def test_delay_margin_between_zero_and_one_step() -> None:
    th, y = start_grid(4, 5)
    m = delay_margin(TABLE, P, th, y, 300, step_s=0.5, max_s=3.0)
    assert 0.0 <= m < P.dt_fixed_wing
