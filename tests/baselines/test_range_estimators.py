"""Range-only baselines: the EKF update against the equations, beacons recovered by range SLAM."""

import numpy as np
import pytest
from scipy.stats import norm

from baselines.range_ekf import RangeEKF, RangeEKFConfig
from baselines.range_graph import RangeGraph, RangeGraphConfig
from baselines.range_mcl import RangeMCL, RangeMCLConfig, range_log_likelihood
from baselines.range_models import trilaterate
from ratslam2.core import se2
from ratslam2.core.interface import (
    Odometry,
    Pose2,
    RangeObservation,
    Step,
)
from ratslam2.core.setup import OdometryNoise, RangeSensorSetup, SensorSetup

BEACONS = {0: (-6.0, -6.0), 1: (7.0, -5.0), 5: (6.0, 8.0), 6: (-7.0, 6.0)}
NOISE = OdometryNoise(translation_floor=0.005, rotation_floor=0.002)


def _setup(sigma=0.1, bias=0.0):
    return SensorSetup(dt=0.5, bounds=(-10.0, -10.0, 10.0, 10.0), odometry_noise=NOISE,
                       range_sensor=RangeSensorSetup(range_sigma=sigma, max_range=50.0, range_bias=bias),
                       beacon_map=BEACONS)


def _stream(n=300, sigma=0.1, bias=0.0, seed=0):
    """A circle of radius 5 m around the origin; every step ranges to every beacon."""
    rng = np.random.default_rng(seed)
    u = np.array([0.2, 0.0, 0.04])
    pose = np.array([5.0, 0.0, np.pi / 2])
    start = Pose2.from_array(pose)
    steps, truth = [], []
    for i in range(n):
        pose = se2.compose(pose, u)
        truth.append(pose)
        odo = u + rng.normal(0, [0.005, 0.005, 0.002])
        ranges = tuple(RangeObservation(j, float(np.hypot(*(np.array(m) - pose[:2])) + bias
                                                 + rng.normal(0, sigma)))
                       for j, m in BEACONS.items())
        steps.append(Step(0.5 * (i + 1), Odometry(*odo, 0.5), ranges=ranges))
    return start, steps, np.array(truth)


def test_one_range_update_of_the_map_ekf_matches_the_equations():
    cfg = RangeEKFConfig(initial_position_sigma=0.3, initial_heading_sigma=0.1)
    ekf = RangeEKF(cfg)
    setup = _setup(sigma=0.5, bias=0.7)
    x0 = np.array([1.0, 2.0, 0.3])
    ekf.reset(Pose2.from_array(x0), 0, setup)
    u = np.array([0.4, 0.0, 0.1])
    z = 9.0
    est = ekf.step(Step(0.5, Odometry(*u, 0.5), ranges=(RangeObservation(5, z),)))

    # the EKF by hand: odometry prediction, then one range update
    P = np.diag([0.3**2, 0.3**2, 0.1**2])
    c, s = np.cos(x0[2]), np.sin(x0[2])
    G = np.array([[1, 0, -s * u[0]], [0, 1, c * u[0]], [0, 0, 1]])
    V = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    M = np.diag(NOISE.sigmas(*u) ** 2)
    x = np.array([x0[0] + c * u[0], x0[1] + s * u[0], x0[2] + u[2]])
    P = G @ P @ G.T + V @ M @ V.T
    m = np.array(BEACONS[5])
    d = m - x[:2]
    h = np.hypot(*d)
    H = np.array([[-d[0] / h, -d[1] / h, 0.0]])
    R = np.array([[0.5**2]])
    S = H @ P @ H.T + R
    K = P @ H.T / S
    x = x + (K * ((z - 0.7) - h)).ravel()
    A = np.eye(3) - K @ H
    P = A @ P @ A.T + K @ R @ K.T
    assert est.pose.as_array() == pytest.approx(x, abs=1e-12)
    assert est.covariance == pytest.approx(P, abs=1e-12)


def test_an_outlier_range_is_gated():
    ekf = RangeEKF()
    ekf.reset(Pose2(0.0, 0.0, 0.0), 0, _setup())
    est = ekf.step(Step(0.5, Odometry(0.1, 0.0, 0.0, 0.5), ranges=(RangeObservation(0, 40.0),)))
    assert est.info["n_gated"] == 1 and est.info["n_updates"] == 0
    assert est.pose.x == pytest.approx(0.1)


def test_trilateration_recovers_a_beacon_despite_an_outlier():
    rng = np.random.default_rng(1)
    p = rng.uniform(-5, 5, (20, 2))
    beacon = np.array([3.0, -4.0])
    r = np.hypot(*(beacon - p).T) + rng.normal(0, 0.05, 20)
    r[3] += 10.0
    position, cov = trilaterate(p, r, 0.05)
    assert np.hypot(*(position - beacon)) < 0.1
    assert np.all(np.linalg.eigvalsh(cov) > 0)


@pytest.mark.parametrize("make", [
    lambda: RangeEKF(RangeEKFConfig(mode="slam")),
    lambda: RangeGraph(RangeGraphConfig()),
], ids=["ekf-slam", "isam2"])
def test_range_slam_recovers_the_beacons_of_a_synthetic_stream(make):
    start, steps, truth = _stream(n=250, bias=0.4)
    est = make()
    setup = _setup(bias=0.4)
    est.reset(start, 0, setup)
    poses = np.array([est.step(s).pose.as_array() for s in steps])
    found = est.beacon_estimates()
    assert sorted(found) == sorted(BEACONS)
    for j, m in BEACONS.items():
        assert np.hypot(*(found[j] - np.array(m))) < 0.3
    assert np.sqrt(np.mean(np.sum((poses[:, :2] - truth[:, :2]) ** 2, axis=1))) < 0.3


def test_mcl_likelihood_is_the_gaussian_uniform_mixture():
    particles = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.5]])
    beacons = np.array([[3.0, 4.0], [0.0, -2.0]])
    z = np.array([5.2, 2.5])
    got = range_log_likelihood(particles, beacons, z, 0.3, 0.1, 50.0)
    for i, p in enumerate(particles):
        h = np.hypot(*(beacons - p[:2]).T)
        want = np.sum(np.log(0.9 * norm.pdf(z, h, 0.3) + 0.1 / 50.0))
        assert got[i] == pytest.approx(want)


def test_mcl_localises_on_the_beacon_map():
    start, steps, truth = _stream(n=150)
    mcl = RangeMCL(RangeMCLConfig(n_particles=300))
    mcl.reset(start, 0, _setup())
    poses = np.array([mcl.step(s).pose.as_array() for s in steps])
    assert np.max(np.hypot(*(poses[:, :2] - truth[:, :2]).T)) < 0.3
