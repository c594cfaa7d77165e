"""The original RatSLAM's experience map: when experiences are made, loop closures, relaxation."""

import math

import numpy as np
import pytest

from baselines.ratslam.experiences import (
    CREATE_EDGE,
    CREATE_NODE,
    NO_ACTION,
    SET_NODE,
    ExperienceConfig,
    Experiences,
)
from ratslam2.core import se2

DIMS = (21, 36)


def _square_loop(n_side=10, step=0.5):
    """Increments of a closed square loop (4 sides of ``n_side`` steps, turning 90 deg at corners)."""
    inc = []
    for _ in range(4):
        inc += [(step, 0.0, 0.0)] * (n_side - 1) + [(step, 0.0, math.pi / 2)]
    return np.array(inc)


def _drive(exp, increments, bias, first_vt=0):
    """Feed biased odometry, one new template (and a peak 3 cells on) per step; returns truth."""
    truth = [np.zeros(3)]
    for k, u in enumerate(increments):
        exp.accumulate(u + bias)
        truth.append(se2.compose(truth[-1], u))
        assert exp.act(first_vt + k + 1, first_vt + k, np.array([3.0 * (k + 1) % 21, 0.0, 0.0]), k) == CREATE_NODE
    return np.array(truth)


def test_relaxation_reduces_the_loop_residual_and_the_error_of_the_map():
    exp = Experiences(ExperienceConfig(), np.zeros(3), DIMS)
    assert exp.act(0, None, np.zeros(3), 0) == CREATE_NODE  # experience 0 at the start
    inc = _square_loop()
    truth = _drive(exp, inc[:-1], bias=np.array([0.0, 0.0, 0.03]))  # heading drift
    exp.accumulate(inc[-1] + np.array([0.0, 0.0, 0.03]))
    before = exp.map.poses[: exp.map.n].copy()
    closure = se2.between(before[-1], exp.pose())  # the odometry the closure link will carry
    residual_before = np.linalg.norm(exp.pose()[:2] - before[0, :2])  # back at the start, by odometry
    error_before = np.linalg.norm(before[:, :2] - truth[:, :2], axis=1).mean()
    # the start's template again, with the peak at experience 0's cell: a loop closure
    assert exp.act(0, len(inc) - 1, exp.map.labels[0].copy(), len(inc)) == CREATE_EDGE
    assert exp.current == 0 and exp.n_closures == 1
    after = exp.map.poses[: exp.map.n]
    last = exp.map.n - 1
    residual_after = np.linalg.norm(se2.compose(after[last], closure)[:2] - after[0, :2])
    error_after = np.linalg.norm(after[:, :2] - truth[:, :2], axis=1).mean()
    assert residual_before > 1.0
    assert residual_after < 0.2 * residual_before
    assert error_after < 0.5 * error_before
    assert np.allclose(after[0], 0.0)  # the start is held


def test_an_unmoved_peak_and_unchanged_view_do_nothing_and_a_moved_peak_makes_an_experience():
    exp = Experiences(ExperienceConfig(exp_delta_pc_threshold=2.0), np.zeros(3), DIMS)
    assert exp.act(0, None, np.zeros(3), 0) == CREATE_NODE
    exp.accumulate(np.array([0.1, 0.0, 0.0]))
    assert exp.act(0, 0, np.array([1.5, 0.0, 0.0]), 1) == NO_ACTION
    assert exp.pose() == pytest.approx([0.1, 0.0, 0.0])
    assert exp.act(0, 0, np.array([2.5, 0.0, 0.0]), 2) == CREATE_NODE
    assert exp.map.n == 2 and exp.map.poses[1] == pytest.approx([0.1, 0.0, 0.0])


def test_a_known_view_far_from_its_experience_in_pose_cells_makes_a_new_one():
    exp = Experiences(ExperienceConfig(), np.zeros(3), DIMS)
    exp.act(0, None, np.zeros(3), 0)
    exp.act(1, 0, np.array([3.0, 0.0, 0.0]), 1)
    assert exp.act(0, 1, np.array([10.0, 0.0, 0.0]), 2) == CREATE_NODE  # view 0, elsewhere
    assert exp.n_closures == 0 and exp.by_template[0] == [0, 2]


def test_returning_along_an_existing_link_closes_no_new_loop():
    exp = Experiences(ExperienceConfig(), np.zeros(3), DIMS)
    exp.act(0, None, np.zeros(3), 0)
    exp.act(1, 0, np.array([3.0, 0.0, 0.0]), 1)
    assert exp.act(0, 1, np.zeros(3), 2) == SET_NODE  # 1 -> 0 is already linked (0 -> 1)
    assert exp.n_closures == 0 and exp.map.n_links == 1 and exp.current == 0


def test_bad_experience_settings_are_one_line_errors():
    with pytest.raises(ValueError, match=r"^ratslam\.experience\.exp_delta_pc_threshold must be > 0, got 0$"):
        ExperienceConfig(exp_delta_pc_threshold=0)
