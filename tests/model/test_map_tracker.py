"""The experience map's tracker: its drift covariance against the matrix form, the link
variances from the calibrated noise."""

from __future__ import annotations

import math

import numpy as np

from ratslam2.core.experience_map import ExperienceMap
from ratslam2.core.setup import OdometryNoise
from ratslam2.model.map_config import ExperienceMapConfig
from ratslam2.model.map_tracker import MapTracker, squared_mahalanobis, squared_mahalanobis_xy

NOISE = OdometryNoise(translation_floor=0.01, translation_fraction=0.05, rotation_floor=0.002,
                      rotation_fraction=0.1, rotation_per_metre=0.02)


def test_propagation_is_f_p_ft_plus_q_with_the_calibrated_noise():
    rng = np.random.default_rng(5)
    cfg = ExperienceMapConfig(enabled=True)
    tr = MapTracker(ExperienceMap(cfg.graph(), 4, keep_views=False), np.array([1.0, 2.0, 0.3]), noise=NOISE)
    p = np.zeros((3, 3))
    for _ in range(50):
        u = np.array([rng.uniform(0, 0.2), rng.normal(0, 0.02), rng.normal(0, 0.1)])
        th = tr.pose()[2]
        wx = math.cos(th) * u[0] - math.sin(th) * u[1]
        wy = math.sin(th) * u[0] + math.cos(th) * u[1]
        f = np.array([[1.0, 0.0, -wy], [0.0, 1.0, wx], [0.0, 0.0, 1.0]])
        s = NOISE.sigmas(*u)
        p = f @ p @ f.T + np.diag(s ** 2)
        tr.propagate(u, cfg)
        tr.advance(u)
        np.testing.assert_allclose(tr.cov, p, rtol=1e-12, atol=1e-15)


def test_a_link_carries_the_summed_calibrated_variances_of_its_steps():
    cfg = ExperienceMapConfig(enabled=True)
    m = ExperienceMap(cfg.graph(), 4, keep_views=False)
    tr = MapTracker(m, np.zeros(3), noise=NOISE)
    tr.new_node(np.zeros(3), 0, None)
    steps = [np.array([0.1, 0.0, 0.05])] * 7
    for u in steps:
        tr.propagate(u, cfg)
        tr.advance(u)
    tr.new_node(np.zeros(3), 7, None)
    want_xy = sum(NOISE.sigmas(*u)[0] ** 2 for u in steps)
    want_th = sum(NOISE.sigmas(*u)[2] ** 2 for u in steps)
    assert m.n_links == 1
    np.testing.assert_allclose(m._links_var[0], (want_xy, want_th), rtol=1e-12)


def test_squared_mahalanobis_is_nu_solve_cov_nu():
    rng = np.random.default_rng(7)
    root = rng.normal(size=(50, 3, 3))
    cov = root @ root.transpose(0, 2, 1) + 0.01 * np.eye(3)  # SPD, some badly conditioned
    nu = rng.normal(size=(50, 3)) * [2.0, 2.0, 0.5]
    direct = np.array([n @ np.linalg.solve(c, n) for n, c in zip(nu, cov)])
    np.testing.assert_allclose(squared_mahalanobis(nu, cov), direct, rtol=1e-9)
    # the position block alone: the test a panorama's drift gate makes
    direct_xy = np.array([n[:2] @ np.linalg.solve(c[:2, :2], n[:2]) for n, c in zip(nu, cov)])
    np.testing.assert_allclose(squared_mahalanobis_xy(nu[:, :2], cov[:, :2, :2]), direct_xy, rtol=1e-9)
