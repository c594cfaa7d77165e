"""The camera baselines' front ends take a panorama: a change of heading is a column roll."""

import math

import numpy as np

from baselines.place_recognition import PlaceRecognitionConfig, PlaceRecognizer
from baselines.ratslam import RatSLAM
from baselines.ratslam.local_view import template_errors
from ratslam2.core.interface import Odometry, Pose2, Step
from ratslam2.core.setup import CameraSetup, SensorSetup

H, W = 12, 64  # a panorama strip: 64 columns over 360 degrees


def _panorama(seed):
    return np.random.default_rng(seed).integers(0, 256, size=(H, W, 3), dtype=np.uint8)


def test_place_recognizer_recognises_a_turned_panorama_and_its_heading():
    cfg = PlaceRecognitionConfig(crop=(0.0, 1.0), sequence_length=1, exclude_recent=1, threshold=0.99)
    rec = PlaceRecognizer(cfg, (H, W), 2 * math.pi)
    assert rec.panoramic
    place = _panorama(0)
    rec.add(_panorama(1))
    rec.add(place)
    # the robot turned left by 3 descriptor columns (12 pixels): the scene moved right
    match = rec.add(np.roll(place, 3 * W // cfg.cols, axis=1))
    assert match is not None and match.view == 1
    assert math.isclose(match.score, 1.0, abs_tol=1e-9)
    assert match.shift == 3
    assert math.isclose(match.heading_offset, 3 * 2 * math.pi / cfg.cols)


def test_a_forward_place_recognizer_does_not_wrap():
    cfg = PlaceRecognitionConfig(crop=(0.0, 1.0), sequence_length=1, exclude_recent=1, threshold=0.99)
    rec = PlaceRecognizer(cfg, (H, W), math.radians(90))
    assert not rec.panoramic
    place = _panorama(0)
    rec.add(place)
    assert rec.add(np.roll(place, 6 * W // cfg.cols, axis=1)) is None


def test_wrapped_template_errors_find_a_rolled_template():
    rng = np.random.default_rng(3)
    templates = rng.random((4, 6, 32))
    view = np.roll(templates[2], 11, axis=1)
    err = template_errors(templates, view, shift=2, step=1, wrap=True)
    assert int(np.argmin(err)) == 2 and err[2] == 0.0
    assert template_errors(templates, view, shift=2, step=1)[2] > 0.1  # the forward comparison


def test_ratslam_on_a_panorama_matches_a_turned_view():
    setup = SensorSetup(dt=0.1, bounds=(0, 0, 5, 5), camera=CameraSetup(W, H, 2 * math.pi))
    est = RatSLAM()
    est.reset(Pose2(1.0, 1.0, 0.0), 0, setup)
    place = _panorama(4)
    first = est.step(Step(0.1, Odometry(0.0, 0.0, 0.0), place))
    assert first.info["new_template"] == 1.0
    turned = est.step(Step(0.2, Odometry(0.0, 0.0, 0.5), np.roll(place, 10, axis=1)))
    assert turned.info["new_template"] == 0.0 and turned.info["template_error"] < 1e-9
