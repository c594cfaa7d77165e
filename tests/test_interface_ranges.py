"""Range readings in the interface: validation and restriction by ``uses``."""

import math

import pytest

from ratslam2.core.interface import (
    LandmarkObservation,
    Odometry,
    RangeObservation,
    Sensor,
    Step,
    restrict_step,
)
from ratslam2.core.setup import RangeSensorSetup


def test_a_range_reading_must_be_finite_and_positive():
    assert RangeObservation(2, 3).range == 3.0
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="RangeObservation.range"):
            RangeObservation(1, bad)
    with pytest.raises(ValueError, match="Step.ranges must hold RangeObservation"):
        Step(0.1, Odometry(0.1, 0.0, 0.0), ranges=(LandmarkObservation(1, 2.0, 0.0),))
    with pytest.raises(ValueError, match="RangeSensorSetup.range_sigma"):
        RangeSensorSetup(range_sigma=0.0, max_range=10.0)


def test_ranges_reach_only_an_estimator_that_uses_them():
    step = Step(0.1, Odometry(0.1, 0.0, 0.0), landmarks=(LandmarkObservation(1, 2.0, 0.1),),
                ranges=(RangeObservation(5, 3.0), RangeObservation(None, 4.0)))
    kept = restrict_step(step, frozenset({Sensor.ODOMETRY, Sensor.RANGES}))
    assert kept.ranges == step.ranges and kept.landmarks == ()
    dropped = restrict_step(step, frozenset({Sensor.ODOMETRY, Sensor.LANDMARKS}))
    assert dropped.ranges == () and dropped.landmarks == step.landmarks
    assert restrict_step(step, frozenset(Sensor)) is step
