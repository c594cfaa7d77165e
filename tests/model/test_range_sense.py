"""RatSLAM 2.0's range sense: the population code and when a step has a view."""

import numpy as np
import pytest

from ratslam2.core.interface import Odometry, RangeObservation, Sensor, Step
from ratslam2.model.range_sense import HOLD_S, RangeSenses, population_code
from ratslam2.model.range_slam import RangeRatSLAM2


def test_population_code_is_gaussian_tuning_per_beacon_scaled_to_unit_length():
    centres = np.array([0.0, 5.0, 10.0])
    v = population_code([4.0, 9.0], [True, False], centres, 2.0)
    raw = np.exp(-0.5 * ((4.0 - centres) / 2.0) ** 2)
    assert v[:3] == pytest.approx(raw / np.linalg.norm(raw))
    assert np.all(v[3:] == 0)


def _step(t, *readings):
    return Step(t, Odometry(0.1, 0.0, 0.0, 0.1), ranges=tuple(RangeObservation(i, r) for i, r in readings))


def test_a_view_needs_a_fresh_reading_and_three_held_beacons():
    senses = RangeSenses(4, 11, 100.0, range_bias=1.0)
    assert senses.width == pytest.approx(10.0)
    assert senses.vector(_step(0.1, (7, 21.0))) is None
    assert senses.vector(_step(0.2, (3, 31.0))) is None
    v = senses.vector(_step(0.3, (5, 41.0)))
    assert v is not None and v.shape == (44,)
    # bias removed: beacon 7 (slot 0) read 21 m, so its unit at 20 m is the most active
    assert int(np.argmax(v[:11])) == 2
    assert senses.vector(_step(0.4)) is None  # nothing new
    assert senses.vector(_step(0.3 + HOLD_S + 0.5, (5, 41.0))) is None  # the others expired


def test_the_range_estimator_uses_odometry_and_ranges_only():
    assert RangeRatSLAM2.uses == frozenset({Sensor.ODOMETRY, Sensor.RANGES})
    cfg = RangeRatSLAM2.presets["default"]
    assert cfg.senses.size == cfg.senses.rows * cfg.senses.cols and not cfg.senses.colour
