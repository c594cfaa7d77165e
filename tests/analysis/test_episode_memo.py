"""The per-process episode memo: one read and one set of steps per episode, bounded, safe."""

from __future__ import annotations

import os

import numpy as np
import pytest
from synthetic_episode import make_episode

from analysis.run import episode_memo
from analysis.run.estimators import EstimatorSpec
from analysis.run.results import load_trajectory
from analysis.run.runner import RunSpec, run_one
from ratslam2.core.interface import Sensor

ODO = frozenset({Sensor.ODOMETRY})


@pytest.fixture(autouse=True)
def _empty_memo():
    episode_memo.clear()
    yield
    episode_memo.clear()


def _saved(tmp_path, name="a", n=30, seed=0):
    return str(make_episode(n, kidnap_step=None, seed=seed, name=name).save(tmp_path / f"{name}.npz"))


def test_an_unchanged_file_is_read_once_and_its_steps_built_once(tmp_path):
    path = _saved(tmp_path)
    first = episode_memo.episode(path, 0)
    assert episode_memo.episode(path, 0) is first
    a, b = episode_memo.steps(first, ODO), episode_memo.steps(first, ODO)
    assert a[7] is b[7]
    assert len(a) == 30
    step = first.step(7)
    assert a[7].odometry == step.odometry and a[7].t == step.t


def test_a_rewritten_file_is_read_again(tmp_path):
    path = _saved(tmp_path, seed=0)
    first = episode_memo.episode(path, 0)
    make_episode(30, kidnap_step=None, seed=1, name="a").save(path)  # other noise, same name
    st = os.stat(path)
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))  # a new mtime, always
    second = episode_memo.episode(path, 0)
    assert second is not first
    assert not np.array_equal(second.odometry, first.odometry)


def test_at_most_memo_size_episodes_are_kept(tmp_path):
    paths = [_saved(tmp_path, name=f"e{k}") for k in range(episode_memo.MEMO_SIZE + 1)]
    first = episode_memo.episode(paths[0], 0)
    for p in paths[1:]:
        episode_memo.episode(p, 0)
    assert episode_memo.episode(paths[-1], 0) is episode_memo.episode(paths[-1], 0)
    assert episode_memo.episode(paths[0], 0) is not first  # dropped, read again


def test_a_kept_episode_cannot_be_written_into(tmp_path):
    episode = episode_memo.episode(_saved(tmp_path), 0)
    with pytest.raises(ValueError, match="read-only"):
        episode.odometry[0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        episode.truth[0, 0] = 1.0


def test_restricted_steps_differ_by_uses_and_an_unkept_episode_is_served_too(tmp_path):
    episode = make_episode(10, kidnap_step=None)
    steps = episode_memo.steps(episode, ODO)  # not kept: built for this call
    assert steps[3].odometry == episode.step(3).odometry
    assert episode_memo.steps(episode, ODO) is not steps


def test_runs_on_a_kept_episode_are_the_runs_on_a_fresh_one(tmp_path):
    path = _saved(tmp_path, n=40)
    spec = RunSpec(EstimatorSpec("odometry"), path, 0)
    run_one(spec, tmp_path / "fresh")
    fresh = load_trajectory(tmp_path / "fresh", spec.run_id)
    run_one(spec, tmp_path / "kept")  # the episode and its steps come from the memo now
    kept = load_trajectory(tmp_path / "kept", spec.run_id)
    assert episode_memo.episode(path, 0) is episode_memo.episode(path, 0)
    np.testing.assert_array_equal(kept[["x", "y", "theta"]].to_numpy(),
                                  fresh[["x", "y", "theta"]].to_numpy())
