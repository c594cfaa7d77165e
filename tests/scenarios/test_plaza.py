"""The Plaza logs read from the installed gtsam data: counts, beacons, conversion, name resolution."""

import numpy as np
import pytest
from scipy.io import loadmat

from ratslam2.core import se2
from ratslam2.core.angles import angle_diff
from scenarios import plaza
from scenarios.record import episode_for


@pytest.fixture(scope="module", params=["plaza1", "plaza2"])
def log(request):
    return request.param, plaza.load_log(request.param)


def _path_length(xy):
    return float(np.hypot(*np.diff(xy[:, :2], axis=0).T).sum())


def test_counts_and_beacon_ids_match_the_data_file(log):
    name, ep = log
    raw = loadmat(plaza.data_file(name))
    assert len(ep) == len(raw["DR"]) == len(raw["GT"]) - 1
    assert len(ep.ranges) == len(raw["TD"])
    assert sorted(ep.setup.beacon_map) == [0, 1, 5, 6]
    assert sorted(np.unique(ep.ranges[:, 1]).astype(int)) == [0, 1, 5, 6]
    for row in raw["TL"]:
        assert ep.setup.beacon_map[int(row[0])] == pytest.approx((row[1], row[2]))
    expected = {"plaza1": (9657, 3529), "plaza2": (4090, 1816)}[name]
    assert (len(ep), len(ep.ranges)) == expected


def test_integrated_odometry_follows_the_true_path_length(log):
    name, ep = log
    pose = ep.initial_pose.as_array()
    path = [pose]
    for o in ep.odometry:
        pose = se2.compose(pose, o[:3])
        path.append(pose)
    truth = np.vstack([ep.initial_pose.as_array(), ep.truth])
    ratio = _path_length(np.array(path)) / _path_length(truth)
    assert abs(ratio - 1) < 0.02
    km = {"plaza1": 1.86, "plaza2": 1.35}[name]
    assert _path_length(truth) / 1e3 == pytest.approx(km, abs=0.01)


def test_time_stamps_are_uneven_positive_and_match_the_odometry_dt(log):
    _, ep = log
    dt = ep.odometry[:, 3]
    assert np.all(dt > 0) and dt.max() / dt.min() > 1.3
    assert np.allclose(np.cumsum(dt), ep.times)


def test_each_range_is_attached_to_the_first_step_at_or_after_its_time(log):
    name, ep = log
    td = loadmat(plaza.data_file(name))["TD"]
    dr = loadmat(plaza.data_file(name))["DR"]
    k = 100
    step = int(ep.ranges[k, 0])
    assert dr[step, 0] >= td[k, 0] and (step == 0 or dr[step - 1, 0] < td[k, 0])
    got = [(o.id, o.range) for o in ep.step(step).ranges]
    assert (int(td[k, 2]), pytest.approx(td[k, 3])) in got


def test_the_true_heading_points_along_the_direction_of_travel(log):
    _, ep = log
    d = np.diff(ep.truth[:, :2], axis=0)
    moving = np.hypot(*d.T) > 0.1
    direction = np.arctan2(d[:, 1], d[:, 0])
    assert abs(np.median(angle_diff(ep.truth[1:, 2], direction)[moving])) < 0.1


def test_the_logs_resolve_like_any_scenario_name():
    ep = episode_for("plaza2", 3)
    assert ep.scenario == "plaza2" and ep.seed == 3 and len(ep.ranges) == 1816
    assert plaza.is_log("plaza1") and not plaza.is_log("square-loop")
    with pytest.raises(ValueError, match="unknown log"):
        plaza.load_log("plaza3")


def test_compare_and_record_accept_the_logs(tmp_path):
    from analysis.commands.compare import check_scenario
    from scenarios.record import record_many

    check_scenario("plaza1")
    assert record_many([("plaza2", 0)], cache_dir=tmp_path) == [plaza.data_file("plaza2")]
    assert list(tmp_path.iterdir()) == []  # nothing cached: the log is read from gtsam's data


def test_plaza1_truth_heading_is_the_integrated_odometry_heading():
    ep = plaza.load_log("plaza1")
    integrated = ep.initial_pose.theta + np.cumsum(ep.odometry[:, 2])
    assert np.max(np.abs(angle_diff(integrated, ep.truth[:, 2]))) < 1e-6


def test_the_ranges_read_long_by_the_nominal_bias(log):
    _, ep = log
    steps = ep.ranges[:, 0].astype(int)
    beacons = np.array([ep.setup.beacon_map[int(j)] for j in ep.ranges[:, 1]])
    residual = ep.ranges[:, 2] - np.hypot(*(beacons - ep.truth[steps, :2]).T)
    assert np.median(residual) == pytest.approx(ep.setup.range_sensor.range_bias, abs=0.3)
