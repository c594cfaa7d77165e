"""Angle wrapping: a scalar and an array of the same angles wrap alike, bit for bit, into (-pi, pi]
(-pi itself only where rounding puts an angle a hair beyond an odd multiple of pi there)."""

from __future__ import annotations

import math

import numpy as np

from ratslam2.core.angles import wrap_angle


def _angles():
    rng = np.random.default_rng(3)
    edges = [math.pi, -math.pi, 0.0, -0.0, 3 * math.pi, -3 * math.pi, 2 * math.pi, -2 * math.pi, 1e-300,
             np.nextafter(math.pi, 4.0), np.nextafter(-math.pi, -4.0)]
    return np.concatenate([rng.normal(0.0, 10.0, 5000), rng.uniform(-1e6, 1e6, 2000), edges])


def test_a_scalar_wraps_as_the_same_angle_in_an_array_does():
    x = _angles()
    whole = wrap_angle(x)
    one_by_one = np.array([wrap_angle(float(v)) for v in x])
    assert whole.view(np.int64).tolist() == one_by_one.view(np.int64).tolist()
    assert all(type(wrap_angle(v)) is float for v in (1.0, np.float64(7.0), 4))


def test_a_wrapped_angle_is_in_the_half_open_interval_and_a_whole_number_of_turns_away():
    x = _angles()
    for v in x:
        w = wrap_angle(float(v))
        assert -math.pi <= w <= math.pi
        if w == -math.pi:  # rounding: pi - (2 pi less half an ulp) is -pi
            half_turns = float(v) / math.pi
            assert abs(half_turns - round(half_turns)) < 1e-12 and round(half_turns) % 2 == 1
        turns = (float(v) - w) / (2.0 * math.pi)
        assert abs(turns - round(turns)) < 1e-6
    assert wrap_angle(-math.pi) == math.pi and wrap_angle(math.pi) == math.pi
    assert math.isnan(wrap_angle(float("nan")))
