"""Comparing panoramic views over circular column shifts (ratslam2.core.panorama, ExperienceMap)."""

import math

import numpy as np

from ratslam2.core.experience_map import ExperienceGraphConfig, ExperienceMap
from ratslam2.core.panorama import best_roll, is_panoramic, roll_similarity_matrix
from ratslam2.core.setup import CameraSetup


def _brute(query, stored):
    """Best cosine over np.roll shifts, one pair at a time (the reference)."""
    out = np.empty(len(stored))
    shifts = np.empty(len(stored), dtype=int)
    for k, s in enumerate(stored):
        sims = [float(np.sum(np.roll(query, -sh, axis=1) * s)) / (np.linalg.norm(query) * np.linalg.norm(s))
                for sh in range(query.shape[1])]
        out[k] = max(sims)
        shifts[k] = int(np.argmax(sims))
    return out, shifts


def test_is_panoramic_only_for_a_whole_turn():
    assert is_panoramic(CameraSetup(64, 8, 2 * math.pi))
    assert not is_panoramic(CameraSetup(64, 8, 2 * math.pi - 1e-6))
    assert not is_panoramic(CameraSetup(64, 48, math.radians(90)))
    assert not is_panoramic(None)


def test_a_rolled_view_matches_itself_at_its_shift():
    rng = np.random.default_rng(0)
    view = rng.normal(size=(5, 12))
    stored = np.stack([np.roll(view, k, axis=1) for k in (0, 3, -2, 6)] + [rng.normal(size=(5, 12))])
    sim, shift = best_roll(stored, view)
    np.testing.assert_allclose(sim[:4], 1.0)
    assert sim[4] < 0.9
    # stored = view rolled right by k: query column a equals stored column a + k, i.e. shift -k
    assert list(shift[:4]) == [0, -3, 2, 6]


def test_best_roll_and_the_matrix_agree_with_a_brute_force_search():
    rng = np.random.default_rng(1)
    queries = rng.normal(size=(4, 3, 7))
    stored = rng.normal(size=(6, 3, 7))
    matrix = roll_similarity_matrix(queries, stored)
    for i, q in enumerate(queries):
        ref, ref_shift = _brute(q, stored)
        sim, shift = best_roll(stored, q)
        np.testing.assert_allclose(sim, ref, atol=1e-12)
        np.testing.assert_allclose(matrix[i], ref, atol=1e-12)
        assert np.all(np.mod(shift, 7) == ref_shift)


def test_experience_map_compares_panoramic_views_at_any_heading():
    rng = np.random.default_rng(2)
    rows, cols = 6, 12
    views = rng.normal(size=(3, rows * cols))
    query = np.roll(views[1].reshape(rows, cols), 4, axis=1).reshape(-1)  # node 1 seen turned by 4 columns
    for columns, expect_one in ((cols, True), (None, False)):
        m = ExperienceMap(ExperienceGraphConfig(), rows * cols, keep_views=True, columns=columns)
        for k, v in enumerate(views):
            m.add(np.zeros(3), np.zeros(3), k, v)
        node, sim = m.best_view(np.arange(3), query)
        if expect_one:
            assert node == 1 and math.isclose(sim, 1.0)
        else:
            assert sim < 0.9  # a forward camera's comparison does not turn


def test_ratslam2_compares_views_over_rolls_only_with_a_panorama():
    from dataclasses import replace

    from ratslam2.core.interface import Pose2
    from ratslam2.core.setup import SensorSetup
    from ratslam2.model.slam import RatSLAM2

    base = RatSLAM2.presets["default"]
    cfg = replace(base, scaffold=replace(base.scaffold, modules=((4, 4, 4), (5, 5, 5)), n_h=200))
    # a panorama is described by the preset's panoramic senses (24 columns), a forward view by 12
    assert (cfg.senses.cols, cfg.senses.panoramic_cols) == (12, 24)
    for fov, columns in ((2 * math.pi, 24), (math.radians(90), None)):
        est = RatSLAM2(cfg)
        est.reset(Pose2(1.0, 1.0, 0.0), 0, SensorSetup(dt=0.1, bounds=(0, 0, 5, 5),
                                                       camera=CameraSetup(48, 8, fov)))
        assert est.map.columns == columns
