"""The landmark estimators without known ids: they associate readings themselves, nearly as well."""

from dataclasses import replace

import numpy as np
import pytest

from analysis.evaluate.metrics import association_scores
from baselines.association import AssociationConfig
from baselines.ekf import EKF, EKFConfig
from baselines.factor_graph import FactorGraph, FactorGraphConfig
from baselines.mcl import MCL, MCLConfig, associated_log_likelihood, log_likelihood
from baselines.noise import NoiseConfig
from ratslam2.core.contract import feed, synthetic_episode
from ratslam2.core.interface import Sensor
from ratslam2.core.setup import LandmarkSensorSetup

NOMINAL = NoiseConfig(motion_noise_scale=1.0, turn_translation_sigma=0.0, turn_rotation_sigma=0.0)


def _run(est, ep, seed=0):
    """Feed the episode as the runner does; position errors, associations and true ids per reading."""
    est.reset(ep.initial_pose, seed, ep.setup)
    err, assigned, truth = [], [], []
    for k, s in enumerate(ep.steps):
        e = feed(est, s)
        err.append(np.hypot(e.pose.x - ep.truth[k, 0], e.pose.y - ep.truth[k, 1]))
        if e.associations is not None:
            assert len(e.associations) == len(s.landmarks)
            assigned += [np.nan if a is None else a for a in e.associations]
            truth += [o.id for o in s.landmarks]
    return np.sqrt(np.mean(np.square(err))), np.array(assigned), np.array(truth)


def test_anonymous_presets_use_anonymous_landmarks_and_known_ones_keep_ids():
    for cls in (EKF, MCL, FactorGraph):
        assert cls().uses == {Sensor.ODOMETRY, Sensor.LANDMARKS}
        assert cls(cls.presets["nn"]).uses == {Sensor.ODOMETRY, Sensor.ANONYMOUS_LANDMARKS}


def test_an_anonymous_estimator_is_handed_readings_without_ids():
    ep = synthetic_episode(20, 1)
    seen = []

    class Spy(EKF):
        def step(self, step):
            seen.extend(o.id for o in step.landmarks)
            return super().step(step)

    spy = Spy(EKF.presets["nn"])
    spy.reset(ep.initial_pose, 0, ep.setup)
    for s in ep.steps:
        feed(spy, s)
    assert seen and all(i is None for i in seen)


@pytest.mark.parametrize("preset", ["nn", "jcbb"])
def test_ekf_slam_without_ids_tracks_nearly_as_well_and_associates_consistently(preset):
    ep = synthetic_episode(150, 3)
    known, _, _ = _run(EKF(EKFConfig(noise=NOMINAL)), ep)
    anon, assigned, truth = _run(EKF(replace(EKF.presets[preset], noise=NOMINAL)), ep)
    correct, dropped = association_scores(assigned, truth, "own")
    assert correct > 0.95 and dropped < 0.05
    assert anon < 1.5 * known + 0.02


@pytest.mark.parametrize("preset", ["map-nn", "map-jcbb"])
def test_ekf_on_a_map_without_ids_names_the_right_map_landmarks(preset):
    ep = synthetic_episode(150, 4)
    known, _, _ = _run(EKF(EKFConfig(mode="map", noise=NOMINAL)), ep)
    anon, assigned, truth = _run(EKF(replace(EKF.presets[preset], noise=NOMINAL)), ep)
    correct, _ = association_scores(assigned, truth, "map")
    # the contract's extra readings are not in the synthetic episode, so every reading has a landmark
    assert correct > 0.95
    assert anon < 1.5 * known + 0.02


def test_mcl_without_ids_localises_and_names_the_right_map_landmarks():
    ep = synthetic_episode(150, 5)
    known, _, _ = _run(MCL(MCLConfig(n_particles=300)), ep)
    anon, assigned, truth = _run(MCL(replace(MCL.presets["nn"], n_particles=300)), ep)
    correct, _ = association_scores(assigned, truth, "map")
    assert correct > 0.9
    assert anon < 1.5 * known + 0.05


def test_per_particle_association_picks_the_best_landmark_and_floors_outliers():
    landmarks = np.array([[2.0, 0.0], [0.0, 2.0], [-2.0, 0.0]])
    particles = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, np.pi / 2]])
    z = np.array([[2.0, 0.0], [20.0, 0.0]])  # the second reading fits no landmark
    sigmas = np.array([0.1, 0.05])
    ll, choice = associated_log_likelihood(particles, landmarks, z, sigmas, gate=9.0)
    # particle 0 sees landmark 0 dead ahead; particle 1 (facing +y) sees landmark 1 there
    assert choice.tolist() == [[0, -1], [1, -1]]
    exact = log_likelihood(particles[:1], landmarks[:1], z[:1], sigmas)[0]
    floor = -0.5 * 9.0 - np.log(2 * np.pi * 0.1 * 0.05)
    assert ll[0] == pytest.approx(exact + floor)


def test_factor_graph_without_ids_beats_dead_reckoning_and_associates_consistently():
    ep = synthetic_episode(100, 7)
    anon, assigned, truth = _run(FactorGraph(replace(FactorGraph.presets["nn"], noise=NOMINAL)), ep)
    known, _, _ = _run(FactorGraph(FactorGraphConfig(noise=NOMINAL)), ep)
    correct, _ = association_scores(assigned, truth, "own")
    assert correct > 0.95
    assert anon < 1.5 * known + 0.02


@pytest.mark.parametrize("cls, preset", [(EKF, "default"), (EKF, "map"), (MCL, "default"), (FactorGraph, "default")])
def test_a_known_id_preset_refuses_a_sensor_without_identities(cls, preset):
    ep = synthetic_episode(5, 0)
    blind = replace(ep.setup, landmark_sensor=replace(ep.setup.landmark_sensor, identities=False))
    with pytest.raises(ValueError, match=r"association.method = 'known' needs landmark ids.*:nn\)$"):
        cls(cls.presets[preset]).reset(ep.initial_pose, 0, blind)
    cls(cls.presets["nn"]).reset(ep.initial_pose, 0, blind)  # the anonymous twin accepts it


@pytest.mark.parametrize("cls, config", [(MCLConfig, "MCLConfig"), (FactorGraphConfig, "FactorGraphConfig")])
def test_jcbb_is_offered_for_the_ekf_only(cls, config):
    with pytest.raises(ValueError, match=f"{config}.association.method must be 'known' or 'nn'"):
        cls(association=AssociationConfig(method="jcbb"))


def test_landmark_sensor_setup_defaults_to_identities():
    assert LandmarkSensorSetup(4.0, 3.0, 0.1, 0.1).identities is True


def test_factor_graph_gates_with_the_pose_landmark_correlation_under_large_drift():
    # noisy odometry: the pose and the landmarks it placed are uncertain together; gating on
    # their separate marginals (no correlation) pairs only about 90 % of these readings right
    from ratslam2.core.setup import OdometryNoise

    ep = synthetic_episode(200, 1, n_landmarks=12, odometry_noise=OdometryNoise(0.01, 0.1, 0.01, 0.05, 0.05))
    _, assigned, truth = _run(FactorGraph(replace(FactorGraph.presets["nn"], noise=NOMINAL)), ep)
    assert association_scores(assigned, truth, "own")[0] > 0.97
