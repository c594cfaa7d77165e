"""The final trajectory beside the online one: read once after the last step, scored as
``final_ate_m``, kept as ``final.tum``; a bad read-out is one clear error that writes nothing."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic_episode import make_episode

from analysis.run.estimators import BUILTIN, EstimatorSpec
from analysis.run.results import load_run, read_tum
from analysis.run.runner import RunSpec, run_one
from ratslam2.core.interface import Estimate, NotResetError, Sensor


class _Tracking:
    """Dead reckoning with a final read-out that subclasses set."""

    name = "final-readout"
    uses = frozenset({Sensor.ODOMETRY})
    config_class = None
    presets = {}

    def reset(self, initial_pose, seed, setup):
        self.start = initial_pose
        self.pose = initial_pose
        self.n = 0

    def step(self, step):
        if not hasattr(self, "pose"):
            raise NotResetError(type(self).__name__)
        self.pose = self.pose.compose(step.odometry)
        self.n += 1
        return Estimate(self.pose)


class BackAtTheStart(_Tracking):
    """Its final trajectory puts every step at the start pose, heading unwrapped (+2 pi)."""

    def final_trajectory(self):
        return np.tile(self.start.as_array() + (0.0, 0.0, 2 * np.pi), (self.n, 1))


class OneShort(_Tracking):
    def final_trajectory(self):
        return np.zeros((self.n - 1, 3))


class NotFinite(_Tracking):
    def final_trajectory(self):
        out = np.zeros((self.n, 3))
        out[3, 1] = np.nan
        return out


class Failing(_Tracking):
    def final_trajectory(self):
        raise RuntimeError("the map is gone")


@pytest.fixture
def episode_path(tmp_path):
    return str(make_episode().save(tmp_path / "eps" / "loop.npz"))


def test_dead_reckoning_has_no_read_out_so_its_final_ate_is_its_ate(tmp_path, episode_path):
    spec = RunSpec(EstimatorSpec("odometry"), episode_path, 0)
    row = run_one(spec, tmp_path / "out")
    assert row["ate_m"] > 0.05  # the kidnap leaves dead reckoning wrong
    assert row["final_ate_m"] == row["ate_m"]
    record = load_run(tmp_path / "out", spec.run_id)
    assert record["final_trajectory"] == "online"
    folder = tmp_path / "out" / "runs" / spec.run_id
    assert (folder / "final.tum").read_text() == (folder / "estimate.tum").read_text()


def test_the_read_out_is_scored_and_kept_as_final_tum(tmp_path, episode_path):
    episode = make_episode()
    spec = RunSpec(EstimatorSpec(f"{__name__}:BackAtTheStart"), episode_path, 0)
    row = run_one(spec, tmp_path / "out")
    start = episode.initial_pose.as_array()
    # every final pose is the start: the ATE is the RMS distance of the truth from it
    expected = np.sqrt(np.mean(np.sum((episode.truth[:, :2] - start[:2]) ** 2, axis=1)))
    assert row["final_ate_m"] == pytest.approx(expected, rel=1e-12)
    assert row["final_ate_m"] != pytest.approx(row["ate_m"])
    assert load_run(tmp_path / "out", spec.run_id)["final_trajectory"] == "read-out"
    times, poses = read_tum(tmp_path / "out" / "runs" / spec.run_id / "final.tum")
    np.testing.assert_allclose(times, episode.times)
    np.testing.assert_allclose(poses, np.tile(start, (len(episode), 1)), atol=1e-9)  # heading wrapped
    _, online = read_tum(tmp_path / "out" / "runs" / spec.run_id / "estimate.tum")
    assert np.abs(online[:, :2] - start[:2]).max() > 1.0  # the online one moved


@pytest.mark.parametrize("cls, message", [
    ("OneShort", r"final_trajectory\(\) must be a finite \(40, 3\) array, one pose per step, got shape \(39, 3\)"),
    ("NotFinite", r"final_trajectory\(\) must be a finite \(40, 3\) array, one pose per step, got a value that is not finite"),
    ("Failing", r"final_trajectory\(\): RuntimeError: the map is gone"),
])
def test_a_bad_read_out_is_one_line_naming_the_estimator_and_writes_nothing(tmp_path, episode_path, cls,
                                                                            message):
    spec = RunSpec(EstimatorSpec(f"{__name__}:{cls}"), episode_path, 0)
    with pytest.raises(ValueError, match=rf"^run {spec.run_id} \(estimator 'final-readout'\): {message}$"):
        run_one(spec, tmp_path / "out")
    assert not (tmp_path / "out" / "runs" / spec.run_id).exists()


def test_the_estimators_that_smooth_have_the_read_out_and_no_other_does():
    # readouts.TrajectoryReadout's rule: an estimator whose map or graph revises its past hands
    # back its final trajectory; a filter or dead reckoning does not (its final is its online)
    have = set()
    for name in BUILTIN:
        spec = EstimatorSpec(name)
        for preset in spec.estimator_class().presets:
            if hasattr(EstimatorSpec(name, preset).build(), "final_trajectory"):
                have.add(name if preset == "default" else f"{name}:{preset}")
    assert have == {
        "factor-graph", "factor-graph:robust", "factor-graph:nn", "visual-graph", "visual-graph:strict",
        "ratslam", "ratslam:colour", "ratslam2", "ratslam2:views", "ratslam2-ranges",
    } | {f"ratslam2:{p}" for p in _map_loop_presets()} | {f"ratslam2-ranges:{p}" for p in _range_presets()}


def _map_loop_presets():
    from ratslam2.model.loop_configs import MapLoopConfig
    from ratslam2.model.slam import RatSLAM2

    return {p for p, c in RatSLAM2.presets.items() if isinstance(c, MapLoopConfig) and p != "default"}


def _range_presets():
    from ratslam2.model.range_slam import RangeRatSLAM2

    return {p for p in RangeRatSLAM2.presets if p != "default"}
