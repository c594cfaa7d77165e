"""The grid loop's kidnap detector, and the contradiction both loops use."""

import math

import numpy as np

from ratslam2.core.interface import Odometry
from ratslam2.model.kidnap_streak import KidnapDetector
from ratslam2.model.sections import ContradictionConfig, RelocalisationConfig

CFG = RelocalisationConfig(enabled=True, steps=3, patience=2, consistency=0.5, consistency_heading=0.6)


def test_contradiction_is_the_larger_of_the_scaled_position_and_heading_offsets():
    assert ContradictionConfig(distance=2.5, heading=1.0).contradiction(np.array([3.0, 4.0, 0.0])) == 2.0
    assert ContradictionConfig(distance=2.5, heading=0.8).contradiction(np.array([0.3, 0.4, -1.6])) == 2.0


def test_a_streak_of_consistent_places_moving_with_the_odometry_triggers():
    det = KidnapDetector(CFG)
    odo = Odometry(0.2, 0.0, 0.0)
    place = np.array([1.0, 2.0, math.pi / 2])
    assert not det.support(place)
    for _ in range(2):
        det.move(odo)  # the candidate moves with the robot: 0.2 m along its heading (+y)
        place = place + np.array([0.0, 0.2, 0.0])
        np.testing.assert_allclose(det.candidate, place, atol=1e-12)
        reached = det.support(place + np.array([0.1, -0.1, 0.0]))  # within the consistency
        place = det.candidate
    assert reached and det.streak == 3


def test_an_inconsistent_place_starts_a_new_streak():
    det = KidnapDetector(CFG)
    det.support(np.array([1.0, 1.0, 0.0]))
    det.support(np.array([1.1, 1.0, 0.0]))
    assert det.streak == 2
    det.support(np.array([3.0, 1.0, 0.0]))  # 1.9 m away: another place
    assert det.streak == 1
    det.support(np.array([3.0, 1.0, 1.0]))  # the heading differs by 1 rad > 0.6
    assert det.streak == 1


def test_the_candidate_expires_after_patience_steps_and_clears_on_confirmation():
    det = KidnapDetector(CFG)
    det.support(np.array([1.0, 1.0, 0.0]))
    det.move(Odometry(0.0, 0.0, 0.0))
    det.move(Odometry(0.0, 0.0, 0.0))
    assert det.pending
    det.move(Odometry(0.0, 0.0, 0.0))  # the third step without support
    assert not det.pending and det.streak == 0
    det.support(np.array([1.0, 1.0, 0.0]))
    det.clear()
    assert not det.pending and det.streak == 0
