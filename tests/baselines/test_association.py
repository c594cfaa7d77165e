"""Data association kernels: nearest neighbour and JCBB against hand-computed cases and brute force."""

import itertools

import numpy as np
import pytest
from scipy.stats import chi2

from baselines import range_bearing
from baselines.association import (
    DROPPED,
    NEW,
    AssociationConfig,
    check_identities,
    jcbb,
    joint_mahalanobis,
    landmark_uses,
    mahalanobis_table,
    nearest_neighbour,
    unassigned_kind,
)
from ratslam2.core.interface import Sensor
from ratslam2.core.setup import LandmarkSensorSetup, SensorSetup


def test_mahalanobis_table_and_nearest_neighbour_on_a_hand_computed_case():
    # Two landmarks predicted at (2, 0) and (3, 0.5); S_0 = diag(1, 0.25), S_1 = diag(4, 1).
    zhat = np.array([[2.0, 0.0], [3.0, 0.5]])
    S = np.array([np.diag([1.0, 0.25]), np.diag([4.0, 1.0])])
    z = np.array([[2.5, 0.1], [3.0, 0.4], [9.0, 0.0]])
    d2 = mahalanobis_table(z, zhat, S)
    # reading 0: (0.5^2/1 + 0.1^2/0.25, 0.5^2/4 + 0.4^2/1) = (0.29, 0.2225)
    # reading 1: (1 + 0.16/0.25, 0 + 0.01) = (1.64, 0.01); reading 2: (49, 36/4 + 0.25)
    expected = np.array([[0.29, 0.2225], [1.64, 0.01], [49.0, 9.25]])
    np.testing.assert_allclose(d2, expected, rtol=1e-12)
    # Globally: (1, 1) is the smallest pair, so reading 0 takes landmark 0 although landmark 1 is
    # nearer to it; reading 2 is outside the gate of 5.99.
    assert nearest_neighbour(d2, chi2.ppf(0.95, 2)).tolist() == [0, 1, -1]


def test_bearing_residuals_wrap_across_pi():
    d2 = mahalanobis_table([[1.0, np.pi - 0.01]], [[1.0, -np.pi + 0.01]], [np.eye(2)])
    assert d2[0, 0] == pytest.approx(0.02**2)


def test_unassigned_readings_are_new_only_far_from_every_landmark():
    d2 = np.array([[1.0, 50.0], [10.0, 60.0], [40.0, 30.0]])
    out = unassigned_kind(d2, np.array([0, -1, -1]), new_landmark_gate=23.0)
    assert out.tolist() == [0, DROPPED, NEW]
    assert unassigned_kind(np.zeros((2, 0)), np.array([-1, -1]), 23.0).tolist() == [NEW, NEW]


def _brute_force(z, zhat, H, P, R, gate, joint_probability):
    """Every one-to-one hypothesis, individually and jointly compatible: most pairs, then least d2."""
    K, L = len(z), len(zhat)
    S = np.einsum("lin,nm,ljm->lij", H, P, H) + R
    d2 = mahalanobis_table(z, zhat, S)
    best, best_key = None, None
    for hyp in itertools.product(range(-1, L), repeat=K):
        used = [j for j in hyp if j >= 0]
        if len(used) != len(set(used)) or any(j >= 0 and d2[k, j] > gate for k, j in enumerate(hyp)):
            continue
        joint = joint_mahalanobis(z, zhat, H, P, R, hyp)
        if used and joint > chi2.ppf(joint_probability, 2 * len(used)):
            continue
        key = (-len(used), joint)
        if best_key is None or key < best_key:
            best, best_key = hyp, key
    return np.array(best)


@pytest.mark.parametrize("seed", range(12))
def test_jcbb_finds_the_brute_force_hypothesis(seed):
    rng = np.random.default_rng(seed)
    n_lm = int(rng.integers(2, 5))
    # an EKF-SLAM-like state: an uncertain pose and a few landmarks, correlated
    pose = np.array([0.0, 0.0, 0.0])
    landmarks = rng.uniform(-3, 3, size=(n_lm, 2)) + np.array([4.0, 0.0])
    A = rng.normal(size=(3 + 2 * n_lm, 3 + 2 * n_lm)) * 0.08
    P = A @ A.T + np.diag([0.05, 0.05, 0.02] + [0.02] * (2 * n_lm))
    Hp, Hm = range_bearing.observation_jacobians(pose, landmarks)
    H = np.zeros((n_lm, 2, 3 + 2 * n_lm))
    H[:, :, :3] = Hp
    for j in range(n_lm):
        H[j, :, 3 + 2 * j:5 + 2 * j] = Hm[j]
    zhat = range_bearing.observation_model(pose, landmarks)
    R = np.diag([0.05**2, 0.03**2])
    # readings of a random subset of the landmarks (seen from a perturbed pose), plus clutter
    true_pose = pose + rng.normal(size=3) * [0.3, 0.3, 0.1]
    seen = rng.permutation(n_lm)[: int(rng.integers(1, n_lm + 1))]
    z = range_bearing.observation_model(true_pose, landmarks[seen]) + rng.normal(size=(len(seen), 2)) * [0.05, 0.03]
    if rng.random() < 0.5:
        z = np.vstack([z, [rng.uniform(1, 6), rng.uniform(-1, 1)]])
    gate = chi2.ppf(0.99, 2)
    found = jcbb(z, zhat, H, P, R, gate, 0.99)
    expected = _brute_force(z, zhat, H, P, R, gate, 0.99)
    assert found.tolist() == expected.tolist()


def test_jcbb_rejects_a_pairing_that_each_reading_passes_alone_but_not_jointly():
    # A linear toy: the state is a 2-D offset with sigma 1 shared by both predictions, the
    # readings noise is small. Each reading is 1 sigma off its landmark, in opposite directions:
    # individually fine, jointly impossible (one common offset cannot explain both).
    zhat = np.array([[0.0, 0.0], [5.0, 0.0]])
    H = np.array([np.eye(2), np.eye(2)])
    P = np.eye(2)
    R = 0.01 * np.eye(2)
    z = np.array([[1.0, 0.0], [4.0, 0.0]])
    gate = chi2.ppf(0.99, 2)
    assert nearest_neighbour(mahalanobis_table(z, zhat, H @ P @ H.transpose(0, 2, 1) + R), gate).tolist() == [0, 1]
    pairing = jcbb(z, zhat, H, P, R, gate, 0.99)
    assert (pairing >= 0).sum() == 1
    # the same readings shifted together are jointly compatible: both are paired
    assert jcbb(z + [[0.0, 0.0], [2.0, 0.0]], zhat, H, P, R, gate, 0.99).tolist() == [0, 1]


def test_association_config_rejects_bad_values_naming_the_field():
    with pytest.raises(ValueError, match="AssociationConfig.method"):
        AssociationConfig(method="greedy")
    with pytest.raises(ValueError, match="AssociationConfig.gate_probability"):
        AssociationConfig(gate_probability=1.0)
    with pytest.raises(ValueError, match="AssociationConfig.new_landmark_probability"):
        AssociationConfig(gate_probability=0.99, new_landmark_probability=0.9)
    with pytest.raises(ValueError, match="AssociationConfig.max_nodes"):
        AssociationConfig(max_nodes=0)


def test_uses_and_the_identity_check_follow_the_method():
    assert landmark_uses(AssociationConfig()) == {Sensor.ODOMETRY, Sensor.LANDMARKS}
    assert landmark_uses(AssociationConfig(method="nn")) == {Sensor.ODOMETRY, Sensor.ANONYMOUS_LANDMARKS}
    blind = SensorSetup(1.0, (0, 0, 1, 1), landmark_sensor=LandmarkSensorSetup(4.0, 3.0, 0.1, 0.1, identities=False))
    with pytest.raises(ValueError, match="needs landmark ids.*ekf:nn"):
        check_identities("EKF", "EKFConfig", "ekf:nn", AssociationConfig(), blind)
    check_identities("EKF", "EKFConfig", "ekf:nn", AssociationConfig(method="nn"), blind)


def test_jcbb_within_a_small_search_budget_still_returns_a_valid_hypothesis():
    # ten readings of ten landmarks stacked on one spot: every pairing is compatible
    zhat = np.zeros((10, 2)) + [3.0, 0.0]
    H = np.tile(np.eye(2), (10, 1, 1))
    P, R = 0.01 * np.eye(2), 0.01 * np.eye(2)
    z = zhat + 0.001
    gate = chi2.ppf(0.99, 2)
    out = jcbb(z, zhat, H, P, R, gate, 0.99, max_nodes=50)
    paired = out[out >= 0]
    assert len(set(paired.tolist())) == len(paired)  # one-to-one
    assert joint_mahalanobis(z, zhat, H, P, R, out) <= chi2.ppf(0.99, 2 * max(1, len(paired)))


def test_the_former_name_of_jcbb_is_a_one_line_error_naming_the_new_one():
    from baselines.association import AssociationConfig
    from baselines.ekf import EKFConfig
    from ratslam2.core.config import from_mapping

    with pytest.raises(ValueError, match=r"^association: AssociationConfig\.method 'jcbc' is now called 'jcbb'$"):
        from_mapping(EKFConfig, {"association": {"method": "jcbc"}})
    assert from_mapping(EKFConfig, {"association": {"method": "jcbb"}}).association.method == "jcbb"
    with pytest.raises(ValueError, match=r"AssociationConfig\.method must be one of 'known', 'nn', 'jcbb', got 'jcbd'"):
        AssociationConfig(method="jcbd")


def test_the_gates_are_scipys_chi_square_quantiles_computed_once():
    from baselines.association import AssociationConfig, _joint_limits, chi2_quantile

    cfg = AssociationConfig(method="nn", gate_probability=0.97)
    assert cfg.gate == chi2.ppf(0.97, 2) and cfg.new_landmark_gate == chi2.ppf(cfg.new_landmark_probability, 2)
    before = chi2_quantile.cache_info().hits
    assert chi2_quantile(0.97, 2) == chi2.ppf(0.97, 2) and chi2_quantile.cache_info().hits == before + 1
    limits = _joint_limits(0.95, 4)
    np.testing.assert_array_equal(limits, chi2.ppf(0.95, [2, 4, 6, 8]))
    assert _joint_limits(0.95, 4) is limits and not limits.flags.writeable
