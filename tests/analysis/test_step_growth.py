"""bench step-growth: per-step cost of a replay in windows of the run."""

import numpy as np
import pytest

from analysis.benchmarks import all_benchmarks
from analysis.benchmarks.step_growth import StepCosts, growth_rows, measure, recognizer_rows, step_costs, windows
from analysis.run.replay import load_episode
from ratslam2.core.interface import Estimate, Sensor


class _Growing:
    """Dead reckoning that burns CPU in proportion to the steps it has taken."""

    name = "growing"
    uses = frozenset({Sensor.ODOMETRY})

    def reset(self, initial_pose, seed, setup):
        self.pose, self.k = initial_pose, 0

    def step(self, step):
        self.k += 1
        x = 0.0
        for i in range(20000 * self.k):
            x += i * 1e-9
        self.pose = self.pose.compose(step.odometry)
        return Estimate(self.pose)


def test_windows_are_the_means_of_consecutive_fifths_in_order():
    np.testing.assert_array_equal(windows(np.arange(10.0)), [0.5, 2.5, 4.5, 6.5, 8.5])
    np.testing.assert_array_equal(windows(np.arange(7.0), 3), [1.0, 3.5, 5.5])
    with pytest.raises(ValueError, match="need at least 5"):
        windows(np.ones(4))


def test_a_step_whose_work_grows_with_the_run_shows_a_growing_last_window():
    costs = step_costs(_Growing, load_episode("tiny", 0))
    assert costs.cpu.shape == costs.wall.shape == (16,)
    assert np.all(costs.cpu >= 0) and np.all(costs.wall > 0)
    rows = {r.measure: r.value for r in growth_rows("growing", costs, "synthetic")}
    assert rows["growing: last/first window"] > 3  # the last fifth does ~7 times the first's work
    assert rows["growing: window 5/5 CPU ms/step"] > rows["growing: window 1/5 CPU ms/step"]


def test_the_rows_name_each_estimator_and_its_five_windows():
    costs = StepCosts(np.full(20, 2e-3), np.full(20, 3e-3))
    rows = growth_rows("flat", costs, "note")
    assert [r.measure for r in rows] == (
        ["flat: CPU ms/step median", "flat: CPU ms/step p95", "flat: wall ms/step median"]
        + [f"flat: window {i}/5 CPU ms/step" for i in range(1, 6)] + ["flat: last/first window"])
    assert rows[0].value == pytest.approx(2.0) and rows[2].value == pytest.approx(3.0)
    assert rows[-1].value == pytest.approx(1.0) and rows[0].note == "note"


def test_the_benchmark_is_registered_and_replays_a_shipped_scenario():
    assert "step-growth" in all_benchmarks()
    rows = measure("tiny", ("odometry", "ratslam"))
    assert rows[0].note.startswith("tiny, seed 0, 16 steps")
    assert {r.measure.split(":")[0] for r in rows} == {"odometry", "ratslam"}


def test_the_recognizer_benchmark_times_every_view_in_five_windows():
    assert "place-recognition" in all_benchmarks() and "replay-growth" not in all_benchmarks()
    rows = recognizer_rows("tiny")
    assert [r.measure for r in rows] == (["ms/view (mean, CPU)"]
                                         + [f"window {i}/5 ms/view (CPU)" for i in range(1, 6)])
    assert rows[0].note.startswith("tiny, 16 views")
    # the windows are consecutive parts of the 16 views (4, 3, 3, 3, 3): weighted, the overall mean
    sizes = [len(w) for w in np.array_split(np.arange(16), 5)]
    assert np.average([r.value for r in rows[1:]], weights=sizes) == pytest.approx(rows[0].value, rel=1e-9)
