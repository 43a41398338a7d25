"""Stone Soup cross-validation (issue 32, item 1, in part): on identical fixes, Stone Soup's
own KalmanPredictor and KalmanUpdater with hmpc's motion model give hmpc's filter, and
Stone Soup's OSPAMetric gives hmpc's OSPA.

Tolerances.  Both run the same equations in double precision but not the same arithmetic:
hmpc updates the covariance in Joseph form and symmetrises it, Stone Soup uses
``P - K S K^T``; each update loses about 1e-16 relative per operation, amplified by the
condition number of S (the 2 km prior against a 50 m cross-range sigma: up to about 1e6
here), so each update may differ by ~1e-10 of the covariance's scale sqrt(P_ii P_jj); the
differences do not grow from update to update (the filter forgets), so the tests allow
1e-9 of the scale (measured: 9e-13; an entry near zero by cancellation agrees in absolute
terms, not relative ones), and rtol 1e-9 with atol 1e-6 m on the states (positions of
1e4 m).  The fixes' times are multiples of 1/4 s: with times that whole microseconds do not
hold, Stone Soup's datetimes alone moved the covariance by 8e-8 of its scale.

The bearing-only EKF and iterated EKF (:class:`hmpc.sensors.bearing.filter.BearingEkfTracker`,
:func:`hmpc.tracking.iekf.iekf_update`) against Stone Soup's ExtendedKalmanUpdater and
IteratedKalmanUpdater with its Cartesian2DToBearing: the tolerances are derived where those
tests are (below the linear tests), and Stone Soup has no IMM to check hmpc's against
(:func:`test_stone_soup_has_no_imm_to_check_hmpcs_against`).
"""

from __future__ import annotations

import datetime as dt
import importlib.util
from typing import Any, NamedTuple

import numpy as np
import pytest

pytest.importorskip("stonesoup")

from stonesoup.metricgenerator.ospametric import OSPAMetric  # noqa: E402
from stonesoup.models.measurement.nonlinear import Cartesian2DToBearing  # noqa: E402
from stonesoup.predictor.kalman import KalmanPredictor  # noqa: E402
from stonesoup.types.angle import Bearing  # noqa: E402
from stonesoup.types.array import StateVector  # noqa: E402
from stonesoup.types.detection import Detection  # noqa: E402
from stonesoup.types.groundtruth import GroundTruthState  # noqa: E402
from stonesoup.types.hypothesis import SingleHypothesis  # noqa: E402
from stonesoup.types.state import State  # noqa: E402
from stonesoup.updater.kalman import (  # noqa: E402
    ExtendedKalmanUpdater,
    IteratedKalmanUpdater,
    KalmanUpdater,
)

from hmpc.interop import stonesoup as ss  # noqa: E402
from hmpc.metrics.ospa import ospa  # noqa: E402
from hmpc.sensors.bearing.filter import BearingEkfTracker, bearing_update  # noqa: E402
from hmpc.tracking.kalman import predict, update  # noqa: E402


def _fixes(rng: np.random.Generator, n: int) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(t, z, R): a bearing-range-like fix every 1-6 s, elongated R (range 20 %).

    The times are multiples of 1/4 s: Stone Soup's timestamps are datetimes of whole
    microseconds, so any other time would change its prediction interval by up to 0.5 us
    (1e-8 of the covariance's scale), which is not the arithmetic compared here.
    """
    out, t = [], 0.0
    truth = np.array([20000.0, 3.0, 30000.0, -2.0])
    for _ in range(n):
        t += round(float(rng.uniform(1.0, 6.0)) * 4) / 4
        pos = truth[[0, 2]] + t * truth[[1, 3]]
        ang = rng.uniform(0, np.pi)
        rot = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
        R = rot @ np.diag([rng.uniform(500, 3000) ** 2, rng.uniform(50, 300) ** 2]) @ rot.T
        out.append((t, pos + rng.multivariate_normal([0, 0], R), R))
    return out


@pytest.mark.parametrize("sigma_a", [0.01, 1.0])
def test_stone_soup_kalman_with_hmpcs_model_is_hmpcs_filter(sigma_a: float) -> None:
    rng = np.random.default_rng(7)
    fixes = _fixes(rng, 40)
    x = np.array([19000.0, 0.0, 31000.0, 0.0])
    P = np.diag([2000.0**2, 20.0**2, 2000.0**2, 20.0**2])
    predictor = KalmanPredictor(ss.transition_model(sigma_a))
    updater = KalmanUpdater(measurement_model=None)
    state = ss.to_state(x, P, 0.0)
    t_prev = 0.0
    worst = 0.0
    for t, z, R in fixes:
        x, P = predict(x, P, t - t_prev, sigma_a)
        x, P, _, _ = update(x, P, z, R)
        t_prev = t
        det = ss.to_detection(z, R, t, uav=1)
        pred = predictor.predict(state, timestamp=det.timestamp)
        state = updater.update(SingleHypothesis(pred, det))
        xs, ps, ts = ss.from_state(state)
        assert ts == t  # a multiple of 1/4 s survives the datetime exactly
        np.testing.assert_allclose(xs, x, rtol=1e-9, atol=1e-6)
        scale = np.sqrt(np.outer(np.diag(P), np.diag(P)))  # |P_ij| <= sqrt(P_ii P_jj)
        worst = max(worst, float(np.max(np.abs(ps - P) / scale)))
    assert worst < 1e-9


def test_stone_soups_constant_velocity_differs_by_design() -> None:
    """Stone Soup's ConstantVelocity is continuous white-noise acceleration: for the same
    sigma_a^2 its position variance grows as T^3/3 where hmpc's grows as T^4/4, so the two
    differ (by T / 4 - 1 / 3 relative at T = 1 s, not a bug): what the adapter's model is for."""
    from stonesoup.models.transition.linear import (
        CombinedLinearGaussianTransitionModel,
        ConstantVelocity,
    )

    cwna = CombinedLinearGaussianTransitionModel([ConstantVelocity(1.0), ConstantVelocity(1.0)])
    q_ss = cwna.covar(time_interval=dt.timedelta(seconds=2.0))
    q_hmpc = ss.transition_model(1.0).covar(time_interval=dt.timedelta(seconds=2.0))
    assert q_ss[0, 0] == pytest.approx(2.0**3 / 3) and q_hmpc[0, 0] == pytest.approx(2.0**4 / 4)
    np.testing.assert_array_equal(
        ss.transition_model(1.0).matrix(time_interval=dt.timedelta(seconds=2.0)),
        cwna.matrix(time_interval=dt.timedelta(seconds=2.0)))


def test_conversions_round_trip() -> None:
    x = np.array([1.0, 2.0, 3.0, 4.0])
    P = np.diag([5.0, 6.0, 7.0, 8.0])
    back = ss.from_state(ss.to_state(x, P, 12.5))
    assert np.array_equal(back[0], x) and np.array_equal(back[1], P) and back[2] == 12.5
    det = ss.to_detection([10.0, 20.0], np.eye(2) * 4.0, 3.0, uav=2, emitter=1)
    assert det.metadata == {"uav": 2, "emitter": 1}
    assert det.measurement_model.mapping == (0, 2)
    np.testing.assert_array_equal(det.measurement_model.matrix(),
                                  [[1, 0, 0, 0], [0, 0, 1, 0]])
    tracks = {"t": np.array([0.0, 1.0, 2.0]), "emitter": np.array([1, 2, 1]),
              "x": np.array([1.0, 9.0, 2.0]), "vx": np.zeros(3), "y": np.array([3.0, 9.0, 4.0]),
              "vy": np.zeros(3), "pxx": np.ones(3), "pxy": np.zeros(3), "pyy": np.ones(3)}
    track = ss.track_of(tracks, 1)
    assert len(track) == 2 and track.id == "1"
    assert ss.from_state(track[-1])[0][0] == 2.0


@pytest.mark.parametrize("p", [1.0, 2.0])
def test_ospa_equals_stone_soups(p: float) -> None:
    """hmpc's OSPA against Stone Soup's OSPAMetric.compute_OSPA_distance on random sets of
    different sizes (the cutoff binds for some pairs)."""
    rng = np.random.default_rng(3)
    metric = OSPAMetric(c=500.0, p=p)
    when = ss.EPOCH
    for n, m in [(3, 3), (2, 4), (4, 1), (0, 2)]:
        a = rng.uniform(0, 1500, (n, 2))
        b = rng.uniform(0, 1500, (m, 2))
        tracks = [State(np.array([[u[0]], [0.0], [u[1]], [0.0]]), timestamp=when) for u in a]
        truths = [GroundTruthState(np.array([[v[0]], [0.0], [v[1]], [0.0]]), timestamp=when)
                  for v in b]
        # Stone Soup measures on the whole state vector: the velocities are zero in both
        got = metric.compute_OSPA_distance(tracks, truths).value
        assert ospa(a, b, 500.0, p) == pytest.approx(got, rel=1e-12, abs=1e-12)


@pytest.mark.slow
def test_stone_soup_tracker_flies_thesis_4_6_1_as_hmpcs_kalman() -> None:
    """Issue 32's "Done when": StoneSoupTracker (Stone Soup's KalmanPredictor and
    KalmanUpdater with hmpc's model, R at the predicted geometry) flies thesis-4.6.1 within
    5 % of hmpc's own Kalman RMSE on the same seed; measured: equal to 1e-8 m, and the same
    times to localize (the same filter, so the controller makes the same choices)."""
    import dataclasses

    import hmpc
    from hmpc.tracking.tracker import TrackerBase

    scn = hmpc.load_scenario("thesis-4.6.1")
    parts = hmpc.assemble(scn)
    own = parts.tracker
    assert isinstance(own, TrackerBase)  # its settings below (and for mypy)
    tracker = ss.StoneSoupTracker(sigma_a=own.sigma_a, init_velocity_sigma=own.init_velocity_sigma,
                                  timeout_s=own.timeout_s, init_r_scale=own.init_r_scale)
    theirs = hmpc.simulate(scn, parts=dataclasses.replace(parts, tracker=tracker)).summary()
    ours = hmpc.simulate(scn).summary()
    assert theirs["user_parts"] == {"tracker": "hmpc.interop.stonesoup.StoneSoupTracker"}
    assert theirs["nfz_intrusions"] == 0
    for a, b in zip(theirs["emitters"], ours["emitters"], strict=True):
        assert a["rms_error_last_300s_m"] == pytest.approx(b["rms_error_last_300s_m"], rel=0.05)
        assert a["time_to_localize_s"] == b["time_to_localize_s"]


# --- The bearing-only EKF and iterated EKF (issue 32, item 1, in part) --------------------
#
# hmpc's EKF measures a bearing only (hmpc.sensors.bearing.filter: theta = atan2(y - s_y,
# x - s_x) from the UAV at s, rad counter-clockwise from +x), R = bearing_sigma^2 constant
# (it does not depend on the geometry), updated by hmpc.tracking.iekf.iekf_update in Joseph
# form.  Its Stone Soup counterpart is Cartesian2DToBearing with mapping (0, 2) (the state
# order [x, x', y, y'] is the same), translation_offset the UAV's position and noise_covar
# [[bearing_sigma^2]]; both wrap bearing residuals to [-pi, pi) by (a + pi) mod 2 pi - pi
# (hmpc.core.angles.wrap_angle, Stone Soup's Bearing / mod_bearing), and the detections
# below cross +-pi (a UAV due east of the emitter) so the wrapping is exercised.
#
# Times.  The detections come every 1-6 s in steps of 0.25 s: the adapter's timestamps are
# datetimes, whose timedelta holds whole microseconds, so a time that is not a multiple of
# 1 us changes the prediction interval by up to 0.5 us (1e-7 of it), enough for ~1e-8 of a
# sigma between the filters (measured, uniform times: 1.1e-8 state, 1.4e-8 covariance,
# 5e-6 m); dyadic times make both filters' intervals the same double.
#
# Tolerances.  With the same Jacobian (_AnalyticBearing) the filters differ by rounding
# only: each update moves the state by a few ulp of its largest entry (3e4 m: 3.6e-12 m) and
# the covariance by a few eps of its scale sqrt(P_ii P_jj) (Joseph form against Stone
# Soup's P - K S K^T, symmetrised or not); a later update carries an earlier difference
# through a gain whose sensitivity is at most the condition number kappa of the normalised
# covariance P_ij / sqrt(P_ii P_jj) (up to 17 here).  So after N updates the tests allow
# N kappa 4 ulp(max |x|) on the state and N kappa 4 eps of the covariance's scale (times
# the linearisations per update for the iterated filter), 1.0e-8 m and 6e-13 here;
# measured: 1.1e-11 m (3 ulp of 3e4 m) and 2e-15 (iterated: 2.2e-11 m, 3e-15).
#
# Stone Soup's own Cartesian2DToBearing has no analytic Jacobian: it is the generic forward
# difference of stonesoup.functions.jacobian, the step delta = 1e8 ulp(x_i) (>= 1e-8).  Its
# error relative to |H| = 1/r is eps_H <= delta_max / (2 r) (truncation: |d^2 theta / dx^2|
# <= 1 / r^2) + 4 ulp(pi) r / delta_min (the rounding of two bearings, wrapped, over the
# step): up to 1.8e-7 at the 20-40 km ranges here (_fd_jacobian_error, checked against the
# analytic one in test_stone_soups_bearing_jacobian_is_a_forward_difference).  A relative
# error eps_H in H moves the gain P H^T / (H P H^T + R) by <= 3 eps_H, so an update's step
# K nu (a <= 4-sigma innovation) and the removed K S K^T (<= P^-) by <= 12 eps_H of the
# prior's scale; carried, not amplified, over N updates, <= 16 N max eps_H of the
# posterior's scale (16 for the prior's scale, up to 1.3 times the posterior's), 1.2e-4
# here; measured: 8.0e-8 (state, in sigmas) and 6.8e-8 (covariance).

BEARING_SIGMA = float(np.deg2rad(2.0))  # rad
UAVS = np.array([[0.0, 0.0], [45000.0, 29850.0], [10000.0, 50000.0], [40000.0, 5000.0]])  # m
"""Fixed UAV positions, m; the second is due east of the emitter: bearings near +-pi."""
EMITTER = np.array([20000.0, 3.0, 30000.0, -2.0])  # [x, x', y, y'] at t = 0, m and m/s
SIGMA_A = 0.1  # m/s^2, both filters' acceleration noise
EPS = float(np.finfo(float).eps)


def _bearings(rng: np.random.Generator, n: int) -> list[tuple[float, float, np.ndarray]]:
    """(t s, bearing rad in [-pi, pi), UAV position (2,) m): n detections of the
    constant-velocity EMITTER from the UAVS in turn, every 0.25 s x 4..24 (module comment)."""
    out, t = [], 0.0
    for k in range(n):
        t += 0.25 * float(rng.integers(4, 25))
        uav = UAVS[k % len(UAVS)]
        d = EMITTER[[0, 2]] + t * EMITTER[[1, 3]] - uav
        bearing = np.arctan2(d[1], d[0]) + BEARING_SIGMA * rng.standard_normal()
        out.append((t, float((bearing + np.pi) % (2 * np.pi) - np.pi), uav))
    return out


class _CountingBearing(Cartesian2DToBearing):
    """Stone Soup's stock bearing model (forward-difference Jacobian), counting its
    linearisations in ``_CountingBearing.linearisations`` (all instances, subclasses
    included; :func:`_filter_both` reads its change over each update)."""

    linearisations = 0

    def jacobian(self, state: Any, **kwargs: Any) -> Any:
        _CountingBearing.linearisations += 1
        return super().jacobian(state, **kwargs)


class _AnalyticBearing(_CountingBearing):
    """The bearing model with the analytic Jacobian of atan2 (rad per m; zero for the
    velocities), ``[-dy, 0, dx, 0] / r^2``, in place of the forward difference."""

    def jacobian(self, state: Any, **kwargs: Any) -> Any:
        _CountingBearing.linearisations += 1
        sv = np.asarray(state.state_vector, float)
        dx = float(sv[self.mapping[0], 0]) - float(self.translation_offset[0, 0])
        dy = float(sv[self.mapping[1], 0]) - float(self.translation_offset[1, 0])
        jac = np.zeros((1, self.ndim_state))
        jac[0, self.mapping[0]], jac[0, self.mapping[1]] = -dy / (dx * dx + dy * dy), dx / (
            dx * dx + dy * dy)
        return jac


def _bearing_model(uav: np.ndarray, cls: type = Cartesian2DToBearing) -> Any:
    """Stone Soup's bearing of state [x, x', y, y'] from a UAV at ``uav`` (2,) m, noise
    BEARING_SIGMA^2 rad^2."""
    return cls(ndim_state=4, mapping=(0, 2), noise_covar=np.array([[BEARING_SIGMA**2]]),
               translation_offset=StateVector(np.asarray(uav, float).reshape(2, 1)))


class _Step(NamedTuple):
    """One update of both filters."""

    x: np.ndarray
    """hmpc's posterior (4,), m and m/s."""
    P: np.ndarray
    """Its covariance (4, 4)."""
    xs: np.ndarray
    """Stone Soup's posterior (4,)."""
    ps: np.ndarray
    """Its covariance (4, 4)."""
    prediction: np.ndarray
    """Stone Soup's predicted state (4,) (where its first Jacobian is)."""
    uav: np.ndarray
    """The UAV's position (2,), m."""
    linearisations: int
    """Stone Soup's Jacobian evaluations in the update."""


def _filter_both(updater: Any, model_cls: type, iterations: int | list[int],
                 n: int = 40) -> list[_Step]:
    """hmpc's bearing EKF and Stone Soup's KalmanPredictor (hmpc's motion model) and
    ``updater`` with ``model_cls`` (:func:`_bearing_model`) on the same ``n`` detections
    (:func:`_bearings`, seed 11), from the same single-point initiation.

    ``iterations``: one count, hmpc's :class:`BearingEkfTracker` (``iterations``
    linearisations per update, 1 the EKF); or one count per update, the tracker's
    prediction and :func:`bearing_update` with that update's count.
    """
    dets = _bearings(np.random.default_rng(11), n)
    tracker = BearingEkfTracker(sigma_a=SIGMA_A, init_velocity_sigma=10.0, timeout_s=1e9,
                                bearing_sigma=BEARING_SIGMA,
                                iterations=iterations if isinstance(iterations, int) else 1)
    tracker.initiate(1, 0.0, np.array([21500.0, 28500.0]), np.eye(2) * 3000.0**2)
    t0, x, P = tracker.estimate(1)
    state = ss.to_state(x, P, t0)
    predictor = KalmanPredictor(ss.transition_model(SIGMA_A))
    out = []
    for k, (t, bearing, uav) in enumerate(dets):
        if isinstance(iterations, int):
            tracker.update_bearing(1, t, bearing, uav)
        else:
            xp, pp = tracker.predicted(1, t)
            xu, pu, _, _ = bearing_update(xp, pp, bearing, uav, BEARING_SIGMA, iterations[k])
            tracker.table.set_posterior(1, t, xu, pu)
        _, x, P = tracker.estimate(1)
        det = Detection(StateVector([Bearing(bearing)]), timestamp=ss.EPOCH + dt.timedelta(
            seconds=t), measurement_model=_bearing_model(uav, model_cls))
        pred = predictor.predict(state, timestamp=det.timestamp)
        before = _CountingBearing.linearisations
        state = updater.update(SingleHypothesis(pred, det))
        xs, ps, ts = ss.from_state(state)
        assert ts == t  # dyadic times: exact
        out.append(_Step(x, P, xs, ps, ss.from_state(pred)[0], uav,
                         _CountingBearing.linearisations - before))
    return out


def _differences(steps: list[_Step]) -> tuple[float, float, float, float]:
    """Over the updates: max |xs - x| (m, m/s), max |xs - x| / sqrt(P_ii) (sigmas), max
    |ps - P| / sqrt(P_ii P_jj), and max kappa, the condition number of hmpc's normalised
    covariance."""
    dx = dsig = dp = kappa = 0.0
    for s in steps:
        sd = np.sqrt(np.diag(s.P))
        scale = np.outer(sd, sd)
        dx = max(dx, float(np.max(np.abs(s.xs - s.x))))
        dsig = max(dsig, float(np.max(np.abs(s.xs - s.x) / sd)))
        dp = max(dp, float(np.max(np.abs(s.ps - s.P) / scale)))
        kappa = max(kappa, float(np.linalg.cond(s.P / scale)))
    return dx, dsig, dp, kappa


def _rounding_tolerances(steps: list[_Step], per_update: int = 1) -> tuple[float, float]:
    """(state, m and m/s; covariance, of its scale): N kappa 4 ulp(max |x|) and N kappa 4
    eps, times the linearisations ``per_update`` (module comment above the bearing tests)."""
    _, _, _, kappa = _differences(steps)
    top = max(float(np.max(np.abs(s.x))) for s in steps)
    n = len(steps) * kappa * 4 * per_update
    return n * float(np.spacing(top)), n * EPS


def _fd_jacobian_error(x: np.ndarray, uav: np.ndarray) -> float:
    """The bound on the relative error ``|H_fd - H| r`` of Stone Soup's forward-difference
    bearing Jacobian at state ``x`` (4,) seen from ``uav`` (2,) m (module comment)."""
    delta = np.maximum(1e8 * np.spacing(np.abs(x[[0, 2]])), 1e-8)
    r = float(np.hypot(x[0] - uav[0], x[2] - uav[1]))
    return float(np.max(delta)) / (2 * r) + 4 * float(np.spacing(np.pi)) * r / float(
        np.min(delta))


def test_bearing_detections_cross_the_wrap() -> None:
    """The detections of the bearing tests exercise the +-pi wrapping: some measured
    bearings lie within 0.1 rad of +pi and some of -pi."""
    bearings = np.array([b for _, b, _ in _bearings(np.random.default_rng(11), 40)])
    assert np.any(bearings > np.pi - 0.1) and np.any(bearings < -np.pi + 0.1)


@pytest.mark.parametrize("joseph", [False, True])
def test_stone_soup_ekf_with_an_analytic_jacobian_is_hmpcs_bearing_ekf(joseph: bool) -> None:
    """hmpc's bearing EKF (BearingEkfTracker, iterations 1) and Stone Soup's
    ExtendedKalmanUpdater (P - K S K^T, or its Joseph form) with Cartesian2DToBearing given
    the analytic Jacobian agree to rounding over 40 updates (module comment: N kappa 4 ulp
    of the state, N kappa 4 eps of the covariance's scale; measured 1.1e-11 m, 2e-15)."""
    steps = _filter_both(ExtendedKalmanUpdater(measurement_model=None, use_joseph_cov=joseph),
                         _AnalyticBearing, 1)
    dx, _, dp, _ = _differences(steps)
    tol_x, tol_p = _rounding_tolerances(steps)
    assert dx <= tol_x and dp <= tol_p, (dx, tol_x, dp, tol_p)


@pytest.mark.parametrize("joseph", [False, True])
def test_stone_soups_stock_bearing_model_is_hmpcs_ekf_to_its_jacobian(joseph: bool) -> None:
    """With Stone Soup's own Cartesian2DToBearing (forward-difference Jacobian) the EKFs
    agree to the Jacobian's error: 16 N max eps_H of the posterior's scale, state in sigmas
    and covariance (module comment; eps_H up to 1.8e-7 here, so 1.2e-4; measured 8.0e-8
    and 6.8e-8)."""
    steps = _filter_both(ExtendedKalmanUpdater(measurement_model=None, use_joseph_cov=joseph),
                         Cartesian2DToBearing, 1)
    _, dsig, dp, _ = _differences(steps)
    tol = 16 * len(steps) * max(_fd_jacobian_error(s.prediction, s.uav) for s in steps)
    assert dsig <= tol and dp <= tol, (dsig, dp, tol)


def test_stone_soups_bearing_jacobian_is_a_forward_difference() -> None:
    """Pins the design difference behind the test above: Stone Soup 1.9.1's
    Cartesian2DToBearing has no analytic Jacobian (the generic forward difference, step 1e8
    ulp): at states around the emitter it is exactly zero for the velocities, within
    eps_H (:func:`_fd_jacobian_error`) of hmpc's analytic one for the positions, and not
    equal to it.  When Stone Soup gives the model an analytic Jacobian, the last assertion
    fails: then the stock-model EKF test above can take the rounding tolerances."""
    from hmpc.sensors.bearing.filter import bearing_jacobian

    rng = np.random.default_rng(5)
    worst = 0.0
    for uav in UAVS:
        model = _bearing_model(uav)
        for _ in range(50):
            x = EMITTER + rng.normal(0.0, [2000.0, 10.0, 2000.0, 10.0])
            fd = np.asarray(model.jacobian(State(StateVector(x.reshape(4, 1)))), float)
            _, h = bearing_jacobian(x, uav)
            r = float(np.hypot(x[0] - uav[0], x[2] - uav[1]))
            assert fd.shape == (1, 4) and fd[0, 1] == 0.0 and fd[0, 3] == 0.0
            err = float(np.linalg.norm(fd[0] - h)) * r  # relative to |H| = 1 / r
            assert err <= _fd_jacobian_error(x, uav)
            worst = max(worst, err)
    assert worst > 1e-9  # measured: 1.3e-7, 0.78 of the bound


def _forced(iterations: int) -> Any:
    """Stone Soup's IteratedKalmanUpdater made to linearise exactly ``iterations`` (>= 2)
    times: its first update is the EKF and its loop always runs once more; with tolerance -1
    no step is small enough, and max_iterations m stops it after m + 1 more (warning that
    it did not converge)."""
    return IteratedKalmanUpdater(measurement_model=None, tolerance=-1.0,
                                 max_iterations=iterations - 2)


@pytest.mark.parametrize("iterations", [2, 3, 5])
def test_stone_soup_iterated_ekf_with_hmpcs_count_is_hmpcs_iekf(iterations: int) -> None:
    """hmpc's iterated EKF (BearingEkfTracker, ``iterations`` Gauss-Newton linearisations)
    and Stone Soup's IteratedKalmanUpdater with the analytic Jacobian, forced to the same
    count (:func:`_forced`), agree to rounding: the two iterate the same Gauss-Newton step
    x_{i+1} = x^- + K_i (z - h(x_i) - H_i (x^- - x_i)) and end with the last iterate's
    covariance (hmpc's Joseph form, Stone Soup's P - K_i S_i K_i^T); tolerance as the EKF's
    times the count; measured: up to 2.2e-11 m and 3e-15."""
    with pytest.warns(UserWarning, match="did not converge"):
        steps = _filter_both(_forced(iterations), _AnalyticBearing, iterations)
    assert all(s.linearisations == iterations for s in steps)
    dx, _, dp, _ = _differences(steps)
    tol_x, tol_p = _rounding_tolerances(steps, iterations)
    assert dx <= tol_x and dp <= tol_p, (dx, tol_x, dp, tol_p)


def test_stone_soups_iekf_stopping_rule_differs_from_hmpcs_fixed_count() -> None:
    """The iteration rules differ by design.  hmpc's IEKF runs a fixed count (``iterations``
    >= 1; 1 is the EKF); Stone Soup's IteratedKalmanUpdater linearises at least twice (its
    loop always runs once after the EKF) and stops when the Euclidean distance between
    consecutive iterates, over the whole state (m and m/s mixed), is <= tolerance (1e-6).

    Pinned three ways on the 40 updates: (1) Stone Soup's default took 3 or more
    linearisations, not the same number every update; (2) hmpc replaying Stone Soup's
    count, update by update, is Stone Soup to rounding (so the stopping rule is the only
    difference); (3) hmpc converged (20 iterations) agrees with Stone Soup's default to the
    stopping tolerance: Gauss-Newton contracts (rate rho < 1/2 here: 0.09 at most), so
    Stone Soup stops within rho / (1 - rho) 1e-6 <= 1e-6 of the fixed point, <= N 1e-6
    (m, m/s) after N updates, and its last H, at most 1e-6 m from the converged one, moves
    the covariance by <= 3 (1e-6 / r_min) of the prior's scale (up to twice the
    posterior's) per update: 4e-5 m and 1.1e-8 here; measured: 2.3e-8 m and 3.4e-11 (20
    iterations against 3-8).  Replaying the counts agrees to 7e-12 m and 2e-15."""
    default = _filter_both(IteratedKalmanUpdater(measurement_model=None), _AnalyticBearing, 1)
    counts = [s.linearisations for s in default]
    assert min(counts) >= 3 and len(set(counts)) > 1, counts
    replay = _filter_both(IteratedKalmanUpdater(measurement_model=None), _AnalyticBearing,
                          counts)
    assert [s.linearisations for s in replay] == counts
    dx, _, dp, _ = _differences(replay)
    tol_x, tol_p = _rounding_tolerances(replay, max(counts))
    assert dx <= tol_x and dp <= tol_p, (dx, tol_x, dp, tol_p)
    converged = _filter_both(IteratedKalmanUpdater(measurement_model=None), _AnalyticBearing,
                             20)
    dx, _, dp, _ = _differences(converged)
    n, tol = len(converged), 1e-6
    r_min = min(float(np.hypot(*(s.x[[0, 2]] - s.uav))) for s in converged)
    assert dx <= n * tol and dp <= n * 6 * tol / r_min, (dx, dp)


def test_stone_soups_iekf_stalls_on_its_forward_difference_jacobian() -> None:
    """Why the iterated tests give Stone Soup the analytic Jacobian: with the stock
    Cartesian2DToBearing, the forward difference's ~1e-7 relative error (eps_H) is redrawn
    at every iterate, so the iterates jitter by ~eps_H |K nu| (1e-7 of steps of hundreds of
    metres) and some updates (11 of the 40) never meet the default 1e-6 tolerance: they run
    to max_iterations (30 here, 32 linearisations) and warn.  With the analytic Jacobian
    the same updates converge in at most 8."""
    with pytest.warns(UserWarning, match="did not converge"):
        stock = _filter_both(IteratedKalmanUpdater(measurement_model=None, max_iterations=30),
                             _CountingBearing, 1)
    assert max(s.linearisations for s in stock) == 32
    analytic = _filter_both(IteratedKalmanUpdater(measurement_model=None, max_iterations=30),
                            _AnalyticBearing, 1)
    assert max(s.linearisations for s in analytic) <= 8


def test_stone_soups_iterated_joseph_covariance_is_not_the_iekfs() -> None:
    """Stone Soup 1.9.1's IteratedKalmanUpdater with ``use_joseph_cov=True`` is not an
    iterated EKF's covariance: its Joseph form recomputes H at the prediction, H_0, and
    pairs it with the last iterate's gain K_i, (I - K_i H_0) P (I - K_i H_0)^T + K_i R K_i^T
    (exactly, measured), while hmpc (and Stone Soup's default P - K_i S_i K_i^T) use H_i.
    After one update from a 3 km prior at 36 km it is 10 % of the covariance's scale off
    (0.0975 measured); the state, from K_i, agrees.  Hence the iterated tests use the
    default form; when Stone Soup pairs K_i with H_i this test fails, and the iterated
    cross-checks can add the Joseph form."""
    from hmpc.sensors.bearing.filter import bearing_jacobian

    x = np.array([21500.0, 0.0, 28500.0, 0.0])
    P = np.diag([3000.0**2, 10.0**2, 3000.0**2, 10.0**2])
    uav = UAVS[0]
    bearing = float(np.arctan2(30000.0, 20000.0))
    det = Detection(StateVector([Bearing(bearing)]), timestamp=ss.EPOCH,
                    measurement_model=_bearing_model(uav, _AnalyticBearing))
    theirs = IteratedKalmanUpdater(measurement_model=None, tolerance=np.inf,
                                   use_joseph_cov=True).update(
        SingleHypothesis(ss.to_state(x, P, 0.0), det))  # tolerance inf: 2 linearisations
    xs, ps, _ = ss.from_state(theirs)
    x2, p2, _, _ = bearing_update(x, P, bearing, uav, BEARING_SIGMA, 2)
    x1, _, _, _ = bearing_update(x, P, bearing, uav, BEARING_SIGMA, 1)
    h0, h1 = bearing_jacobian(x, uav)[1][None, :], bearing_jacobian(x1, uav)[1][None, :]
    k1 = P @ h1.T / (h1 @ P @ h1.T + BEARING_SIGMA**2)
    a = np.eye(4) - k1 @ h0
    mixed = a @ P @ a.T + BEARING_SIGMA**2 * (k1 @ k1.T)
    sd = np.sqrt(np.diag(p2))
    scale = np.outer(sd, sd)
    np.testing.assert_allclose(xs, x2, rtol=0, atol=4 * float(np.spacing(3e4)))
    assert np.max(np.abs(ps - mixed) / scale) <= 16 * EPS
    assert np.max(np.abs(ps - p2) / scale) > 0.05


def test_stone_soup_has_no_imm_to_check_hmpcs_against() -> None:
    """Stone Soup 1.9.1 (the lock's) has no interacting multiple model predictor or updater
    (no ``stonesoup.updater.imm`` or ``stonesoup.predictor.imm``, and no IMM class anywhere
    in the package), so hmpc's IMM (:mod:`hmpc.tracking.imm`) has no Stone Soup counterpart to
    cross-validate against at this version.  When the lock moves to a Stone Soup that has
    one, this test fails: add the IMM cross-check (mixing, mode probabilities, combination)
    beside the Kalman and EKF ones here, then drop or invert this test."""
    assert importlib.util.find_spec("stonesoup.updater.imm") is None
    assert importlib.util.find_spec("stonesoup.predictor.imm") is None
