"""The RatSLAM 2.0 report's kidnap (a short leg, a turn, back to the start) in a small drawn
world: the ``ratslam2`` preset recovers it, dead reckoning does not."""

import numpy as np
import pytest

from analysis.evaluate.scoring import score_kidnaps
from analysis.run.estimators import EstimatorSpec
from analysis.run.runner import replay
from scenarios.family import load_family
from scenarios.record import record

FAMILY = """
name = "small-report"
description = "a small kinematic family whose every world has the report's kidnap"
[arena]
width = [6.0, 7.0]
height = [6.0, 7.0]
[pillars]
count = [2, 3]
min_spacing = 2.0
[route]
steps = [60, 90]
min_leg = 1.5
[kidnap]
kinds = ["visited"]
report = 1.0
[robot]
modes = ["kinematic"]
[odometry]
translation_fraction = 0.02
"""


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    path = tmp_path_factory.mktemp("fam") / "small-report.toml"
    path.write_text(FAMILY)
    return record(load_family(path).draw("tune", 0), seed=0)


@pytest.mark.parametrize("estimator, recovers", [("ratslam2", True), ("odometry", False)])
def test_the_report_kidnap_is_recovered_by_ratslam2_and_not_by_dead_reckoning(episode, estimator, recovers):
    poses, _, infos = replay(EstimatorSpec(estimator), episode, 0)
    flags = [i.get("relocalised", np.nan) for i in infos] if estimator == "ratslam2" else None
    (ev,) = score_kidnaps(episode, poses, flags)
    assert ev.landing == "visited"
    assert ev.recovered is recovers
    if recovers:
        assert ev.steps_to_recover <= 25  # within a few metres of the first familiar view
        assert sum(i.get("relocalised", 0) for i in infos) == 1
