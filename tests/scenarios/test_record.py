"""Recording: determinism, kidnap semantics, the cache, calibrated odometry, quiet PyBullet."""

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest

from ratslam2.core.angles import angle_diff
from ratslam2.core.interface import Pose2
from ratslam2.core.setup import OdometryNoise
from scenarios.episode import Episode
from scenarios.record import cache_path, episode_for, record, setup_for
from scenarios.robot import HUSKY_EFFECTIVE_TRACK, HUSKY_TRACK
from scenarios.spec_io import load_spec, parse_spec


def _kinematic_kidnap_spec(noise: dict | None = None):
    return parse_spec({
        "name": "kin-kidnap",
        "world": {"width": 8.0, "height": 6.0,
                  "landmarks": [{"id": 3, "x": 6.0, "y": 3.0}, {"id": 7, "x": 2.0, "y": 5.0}]},
        "robot": {"mode": "kinematic", "start": {"x": 1.0, "y": 3.0, "theta_deg": 0.0}},
        "sensors": {"camera": {"width": 16, "height": 12}},
        "odometry": noise or {},
        "trajectory": [{"kind": "forward", "steps": 5, "distance": 1.0},
                       {"kind": "turn", "steps": 5, "angle_deg": -90.0},
                       {"kind": "forward", "steps": 4, "distance": 1.0}],
        "events": [{"kind": "kidnap", "step": 10, "to": "pose", "x": 5.0, "y": 1.0, "theta_deg": 90.0}],
    })


def _noise_free(spec):
    return dataclasses.replace(spec, odometry=OdometryNoise())


def _dead_reckon(initial: Pose2, odometry: np.ndarray) -> np.ndarray:
    pose, out = initial, []
    for dx, dy, dth, _ in odometry:
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        pose = Pose2(pose.x + c * dx - s * dy, pose.y + s * dx + c * dy, pose.theta + dth)
        out.append(pose.as_array())
    return np.array(out)


@pytest.fixture(scope="module")
def tiny_episode():
    return record(load_spec("tiny"), 3)


def test_same_spec_and_seed_give_identical_episodes(tiny_episode):
    again = record(load_spec("tiny"), 3)
    for name in ("times", "odometry", "truth", "landmarks", "images"):
        np.testing.assert_array_equal(getattr(again, name), getattr(tiny_episode, name), err_msg=name)


def test_another_seed_changes_the_noise_but_not_the_scripted_motion(tiny_episode):
    other = record(load_spec("tiny"), 4)
    np.testing.assert_array_equal(other.truth, tiny_episode.truth)  # no random choices in tiny
    assert np.abs(other.odometry - tiny_episode.odometry).max() > 1e-4
    assert not np.array_equal(other.landmarks[:, 2:], tiny_episode.landmarks[:, 2:])


def test_random_tour_depends_on_the_world_seed():
    spec = parse_spec({
        "name": "tour", "world": {"width": 6.0, "height": 6.0},
        "robot": {"mode": "kinematic", "start": {"x": 3.0, "y": 3.0}},
        "sensors": {"camera": {"enabled": False}, "landmarks": {"enabled": False}},
        "trajectory": [{"kind": "random_tour", "steps": 30, "speed": 0.5}],
    })
    a, b, a2 = record(spec, 0), record(spec, 1), record(spec, 0)
    np.testing.assert_array_equal(a.truth, a2.truth)
    assert np.abs(a.truth - b.truth).max() > 0.1
    assert a.images is None and len(a.landmarks) == 0


def test_kidnap_step_odometry_excludes_the_jump_and_truth_jumps():
    ep = record(_noise_free(_kinematic_kidnap_spec()), 0)
    (k,) = ep.kidnaps
    assert k.step == 10 and k.pose == Pose2(5.0, 1.0, math.pi / 2)
    # Truth jumps by metres between steps 9 and 10 ...
    assert np.hypot(*(ep.truth[10, :2] - ep.truth[9, :2])) > 2.0
    # ... but step 10's odometry is only the robot's own 0.25 m forward motion from the new pose.
    np.testing.assert_allclose(ep.odometry[10, :3], [0.25, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(ep.truth[10], [5.0, 1.25, math.pi / 2], atol=1e-12)
    # Dead reckoning with the odometry alone never sees the jump.
    est = _dead_reckon(ep.initial_pose, ep.odometry)
    np.testing.assert_allclose(est[:10], ep.truth[:10], atol=1e-12)
    assert np.hypot(*(est[10, :2] - ep.truth[10, :2])) > 2.0
    # The landmarks of step 10 are seen from the new pose (landmark 3 ahead-left at (6, 3)).
    rows = ep.landmarks[ep.landmarks[:, 0] == 10]
    assert 3 in rows[:, 1]


def test_kinematic_odometry_is_truth_plus_the_specified_noise():
    noisy = record(_kinematic_kidnap_spec({"translation_floor": 0.01, "rotation_floor": 0.01}), 0)
    clean = record(_noise_free(_kinematic_kidnap_spec()), 0)
    np.testing.assert_array_equal(noisy.truth, clean.truth)
    err = noisy.odometry[:, :3] - clean.odometry[:, :3]
    assert 0.004 < err.std() < 0.02  # sigma = 0.01 per component, 42 draws


def test_seed_kidnap_follows_the_report_protocol():
    ep = record(_noise_free(load_spec("seed-kidnap")), 0)
    assert len(ep) == 35 and [k.step for k in ep.kidnaps] == [25]
    np.testing.assert_allclose(ep.odometry[:10, 0], 0.25, atol=1e-12)
    np.testing.assert_allclose(ep.odometry[10:25, 2], -math.radians(6.0), atol=1e-12)
    assert ep.truth[24, 2] == pytest.approx(-math.pi / 2, abs=1e-9)
    np.testing.assert_allclose(ep.truth[25], ep.initial_pose.as_array() + [0.25, 0, 0], atol=1e-12)


def test_landmark_readings_have_true_ids_and_respect_range_and_view(tiny_episode):
    spec = load_spec("tiny")
    lm = {l.id: (l.x, l.y) for l in spec.world.landmarks}
    s = spec.sensors.landmarks
    for step, lid, rng, bearing in tiny_episode.landmarks:
        x, y, th = tiny_episode.truth[int(step)]
        true_r = math.hypot(lm[int(lid)][0] - x, lm[int(lid)][1] - y)
        true_b = angle_diff(math.atan2(lm[int(lid)][1] - y, lm[int(lid)][0] - x), th)
        assert true_r <= s.max_range and abs(true_b) <= math.radians(s.fov_deg) / 2
        assert abs(rng - true_r) < 5 * s.range_sigma + 1e-9
        assert abs(angle_diff(bearing, true_b)) < 5 * math.radians(s.bearing_sigma_deg)


def test_cache_round_trip(tmp_path):
    spec = load_spec("seed-kidnap")
    first = episode_for("seed-kidnap", 5, tmp_path)
    path = cache_path(spec, 5, tmp_path)
    assert path.is_file() and spec.hash in path.name
    second = episode_for("seed-kidnap", 5, tmp_path)
    for name in ("odometry", "truth", "landmarks", "images"):
        np.testing.assert_array_equal(getattr(second, name), getattr(first, name))
    assert second.kidnaps == first.kidnaps and second.setup == setup_for(spec)
    direct = episode_for(str(path), 0)
    np.testing.assert_array_equal(direct.truth, first.truth)
    assert isinstance(direct, Episode) and direct.seed == 5


def test_cache_folder_from_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("RATSLAM2_CACHE", str(tmp_path))
    episode_for("seed-kidnap", 1)
    assert cache_path(load_spec("seed-kidnap"), 1).parent == tmp_path
    assert len(list(tmp_path.glob("seed-kidnap-*-s1-v*.npz"))) == 1


def test_setup_exposes_what_an_estimator_may_know():
    spec = load_spec("tiny")
    setup = setup_for(spec)
    assert setup.bounds == (0.0, 0.0, 6.0, 6.0)
    assert setup.landmark_map == {l.id: (l.x, l.y) for l in spec.world.landmarks}
    assert setup.camera.width == 32 and setup.odometry_noise == spec.odometry.added_noise()
    assert setup.landmark_sensor.bearing_sigma == pytest.approx(math.radians(2.0))


def test_calibrated_encoder_odometry_follows_truth_on_a_short_drive():
    # 7.5 m with two 90-degree turns, driven by the controller the calibration was fitted with.
    spec = parse_spec({
        "name": "short-drive", "world": {"width": 6.0, "height": 6.0},
        "robot": {"mode": "physics", "start": {"x": 1.5, "y": 1.5}},
        "sensors": {"camera": {"enabled": False}, "landmarks": {"enabled": False}},
        "trajectory": [{"kind": "waypoints", "points": [[4.0, 1.5], [4.0, 4.0], [1.5, 4.0]],
                        "speed": 0.5}],
    })
    ep = record(spec, 0)
    np.testing.assert_allclose(ep.truth[-1, :2], [1.5, 4.0], atol=0.2)  # it did drive the course

    def errors(odometry):
        est = _dead_reckon(ep.initial_pose, odometry)
        pos = np.hypot(*(est[:, :2] - ep.truth[:, :2]).T)
        return pos.max(), np.degrees(np.abs(angle_diff(est[:, 2], ep.truth[:, 2])).max())

    pos, head = errors(ep.odometry)
    assert pos < 0.2 * 7.5 and head < 20.0  # skid-steer turns slip: a few degrees per turn
    # The same wheel angles read with the geometric track: turns overstated about threefold.
    geometric = ep.odometry.copy()
    geometric[:, 2] *= HUSKY_EFFECTIVE_TRACK / HUSKY_TRACK
    pos_geo, head_geo = errors(geometric)
    assert pos_geo > 3 * pos and head_geo > 3 * head


def test_physics_encoder_odometry_differs_from_truth_without_injected_noise():
    ep = record(_noise_free(load_spec("tiny")), 0)
    true_inc = np.array([Pose2.from_array(a).between(Pose2.from_array(b)).as_array()
                         for a, b in zip(np.vstack([ep.initial_pose.as_array(), ep.truth[:-1]]), ep.truth)])
    assert np.abs(ep.odometry[:, :3] - true_inc).max() > 1e-3  # slip, not noise


def test_recording_prints_nothing(tmp_path):
    code = ("from scenarios.record import record; from scenarios.spec_io import load_spec; "
            "record(load_spec('tiny'), 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout == "" and out.stderr == ""


def test_kidnap_after_a_segment_happens_between_its_last_step_and_the_next_segment():
    spec = parse_spec({
        "name": "after-seg", "world": {"width": 8.0, "height": 6.0},
        "robot": {"mode": "kinematic", "start": {"x": 1.0, "y": 1.0}},
        "sensors": {"camera": {"enabled": False}, "landmarks": {"enabled": False}},
        "trajectory": [{"kind": "waypoints", "points": [[3.0, 1.0], [3.0, 3.0]], "speed": 0.5},
                       {"kind": "forward", "steps": 3, "distance": 0.6}],
        "events": [{"kind": "kidnap", "after_segment": 0, "to": "pose",
                    "x": 6.0, "y": 4.0, "theta_deg": 180.0}],
    })
    ep = record(spec, 0)
    (k,) = ep.kidnaps
    assert len(ep) == k.step + 3  # the forward segment's three steps follow the kidnap
    np.testing.assert_allclose(ep.truth[k.step - 1, :2], [3.0, 3.0], atol=0.15)  # waypoint reached
    np.testing.assert_allclose(ep.odometry[k.step, :3], [0.2, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(ep.truth[-1], [5.4, 4.0, math.pi], atol=1e-9)


def test_a_sensor_without_identities_records_readings_without_ids():
    import dataclasses

    spec = load_spec("tiny")
    blind = dataclasses.replace(spec, sensors=dataclasses.replace(
        spec.sensors, landmarks=dataclasses.replace(spec.sensors.landmarks, identities=False)))
    ep = record(blind, 3)
    readings = [o for s in ep.steps() for o in s.landmarks]
    assert readings and all(o.id is None for o in readings)
    assert ep.setup.landmark_sensor.identities is False
    assert set(ep.landmarks[:, 1].astype(int)) <= {lm.id for lm in spec.world.landmarks}  # the truth stays
