"""A fix after a long coast (issue 31, item 2): with ``tracker.fix_covariance =
"expected"`` R is its expectation over the predicted position, so a close fix cannot
collapse a coasted track's covariance (manoeuvring-emitters, seed 311, emitter 2)."""

from __future__ import annotations

import numpy as np
import pytest

import hmpc
from hmpc.sensors.es.model import SensorModel


def test_expected_covariance_is_r_times_the_expected_squared_range() -> None:
    """R = r^2 M(theta), and E|delta + e|^2 = |delta|^2 + tr P for e ~ N(0, P): a Monte
    Carlo of r^2 agrees to 1 %, and P = 0 gives R itself."""
    es = SensorModel(detection_range=4e4, bearing_sigma=np.radians(5.0), range_sigma_frac=0.2)
    delta = np.array([600.0, 300.0])
    p = np.array([[4e5, 1e5], [1e5, 2e5]])
    assert np.array_equal(es.expected_covariance(delta, np.zeros((2, 2))),
                          es.covariance(delta))
    rng = np.random.default_rng(0)
    e = rng.multivariate_normal(np.zeros(2), p, size=200_000)
    mc = np.mean(np.sum((delta + e) ** 2, axis=1))
    scale = es.expected_covariance(delta, p)[0, 0] / es.covariance(delta)[0, 0]
    assert scale == pytest.approx(mc / float(delta @ delta), rel=0.01)


@pytest.mark.slow
def test_seed_311_reacquisition_does_not_collapse_the_covariance() -> None:
    """Emitter 2 comes back on at 1,100 s after a 2.2 km coast; UAV 4's fix at 1,101.68 s
    measures 366 m for a true 717 m.  With R at the prediction (the default) sqrt(tr P)
    drops to 62 m while the error is 354 m: NEES 194.  With R's expectation over the
    prediction the NEES stays below 30 over the re-acquisition (1,100-1,130 s)."""
    scn = hmpc.load_scenario("manoeuvring-emitters").with_overrides(seed=311,
                                                                   duration_s=1140.0)

    def worst(mode: str) -> float:
        res = hmpc.simulate(scn.with_overrides(**{"tracker.fix_covariance": mode}))
        q = res.track_quality()[2]
        t = res.recording.tracks["t"][q.rows]
        return float(np.nanmax(q.nees[(t > 1100.0) & (t < 1130.0)]))

    assert worst("predicted") > 150.0  # the collapse, reproduced
    assert worst("expected") < 30.0


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "issue 31 item 3, open: on seed 328 emitter 1's NEES stays above its 95 % band for "
    "279 s in its first 800 s, through and after the 400-460 s turn (target: at most 60 s). "
    "On seeds 301-320 such stretches were diagnosed (docs/tracking.md) as the IMM's stop "
    "mode, which resets the velocity to zero, holding the probability while the truth keeps "
    "the velocity its noise built up, and the quiet cv mode retaking the probability too "
    "soon after a turn. Once fixed this passes, and so fails as a strict xfail."))
def test_seed_328_stays_consistent_through_the_turn() -> None:
    scn = hmpc.load_scenario("manoeuvring-emitters").with_overrides(seed=328,
                                                                     duration_s=800.0)
    e1 = next(e for e in hmpc.simulate(scn).summary()["emitters"] if e["id"] == 1)
    assert e1["nees_above_band_max_s"] <= 60.0
