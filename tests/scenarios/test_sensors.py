"""The landmark sensor's range, field-of-view and line-of-sight limits; camera images."""

import math

import numpy as np
import pytest

from ratslam2.core.interface import Pose2
from scenarios.bullet import connect
from scenarios.sensors import landmark_candidates, render_camera, sense_landmarks
from scenarios.spec import CameraSpec, Clutter, Landmark, LandmarkSensorSpec, StartPose, WorldSpec
from scenarios.world import build_world


def _direct_candidates(pose, positions, max_range, fov):
    """A slow direct loop over the landmarks, the reference for the vectorised kernel."""
    out = []
    for i, (x, y) in enumerate(positions):
        r = math.hypot(x - pose.x, y - pose.y)
        b = math.atan2(y - pose.y, x - pose.x) - pose.theta
        b = math.atan2(math.sin(b), math.cos(b))
        if r <= max_range and (fov >= 2 * math.pi or abs(b) <= fov / 2):
            out.append((i, r, b))
    return out


@pytest.mark.parametrize("fov_deg", [60.0, 180.0, 360.0])
def test_candidates_match_a_direct_loop(fov_deg):
    rng = np.random.default_rng(0)
    positions = rng.uniform(0, 10, size=(200, 2))
    pose = Pose2(5.0, 4.0, 2.5)
    idx, r, b = landmark_candidates(pose, positions, 4.0, math.radians(fov_deg))
    ref = _direct_candidates(pose, positions, 4.0, math.radians(fov_deg))
    assert list(idx) == [i for i, _, _ in ref]
    np.testing.assert_allclose(r, [x for _, x, _ in ref])
    np.testing.assert_allclose(b, [x for _, _, x in ref], atol=1e-12)


def test_candidates_respect_range_and_field_of_view_limits():
    positions = np.array([[3.0, 0.0], [0.0, 3.0], [-3.0, 0.0], [6.0, 0.0], [2.0, 1.9]])
    idx, _, b = landmark_candidates(Pose2(0, 0, 0), positions, 5.0, math.radians(90.0))
    assert list(idx) == [0, 4]  # ahead within 45 degrees; behind, beside and too far are not
    assert abs(b[1]) <= math.radians(45.0)


@pytest.fixture(scope="module")
def occlusion_world():
    """Pillar 0 at (3, 2) hides pillar 1 at (5, 2) from (1, 2); pillar 2 at (3, 4) is in view."""
    spec = WorldSpec(width=8.0, height=6.0, landmarks=(
        Landmark(0, 3.0, 2.0, radius=0.2), Landmark(1, 5.0, 2.0, radius=0.2),
        Landmark(2, 3.0, 4.0, radius=0.2)))
    client = connect()
    world = build_world(client, spec, StartPose(1.0, 2.0, 0.0), np.random.default_rng(0))
    yield client, world, spec
    client.disconnect()


def _sense(occlusion_world, pose, **kw):
    client, world, spec = occlusion_world
    ids = np.array([lm.id for lm in spec.landmarks])
    pos = np.array([(lm.x, lm.y) for lm in spec.landmarks])
    bodies = np.array([world.landmark_bodies[i] for i in ids])
    sensor = LandmarkSensorSpec(range_sigma=0.0, bearing_sigma_deg=0.0, **kw)
    return sense_landmarks(client, pose, ids, pos, bodies, sensor, np.random.default_rng(0))


def test_a_pillar_behind_another_is_not_seen(occlusion_world):
    seen = _sense(occlusion_world, Pose2(1.0, 2.0, 0.0), max_range=10.0, fov_deg=180.0)
    assert sorted(seen[:, 0].astype(int)) == [0, 2]
    row = seen[seen[:, 0] == 0][0]
    assert row[1] == pytest.approx(2.0) and row[2] == pytest.approx(0.0, abs=1e-12)


def test_the_hidden_pillar_is_seen_from_the_side(occlusion_world):
    seen = _sense(occlusion_world, Pose2(5.0, 0.5, math.pi / 2), max_range=10.0, fov_deg=180.0)
    assert 1 in seen[:, 0]


def test_range_and_view_limits_apply_with_line_of_sight(occlusion_world):
    near = _sense(occlusion_world, Pose2(1.0, 2.0, 0.0), max_range=2.5, fov_deg=180.0)
    assert list(near[:, 0].astype(int)) == [0]  # pillar 2 is 2.8 m away
    narrow = _sense(occlusion_world, Pose2(1.0, 2.0, 0.0), max_range=10.0, fov_deg=20.0)
    assert list(narrow[:, 0].astype(int)) == [0]  # pillar 2 is 45 degrees to the left


def test_noise_has_the_specified_spread(occlusion_world):
    client, world, spec = occlusion_world
    ids = np.array([0])
    sensor = LandmarkSensorSpec(range_sigma=0.1, bearing_sigma_deg=3.0, max_range=10.0)
    rng = np.random.default_rng(1)
    rows = np.concatenate([
        sense_landmarks(client, Pose2(1.0, 2.0, 0.0), ids, np.array([[3.0, 2.0]]),
                        np.array([world.landmark_bodies[0]]), sensor, rng) for _ in range(400)])
    assert rows[:, 1].std() == pytest.approx(0.1, rel=0.15)
    assert np.degrees(rows[:, 2].std()) == pytest.approx(3.0, rel=0.15)
    assert rows[:, 1].mean() == pytest.approx(2.0, abs=0.02)


def test_camera_images_differ_between_places_and_are_uint8(occlusion_world):
    client, _, _ = occlusion_world
    cam = CameraSpec(width=32, height=24)
    a = render_camera(client, Pose2(1.0, 1.0, 0.0), cam)
    b = render_camera(client, Pose2(1.0, 1.0, math.pi), cam)
    c = render_camera(client, Pose2(6.0, 5.0, math.pi / 2), cam)
    assert a.shape == (24, 32, 3) and a.dtype == np.uint8
    for x, y in ((a, b), (a, c), (b, c)):
        assert np.abs(x.astype(int) - y.astype(int)).mean() > 10


def test_clutter_is_placed_clear_of_pillars_and_start():
    from scenarios.world import place_clutter

    spec = WorldSpec(width=8.0, height=8.0, landmarks=(Landmark(0, 4.0, 4.0),),
                     clutter=Clutter(count=5, clearance=1.0))
    boxes = place_clutter(spec, StartPose(1.0, 1.0), np.random.default_rng(3))
    assert boxes.shape == (5, 3)
    for x, y, side in boxes:
        r = side / math.sqrt(2)
        assert math.hypot(x - 4.0, y - 4.0) > r + 0.15 + 1.0
        assert math.hypot(x - 1.0, y - 1.0) > r + 1.0
    again = place_clutter(spec, StartPose(1.0, 1.0), np.random.default_rng(3))
    np.testing.assert_array_equal(boxes, again)
