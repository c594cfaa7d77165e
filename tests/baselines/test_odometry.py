"""Dead reckoning: exact integration by composition, first-order covariance, the contract."""

import math

import numpy as np
import pytest

from baselines.odometry import DeadReckoning, DeadReckoningConfig, compose_covariance
from ratslam2.core.interface import Estimator, NotResetError, Odometry, Pose2, Step
from ratslam2.core.setup import OdometryNoise, SensorSetup

SETUP = SensorSetup(
    dt=0.1,
    bounds=(-10.0, -10.0, 10.0, 10.0),
    odometry_noise=OdometryNoise(translation_floor=0.01, rotation_floor=0.02, translation_fraction=0.05),
)


def _increments(rng, n):
    return np.column_stack([rng.uniform(0, 0.3, n), rng.normal(0, 0.02, n), rng.normal(0, 0.2, n)])


def test_dead_reckoning_integrates_by_explicit_composition():
    rng = np.random.default_rng(3)
    inc = _increments(rng, 200)
    start = Pose2(1.0, -2.0, 3.0)
    est = DeadReckoning()
    est.reset(start, np.random.SeedSequence(0), SETUP)
    # Independent reference: homogeneous SE(2) matrices multiplied in a loop.
    T = np.array([[math.cos(3.0), -math.sin(3.0), 1.0], [math.sin(3.0), math.cos(3.0), -2.0], [0, 0, 1]])
    for i, (dx, dy, dth) in enumerate(inc):
        out = est.step(Step(t=0.1 * i, odometry=Odometry(dx, dy, dth, 0.1)))
        T = T @ np.array([[math.cos(dth), -math.sin(dth), dx], [math.sin(dth), math.cos(dth), dy], [0, 0, 1]])
        assert out.pose.x == pytest.approx(T[0, 2], abs=1e-9)
        assert out.pose.y == pytest.approx(T[1, 2], abs=1e-9)
        heading = math.atan2(T[1, 0], T[0, 0])
        assert math.cos(out.pose.theta - heading) == pytest.approx(1.0, abs=1e-12)
        assert -math.pi < out.pose.theta <= math.pi
    assert out.info["distance_m"] == pytest.approx(np.hypot(inc[:, 0], inc[:, 1]).sum())
    assert out.info["turned_rad"] == pytest.approx(np.abs(inc[:, 2]).sum())


def test_reset_restarts_identically():
    rng = np.random.default_rng(4)
    steps = [Step(t=float(i), odometry=Odometry(*row)) for i, row in enumerate(_increments(rng, 30))]
    est = DeadReckoning()
    runs = []
    for _ in range(2):
        est.reset(Pose2(0, 0, 0), 7, SETUP)
        runs.append([est.step(s).pose for s in steps])
    assert runs[0] == runs[1]


def test_covariance_matches_monte_carlo_of_noisy_composition():
    rng = np.random.default_rng(5)
    inc = _increments(rng, 15)
    est = DeadReckoning()
    est.reset(Pose2(0.5, 0.5, 0.3), 0, SETUP)
    for i, row in enumerate(inc):
        out = est.step(Step(t=float(i), odometry=Odometry(*row)))
    # Reference: compose 20000 noisy replays of the same increments (vectorised over samples).
    m = 20000
    x, y, th = np.full(m, 0.5), np.full(m, 0.5), np.full(m, 0.3)
    for dx, dy, dth in inc:
        sig = SETUP.odometry_noise.sigmas(dx, dy, dth)
        ndx = dx + sig[0] * rng.standard_normal(m)
        ndy = dy + sig[1] * rng.standard_normal(m)
        ndth = dth + sig[2] * rng.standard_normal(m)
        x, y, th = x + np.cos(th) * ndx - np.sin(th) * ndy, y + np.sin(th) * ndx + np.cos(th) * ndy, th + ndth
    mc = np.cov(np.vstack([x, y, th]))
    cov = out.covariance
    np.testing.assert_allclose(cov, cov.T)
    assert np.all(np.linalg.eigvalsh(cov) > 0)
    # First order is accurate for small noise: within 10 % on the diagonal.
    np.testing.assert_allclose(np.diag(cov), np.diag(mc), rtol=0.1)


def test_compose_covariance_zero_noise_keeps_a_known_pose_certain():
    P = compose_covariance(0.7, np.zeros((3, 3)), np.array([0.3, 0.0, 0.1]), np.zeros((3, 3)))
    np.testing.assert_array_equal(P, np.zeros((3, 3)))


def test_no_covariance_preset_reports_none_and_class_satisfies_protocol():
    est = DeadReckoning(DeadReckoning.presets["no-covariance"])
    assert isinstance(est, Estimator)
    est.reset(Pose2(0, 0, 0), 0, SETUP)
    assert est.step(Step(t=0.0, odometry=Odometry(0.1, 0, 0))).covariance is None


def test_step_before_reset_raises_not_reset():
    with pytest.raises(NotResetError, match=r"^DeadReckoning\.step called before reset$"):
        DeadReckoning().step(Step(t=0.0, odometry=Odometry(0.1, 0, 0)))


def test_compose_covariance_matches_a_monte_carlo_of_se2_composition_at_a_turned_pose():
    # An independent check of the Jacobians: sample the pose and the increment, compose exactly.
    rng = np.random.default_rng(3)
    theta, u = 2.2, np.array([0.4, -0.1, 0.3])
    P = np.diag([0.01, 0.02, 0.003]) ** 2
    Q = np.diag([0.01, 0.01, 0.004]) ** 2
    n = 200_000
    poses = np.array([1.0, -1.0, theta]) + rng.multivariate_normal(np.zeros(3), P, n)
    incs = u + rng.multivariate_normal(np.zeros(3), Q, n)
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    out = np.column_stack([poses[:, 0] + c * incs[:, 0] - s * incs[:, 1],
                           poses[:, 1] + s * incs[:, 0] + c * incs[:, 1], poses[:, 2] + incs[:, 2]])
    got, mc = compose_covariance(theta, P, u, Q), np.cov(out.T)
    np.testing.assert_allclose(np.diag(got), np.diag(mc), rtol=0.02)
    np.testing.assert_allclose(got, mc, rtol=0.0, atol=3e-6)  # sampling noise of the cross terms ~7e-7


def test_config_validation_names_the_field():
    with pytest.raises(ValueError, match=r"DeadReckoningConfig\.initial_sigma_xy must be >= 0, got -1\.0"):
        DeadReckoningConfig(initial_sigma_xy=-1.0)
    with pytest.raises(ValueError, match=r"DeadReckoningConfig\.propagate_covariance must be true or false"):
        DeadReckoningConfig(propagate_covariance=1)
