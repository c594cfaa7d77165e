"""The contract suite over every built-in estimator and preset, and proof that it catches faults."""

import math

import numpy as np
import pytest

from analysis.run.estimators import BUILTIN, EstimatorSpec
from ratslam2.core.contract import ContractError, check_estimator, feed, synthetic_episode
from ratslam2.core.interface import (
    INFO_KEYS,
    Estimate,
    NotResetError,
    Odometry,
    Pose2,
    Sensor,
    Step,
    info_flag,
    restrict_step,
)
from ratslam2.core.readouts import GaussianBelief
from tests.builtin_cases import builtin_cases, small_builder


@pytest.mark.parametrize("name, preset", builtin_cases())
def test_every_builtin_estimator_and_preset_passes_the_contract(name, preset):
    passed = check_estimator(small_builder(name, preset), n_steps=10)
    assert len(passed) == 4


class _Good:
    name = "toy"
    uses = frozenset({Sensor.ODOMETRY})

    def reset(self, initial_pose, seed, setup):
        self.pose = initial_pose
        self.rng = np.random.default_rng(seed)

    def step(self, step):
        if not hasattr(self, "pose"):
            raise NotResetError(type(self).__name__)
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


class _IgnoresReset(_Good):
    def step(self, step):
        if not hasattr(self, "pose"):
            self.reset(Pose2(0.0, 0.0, 0.0), 0, None)
        return super().step(step)


class _FailsOtherwiseBeforeReset(_Good):
    def step(self, step):
        return Estimate(self.pose)  # AttributeError before reset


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
        (_IgnoresReset, "step before reset: expected ratslam2.core.interface.NotResetError, the step was accepted"),
        (_FailsOtherwiseBeforeReset, "expected ratslam2.core.interface.NotResetError, got AttributeError"),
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


class _Spy(_Good):
    """Records what each step carried."""

    def __init__(self, uses):
        self.uses = frozenset(uses)
        self.seen = []

    def step(self, step):
        self.seen.append((step.image is not None, len(step.landmarks)))
        return super().step(step)


def test_an_odometry_only_estimator_never_sees_an_image_or_a_landmark():
    spy = _Spy({Sensor.ODOMETRY})
    check_estimator(spy)
    assert spy.seen and all(seen == (False, 0) for seen in spy.seen)


def test_an_estimator_gets_exactly_the_sensors_it_uses():
    both = _Spy({Sensor.ODOMETRY, Sensor.CAMERA, Sensor.LANDMARKS})
    check_estimator(both)
    assert any(image for image, _ in both.seen) and any(n for _, n in both.seen)
    camera = _Spy({Sensor.ODOMETRY, Sensor.CAMERA})
    check_estimator(camera)
    assert any(image for image, _ in camera.seen) and all(n == 0 for _, n in camera.seen)
    landmarks = _Spy({Sensor.ODOMETRY, Sensor.LANDMARKS})
    check_estimator(landmarks)
    assert not any(image for image, _ in landmarks.seen) and any(n for _, n in landmarks.seen)


def test_restrict_step_removes_only_what_is_not_used_and_keeps_an_untouched_step():
    ep = synthetic_episode(10, 0)
    s = next(s for s in ep.steps if s.landmarks)
    img = np.zeros((2, 3, 3), dtype=np.uint8)
    full = Step(s.t, s.odometry, img, s.landmarks)
    odo = restrict_step(full, frozenset({Sensor.ODOMETRY}))
    assert odo.image is None and odo.landmarks == () and odo.odometry == full.odometry and odo.t == full.t
    assert restrict_step(full, frozenset(Sensor)) is full
    assert restrict_step(full, frozenset({Sensor.ODOMETRY, Sensor.CAMERA})).image is img
    assert restrict_step(full, frozenset({Sensor.ODOMETRY, Sensor.LANDMARKS})).landmarks == full.landmarks


def _malformed_steps():
    return [
        pytest.param(lambda: Step(1.0, Odometry(float("nan"), 0.0, 0.0)), r"Odometry\.dx must be a finite number",
                     id="nan-odometry"),
        pytest.param(lambda: Step(1.0, (0.1, 0.0, 0.0)), r"Step\.odometry must be an Odometry, got tuple",
                     id="tuple-odometry"),
        pytest.param(lambda: Step(float("inf"), Odometry(0.1, 0.0, 0.0)), r"Step\.t must be a finite number",
                     id="inf-time"),
        pytest.param(lambda: Step(1.0, Odometry(0.1, 0.0, 0.0), np.zeros((4, 4), dtype=np.uint8)),
                     r"Step\.image must be an \(height, width, 3\) array", id="grey-image"),
        pytest.param(lambda: Step(1.0, Odometry(0.1, 0.0, 0.0), None, ((2.0, 0.1),)),
                     r"Step\.landmarks must hold LandmarkObservation, got tuple", id="tuple-landmark"),
    ]


@pytest.mark.parametrize("build, message", _malformed_steps())
def test_a_malformed_step_cannot_be_built(build, message):
    with pytest.raises(ValueError, match=message):
        build()


@pytest.mark.parametrize("bad", ["not a step", None, (1.0, Odometry(0.1, 0.0, 0.0))])
def test_feed_hands_over_only_steps(bad):
    spy = _Spy({Sensor.ODOMETRY})
    spy.reset(Pose2(0.0, 0.0, 0.0), 0, None)
    with pytest.raises(ValueError, match=rf"step must be a ratslam2\.core\.interface\.Step, got {type(bad).__name__}"):
        feed(spy, bad)
    assert spy.seen == []


class _MisAssociates(_Good):
    uses = frozenset({Sensor.ODOMETRY, Sensor.ANONYMOUS_LANDMARKS})

    def step(self, step):
        est = super().step(step)
        return Estimate(est.pose, None, {}, (None,) * (len(step.landmarks) + 1))


def test_associations_must_match_the_readings_handed_over():
    with pytest.raises(ContractError, match="Estimate.associations has"):
        check_estimator(_MisAssociates)


def test_an_anonymous_landmark_estimator_sees_readings_without_ids():
    anon = _Spy({Sensor.ODOMETRY, Sensor.ANONYMOUS_LANDMARKS})
    ids = []
    original = anon.step

    def step(s):
        ids.extend(o.id for o in s.landmarks)
        return original(s)

    anon.step = step
    check_estimator(anon)
    assert ids and all(i is None for i in ids)


@pytest.mark.parametrize("name", sorted(BUILTIN))
def test_every_builtin_estimator_refuses_a_config_of_another_class_by_name(name):
    cls = EstimatorSpec(name).estimator_class()
    with pytest.raises(ValueError, match=rf"config must be an? {cls.config_class.__name__}, got str$"):
        cls("default")


class _BadAssociationIds(_Good):
    association_ids = "landmarks"


class _RelocalisedHalf(_Good):
    def step(self, step):
        est = super().step(step)
        return Estimate(est.pose, None, {"relocalised": 0.5})


class _RelocalisedFlag(_Good):
    association_ids = "map"

    def step(self, step):
        est = super().step(step)
        return Estimate(est.pose, None, {"relocalised": float(step.t > 3), "familiarity": 0.25})


class _BeliefNotAReadout(_Good):
    def belief(self):
        return np.zeros((3, 3))


class _BeaconsNotFinite(_Good):
    def beacon_estimates(self):
        return {0: np.array([1.0, np.nan])}


class _BeaconsAttribute(_Good):
    beacon_estimates = {0: (1.0, 2.0)}


class _TrajectoryShort(_Good):
    def final_trajectory(self):
        return np.zeros((3, 3))


class _TrajectoryUnwrapped(_Good):
    def reset(self, initial_pose, seed, setup):
        super().reset(initial_pose, seed, setup)
        self.poses = []

    def step(self, step):
        est = super().step(step)
        self.poses.append(est.pose.as_array() + [0.0, 0.0, 2 * np.pi])
        return est

    def final_trajectory(self):
        return np.array(self.poses)


class _GoodReadouts(_Good):
    def reset(self, initial_pose, seed, setup):
        super().reset(initial_pose, seed, setup)
        self.poses = []

    def step(self, step):
        est = super().step(step)
        self.poses.append(est.pose.as_array())
        return est

    def final_trajectory(self):
        return np.array(self.poses)

    def belief(self):
        return GaussianBelief(self.pose.as_array()[:2], np.eye(2))

    def beacon_estimates(self):
        return {3: np.array([1.0, 2.0])}


@pytest.mark.parametrize(
    "cls, message",
    [
        (_BadAssociationIds, r"association_ids must be one of map, own, got 'landmarks'"),
        (_RelocalisedHalf, r"info\['relocalised'\] must be 0 or 1 .*, got 0\.5"),
        (_BeliefNotAReadout, r"belief\(\) must return one of GridBelief2D, ParticleBelief, GaussianBelief or None, "
                             r"got ndarray"),
        (_BeaconsNotFinite, r"beacon_estimates\(\) must map int ids to finite \[x, y\]"),
        (_BeaconsAttribute, r"beacon_estimates must be a method, got dict"),
        (_TrajectoryShort, r"final_trajectory\(\) must be a finite \(25, 3\) array, one pose per step, got shape \(3, 3\)"),
        (_TrajectoryUnwrapped, r"final_trajectory\(\) headings not wrapped"),
    ],
)
def test_what_the_framework_reads_is_checked_where_an_estimator_has_it(cls, message):
    with pytest.raises(ContractError, match=message):
        check_estimator(cls)


def test_declared_attributes_info_keys_and_readouts_in_their_form_pass():
    assert len(check_estimator(_RelocalisedFlag)) == 4
    assert len(check_estimator(_GoodReadouts)) == 4


def test_every_info_key_the_framework_reads_is_declared():
    """Scoring and the experiments read ``info`` keys by name: each is in INFO_KEYS (static scan)."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "analysis"
    # reads: info.get("k"), info["k"] (not an assignment to it), "k" in info
    pattern = re.compile(r"""info(?:s)?(?:\[\w+\])?(?:\.get\(["']([a-z_]+)["']|\[["']([a-z_]+)["']\](?!\s*=[^=]))"""
                         r"""|["']([a-z_]+)["'] in info\b""")
    read = {}
    for path in root.rglob("*.py"):
        for m in pattern.finditer(path.read_text()):
            read.setdefault(m.group(1) or m.group(2) or m.group(3), set()).add(path.relative_to(root.parent).as_posix())
    assert "relocalised" in read  # the scan sees the scorer's read
    undeclared = {k: sorted(v) for k, v in read.items() if k not in INFO_KEYS}
    assert not undeclared, f"info keys read but not declared in ratslam2.core.interface.INFO_KEYS: {undeclared}"


def test_info_flag_reads_a_declared_key_and_names_an_undeclared_one():
    assert info_flag({"relocalised": 1.0}, "relocalised") == 1.0
    assert math.isnan(info_flag({}, "relocalised"))
    with pytest.raises(KeyError, match="'relocalized' is not declared"):
        info_flag({"relocalized": 1.0}, "relocalized")
