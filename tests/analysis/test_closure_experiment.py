"""The closure-ceiling experiment: the oracle experience map on synthetic odometry, and a quick run."""

import math
from types import SimpleNamespace

import numpy as np
import pandas as pd

from analysis.experiments import ExperimentArgs
from analysis.experiments.closure import oracle_closures, run_closure_ceiling
from ratslam2.experience import ExperienceMapConfig
from ratslam2.interface import Odometry, Pose2


class _Episode:
    """Laps of a 4 m square (0.1 m steps) whose odometry over-reports turns by ``turn_bias``:
    what :func:`oracle_closures` reads of an episode."""

    def __init__(self, n, turn_bias=1.0, side=40, turn_steps=6):
        pattern = [(0.1, 0.0)] * side + [(0.0, (math.pi / 2) / turn_steps)] * turn_steps
        self.initial_pose = pose = Pose2(1.0, 1.0, 0.0)
        truth, self._odo = [], []
        for k in range(n):
            dx, dth = pattern[k % len(pattern)]
            pose = pose.compose(Odometry(dx, 0.0, dth))
            truth.append(pose.as_array())
            self._odo.append(Odometry(dx, 0.0, dth * turn_bias))
        self.truth = np.array(truth)

    def __len__(self):
        return len(self._odo)

    def step(self, t):
        return SimpleNamespace(odometry=self._odo[t])


def _dead_reckoning(episode):
    pose, out = episode.initial_pose, []
    for t in range(len(episode)):
        pose = pose.compose(episode.step(t).odometry)
        out.append(pose.as_array())
    return np.array(out)


def test_without_revisits_the_oracle_is_dead_reckoning():
    ep = _Episode(n=40, turn_bias=1.1)  # one side: never back anywhere
    poses, closures, _ = oracle_closures(ep, ExperienceMapConfig(enabled=True))
    assert closures == 0
    np.testing.assert_allclose(poses, _dead_reckoning(ep), atol=1e-9)


def test_perfect_closures_take_out_most_of_a_biased_second_lap():
    ep = _Episode(n=2 * 4 * 46, turn_bias=1.05)
    poses, closures, _ = oracle_closures(ep, ExperienceMapConfig(enabled=True))
    dr = _dead_reckoning(ep)
    truth = ep.truth
    lap = 4 * 46
    err = np.hypot(*(poses[lap:, :2] - truth[lap:, :2]).T)
    dr_err = np.hypot(*(dr[lap:, :2] - truth[lap:, :2]).T)
    assert closures > 10
    assert err.mean() < 0.4 * dr_err.mean()
    np.testing.assert_allclose(poses[: lap // 2], dr[: lap // 2], atol=1e-9)  # nothing to close yet


def test_quick_run_writes_the_table_and_figure(tmp_path):
    paths = run_closure_ceiling(ExperimentArgs(out=tmp_path, quick=True, runs=1))
    table = pd.read_csv(tmp_path / "closure_ceiling.csv")
    assert set(table.estimate) == {"dead reckoning", "oracle closures", "ratslam2"}
    assert (table.ate_m >= 0).all()
    assert (tmp_path / "closure_ceiling.png").stat().st_size > 10_000
    assert all(p.exists() for p in paths)
