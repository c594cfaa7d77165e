"""The closure-ceiling experiment: the oracle experience map on synthetic odometry, and a quick run."""

import math
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from analysis.experiments import ExperimentArgs
from analysis.experiments.closure import oracle_closures, run_closure_ceiling
from ratslam2.core.interface import Odometry, Pose2
from ratslam2.core.setup import CameraSetup, OdometryNoise
from ratslam2.model.map_config import ExperienceMapConfig
from scenarios.episode import Kidnap


class _Episode:
    """Laps of a 4 m square (0.1 m steps) whose odometry over-reports turns by ``turn_bias``:
    what :func:`oracle_closures` reads of an episode."""

    def __init__(self, n, turn_bias=1.0, side=40, turn_steps=6, moves=None, camera=None):
        pattern = [(0.1, 0.0)] * side + [(0.0, (math.pi / 2) / turn_steps)] * turn_steps
        moves = moves or [pattern[k % len(pattern)] for k in range(n)]
        self.initial_pose = pose = Pose2(1.0, 1.0, 0.0)
        self.setup = SimpleNamespace(camera=camera, odometry_noise=None)
        truth, self._odo = [], []
        for dx, dth in moves:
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


def test_with_a_panorama_the_oracle_closes_loops_on_a_lap_driven_the_other_way():
    # a lap anticlockwise, a quarter turn left, the same square clockwise: every place again,
    # facing the other way; odometry that over-reports turns
    quarter = (math.pi / 2) / 6
    side = [(0.1, 0.0)] * 40
    moves = (side + [(0.0, quarter)] * 6) * 4 + [(0.0, quarter)] * 6 + (side + [(0.0, -quarter)] * 6) * 4
    back = 4 * 46 + 6
    runs = {}
    for name, fov in (("forward", math.radians(90)), ("panoramic", 2 * math.pi)):
        ep = _Episode(len(moves), turn_bias=1.05, moves=moves, camera=CameraSetup(64, 48, fov))
        runs[name] = oracle_closures(ep, ExperienceMapConfig(enabled=True))
    truth, dr = ep.truth, _dead_reckoning(ep)
    poses, closures, _ = runs["panoramic"]
    # a forward camera sees the way back as new places (but where a corner's turn passes a
    # stored heading); a panorama sees the places it has been
    assert runs["forward"][1] <= 2 and closures > 10
    err = np.hypot(*(poses[back:, :2] - truth[back:, :2]).T)
    dr_err = np.hypot(*(dr[back:, :2] - truth[back:, :2]).T)
    assert err.mean() < 0.4 * dr_err.mean()
    heading_err = np.abs(np.angle(np.exp(1j * (poses[back:, 2] - truth[back:, 2]))))
    dr_heading_err = np.abs(np.angle(np.exp(1j * (dr[back:, 2] - truth[back:, 2]))))
    assert heading_err.mean() < 0.4 * dr_heading_err.mean()  # the closures' turn is the true one


def test_quick_run_writes_the_table_and_figure(tmp_path):
    paths = run_closure_ceiling(ExperimentArgs(out=tmp_path, quick=True, runs=1))
    table = pd.read_csv(tmp_path / "closure_ceiling.csv")
    assert set(table.estimate) == {"dead reckoning", "oracle closures", "ratslam2"}
    assert (table.kidnaps == 0).all() and (table.visited + table.unvisited == table.kidnaps).all()  # tiny: none
    assert (table.ate_m >= 0).all()
    assert (tmp_path / "closure_ceiling.png").stat().st_size > 10_000
    assert all(p.exists() for p in paths)


class _KidnapEpisode(_Episode):
    """Exact odometry on the square, and at ``kidnap`` steps the robot is carried, unseen by the
    odometry, to where it was at step ``to`` (the same phase of a side, so its motion goes on)."""

    def __init__(self, n, kidnap, to):
        super().__init__(n)
        truth = self.truth.copy()
        pose = Pose2(*truth[to - 1])
        for k in range(kidnap, n):
            pose = pose.compose(self._odo[k])
            truth[k] = pose.as_array()
        self.truth = truth
        self.kidnaps = (Kidnap(kidnap, Pose2(*truth[to - 1])),)
        self.setup = SimpleNamespace(camera=None, odometry_noise=OdometryNoise(translation_floor=0.01,
                                                                  rotation_floor=0.01))


def test_the_oracle_relocalises_after_a_kidnap_onto_a_mapped_side():
    from ratslam2.model.slam import RatSLAM2

    preset = RatSLAM2.presets["default"]
    k = 4 * 46 + 20  # 20 steps into the first side of the second lap ...
    ep = _KidnapEpisode(n=k + 80, kidnap=k, to=2 * 46 + 20)  # ... to the third side's middle (4 m away)
    runs = {mode: oracle_closures(ep, preset.experience_map, relocalisation=preset.relocalisation,
                                  relocalise=mode) for mode in ("rule", "kidnaps", "off")}
    for mode in ("rule", "kidnaps"):
        poses, _, relocalised = runs[mode]
        (first,) = np.flatnonzero(relocalised)  # once, at the first recognition after the kidnap
        assert k <= first < k + 3  # a recognition every 3 steps
        err = np.hypot(*(poses[first:, :2] - ep.truth[first:, :2]).T)
        assert err.max() < 0.2  # exact odometry: off only by where the node is, within the radius
        np.testing.assert_allclose(poses[:k], runs["off"][0][:k], atol=1e-9)  # alike until the kidnap
    poses, _, relocalised = runs["off"]
    assert not relocalised.any()
    # closing with a link across the 4 m jump instead bends the map: off by more than twice the radius
    assert np.hypot(*(poses[k + 3:, :2] - ep.truth[k + 3:, :2]).T).max() > 0.4


def test_the_kidnaps_mode_changes_nothing_without_a_kidnap_and_bad_modes_are_refused():
    from ratslam2.model.slam import RatSLAM2

    preset = RatSLAM2.presets["default"]
    ep = _Episode(n=2 * 4 * 46, turn_bias=1.05)
    ep.kidnaps = ()
    off, _, _ = oracle_closures(ep, ExperienceMapConfig(enabled=True), relocalise="off")
    kid, _, flags = oracle_closures(ep, ExperienceMapConfig(enabled=True),
                                    relocalisation=preset.relocalisation, relocalise="kidnaps")
    assert not flags.any()
    np.testing.assert_array_equal(kid, off)
    with pytest.raises(ValueError, match="relocalise must be one of"):
        oracle_closures(ep, ExperienceMapConfig(enabled=True), relocalise="always")
