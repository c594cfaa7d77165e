"""Episodes carry range readings: saved, loaded, handed out per step; files without them load."""

import json

import numpy as np
import pytest

from ratslam2.core.interface import Pose2, RangeObservation
from ratslam2.core.setup import RangeSensorSetup, SensorSetup
from scenarios.episode import (
    Episode,
    content_checksum,
    load_arrays,
    save_arrays,
    setup_from_dict,
    setup_to_dict,
)


def _episode(ranges=None):
    n = 5
    setup = SensorSetup(dt=0.1, bounds=(0.0, 0.0, 5.0, 5.0),
                        range_sensor=RangeSensorSetup(range_sigma=0.3, max_range=50.0, range_bias=1.5),
                        beacon_map={3: (1.0, 2.0), 7: (4.0, 0.5)})
    return Episode(scenario="r", spec_hash="h", seed=0, spec={"name": "r"}, setup=setup,
                   initial_pose=Pose2(0.0, 0.0, 0.0), times=0.1 * np.arange(1, n + 1),
                   odometry=np.tile([0.1, 0.0, 0.0, 0.1], (n, 1)), truth=np.zeros((n, 3)),
                   ranges=np.zeros((0, 3)) if ranges is None else ranges)


def test_ranges_round_trip_and_reach_their_steps(tmp_path):
    ranges = np.array([[0, 3, 2.5], [2, 7, 4.0], [2, 3, 1.25], [4, -1, 9.0]])
    ep = _episode(ranges)
    back = Episode.load(ep.save(tmp_path / "e.npz"))
    assert np.array_equal(back.ranges, ranges)
    assert back.setup == ep.setup
    assert back.step(2).ranges == (RangeObservation(7, 4.0), RangeObservation(3, 1.25))
    assert back.step(1).ranges == ()
    assert back.step(4).ranges == (RangeObservation(None, 9.0),)


def test_an_episode_file_without_ranges_loads_with_an_empty_table(tmp_path):
    # a file as written before ranges existed: no 'ranges' array, a setup dict without range keys
    ep = _episode()
    path = ep.save(tmp_path / "old.npz")
    arrays = load_arrays(path)
    meta = json.loads(bytes(arrays.pop("meta")).decode())
    assert "ranges" not in arrays
    meta.pop("checksum")
    meta["setup"].pop("range_sensor")
    meta["setup"].pop("beacon_map")
    meta["checksum"] = content_checksum(meta, arrays)
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    save_arrays(path, arrays)
    old = Episode.load(path)
    assert old.ranges.shape == (0, 3) and old.setup.range_sensor is None and old.setup.beacon_map == {}
    assert old.step(0).ranges == ()


def test_a_setup_without_range_sensor_keeps_its_old_dict():
    plain = SensorSetup(dt=0.1, bounds=(0.0, 0.0, 1.0, 1.0))
    d = setup_to_dict(plain)
    assert "range_sensor" not in d and "beacon_map" not in d
    assert setup_from_dict(d) == plain


def test_unsorted_or_out_of_range_ranges_are_refused():
    with pytest.raises(ValueError, match="Episode.ranges must be sorted"):
        _episode(np.array([[2, 3, 1.0], [1, 3, 1.0]]))
    with pytest.raises(ValueError, match="Episode.ranges must be sorted"):
        _episode(np.array([[9, 3, 1.0]]))
    with pytest.raises(ValueError, match=r"Episode.ranges must have shape \(k, 3\)"):
        _episode(np.zeros((2, 4)))
