"""The interface's anonymous landmark readings: ids withheld by restrict_step, associations checked."""

import numpy as np
import pytest

from ratslam2.core.contract import synthetic_episode
from ratslam2.core.interface import (
    Estimate,
    LandmarkObservation,
    Pose2,
    Sensor,
    Step,
    restrict_step,
)


def _step_with_landmarks():
    ep = synthetic_episode(10, 0)
    s = next(s for s in ep.steps if len(s.landmarks) >= 2)
    return Step(s.t, s.odometry, np.zeros((2, 3, 3), dtype=np.uint8), s.landmarks)


def test_anonymous_landmarks_keep_every_reading_but_no_id():
    full = _step_with_landmarks()
    anon = restrict_step(full, frozenset({Sensor.ODOMETRY, Sensor.ANONYMOUS_LANDMARKS}))
    assert [o.id for o in anon.landmarks] == [None] * len(full.landmarks)
    assert [(o.range, o.bearing) for o in anon.landmarks] == [(o.range, o.bearing) for o in full.landmarks]
    assert anon.image is None and anon.odometry == full.odometry
    # an estimator that takes both is given the ids
    both = restrict_step(full, frozenset({Sensor.ODOMETRY, Sensor.LANDMARKS, Sensor.ANONYMOUS_LANDMARKS}))
    assert both.landmarks == full.landmarks
    # already anonymous readings pass through unchanged
    assert restrict_step(anon, frozenset({Sensor.ODOMETRY, Sensor.ANONYMOUS_LANDMARKS})) is anon


def test_a_reading_may_have_no_id():
    obs = LandmarkObservation(None, 2.0, 0.5)
    assert obs.id is None
    assert LandmarkObservation(3.0, 2.0, 0.5).id == 3


def test_estimate_associations_hold_ints_or_none():
    e = Estimate(Pose2(0, 0, 0), associations=[np.int64(2), None])
    assert e.associations == (2, None) and type(e.associations[0]) is int
    assert Estimate(Pose2(0, 0, 0)).associations is None
    with pytest.raises(ValueError, match="Estimate.associations must hold int or None"):
        Estimate(Pose2(0, 0, 0), associations=(1.5,))


def test_the_package_re_exports_what_an_estimator_is_written_with():
    import ratslam2
    from ratslam2.core import contract, interface, setup

    for name in ("Estimate", "Estimator", "EstimatorFamily", "LandmarkObservation", "NotResetError", "Odometry",
                 "Pose2", "RangeObservation", "Sensor", "Step"):
        assert getattr(ratslam2, name) is getattr(interface, name), name
    for name in ("CameraSetup", "LandmarkSensorSetup", "OdometryNoise", "RangeSensorSetup", "SensorSetup"):
        assert getattr(ratslam2, name) is getattr(setup, name), name
    assert ratslam2.check_estimator is contract.check_estimator
    assert sorted(ratslam2.__all__) == sorted(n for n in ratslam2.__all__ if hasattr(ratslam2, n))
