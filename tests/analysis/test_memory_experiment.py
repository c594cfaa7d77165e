"""The memory experiments (figures 6-12) end to end on tiny sizes."""

import json

import numpy as np
import pandas as pd
import pytest

from analysis.experiments import ExperimentArgs, all_experiments
from analysis.experiments.memory import COLUMNS, log_schedule, memory_curves
from ratslam2.model.grid_scaffold import ScaffoldConfig
from ratslam2.model.memory import MemoryConfig


def test_log_schedule_is_increasing_and_contains_the_ends_and_extras():
    sched = log_schedule(800, 20, extra=(400, 999))
    assert sched[0] == 1 and sched[-1] == 800 and 400 in sched and 999 not in sched
    assert all(a < b for a, b in zip(sched, sched[1:]))


def test_memory_curves_analytic_recalls_everything_while_few_pairs_are_stored():
    pool = np.random.default_rng(0).normal(size=(60, 16))
    learners = {"analytic": MemoryConfig(kind="analytic-pinv"), "hebbian": MemoryConfig(kind="hebbian")}
    rows = memory_curves(pool, learners, ScaffoldConfig(n_h=400), n_max=40, schedule=(1, 5, 20, 40),
                         runs=2, seed=3)
    df = pd.DataFrame(rows)
    assert set(COLUMNS) <= set(df.columns)
    assert len(df) == 2 * 2 * 4
    an = df[df["learner"] == "analytic"]
    # 40 pairs, 400 hippocampal cells: H has full column rank, so every image is recalled
    assert an["l2_all"].max() < 1e-12 * an["l2_mean_baseline"].min() + 1e-20
    heb = df[(df["learner"] == "hebbian") & (df["n_stored"] == 40)]
    assert (heb["l2_all"] > 1e-3).all()  # crosstalk: Hebbian recall is not exact
    one = df[df["n_stored"] == 1]
    np.testing.assert_allclose(one["l1_first"], one["l1_last"])
    # the same seed gives the same numbers
    again = pd.DataFrame(memory_curves(pool, learners, ScaffoldConfig(n_h=400), 40, (1, 5, 20, 40), 2, 3))
    pd.testing.assert_series_equal(again["l2_all"], df["l2_all"])


def test_memory_curves_rejects_more_pairs_than_images():
    with pytest.raises(ValueError, match="n_max"):
        memory_curves(np.zeros((5, 4)), {"h": MemoryConfig(kind="hebbian")}, ScaffoldConfig(n_h=10),
                      n_max=6, schedule=(1,), runs=1)


@pytest.mark.parametrize("name", ["memory-pinv", "memory-hebbian"])
def test_quick_experiment_writes_csv_summary_and_figures(tmp_path, name):
    exp = all_experiments()[name]
    paths = exp.run(ExperimentArgs(out=tmp_path, runs=1, quick=True,
                                   options={"n_h": "30", "n_max": "40", "points": "6"}))
    df = pd.read_csv(tmp_path / "curves.csv")
    assert set(COLUMNS) <= set(df.columns) and df["run"].nunique() == 1
    assert np.isfinite(df[["l2_all", "l1_first", "l1_last"]].to_numpy()).all()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary["learners"]) == set(df["learner"])
    pngs = [p for p in paths if str(p).endswith(".png")]
    assert pngs and all(p.stat().st_size > 1000 for p in pngs)


def test_unknown_option_is_rejected(tmp_path):
    with pytest.raises(ValueError, match="unknown option"):
        all_experiments()["memory-pinv"].run(ExperimentArgs(out=tmp_path, quick=True, options={"colour": "red"}))
