"""Parallel recording gives the episodes serial recording gives."""

import numpy as np

from scenarios.episode import Episode
from scenarios.record import episode_for, record_many


def test_record_many_matches_serial_recording(tmp_path):
    jobs = [("seed-kidnap", 0), ("seed-kidnap", 1), ("seed-kidnap", 0)]
    paths = record_many(jobs, cache_dir=tmp_path / "par", workers=2)
    assert len(paths) == 3 and paths[0] == paths[2] and all(p.is_file() for p in paths)
    for (name, seed), path in zip(jobs, paths):
        par = Episode.load(path)
        ser = episode_for(name, seed, tmp_path / "ser")
        assert np.array_equal(par.truth, ser.truth) and np.array_equal(par.odometry, ser.odometry)
        assert np.array_equal(par.images, ser.images)
    # everything cached: nothing is recorded again (the files are left as they are)
    before = [p.stat().st_mtime_ns for p in paths]
    record_many(jobs, cache_dir=tmp_path / "par", workers=2)
    assert [p.stat().st_mtime_ns for p in paths] == before
