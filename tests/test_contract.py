"""The contract suite over every built-in estimator and preset, and proof that it catches faults."""

import math
from dataclasses import replace

import numpy as np
import pytest

from analysis.estimators import BUILTIN, EstimatorSpec
from ratslam2.contract import ContractError, check_estimator, synthetic_episode
from ratslam2.interface import Estimate, Pose2, Sensor, validate_step


def _cases():
    out = []
    for name in sorted(BUILTIN):
        spec = EstimatorSpec(name)
        try:
            cls = spec.estimator_class()
        except ValueError as exc:  # a registered estimator whose module has not landed yet
            out.append(pytest.param(name, None, marks=pytest.mark.skip(reason=str(exc))))
            continue
        for preset in sorted(getattr(cls, "presets", None) or {"default": None}):
            out.append(pytest.param(name, preset, id=f"{name}:{preset}"))
    return out


def _small_ratslam2(spec: EstimatorSpec):
    """RatSLAM 2.0's preset on a small scaffold (modules 3x3x3 and 4x4x4, N_h = 100): the
    contract is about the interface, and Table 3's 64,000-pattern scaffold takes seconds."""
    cfg = spec.config()
    small = replace(cfg, scaffold=replace(cfg.scaffold, modules=((3, 3, 3), (4, 4, 4)), n_h=100))
    cls = spec.estimator_class()
    return lambda: cls(small)


@pytest.mark.parametrize("name, preset", _cases())
def test_every_builtin_estimator_and_preset_passes_the_contract(name, preset):
    spec = EstimatorSpec(name, preset)
    build = _small_ratslam2(spec) if name == "ratslam2" else spec.build
    passed = check_estimator(build, n_steps=10)
    assert len(passed) == 4


class _Good:
    name = "toy"
    uses = frozenset({Sensor.ODOMETRY})

    def reset(self, initial_pose, seed, setup):
        self.pose = initial_pose
        self.rng = np.random.default_rng(seed)

    def step(self, step):
        step = validate_step(step)
        self.pose = self.pose.compose(step.odometry)
        return Estimate(self.pose, np.eye(3) * (1 + self.rng.random()), {"n": 1.0})


class _Unwrapped(_Good):
    def step(self, step):
        est = super().step(step)
        pose = Pose2(est.pose.x, est.pose.y, 0.0)
        object.__setattr__(pose, "theta", 4.0)
        return Estimate(pose)


class _GlobalRandom(_Good):
    def step(self, step):
        super().step(step)
        return Estimate(Pose2(self.pose.x + np.random.random(), self.pose.y, self.pose.theta))


class _AcceptsNaN(_Good):
    def step(self, step):
        self.pose = Pose2(0.0, 0.0, 0.0)
        return Estimate(self.pose)


class _Asymmetric(_Good):
    def step(self, step):
        est = super().step(step)
        return Estimate(est.pose, np.array([[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]))


class _Indefinite(_Good):
    def step(self, step):
        est = super().step(step)
        return Estimate(est.pose, np.diag([1.0, -0.1, 1.0]))


class _NonFiniteInfo(_Good):
    def step(self, step):
        est = super().step(step)
        return Estimate(est.pose, None, {"entropy": math.inf})


class _StateInConstructor(_Good):
    def __init__(self):
        self.count = 0

    def reset(self, initial_pose, seed, setup):
        super().reset(initial_pose, seed, setup)
        self.count += 1  # leaks from one run into the next

    def step(self, step):
        est = super().step(step)
        return Estimate(Pose2(est.pose.x + self.count, est.pose.y, est.pose.theta))


def test_a_well_behaved_user_estimator_passes():
    assert check_estimator(_Good) == check_estimator(_Good())


@pytest.mark.parametrize(
    "cls, message",
    [
        (_Unwrapped, "not wrapped"),
        (_GlobalRandom, "different estimates"),
        (_AcceptsNaN, "NaN odometry"),
        (_Asymmetric, "not symmetric"),
        (_Indefinite, "positive semi-definite"),
        (_NonFiniteInfo, "not finite"),
        (_StateInConstructor, "different estimates"),
    ],
)
def test_each_kind_of_fault_is_caught(cls, message):
    with pytest.raises(ContractError, match=message):
        check_estimator(cls)


def test_an_object_that_is_no_estimator_is_named():
    with pytest.raises(ContractError, match="does not implement"):
        check_estimator(lambda: object())


def test_synthetic_episode_noise_matches_the_nominal_sensors():
    ep = synthetic_episode(400, 3)
    # odometry residuals against the true increments, whitened by the nominal sigmas
    truth = np.vstack([ep.initial_pose.as_array(), ep.truth])
    z = []
    for k, s in enumerate(ep.steps):
        true_u = Pose2.from_array(truth[k]).between(Pose2.from_array(truth[k + 1])).as_array()
        sig = ep.setup.odometry_noise.sigmas(*true_u)
        z.append((s.odometry.as_array() - true_u) / sig)
    z = np.array(z)
    assert np.all(np.abs(z.std(axis=0) - 1.0) < 0.15)
    sensor = ep.setup.landmark_sensor
    ranges = [(o.range, k, o.id) for k, s in enumerate(ep.steps) for o in s.landmarks]
    assert ranges and all(r < sensor.max_range + 5 * sensor.range_sigma for r, _, _ in ranges)
    resid = np.array([r - np.hypot(*(np.array(ep.setup.landmark_map[i]) - ep.truth[k, :2])) for r, k, i in ranges])
    assert abs(resid.std() / sensor.range_sigma - 1.0) < 0.15
