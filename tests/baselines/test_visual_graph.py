"""Visual pose graph: a false closure does not pull the map apart, loop closures reduce drift,
a kidnap is recovered by relocalising, NotResetError, and bad configurations name the field."""

from dataclasses import replace

import numpy as np
import pytest
from rendered_views import camera_episode, panel_colours

from baselines.odometry import DeadReckoning
from baselines.place_recognition import PlaceRecognitionConfig
from baselines.visual_graph import ClosureConfig, VisualGraph, VisualGraphConfig
from ratslam2.core.config import from_mapping
from ratslam2.core.contract import synthetic_episode
from ratslam2.core.interface import NotResetError, Odometry, Pose2, Step
from ratslam2.core.setup import OdometryNoise, SensorSetup

NOISY = OdometryNoise(0.01, 0.05, 0.005, 0.05, 0.03)
# the synthetic loop is 116 steps a lap (29 a side): a wake of 10 views, runs of 3
SMALL = VisualGraphConfig(recognition=PlaceRecognitionConfig(sequence_length=3, exclude_recent=10))


def _run(est, ep):
    est.reset(ep.initial_pose, 0, ep.setup)
    out = [est.step(s) for s in ep.steps]
    return np.array([e.pose.as_array() for e in out]), out


def _errors(poses, truth):
    return np.hypot(*(poses[:, :2] - truth[:, :2]).T)


@pytest.mark.parametrize("kernel, moved", [("cauchy", False), ("none", True)])
def test_a_false_closure_moves_the_map_only_without_the_robust_kernel(kernel, moved):
    ep = synthetic_episode(40, 4)  # a straight 5 m run and a turn: the robot is far from X(0)
    vg = VisualGraph(replace(SMALL, closure=replace(SMALL.closure, kernel=kernel)))
    vg.reset(ep.initial_pose, 0, ep.setup)
    for s in ep.steps:
        vg.step(Step(s.t, s.odometry))
    before = vg.pose
    assert np.hypot(*(before[:2] - ep.initial_pose.as_array()[:2])) > 4.0
    vg.add_closure(0, (0.0, 0.0, 0.0))  # claims the robot is back at the start
    shift = float(np.hypot(*(vg.pose[:2] - before[:2])))
    assert (shift > 2.0) if moved else (shift < 0.3)


def test_loop_closures_reduce_drift_on_a_small_loop():
    colours = panel_colours(seed=5)
    ep = camera_episode(180, 3, colours, odometry_noise=NOISY)  # one and a half laps
    vg, infos = _run(VisualGraph(SMALL), ep)
    dr, _ = _run(DeadReckoning(), ep)
    assert sum(i.info["closure"] for i in infos) >= 10
    assert sum(i.info["relocalised"] for i in infos) == 0
    e_vg, e_dr = _errors(vg, ep.truth), _errors(dr, ep.truth)
    assert np.sqrt(np.mean(e_vg[120:] ** 2)) < 0.6 * np.sqrt(np.mean(e_dr[120:] ** 2))


def test_a_kidnapped_robot_relocalises_at_a_recognised_place():
    colours = panel_colours(seed=6)
    # moved back to the start while on the second side: it drives the first side again
    ep = camera_episode(75, 2, colours, kidnap_at=40, kidnap_pose=Pose2(2.5, 2.5, 0.0))
    vg, infos = _run(VisualGraph(SMALL), ep)
    flags = np.array([i.info["relocalised"] for i in infos])
    assert flags[:40].sum() == 0 and 1 <= flags[40:].sum() <= 3
    first = 40 + int(np.argmax(flags[40:]))
    assert first <= 52
    err = _errors(vg, ep.truth)
    assert err[:40].max() < 1.0 and err[first:].max() < 1.0
    dr, _ = _run(DeadReckoning(), ep)
    assert _errors(dr, ep.truth)[first:first + 5].min() > 3.0  # dead reckoning is lost


def test_step_before_reset_raises():
    with pytest.raises(NotResetError, match=r"VisualGraph\.step called before reset"):
        VisualGraph().step(Step(1.0, Odometry(0.1, 0.0, 0.0)))
    with pytest.raises(NotResetError, match=r"VisualGraph\.add_closure called before reset"):
        VisualGraph().add_closure(0, (0.0, 0.0, 0.0))


def test_a_setup_without_a_camera_is_refused():
    with pytest.raises(ValueError, match="SensorSetup.camera"):
        VisualGraph().reset(Pose2(0.0, 0.0, 0.0), 0, SensorSetup(1.0, (0.0, 0.0, 5.0, 5.0)))


@pytest.mark.parametrize("build, message", [
    (lambda: ClosureConfig(kernel="tukey"), r"ClosureConfig\.kernel must be one of"),
    (lambda: ClosureConfig(gate_chi2=0.0), r"ClosureConfig\.gate_chi2 must be"),
    (lambda: ClosureConfig(relocalise_after=0), r"ClosureConfig\.relocalise_after"),
    (lambda: VisualGraphConfig(relinearize_skip=0), r"VisualGraphConfig\.relinearize_skip"),
    (lambda: VisualGraphConfig(closure=3), r"VisualGraphConfig\.closure must be a ClosureConfig"),
    (lambda: from_mapping(VisualGraphConfig, {"closure": {"position_sigma": -1.0}}, path="params"),
     r"params\.closure.*ClosureConfig\.position_sigma"),
    (lambda: from_mapping(VisualGraphConfig, {"recognition": {"treshold": 0.8}}, path="params"),
     r"treshold"),
    (lambda: VisualGraph("default"), r"VisualGraph config must be a VisualGraphConfig"),
])
def test_bad_configurations_are_one_line_errors_naming_the_field(build, message):
    with pytest.raises(ValueError, match=message) as info:
        build()
    assert "\n" not in str(info.value)


def test_the_final_trajectory_is_the_graph_smoothed_by_the_closures_that_came_later():
    # a lap and a half: the first lap is dead reckoning online (no closure before it ends); the
    # second lap's closures to it are smoothed back into the first lap's poses, so the final
    # trajectory of that lap must be nearer the truth than its online estimate was
    colours = panel_colours(seed=5)
    ep = camera_episode(180, 3, colours, odometry_noise=NOISY)
    vg = VisualGraph(SMALL)
    online, infos = _run(vg, ep)
    final = vg.final_trajectory()
    assert final.shape == (180, 3)
    first = int(np.argmax([i.info["closure"] for i in infos]))
    assert first > 100
    rms = lambda p, sl: float(np.sqrt(np.mean(_errors(p[sl], ep.truth[sl]) ** 2)))  # noqa: E731
    assert rms(final, slice(0, first)) < 0.8 * rms(online, slice(0, first))
    assert rms(final, slice(None)) < rms(online, slice(None))
    np.testing.assert_allclose(final[-1], online[-1], atol=1e-9)  # the newest pose is the estimate
    with pytest.raises(NotResetError, match=r"VisualGraph\.final_trajectory called before reset"):
        VisualGraph().final_trajectory()
