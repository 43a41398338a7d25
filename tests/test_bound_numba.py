"""The PCRLB's recursion compiled (hmpc.kernels.numba.bound, ``numerics.kernels = "numba"``)
against the numpy reference (hmpc.bounds.pcrlb.pcrlb).

The compiled recursion sums the same products in a fixed order without FMA, skips F's exact
zeros and ones, and inverts the Woodbury form's 2 x 2 by its adjugate: a few ulp per step.
The recursion is a Kalman filter's covariance, which contracts, so the differences do not
grow along a run.  Each entry is compared relative to ``sqrt(P_ii P_jj)`` (the scale of a
covariance entry, since off-diagonal ones can be near 0): measured up to 1.4e-13 on these
geometries, asserted 1e-11.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import hmpc
from hmpc.bounds.pcrlb import pcrlb
from hmpc.sensors.es.model import BearingOnlySensor, SensorModel
from reference.backend import load_reference

RTOL = 1e-11


def _rel(got: np.ndarray, ref: np.ndarray) -> float:
    ok = np.isfinite(ref[:, 0, 0])
    assert np.array_equal(np.isnan(got), np.isnan(ref))
    d = np.sqrt(np.einsum("nii->ni", ref[ok]))
    return float((np.abs(got[ok] - ref[ok]) / (d[:, :, None] * d[:, None, :])).max())


def _geometry(seed: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Detection times (with same-time pairs and long gaps), emitter-minus-UAV offsets, and
    sample times before, between, on and after them."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.exponential(2.0, n))
    t[rng.integers(1, n, n // 10)] = 0.0
    t = np.maximum.accumulate(np.concatenate([[5.0], 5.0 + np.cumsum(np.diff(t) * (t[1:] > 0))]))
    t[n // 2:] += 300.0  # a long gap
    ang = np.cumsum(rng.normal(0, 0.05, n))
    rng_m = rng.uniform(2e3, 4e4, n)
    delta = np.stack([rng_m * np.cos(ang), rng_m * np.sin(ang)], -1)
    samples = np.sort(np.concatenate([rng.uniform(0.0, t[-1] + 100.0, 200), t[::7]]))
    return t, delta, samples


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("q", [0.0, 1e-4, 0.5])
def test_compiled_recursion_matches_the_reference(seed: int, q: float) -> None:
    t, delta, samples = _geometry(seed, 400)
    cov = SensorModel(40e3, np.deg2rad(3.0), 0.1).covariance(delta)
    ref = pcrlb(t, cov, samples, q, 5.0)
    got = pcrlb(t, cov, samples, q, 5.0, kernels="numba")
    assert _rel(got, ref) < RTOL
    assert np.isnan(got[samples < t[0]]).all() and np.isfinite(got[samples >= t[0]]).all()


@pytest.mark.parametrize("seed", [3, 4])
def test_compiled_woodbury_update_matches_the_reference(seed: int) -> None:
    """Bearing-only: rank-one information after the first detection (det_info)."""
    t, delta, samples = _geometry(seed, 300)
    sensor = BearingOnlySensor(40e3, np.deg2rad(2.0))
    cov, info = sensor.covariance(delta), sensor.information(delta)
    ref = pcrlb(t, cov, samples, 1e-4, 5.0, det_info=info)
    got = pcrlb(t, cov, samples, 1e-4, 5.0, det_info=info, kernels="numba")
    assert _rel(got, ref) < RTOL


def test_compiled_recursion_with_manoeuvre_windows_and_edge_cases() -> None:
    t, delta, samples = _geometry(5, 200)
    cov = SensorModel(40e3, np.deg2rad(3.0), 0.1).covariance(delta)
    windows = [(t[20], t[40] + 1.0, 0.3), (t[150], t[-1] + 50.0, 2.0)]
    ref = pcrlb(t, cov, samples, 1e-4, 5.0, q_windows=windows)
    got = pcrlb(t, cov, samples, 1e-4, 5.0, q_windows=windows, kernels="numba")
    assert _rel(got, ref) < RTOL
    # one detection: its own covariance and the prior, bit for bit (no arithmetic)
    one = pcrlb(t[:1], cov[:1], t[:1], 0.0, 5.0, kernels="numba")
    assert np.array_equal(one, pcrlb(t[:1], cov[:1], t[:1], 0.0, 5.0))
    none = pcrlb(t[:0], cov[:0], samples, 0.0, 5.0, kernels="numba")
    assert none.shape == (len(samples), 4, 4) and np.isnan(none).all()


@pytest.mark.slow
def test_summary_with_compiled_kernels_differs_only_by_the_bound_rounding() -> None:
    """The run summary's bound metrics from the compiled recursion against the reference's
    on the same recording (the fast options' run of thesis-4.6.1, 600 s)."""
    fast = load_reference("thesis-4.6.1").with_overrides(**{
        "duration_s": 600.0, "numerics.kernels": "numba",
        "numerics.uav_positions": "closed-form", "numerics.crossings": "incremental"})
    res = hmpc.simulate(fast)
    ref_scn = fast.with_overrides(**{"numerics.kernels": "numpy"})
    ref = dataclasses.replace(res, scenario=ref_scn)
    a, b = res.summary(), ref.summary()
    worst = 0.0
    n_bound = 0
    for ea, eb in zip(a["emitters"], b["emitters"], strict=True):
        assert ea.keys() == eb.keys()
        for k in ea:
            if isinstance(ea[k], float) and eb[k] != 0.0:
                worst = max(worst, abs(ea[k] - eb[k]) / abs(eb[k]))
                n_bound += "pcrlb" in k
            elif "pcrlb" not in k:
                assert ea[k] == eb[k], k
    assert n_bound >= 2 and worst < RTOL
    qa, qb = res.track_quality(), ref.track_quality()
    for k in qa:
        np.testing.assert_allclose(qa[k].pcrlb_m, qb[k].pcrlb_m, rtol=RTOL)
        assert np.array_equal(qa[k].nees, qb[k].nees)
