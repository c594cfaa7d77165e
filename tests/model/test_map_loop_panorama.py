"""The map loop with a panoramic camera matches a place at any heading: a lap driven the other
way round closes loops to the first lap's nodes, with the heading the views' column shift gives
(no simulator: the synthetic arena of ``test_slam``)."""

from __future__ import annotations

import math

import numpy as np

from ratslam2.core.experience_map import ExperienceGraphConfig, ExperienceMap
from ratslam2.core.interface import Odometry, Pose2, Step
from ratslam2.core.setup import CameraSetup, OdometryNoise, SensorSetup
from ratslam2.model.slam import RatSLAM2
from tests.model.test_slam import _ours, _render


def _there_and_back(fov: float, seed: int = 0):
    """A lap of a square anticlockwise, a quarter turn left, then the same square clockwise
    (every place again, facing the other way), seen by a camera of field of view ``fov``."""
    arena, h, w = 10.0, 12, 16
    rng = np.random.default_rng(seed)
    noise = OdometryNoise(0.005, 0.03, 0.003, 0.02, 0.01)
    setup = SensorSetup(dt=1.0, bounds=(0.0, 0.0, arena, arena), odometry_noise=noise,
                        camera=CameraSetup(w, h, fov))
    texture = np.random.default_rng(99).integers(0, 256, size=(160, 3))
    side, quarter = [(0.25, 0.0)] * 20, (math.pi / 2) / 6
    moves = (side + [(0.0, quarter)] * 6) * 4 + [(0.0, quarter)] * 6 + (side + [(0.0, -quarter)] * 6) * 4
    pose = start = Pose2(2.5, 2.5, 0.0)
    steps, truth = [], []
    for k, (dx, dth) in enumerate(moves):
        pose = pose.compose(Odometry(dx, 0.0, dth))
        e = rng.normal(size=3) * noise.sigmas(dx, 0.0, dth)
        steps.append(Step(float(k + 1), Odometry(dx + e[0], e[1], dth + e[2]),
                          _render(pose, texture, arena, h, w, fov=fov)))
        truth.append(pose.as_array())
    return setup, start, steps, np.array(truth), 4 * 26 + 6


def _run(fov: float):
    setup, start, steps, truth, back = _there_and_back(fov)
    est = RatSLAM2(_ours())
    est.reset(start, 0, setup)
    out = [est.step(s) for s in steps]
    closures = np.array([e.info["loop_closure"] for e in out])
    err = np.hypot(*(np.array([e.pose.as_array()[:2] for e in out]) - truth[:, :2]).T)
    return est, closures, err, back


def test_a_panoramic_view_turn_is_the_heading_between_the_views():
    texture = np.random.default_rng(99).integers(0, 256, size=(160, 3))
    m = ExperienceMap(ExperienceGraphConfig(), n_s=12 * 16 * 3, keep_views=True, columns=16)
    pose = Pose2(4.0, 3.0, 0.4)

    def view(p):  # a panorama's pixels as a (channels x rows, columns) feature vector
        return _render(p, texture, 10.0, 12, 16, fov=2 * math.pi).astype(float).transpose(2, 0, 1).reshape(-1)

    m.add(pose.as_array(), np.zeros(3), 0, view(pose))
    for k in (-7, -3, 0, 1, 5, 8):
        turned = Pose2(pose.x, pose.y, pose.theta + 2 * math.pi * k / 16)
        assert math.isclose(m.view_turn(0, view(turned)), 2 * math.pi * k / 16, abs_tol=1e-12)
        assert math.isclose(m.best_view(np.array([0]), view(turned))[1], 1.0)
    forward = ExperienceMap(ExperienceGraphConfig(), n_s=4, keep_views=True)
    forward.add(np.zeros(3), np.zeros(3), 0, np.arange(4.0))
    assert forward.view_turn(0, np.arange(4.0)[::-1]) == 0.0


def test_a_lap_the_other_way_closes_loops_with_a_panorama_and_not_with_a_forward_camera():
    est, closures, err, back = _run(2 * math.pi)
    _, fwd_closures, fwd_err, _ = _run(math.radians(90))
    # on the way back every place is seen facing the other way: only the panorama recognises it
    assert closures[back:].sum() >= 5
    assert fwd_closures[back:].sum() == 0
    # and the closures put the robot where it is, heading included: the error on the way back
    # stays below the forward camera's, which has only its odometry there
    assert err[back:].mean() < 0.8 * fwd_err[back:].mean()
    m = est.map
    turned = [abs(math.remainder(m.poses[j, 2] - m.poses[i, 2] - rel[2], 2 * math.pi))
              for i, j, rel in zip(m._links_i, m._links_j, m._links_rel)]
    assert max(turned) < 0.3  # every link, closures included, agrees with the relaxed headings
