"""A bag written with rosbags (ROS 2 sqlite3 and mcap, ROS 1) read back into the episode of the
stream that was written, and each bad input as one line naming what is wrong."""

import math
import sys

import numpy as np
import pytest

pytest.importorskip("rosbags")

from bag_writer import (  # noqa: E402
    KINDS,
    OFFSET,
    SPEED,
    TURN_RATE,
    marker_array,
    odometry,
    stream,
    stream_topics,
    typestore,
    write_bag,
)

from scenarios.episode import Episode  # noqa: E402
from scenarios.rosbag import BagImportConfig, BagTopics, bag_topics, read_bag  # noqa: E402

TOPICS = BagTopics(odometry="/odom", truth="/truth", image="/camera", landmarks="/landmarks")


def _path(tmp_path, kind):
    return tmp_path / ("drive.bag" if kind == "ros1" else f"drive-{kind}")


def _bag(tmp_path, kind="ros2-sqlite3", s=None, **kw):
    s = s or stream()
    return write_bag(_path(tmp_path, kind), kind, stream_topics(kind, s, **kw)), s


@pytest.mark.parametrize("kind", KINDS)
def test_a_written_bag_reads_back_as_the_stream(tmp_path, kind):
    path, s = _bag(tmp_path, kind)
    ep = read_bag(path, TOPICS)
    n = len(s["odo_ns"]) - 1
    assert len(ep) == n and ep.scenario == path.stem
    # times: each step at its message's header stamp, from the first message's
    np.testing.assert_allclose(ep.times, (s["odo_ns"][1:] - s["odo_ns"][0]) * 1e-9, atol=1e-12)
    dt = np.diff(s["odo_ns"]) * 1e-9
    np.testing.assert_allclose(ep.odometry[:, 3], dt, atol=1e-12)
    assert np.ptp(dt) > 0.02  # the stream is unevenly spaced
    # increments: the arc driven at SPEED and TURN_RATE, in the robot frame
    np.testing.assert_allclose(ep.odometry[:, 0], SPEED * dt, atol=1e-9)
    np.testing.assert_allclose(ep.odometry[:, 1], 0.0, atol=1e-9)
    np.testing.assert_allclose(ep.odometry[:, 2], TURN_RATE * dt, atol=1e-9)
    # truth: the truth's pose at each odometry time (the truth's frame is offset)
    expected = s["odo"] + np.array([OFFSET[0], OFFSET[1], 0.0])
    np.testing.assert_allclose(ep.initial_pose.as_array(), expected[0], atol=1e-9)
    np.testing.assert_allclose(ep.truth[:, :2], expected[1:, :2], atol=1e-9)
    np.testing.assert_allclose(np.angle(np.exp(1j * (ep.truth[:, 2] - expected[1:, 2]))), 0.0, atol=1e-9)
    # images: on the step of the odometry message each was stamped 10 ms after, others none
    with_image = {int(i) - 1: im for i, im in zip(s["img_idx"], s["images"])}
    for k in range(n):
        got = ep.step(k).image
        if k in with_image:
            np.testing.assert_array_equal(got, with_image[k])
        else:
            assert got is None
    assert ep.setup.camera.width == 8 and ep.setup.camera.height == 6
    # landmarks: marker ids and robot-frame positions as range and bearing, on their steps
    for i, rows in zip(s["lm_idx"], s["landmarks"]):
        obs = ep.step(int(i) - 1).landmarks
        assert [o.id for o in obs] == [r[0] for r in rows]
        np.testing.assert_allclose([o.range for o in obs], [math.hypot(r[1], r[2]) for r in rows])
        np.testing.assert_allclose([o.bearing for o in obs], [math.atan2(r[2], r[1]) for r in rows])
    assert ep.setup.landmark_sensor.identities
    assert len(ep.landmarks) == 2 * len(s["lm_idx"])
    # the setup: nominal dt the median period, bounds the truth's extent plus the margin
    assert ep.setup.dt == pytest.approx(np.median(dt))
    x0, y0, x1, y1 = ep.setup.bounds
    assert x0 == pytest.approx(expected[:, 0].min() - 1.0) and y1 == pytest.approx(expected[:, 1].max() + 1.0)


def test_the_episode_survives_save_and_load(tmp_path):
    path, _ = _bag(tmp_path)
    ep = read_bag(path, TOPICS)
    back = Episode.load(ep.save(tmp_path / "drive.npz"))
    np.testing.assert_array_equal(back.image_steps, ep.image_steps)
    for k in range(len(ep)):
        a, b = ep.step(k), back.step(k)
        assert a.odometry == b.odometry and a.landmarks == b.landmarks and a.t == b.t
        assert (a.image is None) == (b.image is None)
        if a.image is not None:
            np.testing.assert_array_equal(a.image, b.image)


@pytest.mark.parametrize("encoding", ["bgr8", "mono8"])
def test_image_encodings_become_rgb(tmp_path, encoding):
    path, s = _bag(tmp_path, encoding=encoding)
    ep = read_bag(path, BagTopics("/odom", "/truth", image="/camera"))
    first = s["images"][0]
    want = first if encoding == "bgr8" else np.repeat(first[:, :, :1], 3, axis=2)
    np.testing.assert_array_equal(ep.step(0).image, want)


def test_compressed_images_and_posestamped_truth(tmp_path):
    path, s = _bag(tmp_path, "ros1", compressed=True, truth_type="pose")
    ep = read_bag(path, BagTopics("/odom", "/truth", image="/camera"))
    np.testing.assert_array_equal(ep.images, s["images"])  # png is lossless
    np.testing.assert_allclose(ep.truth[:, :2], s["odo"][1:, :2] + np.array(OFFSET), atol=1e-9)


def test_odometry_outside_the_truth_is_dropped(tmp_path):
    s = stream(n=12)
    keep = s["truth_ns"] >= s["odo_ns"][3]  # the truth starts at the fourth odometry message
    s = {**s, "truth_ns": s["truth_ns"][keep], "truth": s["truth"][keep]}
    path, _ = _bag(tmp_path, s=s)
    ep = read_bag(path, BagTopics("/odom", "/truth"))
    assert len(ep) == 12 - 3 - 1
    np.testing.assert_allclose(ep.initial_pose.as_array()[:2], s["odo"][3, :2] + np.array(OFFSET))


def test_bag_topics_lists_types(tmp_path):
    path, _ = _bag(tmp_path)
    assert bag_topics(path) == {"/odom": "nav_msgs/msg/Odometry", "/truth": "nav_msgs/msg/Odometry",
                                "/camera": "sensor_msgs/msg/Image",
                                "/landmarks": "visualization_msgs/msg/MarkerArray"}


# ------------------------------------------------------------------ bad input

def _one_line(exc):
    text = str(exc.value)
    assert "\n" not in text
    return text


def test_missing_file(tmp_path):
    with pytest.raises(ValueError) as exc:
        read_bag(tmp_path / "nope.bag", TOPICS)
    assert "no such file" in _one_line(exc)


@pytest.mark.parametrize("name", ["junk.bag", "junk.txt", "folder"])
def test_not_a_bag(tmp_path, name):
    target = tmp_path / name
    if name == "folder":
        target.mkdir()
    else:
        target.write_text("this is not a bag\n")
    with pytest.raises(ValueError) as exc:
        read_bag(target, TOPICS)
    assert "not a ROS 1 or ROS 2 bag" in _one_line(exc)


def test_missing_topic_is_named_with_the_topics_present(tmp_path):
    path, _ = _bag(tmp_path)
    with pytest.raises(ValueError) as exc:
        read_bag(path, BagTopics("/odometry", "/truth"))
    text = _one_line(exc)
    assert "no odometry topic '/odometry'" in text
    assert "/camera (sensor_msgs/msg/Image)" in text and "/truth (nav_msgs/msg/Odometry)" in text


@pytest.mark.parametrize("topics, role, found", [
    (BagTopics("/camera", "/truth"), "odometry", "sensor_msgs/msg/Image"),
    (BagTopics("/odom", "/landmarks"), "truth", "visualization_msgs/msg/MarkerArray"),
    (BagTopics("/odom", "/truth", image="/odom"), "image", "nav_msgs/msg/Odometry"),
    (BagTopics("/odom", "/truth", landmarks="/camera"), "landmarks", "sensor_msgs/msg/Image"),
])
def test_wrong_message_type(tmp_path, topics, role, found):
    path, _ = _bag(tmp_path)
    with pytest.raises(ValueError) as exc:
        read_bag(path, topics)
    text = _one_line(exc)
    assert f"{role} topic" in text and f"has type {found}; allowed:" in text


def test_empty_bag_and_empty_topic(tmp_path):
    ts = typestore("ros2-sqlite3")
    empty = write_bag(tmp_path / "empty", "ros2-sqlite3", {}, ts)
    with pytest.raises(ValueError) as exc:
        read_bag(empty, TOPICS)
    assert "topics present: none" in _one_line(exc)
    silent = write_bag(tmp_path / "silent", "ros2-sqlite3", {
        "/odom": ("nav_msgs/msg/Odometry", []),
        "/truth": ("nav_msgs/msg/Odometry", [(1, odometry(ts, 1, 0.0, 0.0, 0.0))])}, ts)
    with pytest.raises(ValueError) as exc:
        read_bag(silent, BagTopics("/odom", "/truth"))
    assert "odometry topic '/odom' has no messages" in _one_line(exc)


@pytest.mark.parametrize("role", ["odometry", "truth", "image", "landmarks"])
def test_non_monotonic_header_stamps(tmp_path, role):
    s = stream()
    key = {"odometry": "odo_ns", "truth": "truth_ns", "image": "img_ns", "landmarks": "lm_ns"}[role]
    stamps = s[key].copy()
    stamps[2], stamps[1] = stamps[1], stamps[2]  # logged in order, stamped back once
    path, _ = _bag(tmp_path, s={**s, f"{key}_header": stamps})
    with pytest.raises(ValueError) as exc:
        read_bag(path, TOPICS)
    text = _one_line(exc)
    assert f"{role} topic" in text and "stamps must increase, message 2" in text


def test_repeated_odometry_stamp(tmp_path):
    s = stream()
    stamps = s["odo_ns"].copy()
    stamps[4] = stamps[3]
    path, _ = _bag(tmp_path, s={**s, "odo_ns_header": stamps})
    with pytest.raises(ValueError) as exc:
        read_bag(path, BagTopics("/odom", "/truth"))
    assert "message 4" in _one_line(exc)


def test_images_of_several_sizes(tmp_path):
    s = stream()
    images = list(s["images"])
    images[1] = np.zeros((4, 5, 3), dtype=np.uint8)
    kind = "ros2-mcap"
    topics = stream_topics(kind, {**s, "images": s["images"]})
    from bag_writer import image
    ts = typestore(kind)
    topics["/camera"] = ("sensor_msgs/msg/Image",
                         [(t, image(ts, t, im)) for t, im in zip(s["img_ns"], images)])
    path = write_bag(tmp_path / "sizes", kind, topics)
    with pytest.raises(ValueError) as exc:
        read_bag(path, BagTopics("/odom", "/truth", image="/camera"))
    assert "several sizes (5x4, 8x6)" in _one_line(exc)


def test_unread_image_encoding(tmp_path):
    s = stream()
    kind = "ros2-sqlite3"
    topics = stream_topics(kind, s)
    msgtype, msgs = topics["/camera"]
    msgs[0][1].encoding = "16UC1"
    path = write_bag(tmp_path / "enc", kind, topics)
    with pytest.raises(ValueError) as exc:
        read_bag(path, BagTopics("/odom", "/truth", image="/camera"))
    text = _one_line(exc)
    assert "image topic '/camera', message 0" in text and "'16UC1' is not read" in text


def test_no_overlap_with_the_truth(tmp_path):
    s = stream()
    late = s["truth_ns"] > s["odo_ns"][-1] - 1
    path, _ = _bag(tmp_path, s={**s, "truth_ns": s["truth_ns"][late], "truth": s["truth"][late]})
    with pytest.raises(ValueError) as exc:
        read_bag(path, BagTopics("/odom", "/truth"))
    assert "fewer than two odometry messages" in _one_line(exc)


def test_empty_marker_arrays_and_deleted_markers_give_no_readings(tmp_path):
    s = stream()
    kind = "ros2-sqlite3"
    ts = typestore(kind)
    topics = stream_topics(kind, s)
    topics["/landmarks"] = ("visualization_msgs/msg/MarkerArray", [
        (s["lm_ns"][0], marker_array(ts, s["lm_ns"][0], [])),
        (s["lm_ns"][1], marker_array(ts, s["lm_ns"][1], [(1, 1.0, 1.0)], action=2))])
    path = write_bag(tmp_path / "markers", kind, topics)
    ep = read_bag(path, TOPICS)
    assert len(ep.landmarks) == 0 and ep.setup.landmark_sensor is None


def test_config_is_validated():
    with pytest.raises(ValueError, match="BagImportConfig.camera_field_of_view must be in"):
        BagImportConfig(camera_field_of_view=0.0)
    with pytest.raises(ValueError, match="BagImportConfig.margin"):
        BagImportConfig(margin=-1.0)
    with pytest.raises(ValueError, match="BagImportConfig.image_size must be"):
        BagImportConfig(image_size=(4,))
    with pytest.raises(ValueError, match="BagImportConfig.image_size height"):
        BagImportConfig(image_size=(4, 0))
    with pytest.raises(ValueError, match="BagImportConfig.max_truth_gap"):
        BagImportConfig(max_truth_gap=0.0)


def test_images_are_area_averaged_to_image_size(tmp_path):
    path, s = _bag(tmp_path)
    ep = read_bag(path, TOPICS, BagImportConfig(image_size=(4, 3)))
    # 6 x 8 to 3 x 4: each pixel the mean of a 2 x 2 block, rounded to the nearest grey level
    blocks = s["images"].astype(float).reshape(-1, 3, 2, 4, 2, 3).mean(axis=(2, 4))
    np.testing.assert_array_equal(ep.images, np.rint(blocks).astype(np.uint8))
    assert (ep.setup.camera.width, ep.setup.camera.height) == (4, 3)
    same = read_bag(path, TOPICS, BagImportConfig(image_size=(8, 6)))  # the bag's own size
    np.testing.assert_array_equal(same.images, s["images"])


def test_only_the_attached_images_are_decoded(tmp_path, monkeypatch):
    import scenarios.rosbag as rosbag

    s = stream(n=8)
    t = s["odo_ns"]
    img_ns = np.array([t[0] - 10**9, t[1] + 10**7, t[1] + 3 * 10**7, t[2] + 10**7, t[-1] + 10**9])
    images = np.arange(len(img_ns), dtype=np.uint8)[:, None, None, None] * np.ones((1, 6, 8, 3), np.uint8)
    path, _ = _bag(tmp_path, s={**s, "img_ns": img_ns, "images": images})
    decoded = []
    real = rosbag.image_rgb
    monkeypatch.setattr(rosbag, "image_rgb", lambda msg, t: decoded.append(1) or real(msg, t))
    ep = read_bag(path, BagTopics("/odom", "/truth", image="/camera"))
    np.testing.assert_array_equal(ep.image_steps, [0, 1])
    assert len(decoded) == 2  # of five messages: two outside the steps, one beaten to its step
    assert ep.step(0).image[0, 0, 0] == 1 and ep.step(1).image[0, 0, 0] == 3


def test_a_step_inside_a_long_truth_gap_is_refused(tmp_path):
    s = stream(n=12)
    t = s["odo_ns"]
    keep = (s["truth_ns"] <= t[4]) | (s["truth_ns"] >= t[8])  # no truth between steps 3 and 7
    s = {**s, "truth_ns": s["truth_ns"][keep], "truth": s["truth"][keep]}
    path, _ = _bag(tmp_path, s=s)
    gap = (t[8] - t[4]) * 1e-9
    with pytest.raises(ValueError) as exc:
        read_bag(path, BagTopics("/odom", "/truth"), BagImportConfig(max_truth_gap=gap - 0.01))
    text = _one_line(exc)
    assert "truth topic '/truth' has 1 gap longer than max_truth_gap" in text
    assert f"the first {gap:.3f} s from {t[4] * 1e-9:.3f} s to {t[8] * 1e-9:.3f} s" in text
    ep = read_bag(path, BagTopics("/odom", "/truth"), BagImportConfig(max_truth_gap=gap + 0.01))
    assert len(ep) == 11  # allowed: interpolated across it


def test_without_rosbags_the_error_says_how_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)
    with pytest.raises(ImportError, match=r"pip install 'ratslam2\[bag\]'"):
        read_bag(tmp_path / "x.bag", TOPICS)


def test_attachment_rule_nearest_step_one_per_step(tmp_path):
    s = stream(n=8)
    t = s["odo_ns"]  # step k is odometry message k + 1
    t[3] += (t[3] - t[2]) % 2  # an even gap (ns), so that half way is a tie
    mid = (t[2] + t[3]) // 2  # half way between steps 1 and 2: a tie goes to the earlier
    img_ns = np.array([t[0] - 10**9, t[1] + 10**7, t[1] + 3 * 10**7, mid, t[-1] + 10**9])
    images = np.arange(len(img_ns), dtype=np.uint8)[:, None, None, None] * np.ones((1, 6, 8, 3), np.uint8)
    path, _ = _bag(tmp_path, s={**s, "img_ns": img_ns, "images": images})
    ep = read_bag(path, BagTopics("/odom", "/truth", image="/camera"))
    # the first and last are more than half a period outside the steps; the 10 ms one beats the 30 ms
    np.testing.assert_array_equal(ep.image_steps, [0, 1])
    assert ep.step(0).image[0, 0, 0] == 1 and ep.step(1).image[0, 0, 0] == 3


def test_episode_image_steps_are_checked(tmp_path):
    path, _ = _bag(tmp_path)
    ep = read_bag(path, TOPICS)
    fields = {f: getattr(ep, f) for f in ("scenario", "spec_hash", "seed", "spec", "setup",
                                          "initial_pose", "times", "odometry", "truth", "landmarks")}
    with pytest.raises(ValueError, match="image_steps must be strictly increasing"):
        Episode(**fields, images=ep.images, image_steps=ep.image_steps[::-1].copy())
    with pytest.raises(ValueError, match="one image per entry of image_steps"):
        Episode(**fields, images=ep.images[:1], image_steps=ep.image_steps)
    with pytest.raises(ValueError, match="strictly increasing step indices"):
        Episode(**fields, images=ep.images, image_steps=ep.image_steps + len(ep))


def test_log_time_base_for_unstamped_headers(tmp_path):
    s = stream()
    zero = {f"{k}_header": np.zeros_like(s[k]) for k in ("odo_ns", "truth_ns", "img_ns", "lm_ns")}
    unstamped, _ = _bag(tmp_path, "ros2-mcap", s={**s, **zero})
    with pytest.raises(ValueError, match="stamps must increase, message 1"):
        read_bag(unstamped, TOPICS)
    by_log = read_bag(unstamped, TOPICS, BagImportConfig(time_base="log"))
    stamped, _ = _bag(tmp_path, "ros2-sqlite3", s=s)  # logged at the times it is stamped with
    by_header = read_bag(stamped, TOPICS)
    for name in ("times", "odometry", "truth", "landmarks", "images", "image_steps"):
        np.testing.assert_array_equal(getattr(by_log, name), getattr(by_header, name))
    with pytest.raises(ValueError, match="BagImportConfig.time_base must be one of"):
        BagImportConfig(time_base="receive")


def test_a_backward_landmark_stamp_is_named_by_its_index_in_the_topic(tmp_path):
    s = stream()
    kind = "ros2-sqlite3"
    ts = typestore(kind)
    topics = stream_topics(kind, s)
    t = s["lm_ns"]
    topics["/landmarks"] = ("visualization_msgs/msg/MarkerArray", [
        (t[0], marker_array(ts, t[0], [])),  # no markers: no readings, but message 0
        (t[1], marker_array(ts, t[2], [(1, 1.0, 0.0)])),
        (t[2], marker_array(ts, t[1], [(1, 1.0, 0.0)]))])  # stamped before message 1
    path = write_bag(tmp_path / "back", kind, topics)
    with pytest.raises(ValueError, match="landmarks topic '/landmarks': stamps must increase, message 2"):
        read_bag(path, TOPICS)
