"""hmpc.core.angles: the one wrap_angle (and wrap_positive), seeded round trips and ranges;
the heading (rad from east, counter-clockwise) to course (deg from north, clockwise)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hmpc.core.angles import (
    TWO_PI,
    course_to_heading,
    heading_to_course,
    wrap_angle,
    wrap_positive,
)

RNG_SEED = 20240611


def _angles() -> np.ndarray:
    rng = np.random.default_rng(RNG_SEED)
    return np.concatenate([rng.uniform(-50.0, 50.0, 20000), rng.normal(0.0, 3.0, 20000)])


def _circular_gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Chord between the unit vectors of directions ``a`` and ``b`` (rad): 0 when equal."""
    return np.hypot(np.cos(a) - np.cos(b), np.sin(a) - np.sin(b))


def test_wrap_angle_range_and_round_trip() -> None:
    a = _angles()
    w = wrap_angle(a)
    assert w.shape == a.shape
    assert np.all((w >= -math.pi) & (w < math.pi))
    k = np.random.default_rng(RNG_SEED + 1).integers(-20, 21, a.shape)
    np.testing.assert_allclose(_circular_gap(wrap_angle(a + TWO_PI * k), w), 0.0, atol=1e-11)
    np.testing.assert_allclose(_circular_gap(w, a), 0.0, atol=1e-11)  # same direction
    np.testing.assert_array_equal(wrap_angle(w), w)  # idempotent inside the range


def test_wrap_positive_range_and_round_trip() -> None:
    a = _angles()
    w = wrap_positive(a)
    assert np.all((w >= 0.0) & (w < TWO_PI))
    k = np.random.default_rng(RNG_SEED + 2).integers(-20, 21, a.shape)
    np.testing.assert_allclose(_circular_gap(wrap_positive(a + TWO_PI * k), w), 0.0, atol=1e-11)
    np.testing.assert_allclose(_circular_gap(wrap_angle(a), w), 0.0, atol=1e-11)


def test_bearing_residual_and_fixed_points() -> None:
    residual = wrap_angle(math.radians(359.0) - math.radians(1.0))
    assert math.degrees(float(residual)) == pytest.approx(-2.0, abs=1e-12)
    assert math.degrees(float(wrap_angle(math.radians(1.0) - math.radians(359.0)))) == (
        pytest.approx(2.0, abs=1e-12))
    assert float(wrap_angle(0.0)) == 0.0
    assert float(wrap_angle(math.pi)) == -math.pi  # the range is closed below, open above
    assert float(wrap_angle(-math.pi)) == -math.pi
    assert float(wrap_positive(-math.pi / 2)) == pytest.approx(1.5 * math.pi)
    assert float(wrap_positive(TWO_PI)) == 0.0
    assert wrap_angle(1.0).shape == ()  # a scalar gives a 0-d array


def test_exact_arithmetic_of_the_former_copies() -> None:
    """Bit for bit what each former private copy computed (the digests rely on it)."""
    a = _angles()
    np.testing.assert_array_equal(wrap_angle(a), (a + np.pi) % (2 * np.pi) - np.pi)
    np.testing.assert_array_equal(wrap_angle(a), np.remainder(a + np.pi, TWO_PI) - np.pi)
    np.testing.assert_array_equal(wrap_positive(a), np.mod(a, 2.0 * math.pi))


@pytest.mark.parametrize(("heading", "course"), [
    (0.0, 90.0), (math.pi / 2, 0.0), (math.pi, 270.0), (-math.pi / 2, 180.0),
    (math.pi / 4, 45.0), (3 * math.pi / 4, 315.0), (-math.pi, 270.0), (2 * math.pi, 90.0),
])
def test_heading_to_course_compass_points(heading: float, course: float) -> None:
    """East is heading 0 and course 90; north is heading pi/2 and course 0."""
    assert float(heading_to_course(heading)) == pytest.approx(course, abs=1e-12)
    assert float(_circular_gap(course_to_heading(course), np.asarray(heading))) < 1e-15


def test_heading_course_round_trips_and_ranges() -> None:
    h = _angles()
    c = heading_to_course(h)
    assert c.shape == h.shape and np.all((c >= 0.0) & (c < 360.0))
    back = course_to_heading(c)
    assert np.all((back >= -math.pi) & (back < math.pi))
    assert np.max(_circular_gap(back, h)) < 1e-12
    cc = np.random.default_rng(RNG_SEED + 2).uniform(-720.0, 720.0, 10000)
    np.testing.assert_allclose(heading_to_course(course_to_heading(cc)), np.remainder(cc, 360.0),
                               atol=1e-9, rtol=0)
    # just below north (heading pi/2 + 1 ulp) is course 0, never 360
    assert 0.0 <= float(heading_to_course(np.nextafter(math.pi / 2, 4.0))) < 360.0
    assert heading_to_course(1.0).shape == ()
