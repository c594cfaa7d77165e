"""EKF SLAM and map EKF: kernels against finite differences, filterpy's gaps handled, consistency."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.stats import chi2

from baselines import range_bearing
from baselines.ekf import EKF, EKFConfig, _SlamEKF, mahalanobis_squared, range_bearing_residual
from baselines.noise import NoiseConfig
from ratslam2.core import se2
from ratslam2.core.angles import angle_diff, wrap_angle
from ratslam2.core.contract import synthetic_episode
from ratslam2.core.interface import LandmarkObservation, NotResetError, Odometry, Pose2, Step


def _numeric_jacobian(f, x, eps=1e-6, angle_rows=()):
    x = np.asarray(x, dtype=float)
    cols = []
    for i in range(x.size):
        dx = np.zeros_like(x)
        dx[i] = eps
        d = np.asarray(f(x + dx), dtype=float) - np.asarray(f(x - dx), dtype=float)
        for r in angle_rows:
            d[r] = wrap_angle(d[r])
        cols.append(d / (2 * eps))
    return np.column_stack(cols)


@pytest.mark.parametrize("seed", range(5))
def test_jacobians_match_finite_differences(seed):
    rng = np.random.default_rng(seed)
    pose = np.array([*rng.uniform(-3, 3, 2), rng.uniform(-np.pi, np.pi)])
    u = np.array([rng.uniform(0, 0.5), rng.uniform(-0.1, 0.1), rng.uniform(-0.5, 0.5)])
    m = pose[:2] + rng.uniform(1, 3, 2) * rng.choice([-1, 1], 2)
    z = range_bearing.observation_model(pose, m)
    checks = [
        (range_bearing.jacobian_observation_pose(pose, m), _numeric_jacobian(lambda p: range_bearing.observation_model(p, m), pose, angle_rows=(1,))),
        (range_bearing.jacobian_observation_landmark(pose, m), _numeric_jacobian(lambda q: range_bearing.observation_model(pose, q), m, angle_rows=(1,))),
        (range_bearing.jacobian_inverse_pose(pose, z), _numeric_jacobian(lambda p: range_bearing.inverse_observation(p, z), pose)),
        (range_bearing.jacobian_inverse_measurement(pose, z), _numeric_jacobian(lambda w: range_bearing.inverse_observation(pose, w), z)),
    ]
    for analytic, numeric in checks:
        np.testing.assert_allclose(analytic, numeric, atol=1e-6)


def test_inverse_observation_inverts_observation_model():
    pose = np.array([1.0, -2.0, 2.9])
    m = np.array([-0.5, -1.0])
    np.testing.assert_allclose(range_bearing.inverse_observation(pose, range_bearing.observation_model(pose, m)), m, atol=1e-12)


def test_bearing_residual_is_wrapped_across_pi():
    y = range_bearing_residual(np.array([[2.0], [np.pi - 0.01]]), np.array([[1.5], [-np.pi + 0.01]]))
    np.testing.assert_allclose(y[:, 0], [0.5, -0.02], atol=1e-12)
    assert y.shape == (2, 1)  # filterpy's column-vector shape is kept


def test_predict_uses_the_nonlinear_motion_model_not_F_x():
    # filterpy's own predict is x = F x + B u; on a turning path it would leave the state put.
    pose = np.array([1.0, 2.0, 3.0])
    kf = _SlamEKF(pose, np.eye(3) * 1e-4)
    u = np.array([0.5, 0.1, 0.4])
    kf.predict(u, np.diag([1e-4, 1e-4, 1e-5]))
    assert kf.x.shape == (3, 1)
    np.testing.assert_allclose(kf.x[:, 0], [1.0 + np.cos(3.0) * 0.5 - np.sin(3.0) * 0.1,
                                            2.0 + np.sin(3.0) * 0.5 + np.cos(3.0) * 0.1,
                                            wrap_angle(3.4)], atol=1e-12)
    G = se2.jacobian_compose_pose(pose, u)
    V = se2.jacobian_compose_increment(pose)
    np.testing.assert_allclose(kf.P, G @ (np.eye(3) * 1e-4) @ G.T + V @ np.diag([1e-4, 1e-4, 1e-5]) @ V.T)


def test_predict_without_odometry_is_rejected():
    kf = _SlamEKF(np.zeros(3), np.eye(3))
    with pytest.raises(ValueError, match="odometry"):
        kf.predict()


def test_without_landmarks_the_ekf_follows_dead_reckoning_exactly():
    ekf = EKF()
    ep = synthetic_episode(40, 3)
    ekf.reset(ep.initial_pose, 0, ep.setup)
    pose = ep.initial_pose
    for s in ep.steps:
        est = ekf.step(Step(s.t, s.odometry))
        pose = pose.compose(s.odometry)
        np.testing.assert_allclose(est.pose.as_array(), pose.as_array(), atol=1e-12)


def test_state_grows_with_each_new_landmark_and_stays_consistent_in_shape():
    ep = synthetic_episode(80, 4)
    ekf = EKF()
    ekf.reset(ep.initial_pose, 0, ep.setup)
    seen = set()
    for s in ep.steps:
        est = ekf.step(s)
        seen.update(o.id for o in s.landmarks)
        x, P = ekf.state
        kf = ekf._filter
        n = 3 + 2 * len(seen)
        assert x.shape == (n,) and P.shape == (n, n)
        assert kf.dim_x == n and kf._I.shape == (n, n) and kf.x.shape == (n, 1)
        assert est.info["n_landmarks"] == len(seen)
    np.testing.assert_allclose(P, P.T, atol=1e-12)
    assert np.min(np.linalg.eigvalsh(P)) > 0
    for i, m in ekf.landmark_estimates.items():
        assert np.hypot(*(m - np.array(ep.setup.landmark_map[i]))) < 0.3


def test_heading_stays_wrapped_when_updates_push_it_across_pi():
    # Drive west (heading pi) past landmarks: updates nudge theta either side of +-pi.
    ep = synthetic_episode(5, 0)
    ekf = EKF(EKFConfig(mode="map"))
    start = Pose2(8.0, 5.0, np.pi - 1e-3)
    lm = {0: (6.0, 5.5), 1: (6.0, 4.5), 2: (4.0, 5.0)}
    setup = type(ep.setup)(ep.setup.dt, ep.setup.bounds, ep.setup.odometry_noise, ep.setup.landmark_sensor,
                           ep.setup.camera, lm)
    ekf.reset(start, 0, setup)
    rng = np.random.default_rng(1)
    truth = start
    for k in range(30):
        truth = truth.compose(Odometry(0.1, 0.0, 0.0))
        z = range_bearing.observation_model(truth.as_array(), np.array(list(lm.values())))
        obs = tuple(LandmarkObservation(i, r + 0.01 * rng.normal(), b + 0.005 * rng.normal())
                    for i, (r, b) in zip(lm, z))
        est = ekf.step(Step(float(k), Odometry(0.1, 0.0, 0.003 * rng.normal()), None, obs))
        assert -np.pi < ekf._filter.x[2, 0] <= np.pi
        assert abs(angle_diff(est.pose.theta, np.pi)) < 0.05
        assert np.hypot(est.pose.x - truth.x, est.pose.y - truth.y) < 0.1


def test_mahalanobis_gate_rejects_an_outlier_reading():
    ep = synthetic_episode(30, 2)
    ekf = EKF(EKFConfig(mode="map", gate_probability=0.999))
    ekf.reset(ep.initial_pose, 0, ep.setup)
    for s in ep.steps[:-1]:
        ekf.step(s)
    last = ep.steps[-1]
    lm_id = next(iter(ep.setup.landmark_map))
    bad = LandmarkObservation(lm_id, 20.0, 0.0)  # 20 m off any plausible reading
    est = ekf.step(Step(last.t, last.odometry, None, last.landmarks + (bad,)))
    assert est.info["n_gated"] == 1
    assert est.info["n_updates"] == len(last.landmarks)
    assert mahalanobis_squared([3.0, 4.0], np.eye(2)) == pytest.approx(25.0)
    ungated = EKF(EKFConfig(mode="map"))  # the default has no gate
    ungated.reset(ep.initial_pose, 0, ep.setup)
    for s in ep.steps[:-1]:
        ungated.step(s)
    assert ungated.step(Step(last.t, last.odometry, None, last.landmarks + (bad,))).info["n_gated"] == 0


def test_map_mode_ignores_landmarks_not_on_the_map():
    ep = synthetic_episode(20, 2)
    a, b = EKF(EKFConfig(mode="map")), EKF(EKFConfig(mode="map"))
    a.reset(ep.initial_pose, 0, ep.setup)
    b.reset(ep.initial_pose, 0, ep.setup)
    for s in ep.steps:
        ea = a.step(s)
        eb = b.step(Step(s.t, s.odometry, None, s.landmarks + (LandmarkObservation(999, 1.0, 0.0),)))
        np.testing.assert_array_equal(ea.pose.as_array(), eb.pose.as_array())


def test_reset_requires_a_landmark_sensor_and_a_map_for_map_mode():
    ep = synthetic_episode(5, 0)
    no_map = type(ep.setup)(ep.setup.dt, ep.setup.bounds, ep.setup.odometry_noise, ep.setup.landmark_sensor)
    with pytest.raises(ValueError, match="landmark_map"):
        EKF(EKFConfig(mode="map")).reset(ep.initial_pose, 0, no_map)
    with pytest.raises(ValueError, match="landmark_sensor"):
        EKF().reset(ep.initial_pose, 0, type(ep.setup)(1.0, (0, 0, 1, 1)))


@pytest.mark.parametrize("field, value, message", [
    ("mode", "ukf", r"EKFConfig\.mode must be one of 'slam', 'map', got 'ukf'"),
    ("gate_probability", 1.5, r"EKFConfig\.gate_probability must be in \(0, 1\], got 1\.5"),
    ("initial_heading_sigma", -1.0, r"EKFConfig\.initial_heading_sigma must be > 0, got -1\.0"),
    ("noise", 3.0, r"EKFConfig\.noise must be a NoiseConfig"),
])
def test_bad_config_is_rejected_naming_the_config_and_field(field, value, message):
    with pytest.raises(ValueError, match=message):
        EKFConfig(**{field: value})


def test_bad_noise_is_rejected_naming_the_section_and_field():
    with pytest.raises(ValueError, match=r"NoiseConfig\.motion_noise_scale must be > 0, got 0\.0"):
        NoiseConfig(motion_noise_scale=0.0)
    with pytest.raises(ValueError, match=r"NoiseConfig\.turn_rotation_sigma must be >= 0, got -0\.1"):
        NoiseConfig(turn_rotation_sigma=-0.1)


def test_step_and_state_before_reset_raise_not_reset():
    ekf = EKF()
    with pytest.raises(NotResetError, match=r"^EKF\.step called before reset$"):
        ekf.step(Step(1.0, Odometry(0.1, 0.0, 0.0)))
    with pytest.raises(NotResetError, match="EKF.state"):
        ekf.state
    with pytest.raises(NotResetError, match="EKF.landmark_estimates"):
        ekf.landmark_estimates


@pytest.mark.parametrize("mode", ["slam", "map"])
def test_ekf_is_consistent_and_beats_dead_reckoning_on_nominal_noise(mode):
    # NEES of the pose, over 3 synthetic runs with the nominal noise: most steps inside the
    # two-sided 95 % chi-square(3) band, and the error far below dead reckoning's.
    lo, hi = chi2.ppf([0.025, 0.975], 3)
    inside, err_ekf, err_dr = [], [], []
    for seed in range(3):
        ep = synthetic_episode(250, 10 + seed)
        ekf = EKF(replace(EKF.presets["nominal"], mode=mode))  # the synthetic noise is nominal
        ekf.reset(ep.initial_pose, 0, ep.setup)
        pose = ep.initial_pose
        for k, s in enumerate(ep.steps):
            est = ekf.step(s)
            pose = pose.compose(s.odometry)
            d = est.pose.as_array() - ep.truth[k]
            d[2] = wrap_angle(d[2])
            nees = d @ np.linalg.solve(est.covariance, d)
            inside.append(lo <= nees <= hi)
            err_ekf.append(np.hypot(d[0], d[1]))
            err_dr.append(np.hypot(pose.x - ep.truth[k, 0], pose.y - ep.truth[k, 1]))
    assert np.mean(inside) > 0.8
    assert np.sqrt(np.mean(np.square(err_ekf))) < 0.25 * np.sqrt(np.mean(np.square(err_dr)))
