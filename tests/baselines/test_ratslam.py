"""The original RatSLAM end to end: the interface, bad configurations, loop closure against drift."""

import math
from dataclasses import replace

import numpy as np
import pytest

from analysis.evaluate.metrics import ate
from analysis.run.estimators import EstimatorSpec
from baselines.odometry import DeadReckoning
from baselines.ratslam import RatSLAM, RatSLAMConfig
from ratslam2.core.config import from_mapping
from ratslam2.core.contract import synthetic_episode
from ratslam2.core.interface import NotResetError, Odometry, Step
from ratslam2.core.setup import CameraSetup


def test_step_before_reset_raises_not_reset_error():
    with pytest.raises(NotResetError, match="RatSLAM.step called before reset"):
        RatSLAM().step(Step(0.0, Odometry(0.1, 0.0, 0.0)))


@pytest.mark.parametrize(
    "params, message",
    [
        ({"pose_cells": {"pc_w_i_dim": 4}}, r"ratslam\.pose_cells\.pc_w_i_dim must be odd"),
        ({"local_view": {"vt_step_match": 0}}, r"ratslam\.local_view\.vt_step_match must be an integer >= 1"),
        ({"experience": {"drift": -1.0}}, r"ratslam\.experience\.drift must be > 0"),
        ({"pose_cells.pc_dim_th": 1.5}, r"ratslam\.pose_cells\.pc_dim_th must be an integer"),
    ],
)
def test_bad_configurations_are_one_line_errors_naming_the_field(params, message):
    with pytest.raises(ValueError, match=message) as err:
        EstimatorSpec("ratslam", params=params).config()
    assert "\n" not in str(err.value)


def test_a_crop_that_does_not_fit_the_camera_is_rejected_at_reset():
    ep = synthetic_episode(5, 0)
    cfg = from_mapping(RatSLAMConfig, {"local_view": {"image_crop_x_max": 100}})
    with pytest.raises(ValueError, match=r"ratslam\.local_view: crop x \[0, 100\).*does not fit a 16 x 12 image"):
        RatSLAM(cfg).reset(ep.initial_pose, 0, ep.setup)


def _place_image(pose, cam, cell=0.5):
    """A view that depends only on the place (a 0.5 m square and the heading's quadrant)."""
    key = (int(math.floor(pose[0] / cell)), int(math.floor(pose[1] / cell)),
           int(math.floor((pose[2] + math.pi / 4) / (math.pi / 2))) % 4)
    rng = np.random.default_rng([k + 1000 for k in key])
    return rng.integers(0, 256, size=(cam.height, cam.width, 3), dtype=np.uint8)


@pytest.mark.parametrize("seed", [1, 5, 7])
def test_loop_closures_reduce_drift_against_dead_reckoning(seed):
    ep = synthetic_episode(400, seed)  # about fourteen laps of a 5 m square
    cam = CameraSetup(64, 48, math.radians(90.0))
    setup = replace(ep.setup, camera=cam)
    steps = [Step(s.t, s.odometry, _place_image(ep.truth[k], cam)) for k, s in enumerate(ep.steps)]
    out, info = {}, {}
    for est in (RatSLAM(), DeadReckoning()):
        est.reset(ep.initial_pose, 0, setup)
        estimates = [est.step(s) for s in steps]
        out[type(est).__name__] = np.array([e.pose.as_array() for e in estimates])
        info[type(est).__name__] = estimates[-1].info
    last = info["RatSLAM"]
    assert last["n_closures"] > 0
    assert last["n_templates"] < 0.5 * len(steps)  # places were recognised, not relearned
    assert ate(out["RatSLAM"], ep.truth) < 0.7 * ate(out["DeadReckoning"], ep.truth)


def test_the_final_trajectory_is_the_experience_map_after_its_last_closure():
    # the drifting laps of a 5 m square: the online estimate of a step can only use the closures
    # made by then, while the final trajectory composes every step's odometry since its
    # experience onto the map relaxed by all of them, node 0 at the true start; the steps before
    # the first closure were dead reckoning online and are pulled towards the truth after it
    ep = synthetic_episode(400, 1)
    cam = CameraSetup(64, 48, math.radians(90.0))
    setup = replace(ep.setup, camera=cam)
    steps = [Step(s.t, s.odometry, _place_image(ep.truth[k], cam)) for k, s in enumerate(ep.steps)]
    est = RatSLAM()
    est.reset(ep.initial_pose, 0, setup)
    estimates = [est.step(s) for s in steps]
    online = np.array([e.pose.as_array() for e in estimates])
    final = est.final_trajectory()
    assert final.shape == (400, 3)
    first = int(np.argmax([e.info["n_closures"] > 0 for e in estimates]))
    assert 0 < first < 200
    assert ate(final, ep.truth) < ate(online, ep.truth)
    assert ate(final[:first], ep.truth[:first]) < 0.8 * ate(online[:first], ep.truth[:first])
    np.testing.assert_allclose(final[-1], online[-1], atol=1e-9)  # the last step: the map as it is now
