"""The place-recognition benchmark: pairs, measures with known answers, descriptors, the command."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from analysis.cli import main
from analysis.placerec.benchmark import BenchmarkPlan, score_world, summarise, world_ref
from analysis.placerec.descriptors import (
    BUILTIN_DESCRIPTORS,
    RatSLAMTemplates,
    VisualGraphDescriptor,
    load_descriptor,
)
from analysis.placerec.scoring import PairRule, label_pairs, world_measures
from baselines.place_recognition import PlaceRecognizer, shifted_similarities
from baselines.ratslam.local_view import template_errors
from ratslam2.core.interface import Pose2
from ratslam2.core.setup import CameraSetup, OdometryNoise, SensorSetup
from scenarios.episode import Episode

FORWARD = CameraSetup(64, 48, math.radians(90))
PANORAMA = CameraSetup(128, 32, 2 * math.pi)


# ------------------------------------------------------------------ measures with known answers
def test_a_perfect_similarity_scores_one_everywhere():
    rng = np.random.default_rng(0)
    m = world_measures(rng.uniform(0.6, 1.0, 200), rng.uniform(0.0, 0.5, 5000))
    assert m["ap"] == 1.0 and m["recall_p100"] == 1.0 and m["recall_fm"] == 1.0
    assert m["false_at_half"] == 0.0
    assert np.all(m["precision"] == 1.0)


def test_a_random_similarity_scores_chance():
    rng = np.random.default_rng(1)
    same, different = rng.random(2000), rng.random(200_000)
    m = world_measures(same, different)
    base = 2000 / 202_000
    assert abs(m["ap"] - base) < 0.005
    assert m["recall_fm"] < 0.004  # chance: 0.1 % of same-place pairs pass 0.1 % false matches
    assert m["recall_p100"] < 0.002
    assert abs(m["false_at_half"] - 0.5) < 0.03


def test_planted_look_alikes_cap_the_recall_at_their_similarity():
    same = 0.5 + 0.5 * np.arange(100) / 99  # 40 of them above 0.8
    rng = np.random.default_rng(2)
    different = np.concatenate([rng.uniform(0.0, 0.4, 10_000), np.full(5, 0.8)])
    m = world_measures(same, different)
    assert m["recall_p100"] == pytest.approx(0.40)
    # 5 look-alikes of 10,005 pairs is within 0.1 % (10 allowed): the threshold falls below them
    assert m["recall_fm"] == 1.0
    assert m["threshold_fm"] < 0.4  # the 11th most similar different pair: one of the uniform ones
    m = world_measures(same, np.concatenate([different, np.full(20, 0.8)]))
    assert m["recall_fm"] == pytest.approx(0.40)  # 25 look-alikes: 0.1 % no longer covers them
    assert m["threshold_fm"] == 0.8  # the 11th most similar is one of the 25 look-alikes


def test_pairs_are_labelled_by_distance_heading_and_gap():
    poses = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.2], [0.3, 0.0, 2.0], [5.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    steps = np.array([0, 60, 120, 180, 200])
    rule = PairRule()
    later, earlier, same = label_pairs(poses, steps, rule, any_heading=False)
    got = {(int(a), int(b)): bool(s) for a, b, s in zip(later, earlier, same)}
    # 1-0 same; 2-0 and 2-1 turned away: neither; 3-* different; 4-0 and 4-1 at 1 m / 0.7 m: neither;
    # 4-3 is 4 m apart but only 20 steps later: not scored
    assert got == {(1, 0): True, (3, 0): False, (3, 1): False, (3, 2): False}
    later, earlier, same = label_pairs(poses, steps, rule, any_heading=True)
    got = {(int(a), int(b)): bool(s) for a, b, s in zip(later, earlier, same)}
    assert got[(2, 0)] and got[(2, 1)]  # a panorama sees every heading


# ------------------------------------------------------------------ a synthetic world, end to end
def _episode(camera, images, truth):
    n = len(truth)
    return Episode(scenario="synthetic", spec_hash="s", seed=0, spec={"name": "synthetic"},
                   setup=SensorSetup(dt=0.1, bounds=(0, 0, 10, 10), odometry_noise=OdometryNoise(),
                                     camera=camera),
                   initial_pose=Pose2(*truth[0]), times=0.1 * np.arange(1, n + 1),
                   odometry=np.zeros((n, 4)), truth=truth, images=images)


def _loops(n_laps=3, per_lap=120):
    """Laps of a 2 m-radius circle: each place is revisited every lap at the same heading."""
    a = np.tile(np.linspace(0, 2 * np.pi, per_lap, endpoint=False), n_laps)
    return np.column_stack([5 + 2 * np.cos(a), 5 + 2 * np.sin(a), a + np.pi / 2])


class PositionDescriptor:
    """Reads the true position written into each image: a perfect front end."""

    name = "position"

    def __init__(self, camera):
        self.camera = camera

    def describe(self, images):
        return images[:, 0, :2, 0].astype(float) / 10.0

    def similarity(self, queries, stored):
        return -cdist(queries, stored)


class LookAlikeDescriptor(PositionDescriptor):
    """A perfect front end, except that one far place looks like the first."""

    name = "look-alike"

    def describe(self, images):
        d = super().describe(images)
        far = np.hypot(d[:, 0] - 7.0, d[:, 1] - 5.0) < 0.3  # a stretch of the circle opposite (3, 5)
        d[far] = [3.0, 5.0]
        return d


def _position_images(truth):
    images = np.zeros((len(truth), 4, 4, 3), dtype=np.uint8)
    images[:, 0, :2, 0] = np.round(truth[:, :2] * 10).astype(np.uint8)
    return images


def test_score_world_is_perfect_for_the_truth_and_capped_by_a_planted_look_alike():
    truth = _loops()
    episode = _episode(CameraSetup(4, 4, math.radians(90)), _position_images(truth), truth)
    plan = BenchmarkPlan(families=("synthetic",), stride=1)
    perfect = score_world(episode, PositionDescriptor, plan)
    assert perfect["n_same"] > 100
    assert perfect["recall_p100"] == 1.0 and perfect["recall_fm"] == 1.0
    assert perfect["ap"] == pytest.approx(1.0)
    alike = score_world(episode, LookAlikeDescriptor, plan)
    assert alike["recall_p100"] < 0.2  # the look-alike place matches the first one exactly
    assert alike["false_at_half"] > 0.0


# ------------------------------------------------------------------ the built-ins are the estimators' kernels
def test_builtin_similarities_equal_the_estimators_own_comparisons():
    rng = np.random.default_rng(3)
    images = rng.integers(0, 256, size=(6, 48, 64, 3), dtype=np.uint8)
    rat = RatSLAMTemplates(FORWARD)
    t = rat.describe(images)
    cfg = rat.config
    for i in range(len(t)):
        ref = template_errors(t, t[i], cfg.vt_shift_match, cfg.vt_step_match)
        np.testing.assert_allclose(rat.similarity(t[i:i + 1], t)[0], -ref, atol=1e-12)
    vg = VisualGraphDescriptor(FORWARD)
    d = vg.describe(images)
    sq = np.sum(d * d, axis=2)
    for i in range(len(d)):
        ref, _ = shifted_similarities(d, sq, d[i], vg.config.max_shift)
        np.testing.assert_allclose(vg.similarity(d[i:i + 1], d)[0], ref, atol=1e-12)


@pytest.mark.parametrize("name", sorted(BUILTIN_DESCRIPTORS))
def test_every_builtin_recognises_a_turned_panorama(name):
    rng = np.random.default_rng(4)
    place = rng.integers(0, 256, size=(32, 128, 3), dtype=np.uint8)
    other = rng.integers(0, 256, size=(32, 128, 3), dtype=np.uint8)
    turned = np.roll(place, 32, axis=1)  # a quarter turn: a whole number of every descriptor's columns
    images = np.stack([place, other, turned])
    for camera, wraps in ((PANORAMA, True), (CameraSetup(128, 32, math.radians(90)), False)):
        desc = BUILTIN_DESCRIPTORS[name](camera)
        s = desc.similarity(desc.describe(images), desc.describe(images))
        assert s.shape == (3, 3)
        if wraps:
            assert s[2, 0] == pytest.approx(s[0, 0]) and s[2, 0] > s[2, 1]
        else:
            assert s[2, 0] < s[0, 0] - 1e-6


def test_world_refs_name_the_axes():
    assert world_ref("rooms", "plain", "forward", "test", 7) == "rooms:test:7"
    assert world_ref("rooms", "textured", "forward", "test", 7) == "rooms+textured:test:7"
    assert world_ref("rooms", "plain", "panoramic", "test", 7) == "rooms+panoramic:test:7"
    assert world_ref("rooms", "textured", "panoramic", "test", 7) == "rooms+textured+panoramic:test:7"
    with pytest.raises(ValueError, match="--appearance"):
        world_ref("rooms", "glossy", "forward", "test", 7)
    with pytest.raises(ValueError, match="--camera"):
        world_ref("rooms", "plain", "fisheye", "test", 7)


def test_summary_gives_intervals_over_worlds():
    import pandas as pd

    rows = [{"descriptor": "d", "camera": "forward", "family": "f", "appearance": "plain", "world": w,
             "n_same": 10, "n_different": 100, "ap": v, "recall_p100": v, "recall_fm": v,
             "false_at_half": 0.0, "precision": [v] * 51} for w, v in enumerate([0.2, 0.4, 0.6])]
    summary, curves = summarise(pd.DataFrame(rows))
    row = summary.iloc[0]
    assert row["recall_fm"] == pytest.approx(0.4) and row["worlds"] == 3
    assert 0.2 <= row["recall_fm_low"] < 0.4 < row["recall_fm_high"] <= 0.6
    assert np.allclose(curves["precision"], 0.4)


# ------------------------------------------------------------------ a user's descriptor; bad input
def test_a_users_descriptor_is_loaded_and_a_non_descriptor_is_refused(tmp_path, monkeypatch):
    (tmp_path / "mydescs.py").write_text(textwrap.dedent("""
        import numpy as np
        class Mine:
            name = "mine"
            def __init__(self, camera):
                pass
            def describe(self, images):
                return images.reshape(len(images), -1).astype(float)
            def similarity(self, queries, stored):
                return queries @ stored.T
        class NotOne:
            name = "not-one"
            def describe(self, images):
                return images
        """))
    monkeypatch.syspath_prepend(str(tmp_path))
    assert load_descriptor("mydescs:Mine").name == "mine"
    with pytest.raises(ValueError, match=r"'mydescs:NotOne' is not a descriptor: .*'similarity'"):
        load_descriptor("mydescs:NotOne")
    out = tmp_path / "out"
    code = main(["place-recognition", "--family", "rooms", "--worlds", "1", "--descriptors", "hog",
                 "mydescs:NotOne", "--out", str(out)])
    assert code == 2 and not out.exists()


@pytest.mark.parametrize("argv, needle", [
    (["--descriptors", "json:JSONDecoder"], "'json:JSONDecoder' is not a descriptor"),
    (["--descriptors", "no_such_module_xyz:Thing"], "cannot import module"),
    (["--descriptors", "sift"], "neither a built-in"),
    (["--appearance", "glossy"], "--appearance must be one of"),
    (["--camera", "fisheye"], "--camera must be one of"),
    (["--family", "nosuchfamily"], "nosuchfamily"),
    (["--stride", "0"], "--stride"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, needle):
    out = tmp_path / "out"
    code = main(["place-recognition", "--worlds", "1", "--out", str(out), *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and needle in err
    assert not out.exists()


def test_the_report_includes_the_benchmark_section(results_factory, tmp_path):
    import pandas as pd

    from analysis.placerec.report import write_outputs

    root = results_factory([{"estimator": "odometry", "scenario": "open", "seed": 0, "ate_m": 1.0,
                             "heading_rmse_deg": 2.0, "final_error_m": 1.0, "kidnaps": 0,
                             "kidnaps_recovered": 0, "steps_to_recover": np.nan}])
    rows = [{"descriptor": "hog", "camera": "stitched", "family": "rooms", "appearance": "plain", "world": w,
             "ref": f"rooms:test:{w}", "n_same": 10, "n_different": 100, "ap": 0.5, "recall_p100": 0.25,
             "recall_fm": 0.375, "false_at_half": 0.01, "precision": [0.5] * 51} for w in range(2)]
    worlds = pd.DataFrame(rows)
    summary, curves = summarise(worlds)
    write_outputs(root / "place-recognition", worlds, summary, curves)
    out = tmp_path / "rep"
    assert main(["report", str(root), "--out", str(out)]) == 0
    md = (out / "report.md").read_text()
    assert "## Place recognition" in md
    assert "| hog | stitched | rooms | plain | 2 | 50.0 [50.0, 50.0] | 25.0 [25.0, 25.0] | 37.5 [37.5, 37.5] |" in md
    assert (out / "figures" / "place_recognition.png").is_file()
    assert "Place recognition" in (out / "report.html").read_text()


def test_stitched_panoramas_turn_with_the_robot():
    from analysis.placerec.stitched import stitched_panoramas
    from scenarios.record import episode_for
    from scenarios.spec_io import load_spec

    spec = load_spec("tiny")
    episode = episode_for("tiny", 0)
    x, y, theta = episode.truth[0]
    cam = spec.sensors.camera
    k = 12  # columns of a left turn
    poses = np.array([[x, y, theta], [x, y, theta + 2 * np.pi * k / (4 * cam.width)]])
    images, setup = stitched_panoramas(spec, 0, poses)
    assert images.shape == (2, cam.height, 4 * cam.width, 3) and setup.field_of_view == 2 * np.pi
    a, b = images.astype(float)
    errors = [np.abs(np.roll(a, s, axis=1) - b).mean() for s in range(4 * cam.width)]
    assert int(np.argmin(errors)) == k  # turned left: the scene moved right by k columns
    assert errors[k] < 0.5 * np.median(errors)  # not 0: the quarters' rows are not resampled


def test_the_ratslam2_descriptor_is_the_estimators_front_end_for_each_camera():
    from analysis.placerec.descriptors import RatSLAM2Senses
    from ratslam2.core.setup import CameraSetup, SensorSetup
    from ratslam2.model.presets import PRESETS
    from ratslam2.model.senses import camera_sense

    for camera in (CameraSetup(64, 48, math.radians(90)), CameraSetup(96, 20, 2 * math.pi)):
        bench = RatSLAM2Senses(camera)
        image = np.random.default_rng(1).integers(0, 256, size=(camera.height, camera.width, 3), dtype=np.uint8)
        sense = camera_sense(PRESETS["default"].senses, SensorSetup(1.0, (0.0, 0.0, 10.0, 10.0), camera=camera))
        np.testing.assert_array_equal(bench._senses.vector(image), sense.senses.vector(image))
        assert bench.config.cols == (24 if camera.field_of_view > 6 else 12)
