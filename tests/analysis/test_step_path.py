"""bench step-path: the project functions one step passes through."""

from analysis.benchmarks.step_path import _project_module, reach
from baselines.odometry import DeadReckoning
from ratslam2.core.interface import Odometry, Pose2, Step
from ratslam2.core.setup import SensorSetup

STEPS = [Step(0.1 * (i + 1), Odometry(0.1, 0.0, 0.01)) for i in range(3)]


def _passed(preset):
    est = DeadReckoning(DeadReckoning.presets[preset])
    est.reset(Pose2(0.0, 0.0, 0.0), 0, SensorSetup(dt=0.1, bounds=(-10.0, -10.0, 10.0, 10.0)))
    return reach(est, STEPS)


def test_a_step_with_covariance_passes_through_its_propagation_and_without_it_does_not():
    with_cov, without = _passed("default"), _passed("no-covariance")
    assert len(with_cov) == len(without) == len(STEPS)
    for passed in with_cov:
        assert {("baselines.odometry", "DeadReckoning.step"),
                ("baselines.odometry", "compose_covariance"),
                ("ratslam2.core.measurements", "Pose2.compose")} <= passed
    for passed in without:
        assert ("baselines.odometry", "DeadReckoning.step") in passed
        assert ("baselines.odometry", "compose_covariance") not in passed


def test_only_project_modules_are_counted():
    import numpy

    assert _project_module(numpy.__file__) is None
    assert _project_module(__file__) is None  # tests/ is not a package of the project
    import baselines.odometry
    import ratslam2.core

    assert _project_module(baselines.odometry.__file__) == "baselines.odometry"
    assert _project_module(ratslam2.core.__file__) == "ratslam2.core"
    for passed in _passed("default"):
        assert all(m.split(".")[0] in {"ratslam2", "baselines", "scenarios", "analysis"} for m, _ in passed)
