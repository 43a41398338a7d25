"""``numerics.kernels = "numba"`` for the fixed-wing look-ahead
(:mod:`hmpc.kernels.numba.lookahead`) against the numpy reference.

Tolerance.  The compiled arcs are eq. (5.1) with the reference's arithmetic, except that
the C library's ``sin``, ``cos`` and ``hypot`` may differ from numpy's in the last bit: a
point at coordinates up to ~1e5 m moves by a few ulp (~1e-11 m) per update, ~1e-10 m over
N_s = 7.  Every compiled clearance test asks for ``KERNEL_TOLERANCE_M`` = 1e-6 m more than
the reference's, so (i) whatever the kernel admits, the reference admits (asserted
everywhere: the no-fly-zone guarantee); (ii) they differ only where an arc passes within
1e-6 m of an inflated zone, which random real states do not produce, so on random states
the answers are asserted equal (for a margin above every chord's sagitta; below it the
reference's chord margin depends on the batch of states it tests together, and the
kernel takes the largest, so it may reject a few more: at most 2 % asserted); (iii) an
arc placed 0.5e-6 m outside the inflated zone is admitted by the reference and rejected
by the kernel (the direction of the tolerance).
The compiled geometry (chords against circles and polygons, signed distances, loiter
circles) is compared with :mod:`hmpc.core.geometry` and :mod:`hmpc.control.terminal` on random
inputs away from their thresholds by more than 1e-9 m (distances: within 1e-9 m).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import hmpc
from hmpc.control.fixed_wing import FixedWingController, LookaheadParams, admissible_options
from hmpc.control.lookahead import arc_margin
from hmpc.control.terminal import LoiterSet, loiter_clear
from hmpc.core.geometry import Zones, distance_to_zones, make_zones, segments_intersect
from hmpc.kernels.numba import lookahead as kn  # noqa: E402
from hmpc.sim.assembly import assemble
from hmpc.world.dynamics import FIXED_WING_ACCELERATIONS, FixedWingDynamics, UavState
from reference.backend import load_reference

SRC = str(Path(__file__).resolve().parents[1] / "src")
TOL = kn.KERNEL_TOLERANCE_M


def _zones(with_polygons: bool = True) -> Zones:
    """Overlapping circles (a notch), a separate circle, a convex and a concave polygon."""
    circles = [(0.0, 0.0, 3000.0), (4000.0, 500.0, 2500.0)]
    polys = []
    if with_polygons:
        polys = [[(9000.0, -3000.0), (13000.0, -2500.0), (12000.0, 1500.0), (9500.0, 800.0)],
                 [(-9000.0, 6000.0), (-4000.0, 6000.0), (-4000.0, 10000.0), (-5000.0, 10000.0),
                  (-5000.0, 7000.0), (-8000.0, 7000.0), (-8000.0, 10000.0), (-9000.0, 10000.0)]]
    return make_zones([("A", circles, []), ("B", [(2000.0, 9000.0, 1500.0)], polys)])


def _states(rng: np.random.Generator, zones: Zones, n: int, margin: float,
            within: float = 600.0) -> UavState:
    """Random states within ``within`` m of a zone, outside every zone inflated by the
    margin (positions in the zones' bounding box grown by 3 km).
    """
    c = zones.circles
    pts = np.concatenate([c[:, :2] - c[:, 2:], c[:, :2] + c[:, 2:], *zones.polygons])
    lo, hi = pts.min(axis=0) - 3000.0, pts.max(axis=0) + 3000.0
    pos = []
    while len(pos) < n:
        p = rng.uniform(lo, hi)
        d = float(distance_to_zones(zones, p))
        if margin + 5.0 < d < within:
            pos.append(p)
    heading = rng.uniform(-np.pi, np.pi, n)
    speed = rng.choice([25.0, 30.0, 35.0], n)
    return UavState(pos=np.array(pos), heading=heading, speed=speed, accel=np.zeros(n))


def _look(terminal: bool = True, n_steps: int = 7) -> LookaheadParams:
    subset = np.array([0.0, 5.0, -5.0])
    loiter = LoiterSet(np.array([-5.0, 5.0]), chord_time=1.0) if terminal else None
    return LookaheadParams(variant="dfs", n_steps=n_steps, subset=subset, terminal=loiter)


@pytest.mark.parametrize("terminal", [True, False])
@pytest.mark.parametrize("with_polygons", [True, False])
def test_random_states_same_admissibility(terminal: bool, with_polygons: bool) -> None:
    rng = np.random.default_rng(13 + 2 * terminal + with_polygons)
    zones = _zones(with_polygons)
    state = _states(rng, zones, 30, 10.0)
    dyn = FixedWingDynamics(cruise_speed=state.speed, accelerations=FIXED_WING_ACCELERATIONS,
                            update_interval=3.0)
    look = _look(terminal)
    for margin in (10.0, 5.0, 0.0):  # 0: the chords' sagitta is the margin
        ref = admissible_options(state, dyn, zones, margin, look)[2]
        new = admissible_options(state, dyn, zones, margin, replace(look, kernels="numba"))[2]
        assert not np.any(new & ~ref)  # never admits what the reference rejects
        if margin > 1.0:  # above every sagitta (0.9 m at 35 m/s, 25 m/s, 5 m/s^2)
            assert np.array_equal(new, ref)
        else:
            # below it, the reference's chord margin is its batch's sagitta, which depends
            # on the speeds of the other states in the batch; the kernel uses the largest
            # (all speeds here), so it may reject a few more
            assert np.count_nonzero(new != ref) <= 0.02 * ref.size
        # the comparison is not vacuous: both answers occur, and some UAV is split
        assert ref.any() and not ref.all()
        assert np.any(ref.any(axis=1) & ~ref.all(axis=1))


def test_tolerance_direction_on_a_grazing_arc() -> None:
    zones = make_zones([("Z", [(0.0, 0.0, 1000.0)], [])])
    dyn = FixedWingDynamics(cruise_speed=np.array([30.0]), accelerations=np.array([0.0]),
                            update_interval=3.0)
    look = LookaheadParams(variant="dfs", n_steps=1, subset=np.array([0.0]))
    fast = replace(look, kernels="numba")

    def both(y0: float) -> tuple[bool, bool]:
        # straight east over the top of the circle: the closest chord point is (0, y0)
        st = UavState(pos=np.array([[-45.0, y0]]), heading=np.zeros(1), speed=np.array([30.0]),
                      accel=np.zeros(1))
        return (bool(admissible_options(st, dyn, zones, 10.0, look)[2][0, 0]),
                bool(admissible_options(st, dyn, zones, 10.0, fast)[2][0, 0]))

    assert both(1010.0 + 0.5 * TOL) == (True, False)  # within the tolerance: kernel rejects
    assert both(1010.0 + 2.0 * TOL) == (True, True)
    assert both(1010.0 - 1e-3) == (False, False)


def test_chords_against_segments_intersect() -> None:
    rng = np.random.default_rng(3)
    zones = _zones()
    circles, edges, start, box = kn._zone_data(zones)
    a = rng.uniform([-12000.0, -6000.0], [16000.0, 13000.0], (3000, 2))
    b = a + rng.normal(0.0, 400.0, (3000, 2))
    b[:50] = a[:50]  # degenerate chords: points
    for m in (10.0, 0.7):
        ref = segments_intersect(zones, a, b, m)
        # away from the threshold: both tests at m -+ 1e-9 agree with the reference
        lo = segments_intersect(zones, a, b, m - 1e-9)
        hi = segments_intersect(zones, a, b, m + 1e-9)
        settled = lo == hi
        new = np.array([kn._chord_hits(*a[i], *b[i], circles, edges, start, box, m)
                        for i in range(len(a))])
        assert np.array_equal(new[settled], ref[settled])
        assert 100 < ref.sum() < len(a) - 100 and settled.mean() > 0.99


def test_distance_and_loiter_against_reference() -> None:
    rng = np.random.default_rng(4)
    zones = _zones()
    circles, edges, start, _ = kn._zone_data(zones)
    p = rng.uniform([-12000.0, -6000.0], [16000.0, 13000.0], (2000, 2))
    ref = distance_to_zones(zones, p)
    new = np.array([kn._distance(x, y, circles, edges, start) for x, y in p])
    assert np.all(np.abs(new - ref) <= 1e-9)
    assert np.any(ref < 0) and np.any(ref > 0)
    loiter = LoiterSet(np.array([-5.0, 5.0]), chord_time=1.0)
    v = 30.0 * np.column_stack([np.cos(th := rng.uniform(-np.pi, np.pi, len(p))), np.sin(th)])
    ref_l = loiter_clear(zones, p, v, loiter, 10.0)
    new_l = np.array([kn._loiter_ok(*p[i], *v[i], loiter.accelerations, 1.0, 10.0, circles,
                                    edges, start, 0.0) for i in range(len(p))])
    strict = np.array([kn._loiter_ok(*p[i], *v[i], loiter.accelerations, 1.0, 10.0, circles,
                                     edges, start, TOL) for i in range(len(p))])
    assert np.array_equal(new_l, ref_l)
    assert not np.any(strict & ~ref_l)
    assert 100 < ref_l.sum() < len(p) - 100


def test_margin_bound_bounds_every_batch() -> None:
    rng = np.random.default_rng(6)
    speed = rng.uniform(20.0, 40.0, 30)
    vel = speed[:, None] * np.array([1.0, 0.0])
    acc = np.array([0.0, 5.0, -5.0, 2.5])
    for margin in (0.0, 0.3, 10.0):
        bound = kn.margin_bound(speed, acc, 1.0, margin)
        assert bound == pytest.approx(arc_margin(vel, acc, 1.0, margin), rel=0, abs=0)
        for _ in range(20):  # any batch of these states and controls
            rows = rng.choice(30, rng.integers(1, 30), replace=False)
            a = rng.choice(acc, len(rows))
            assert arc_margin(vel[rows], a, 1.0, margin) <= bound


def test_thesis_5_5_ticks_same_admissibility() -> None:
    scn = load_reference("thesis-5.5")
    ctl = assemble(scn.with_overrides(**{"numerics.kernels": "numba"})).controller
    assert isinstance(ctl, FixedWingController) and ctl.lookahead.kernels == "numba"
    ref_look = replace(ctl.lookahead, kernels="numpy")
    rng = np.random.default_rng(8)
    # random states near the thesis's zones (the concave notch among them)
    state = _states(rng, ctl.zones, 40, ctl.params.nfz_margin, within=400.0)
    for m in (ctl.params.nfz_margin, 0.5 * ctl.params.nfz_margin):
        ref = admissible_options(state, ctl.dynamics, ctl.zones, m, ref_look)[2]
        new = admissible_options(state, ctl.dynamics, ctl.zones, m, ctl.lookahead)[2]
        assert np.array_equal(new, ref) and ref.any() and not ref.all()



@pytest.mark.slow
def test_closed_loop_thesis_5_5() -> None:
    base = load_reference("thesis-5.5").with_overrides(duration_s=300.0)
    ref = hmpc.simulate(base)
    new = hmpc.simulate(base.with_overrides(**{"numerics.kernels": "numba"}))
    a, b = ref.summary(), new.summary()
    assert b["nfz_intrusions"] == 0
    # the same admissible options, crossings within ~1e-14 s: the same flight to rounding
    n_a = len(ref.recording.detections["emitter"])
    n_b = len(new.recording.detections["emitter"])
    assert abs(n_a - n_b) <= max(2, 0.01 * n_a)
    for ua, ub in zip(a["uavs"], b["uavs"], strict=True):
        assert ub["path_length_m"] == pytest.approx(ua["path_length_m"], rel=1e-6)
