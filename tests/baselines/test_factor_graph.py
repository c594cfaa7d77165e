"""Factor graph on iSAM2: equals GTSAM batch optimisation, world-frame marginals, incremental
updates only, and kidnap absorption with robust odometry."""

from dataclasses import replace

import gtsam
import numpy as np
import pytest
from gtsam.symbol_shorthand import L, X

from baselines.ekf import EKF
from baselines.factor_graph import FactorGraph, FactorGraphConfig, body_to_world_covariance
from baselines.landmark_pose import pose_from_landmarks
from baselines.range_bearing import observation_model
from ratslam2.core.angles import wrap_angle
from ratslam2.core.contract import synthetic_episode
from ratslam2.core.interface import NotResetError, Odometry, Pose2, Step


@pytest.mark.parametrize("preset", ["default", "robust"])
def test_isam2_matches_batch_levenberg_marquardt_on_a_short_run(preset):
    # With a tight relinearisation threshold iSAM2 must reach the batch optimum of the same graph.
    ep = synthetic_episode(40, 8)
    fg = FactorGraph(replace(FactorGraph.presets[preset], relinearize_threshold=1e-5))
    fg.reset(ep.initial_pose, 0, ep.setup)
    for s in ep.steps:
        fg.step(s)
    fg.refine(10)
    graph, initial = fg.graph
    params = gtsam.LevenbergMarquardtParams()
    params.setRelativeErrorTol(1e-12)
    params.setAbsoluteErrorTol(1e-12)
    batch = gtsam.LevenbergMarquardtOptimizer(graph, initial, params).optimize()
    incremental = fg.current_estimate()
    for k in range(len(ep.steps) + 1):
        a, b = batch.atPose2(X(k)), incremental.atPose2(X(k))
        assert np.hypot(a.x() - b.x(), a.y() - b.y()) < 1e-5
        assert abs(wrap_angle(a.theta() - b.theta())) < 1e-5
    for j in {o.id for s in ep.steps for o in s.landmarks}:
        np.testing.assert_allclose(batch.atPoint2(L(j)), incremental.atPoint2(L(j)), atol=1e-5)


def test_each_update_adds_only_the_new_factors():
    ep = synthetic_episode(25, 9)
    fg = FactorGraph()
    fg.reset(ep.initial_pose, 0, ep.setup)
    expected = 1  # the prior
    for s in ep.steps:
        est = fg.step(s)
        expected += 1 + len(s.landmarks)
        assert fg.graph[0].size() == expected == est.info["n_factors"]


def test_body_frame_marginal_is_rotated_to_the_world_frame():
    # A single pose with a prior that is loose along the body x axis, heading north: in the world
    # frame the loose axis is y.
    graph = gtsam.NonlinearFactorGraph()
    pose = gtsam.Pose2(1.0, 2.0, np.pi / 2)
    graph.add(gtsam.PriorFactorPose2(X(0), pose, gtsam.noiseModel.Diagonal.Sigmas(np.array([0.5, 0.1, 0.05]))))
    values = gtsam.Values()
    values.insert(X(0), pose)
    isam = gtsam.ISAM2()
    isam.update(graph, values)
    body = isam.marginalCovariance(X(0))
    np.testing.assert_allclose(np.diag(body), [0.25, 0.01, 0.0025], rtol=1e-9)
    world = body_to_world_covariance(body, np.pi / 2)
    np.testing.assert_allclose(np.diag(world), [0.01, 0.25, 0.0025], rtol=1e-9, atol=1e-12)


def test_odometry_only_marginal_matches_first_order_propagation_in_the_world_frame():
    # With no landmarks the marginal of X(k) is the dead-reckoning covariance; the EKF's predict
    # propagates it to first order in the world frame: the two must agree.
    ep = synthetic_episode(30, 1)
    fg, ekf = FactorGraph(), EKF()
    fg.reset(ep.initial_pose, 0, ep.setup)
    ekf.reset(ep.initial_pose, 0, ep.setup)
    for s in ep.steps[:30]:
        bare = Step(s.t, s.odometry)
        a, b = fg.step(bare), ekf.step(bare)
    np.testing.assert_allclose(a.pose.as_array(), b.pose.as_array(), atol=1e-9)
    np.testing.assert_allclose(a.covariance, b.covariance, rtol=0.05, atol=1e-7)


def test_pose_from_landmarks_recovers_a_pose_from_exact_readings():
    truth = np.array([3.0, -1.0, 2.5])
    lm = np.array([[4.0, 0.0], [1.0, -2.0], [3.5, 1.5]])
    z = observation_model(truth, lm)
    got = pose_from_landmarks(lm, z, np.array([0.0, 0.0, -2.0]))
    np.testing.assert_allclose(got[:2], truth[:2], atol=1e-8)
    assert abs(wrap_angle(got[2] - truth[2])) < 1e-8


def _nominal(config):
    """The synthetic streams' noise is exactly the nominal one: no slip inflation."""
    noise = replace(config.noise, motion_noise_scale=1.0, turn_translation_sigma=0.0, turn_rotation_sigma=0.0)
    return replace(config, noise=noise)


def _errors(est, ep):
    est.reset(ep.initial_pose, 0, ep.setup)
    return np.array([np.hypot(e.pose.x - t[0], e.pose.y - t[1])
                     for e, t in ((est.step(s), t) for s, t in zip(ep.steps, ep.truth))])


def test_factor_graph_beats_dead_reckoning():
    ep = synthetic_episode(400, 12)
    err = _errors(FactorGraph(_nominal(FactorGraph.presets["default"])), ep)
    pose, dr = ep.initial_pose, []
    for k, s in enumerate(ep.steps):
        pose = pose.compose(s.odometry)
        dr.append(np.hypot(pose.x - ep.truth[k, 0], pose.y - ep.truth[k, 1]))
    assert np.sqrt(np.mean(err**2)) < 0.3 * np.sqrt(np.mean(np.square(dr)))


def test_robust_factor_graph_absorbs_a_kidnap_once_known_landmarks_are_seen_again():
    # Kidnapped onto the loop it has mapped: the known landmarks are in view at once.
    ep = synthetic_episode(200, 6, kidnap_at=140, kidnap_pose=Pose2(7.5, 7.5, np.pi))
    fg = FactorGraph(_nominal(FactorGraph.presets["robust"]))
    err = _errors(fg, ep)
    assert err[139] < 0.3
    assert np.all(err[146:] < 0.3)  # within 6 steps
    # Gaussian odometry factors drag the graph instead, for longer
    assert _errors(FactorGraph(_nominal(FactorGraph.presets["default"])), ep)[146] > 1.0
    # the map survives: landmarks seen before the kidnap are still where they were
    est = fg.current_estimate()
    seen_before = {o.id for s in ep.steps[:140] for o in s.landmarks}
    for j in seen_before:
        assert np.hypot(*(est.atPoint2(L(j)) - np.array(ep.setup.landmark_map[j]))) < 0.3


@pytest.mark.parametrize("field, value", [("odometry_kernel", "tukey"), ("kernel_width", -1.0), ("relinearize_skip", 0)])
def test_bad_config_is_rejected_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        FactorGraphConfig(**{field: value})


def test_step_and_accessors_before_reset_raise_not_reset():
    fg = FactorGraph()
    with pytest.raises(NotResetError, match=r"^FactorGraph\.step called before reset$"):
        fg.step(Step(1.0, Odometry(0.1, 0.0, 0.0)))
    for call, what in ((lambda: fg.graph, "graph"), (fg.refine, "refine"), (fg.current_estimate, "current_estimate")):
        with pytest.raises(NotResetError, match=f"FactorGraph.{what}"):
            call()


def test_a_landmark_re_guess_outside_the_arena_is_refused(monkeypatch):
    """After a kidnap, a re-guess from the landmarks is taken only inside the arena: one that
    lands outside (here forced to (-50.5, -15.2), 60 m away) leaves the odometry's guess."""
    import baselines.factor_graph as fg_module

    ep = synthetic_episode(200, 6, kidnap_at=140, kidnap_pose=Pose2(7.5, 7.5, np.pi))
    real = fg_module.pose_from_landmarks
    taken = _errors(FactorGraph(_nominal(FactorGraph.presets["robust"])), ep)
    monkeypatch.setattr(fg_module, "pose_from_landmarks", lambda lm, z, guess: np.array([-50.5, -15.2, 0.0]))
    fg = FactorGraph(_nominal(FactorGraph.presets["robust"]))
    fg.reset(ep.initial_pose, 0, ep.setup)
    poses = np.array([fg.step(s).pose.as_array() for s in ep.steps])
    x0, y0, _, _ = ep.setup.bounds
    # never taken: the graph follows the odometry (it drifts on past the arena's edge, as dead
    # reckoning from a kidnap does), not the fit 60 m away
    assert poses[:, 0].min() > x0 - 1 and poses[:, 1].min() > y0 - 1
    assert real is not fg_module.pose_from_landmarks and np.all(taken[146:] < 0.3)


def test_a_landmark_re_guess_that_fits_worse_than_the_odometry_is_refused():
    fg = FactorGraph(_nominal(FactorGraph.presets["robust"]))
    ep = synthetic_episode(5, 6)
    fg.reset(ep.initial_pose, 0, ep.setup)
    lm = np.array([[3.0, 3.0], [6.0, 2.0]])
    truth = np.array([2.0, 2.0, 0.3])
    z = observation_model(truth, lm)
    assert fg._chi(truth, lm, z) < 1e-9 < fg._chi(truth + [1.0, 0.0, 0.0], lm, z)
    assert fg._in_arena(truth) and not fg._in_arena(np.array([-50.5, -15.2, 0.0]))


def test_the_final_trajectory_is_the_smoothed_pose_after_every_step():
    # converged, iSAM2's smoothed poses are the batch optimum of the same graph: the final
    # trajectory is its X(1..n) in step order (X(0) is the start, before any step)
    ep = synthetic_episode(40, 8)
    fg = FactorGraph(replace(FactorGraph.presets["default"], relinearize_threshold=1e-5))
    fg.reset(ep.initial_pose, 0, ep.setup)
    online = np.array([fg.step(s).pose.as_array() for s in ep.steps])
    np.testing.assert_allclose(fg.final_trajectory()[-1], online[-1], atol=1e-9)  # the newest pose
    fg.refine(10)
    graph, initial = fg.graph
    params = gtsam.LevenbergMarquardtParams()
    params.setRelativeErrorTol(1e-12)
    params.setAbsoluteErrorTol(1e-12)
    batch = gtsam.LevenbergMarquardtOptimizer(graph, initial, params).optimize()
    want = np.array([[batch.atPose2(X(k)).x(), batch.atPose2(X(k)).y(), batch.atPose2(X(k)).theta()]
                     for k in range(1, len(ep.steps) + 1)])
    final = fg.final_trajectory()
    assert final.shape == (40, 3)
    np.testing.assert_allclose(final[:, :2], want[:, :2], atol=1e-5)
    assert np.abs(wrap_angle(final[:, 2] - want[:, 2])).max() < 1e-5
    with pytest.raises(NotResetError, match=r"FactorGraph\.final_trajectory called before reset"):
        FactorGraph().final_trajectory()


def test_the_re_guess_solves_its_starts_as_separate_least_squares_calls_do():
    from baselines.landmark_pose import _stacked_lstsq

    rng = np.random.default_rng(11)
    for trial in range(200):
        n, m = int(rng.integers(1, 9)), int(rng.integers(1, 12))
        a, b = rng.normal(size=(n, m, 3)), rng.normal(size=(n, m))
        if trial % 4 == 0:
            a[:, :, 2] = a[:, :, 1]  # rank-deficient: the minimum-norm solution
        one_by_one = np.stack([np.linalg.lstsq(a[i], b[i], rcond=None)[0] for i in range(n)])
        assert np.array_equal(_stacked_lstsq(a, b), one_by_one)
    with pytest.raises(np.linalg.LinAlgError, match="SVD did not converge"):
        _stacked_lstsq(np.full((2, 4, 3), np.nan), np.ones((2, 4)))
