"""``numerics.kernels = "numba"``: the compiled per-detection path
(:mod:`hmpc.kernels.numba.detection`) against the numpy reference (:mod:`hmpc.sensors.es.model`,
:mod:`hmpc.tracking.kalman`, :class:`hmpc.world.dynamics.UavMotion`), the option's wiring, and short
closed loops.

Tolerances.  Every compiled entry is a short chain of correctly rounded operations
(relative error ``eps`` = 2.2e-16 each) and C-library calls (``atan2``, ``hypot``, ``sin``,
``cos``: within an ulp of numpy's), the same chain as the reference up to the order of a
few sums and the exact zeros and ones of F and H that numpy multiplies and we skip.

- A matrix product's entry has the classical bound ``|fl(A B) - A B| <= gamma_n |A| |B|``,
  ``gamma_n ~ n eps`` (Higham, Accuracy and Stability, sec. 3.5).  Both codes meet it, so
  they differ by at most twice that: for the prediction ``F P F^T + Q`` (two products of
  length 4, one sum) we assert ``|dP| <= 32 eps (|F| |P| |F|^T + Q)`` entrywise.
- The update solves with S (2 x 2, SPD): LAPACK's LU against the adjugate over the
  determinant.  Both are backward stable, so the gain's relative error is ``O(kappa(S)
  eps)``, and it enters ``A P A^T + W R W^T`` linearly.  We assert
  ``|dP| <= 64 kappa(S) eps (|A| |P| |A|^T + |W| |R| |W|^T)`` entrywise.
- A measurement adds noise to a position of size ``|p|`` (up to 1e5 m) and subtracts the
  UAV's: the cancellation leaves an absolute error of a few ``eps |p|``.  We assert the fix
  within ``64 eps |p|`` (m), the bearing within ``64 eps |p| / r`` (rad) and R within
  ``64 eps |R|`` (m^2).
- A UAV's position on its arc (eq. (5.1)) within ``16 eps (|p0| + |v| |dt|)`` m.

Covariances must stay symmetric positive definite; the posterior must not exceed the prior
(``P_pred - P_upd`` positive semi-definite, to the same tolerance), and it must equal the
exact information form ``(P^-1 + H^T R^-1 H)^-1``.
"""

from __future__ import annotations

import numpy as np
import pytest

import hmpc
from hmpc.kernels.numba.detection import (  # noqa: E402
    CompiledKalmanTracker,
    CompiledSensorModel,
    fuse_nb,
    predict_nb,
    uav_position,
    update_nb,
)
from hmpc.sensors.es.model import SensorModel, measure
from hmpc.sim.assembly import assemble
from hmpc.tracking.kalman import H, predict, update
from hmpc.tracking.tracker import KalmanTracker
from hmpc.world.dynamics import UavMotion
from reference.backend import load_reference  # noqa: E402

EPS = float(np.finfo(float).eps)
ES = SensorModel(detection_range=6e4, bearing_sigma=float(np.deg2rad(5.0)),
                 range_sigma_frac=0.2)


def _spd(rng: np.random.Generator) -> np.ndarray:
    """A random SPD covariance of the state [x, x', y, y'] (m and m/s scales, correlated)."""
    scale = np.array([rng.uniform(10, 5e3), rng.uniform(0.1, 20), rng.uniform(10, 5e3),
                      rng.uniform(0.1, 20)])
    a = rng.normal(size=(4, 4))
    c = a @ a.T + 0.1 * np.eye(4)
    d = 1 / np.sqrt(np.diag(c))
    return (scale * d)[:, None] * c * (scale * d)[None, :]


def _assert_spd(p: np.ndarray) -> None:
    assert np.array_equal(p, p.T)
    np.linalg.cholesky(p)  # raises unless positive definite
    assert np.linalg.eigvalsh(p).min() > 0


def test_predict_matches_numpy_within_the_product_bound() -> None:
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(200):
        x, p = rng.normal(0, 1e4, 4), _spd(rng)
        dt, sa = float(rng.choice([0.0, rng.uniform(0, 200)])), float(rng.uniform(0, 3))
        xr, pr = predict(x, p, dt, sa)
        xn, pn = predict_nb(x, p, dt, sa, 0.0)
        f = np.array([[1, dt, 0, 0], [0, 1, 0, 0], [0, 0, 1, dt], [0, 0, 0, 1.0]])
        q = pr - f @ p @ f.T  # Q (>= 0 entrywise), to within the bound below
        bound = 32 * EPS * (np.abs(f) @ np.abs(p) @ np.abs(f).T + np.abs(q))
        assert np.all(np.abs(pn - pr) <= bound)
        assert np.all(np.abs(xn - xr) <= 32 * EPS * (np.abs(f) @ np.abs(x)))
        worst = max(worst, float(np.max(np.abs(pn - pr) / np.where(bound > 0, bound, 1))))
        _assert_spd(pn)
        if dt == 0.0:
            assert np.array_equal(pn, 0.5 * (p + p.T)) and np.array_equal(xn, x)
    assert worst < 1.0


def test_update_matches_numpy_and_the_information_form() -> None:
    rng = np.random.default_rng(2)
    for _ in range(200):
        x, p = rng.normal(0, 1e4, 4), _spd(rng)
        delta = rng.uniform(-5e4, 5e4, 2)
        r = ES.covariance(delta)
        z = x[[0, 2]] + rng.normal(0, 1e3, 2)
        xr, pr, nur, sr = update(x, p, z, r)
        xn, pn, nun, sn = update_nb(x, p, z, r)
        kappa = float(np.linalg.cond(sr))
        w = p @ H.T @ np.linalg.inv(sr)
        a = np.eye(4) - w @ H
        bound = 64 * kappa * EPS * (np.abs(a) @ np.abs(p) @ np.abs(a).T
                                    + np.abs(w) @ np.abs(r) @ np.abs(w).T)
        assert np.all(np.abs(pn - pr) <= bound)
        assert np.all(np.abs(xn - xr) <= 64 * kappa * EPS * (
            np.abs(x) + np.abs(w) @ (np.abs(z) + np.abs(x[[0, 2]]))))
        assert np.array_equal(nun, nur)
        assert np.all(np.abs(sn - sr) <= 4 * EPS * np.abs(sr))
        _assert_spd(pn)
        # the posterior never exceeds the prior, and is the exact conditioning
        gain = np.linalg.eigvalsh(p - pn).min()
        assert gain >= -np.max(bound) * 4
        exact = np.linalg.inv(np.linalg.inv(p) + H.T @ np.linalg.inv(r) @ H)
        kp = float(np.linalg.cond(p))
        assert np.allclose(pn, exact, rtol=0, atol=64 * kp * EPS * np.abs(p).max())


def test_fuse_is_predict_then_update_at_the_predicted_geometry() -> None:
    """:func:`fuse_nb` against :func:`hmpc.tracking.tracker.fuse_fix`'s steps in numpy."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        x, p = rng.normal(0, 1e4, 4), _spd(rng)
        dt, uav = float(rng.uniform(0, 30)), rng.uniform(-5e4, 5e4, 2)
        z = x[[0, 2]] + rng.normal(0, 1e3, 2)
        xp, pp = predict(x, p, dt, 1.0)
        xr, pr, _, sr = update(xp, pp, z, ES.covariance(xp[[0, 2]] - uav))
        xn, pn = fuse_nb(x, p, dt, 1.0, 0.0, z[0], z[1], uav[0], uav[1], ES.bearing_sigma,
                         ES.range_sigma_frac)
        tol = 64 * float(np.linalg.cond(sr)) * EPS
        assert np.allclose(pn, pr, rtol=tol, atol=tol * np.abs(pr).max())
        assert np.allclose(xn, xr, rtol=0, atol=tol * np.abs(xr).max())
        _assert_spd(pn)


def test_measurement_draws_the_same_normals_and_matches_numpy() -> None:
    rng = np.random.default_rng(4)
    nb = CompiledSensorModel(ES.detection_range, ES.bearing_sigma, ES.range_sigma_frac)
    for k in range(300):
        uav = rng.uniform(-1e5, 1e5, 2)
        em = uav + rng.uniform(100, 5e4) * np.array([np.cos(a := rng.uniform(0, 7)),
                                                     np.sin(a)])
        g_ref, g_nb = np.random.default_rng(k), np.random.default_rng(k)
        ref = measure(1.0, 3, 5, uav, em, ES, g_ref)
        new = nb.measure(1.0, 3, 5, uav, em, g_nb)
        # the same stream, consumed the same: the next draws agree bit for bit
        assert g_ref.standard_normal() == g_nb.standard_normal()
        scale = max(np.abs(uav).max(), np.abs(em).max())
        assert np.all(np.abs(new.z - ref.z) <= 64 * EPS * scale)
        assert abs(new.range - ref.range) <= 64 * EPS * scale
        db = np.angle(np.exp(1j * (new.bearing - ref.bearing)))
        assert abs(db) <= 64 * EPS * scale / ref.range
        assert np.all(np.abs(new.R - ref.R) <= 64 * EPS * np.abs(ref.R).max())
        assert (new.t, new.uav, new.emitter) == (1.0, 3, 5)
        _assert_spd(new.R)


def test_compiled_tracker_follows_the_numpy_tracker() -> None:
    """Forty detections of one emitter by two UAVs, through both trackers' fuse."""
    rng = np.random.default_rng(5)
    ref = KalmanTracker(1.0, 15.0, 600.0)
    nb = CompiledKalmanTracker(1.0, 15.0, 600.0, sensor=ES)
    em, t = np.array([2e4, 3e4]), 0.0
    for k in range(40):
        t += float(rng.uniform(0, 10))
        uav = np.array([1e3 * k, 5e2 * (k % 2)])
        m = measure(t, 1, 7, uav, em + 5.0 * np.array([t, 0.0]) / 60, ES, rng)
        ref.fuse(7, m, uav, ES)
        nb.fuse(7, m, uav, ES)
        if k % 3 == 0:  # a prediction asked for at this time first (the controller's)
            nb.position(7, t)
    tr, xr, pr = ref.estimate(7)
    tn, xn, pn = nb.estimate(7)
    assert tn == tr and nb.table[7].n_updates == ref.table[7].n_updates == 40
    assert np.allclose(xn, xr, rtol=1e-12, atol=1e-9)
    assert np.allclose(pn, pr, rtol=1e-10, atol=1e-10 * np.abs(pr).max())
    _assert_spd(pn)
    # predictions and the Protocol's update agree too; time order is still enforced
    assert np.allclose(nb.predicted(7, t + 30)[1], ref.predicted(7, t + 30)[1], rtol=1e-10)
    nb.update(7, t + 1, em, ES.covariance(em))
    ref.update(7, t + 1, em, ES.covariance(em))
    assert np.allclose(nb.estimate(7)[2], ref.estimate(7)[2], rtol=1e-10,
                       atol=1e-10 * np.abs(pr).max())
    with pytest.raises(ValueError, match="time order"):
        nb.fuse(7, measure(t - 5, 1, 7, uav, em, ES, rng), uav, ES)


def test_another_sensor_takes_the_reference_fusion() -> None:
    """A sensor other than the tracker's own (here a different range sigma): fuse_fix,
    i.e. R from that sensor at the predicted geometry."""
    other = SensorModel(6e4, ES.bearing_sigma, 0.05)
    rng = np.random.default_rng(6)
    ref, nb = KalmanTracker(1.0, 15.0, 600.0), CompiledKalmanTracker(1.0, 15.0, 600.0,
                                                                     sensor=ES)
    uav = np.zeros(2)
    for t in (0.0, 5.0):
        m = measure(t, 1, 2, uav, np.array([1e4, 0.0]), other, rng)
        ref.fuse(2, m, uav, other)
        nb.fuse(2, m, uav, other)
    assert np.allclose(nb.estimate(2)[2], ref.estimate(2)[2], rtol=1e-12)


@pytest.mark.parametrize("turning", [False, True])
def test_one_uav_position_matches_the_motion(turning: bool) -> None:
    rng = np.random.default_rng(7 + turning)
    for _ in range(50):
        n = 6
        hd = rng.uniform(0, 2 * np.pi, n)
        v0 = 30.0 * np.column_stack([np.cos(hd), np.sin(hd)])
        om = rng.choice([0.0, 5 / 30, -5 / 30, 5 / 480], n) if turning else None
        m = UavMotion(rng.uniform(-5e4, 5e4, (n, 2)), v0, float(rng.uniform(0, 100)), om)
        t = m.t0 + float(rng.uniform(0, 60))
        ref = m(np.array(t))[0]
        for i in range(n):
            tol = 16 * EPS * (np.abs(m.p0[i]).max() + 30.0 * (t - m.t0))
            assert np.all(np.abs(uav_position(m, i, t) - ref[i]) <= tol)

    def mine(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return m(t)

    assert np.array_equal(uav_position(mine, 2, t), ref[2])  # any other motion: indexed


def test_assembly_wires_the_kernels_only_when_asked() -> None:
    scn = load_reference("thesis-4.6.1")
    parts = assemble(scn)
    assert type(parts.sensor) is SensorModel and type(parts.tracker) is KalmanTracker
    assert parts.uav_position is None
    on = assemble(scn.with_overrides(**{"numerics.kernels": "numba"}))
    assert isinstance(on.sensor, CompiledSensorModel)
    assert isinstance(on.tracker, CompiledKalmanTracker) and on.tracker.sensor == on.sensor
    assert on.uav_position is uav_position
    # another filter: not this module's
    imm = assemble(scn.with_overrides(**{"numerics.kernels": "numba", "tracker.model": "imm"}))
    assert not isinstance(imm.tracker, KalmanTracker)


def _compare(base: hmpc.Scenario, final_tol_m: float) -> None:
    ref = hmpc.simulate(base)
    res = hmpc.simulate(base.with_overrides(**{"numerics.kernels": "numba"}))
    a, b = ref.recording.detections, res.recording.detections
    assert len(a["t"]) == len(b["t"]) > 0
    assert np.array_equal(a["uav"], b["uav"]) and np.array_equal(a["emitter"], b["emitter"])
    assert np.max(np.abs(np.asarray(a["t"]) - np.asarray(b["t"]))) <= 1e-6
    sa, sb = ref.summary(), res.summary()
    assert sb["nfz_intrusions"] == sa["nfz_intrusions"] == 0
    for ea, eb in zip(sa["emitters"], sb["emitters"], strict=True):
        assert abs(ea["final_error_m"] - eb["final_error_m"]) <= final_tol_m
        assert ea["time_to_localize_s"] == eb["time_to_localize_s"]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["thesis-4.6.1", "thesis-5.5"])
def test_closed_loop_same_detections(name: str) -> None:
    """Short closed loops (idealized, fixed wing), closed-form positions on both sides so
    that the one-UAV position is flown too: the same detections, times within 1e-6 s, final
    errors within 1e-6 m (rounding the loop has not amplified: measured ~1e-12 m)."""
    _compare(load_reference(name).with_overrides(
        duration_s=200.0, **{"numerics.uav_positions": "closed-form"}), 1e-6)


@pytest.mark.slow
def test_closed_loop_64_uav_field() -> None:
    """The 64-UAV, 32-emitter field of issue 13, 5 s simulated (about 1,300 detections)."""
    from hmpc.analysis.fields import apply_overrides, valid_field
    from hmpc.config.scenario import parse_scenario

    ov = {"dynamics.model": "fixed-wing", "controller.name": "myopic"}
    field, _ = valid_field(64, [ov], n_uavs=64, n_emitters=32, n_zones=3, notch=False,
                           size_m=80000.0, duration_s=5.0, name="field-64-fixed-wing")
    scn = parse_scenario(apply_overrides(field, ov | {
        "seed": 64, "numerics.backend": "reference", "numerics.crossings": "incremental",
        "numerics.lookahead_table": True,
        "numerics.uav_positions": "closed-form"}))
    _compare(scn, 1e-6)


def test_coincident_points_as_the_reference() -> None:
    """UAV exactly over the emitter: the compiled R is the reference's diag(var_r, var_t)
    at the 1 m floor (bearing 0), not the zero matrix."""
    from hmpc.kernels.numba.detection import covariance_nb
    from hmpc.sensors.es.model import measurement_covariance

    assert np.array_equal(covariance_nb(0.0, 0.0, 0.087, 0.35),
                          measurement_covariance(np.zeros(2), 0.087, 0.35))


def test_batch_prediction_is_predict_nb_row_by_row_bit_for_bit() -> None:
    """The recorder's end-of-run track samples (CompiledKalmanTracker.predict_many): each
    row the bits of predict_nb (the same inlined prediction), dt = 0 included."""
    rng = np.random.default_rng(21)
    n = 300
    x = rng.normal(0, 1e4, (n, 4))
    p = np.stack([_spd(rng) for _ in range(n)])
    dt = rng.choice([0.0, 1e-9, 0.5, 3.0, 60.0, 1234.5], n) * rng.uniform(0.5, 1.5, n)
    for white_s in (0.0, 2.0):  # tracker.process_noise held, white
        trk = CompiledKalmanTracker(0.7, 5.0, 600.0, white_s=white_s)
        xs, ps = trk.predict_many(dt, x, p)
        for r in range(n):
            xr, pr = predict_nb(x[r], p[r], float(dt[r]), 0.7, white_s)
            assert np.array_equal(xs[r], xr) and np.array_equal(ps[r], pr), r
    empty = trk.predict_many(np.zeros(0), np.zeros((0, 4)), np.zeros((0, 4, 4)))
    assert empty[0].shape == (0, 4) and empty[1].shape == (0, 4, 4)


@pytest.mark.slow
def test_track_samples_left_to_the_end_are_the_per_sample_predictions() -> None:
    """With the compiled tracker the recorder predicts the tracks to the sample times at the
    end of the run (Recorder.track_samples): every table of the run is the same, bit for
    bit, as with the predictions made at each sample (tracker.predicted)."""
    import dataclasses

    from hmpc.io.recorder import Recorder

    @dataclasses.dataclass
    class AtEachSample(CompiledKalmanTracker):
        predict_many = None  # type: ignore[assignment]

    scn = load_reference("thesis-4.6.1").with_overrides(**{
        "duration_s": 400.0, "numerics.kernels": "numba",
        "numerics.uav_positions": "closed-form"})
    parts = assemble(scn)
    t = parts.tracker
    assert isinstance(t, CompiledKalmanTracker)
    eager = AtEachSample(t.sigma_a, t.init_velocity_sigma, t.timeout_s,
                         init_r_scale=t.init_r_scale, sensor=t.sensor)
    a = hmpc.simulate(scn).recording
    b = hmpc.simulate(scn, parts=dataclasses.replace(parts, tracker=eager)).recording
    assert (~a.tracks["update"]).sum() > 100 and a.tracks["update"].sum() > 100
    for table in ("uavs", "emitters", "tracks", "detections"):
        ta, tb = getattr(a, table), getattr(b, table)
        assert ta.keys() == tb.keys()
        for k in ta:
            assert ta[k].dtype == tb[k].dtype and np.array_equal(ta[k], tb[k]), (table, k)
    rec = Recorder(np.arange(2), np.arange(1), track_predict=t.predict_many)
    with pytest.raises(ValueError, match="back to"):
        rec.track_samples(1.0, [(0, 2.0, np.zeros(4), np.eye(4))])


def test_positions_of_several_tracks_are_position_bit_for_bit() -> None:
    """CompiledKalmanTracker.positions (the controller's context, one compiled call): each
    row the bits of position(); an empty list; no prediction back in time."""
    rng = np.random.default_rng(23)
    trk = CompiledKalmanTracker(0.5, 5.0, 600.0, sensor=ES)
    for k in range(6):
        z = rng.normal(0, 1e4, 2)
        trk.initiate(k, float(k), z, ES.covariance(z - np.array([1e3, -2e3])))
        for t in np.sort(rng.uniform(k, 90.0, 3)):
            trk.update(k, float(t), z + rng.normal(0, 50, 2), np.diag([900.0, 400.0]))
    ids = [5, 0, 3]
    for t in (95.0, 130.25):
        pos, cov = trk.positions(ids, t)
        assert pos.shape == (3, 2) and cov.shape == (3, 2, 2)
        for r, k in enumerate(ids):
            ref_pos, ref_cov = trk.position(k, t)
            assert np.array_equal(pos[r], ref_pos) and np.array_equal(cov[r], ref_cov)
    pos, cov = trk.positions([], 95.0)
    assert pos.shape == (0, 2) and cov.shape == (0, 2, 2)
    with pytest.raises(ValueError, match="back to"):
        trk.positions(ids, 1.0)
