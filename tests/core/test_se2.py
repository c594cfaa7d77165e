"""ratslam2.core.se2 against a direct matrix computation and finite differences."""

import numpy as np

from ratslam2.core import se2


def _matrix(p):
    c, s = np.cos(p[2]), np.sin(p[2])
    return np.array([[c, -s, p[0]], [s, c, p[1]], [0.0, 0.0, 1.0]])


def _from_matrix(m):
    return np.array([m[0, 2], m[1, 2], np.arctan2(m[1, 0], m[0, 0])])


def test_compose_and_between_match_homogeneous_matrices():
    rng = np.random.default_rng(0)
    a = rng.uniform(-3, 3, (50, 3))
    b = rng.uniform(-3, 3, (50, 3))
    out = se2.compose(a, b)
    rel = se2.between(a, b)
    for k in range(50):
        np.testing.assert_allclose(out[k], _from_matrix(_matrix(a[k]) @ _matrix(b[k])), atol=1e-12)
        expected = _from_matrix(np.linalg.inv(_matrix(a[k])) @ _matrix(b[k]))
        np.testing.assert_allclose(rel[k], expected, atol=1e-12)
    np.testing.assert_allclose(se2.compose(a, rel)[:, :2], b[:, :2], atol=1e-12)


def test_difference_wraps_heading():
    d = se2.difference([1.0, 2.0, 3.1], [0.5, 1.0, -3.1])
    np.testing.assert_allclose(d, [0.5, 1.0, 6.2 - 2 * np.pi], atol=1e-12)


def test_jacobians_match_finite_differences():
    rng = np.random.default_rng(1)
    eps = 1e-6
    for _ in range(10):
        p, u = rng.uniform(-2, 2, 3), rng.uniform(-0.5, 0.5, 3)
        F, G = se2.jacobian_compose_pose(p, u), se2.jacobian_compose_increment(p)
        for j in range(3):
            dp = np.zeros(3)
            dp[j] = eps
            num_f = se2.difference(se2.compose(p + dp, u), se2.compose(p - dp, u)) / (2 * eps)
            num_g = se2.difference(se2.compose(p, u + dp), se2.compose(p, u - dp)) / (2 * eps)
            np.testing.assert_allclose(F[:, j], num_f, atol=1e-6)
            np.testing.assert_allclose(G[:, j], num_g, atol=1e-6)


def test_split_run_seed_matches_the_documented_spawn_and_rejects_bad_seeds():
    import pytest

    from ratslam2.core.seeds import split_run_seed

    seeds = split_run_seed(7)
    direct = np.random.SeedSequence(7).spawn(3)
    for got, want in zip((seeds.world, seeds.sensors, seeds.estimator), direct):
        assert np.array_equal(got.generate_state(4), want.generate_state(4))
    for bad in (-1, 1.5, True, "3"):
        with pytest.raises(ValueError, match="run seed"):
            split_run_seed(bad)


def test_one_pose_composes_bit_for_bit_as_a_batch():
    rng = np.random.default_rng(21)
    p = np.c_[rng.uniform(-10, 10, (2000, 2)), rng.uniform(-4, 4, 2000)]
    u = np.c_[rng.uniform(-3, 3, (2000, 2)), rng.choice([np.pi, -np.pi, 0.5, 2 * np.pi], 2000)]
    batch = se2.compose(p, u)
    one = np.array([se2.compose(a, b) for a, b in zip(p, u)])
    assert np.array_equal(batch, one)
