"""The gate lets nothing through that it cannot compare: infinite and lost values, copied rows,
and baselines or results that compare nothing."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from synthetic_episode import make_episode

from analysis.cli import main
from analysis.gate import regress
from analysis.report.tables import display_table, summarise
from analysis.run.estimators import EstimatorSpec
from analysis.run.results import load_runs
from analysis.run.runner import RunSpec, run_many
from ratslam2.core.interface import Estimate, Pose2, Sensor


class Diverging:
    """Dead reckoning, except that on seed 1 it throws the pose to 1e200 m half-way."""

    name = "diverging"
    uses = frozenset({Sensor.ODOMETRY})
    config_class = None
    presets: dict = {}

    def reset(self, initial_pose, seed, setup) -> None:
        self._pose = initial_pose
        self._away = int(np.random.default_rng(seed).integers(2)) == 1
        self._i = 0

    def step(self, step) -> Estimate:
        self._i += 1
        self._pose = self._pose.compose(step.odometry)
        if self._away and self._i > 10:
            return Estimate(Pose2(1e200, 1e200, 0.0))
        return Estimate(self._pose)


def _rows(**metrics):
    base = {"estimator": "e", "scenario": "s", "ate_m": 1.0, "heading_rmse_deg": 5.0,
            "final_error_m": 2.0, "rpe_m": 0.01, "kidnaps": 1, "kidnaps_recovered": 1,
            "steps_to_recover": 4.0, "spec_hash": "h"}
    return pd.DataFrame([{**base, "seed": 0}, {**base, "seed": 1, **metrics}])


def _status(cmp, metric):
    return cmp.set_index("metric").status[metric]


@pytest.mark.parametrize("value", [np.inf, np.nan], ids=["inf", "nan"])
def test_one_seed_without_a_finite_value_fails(value):
    base = regress.baseline_frame(_rows())
    cmp = regress.compare(_rows(ate_m=value), base)
    assert _status(cmp, "ate_m") == "not finite"
    assert "FAILED" in regress.format_comparison(cmp)


def test_an_infinite_optional_metric_fails_and_an_absent_one_passes():
    base = regress.baseline_frame(_rows())
    assert _status(regress.compare(_rows(steps_to_recover=np.inf), base), "steps_to_recover") == "not finite"
    ok = regress.compare(_rows(), base)
    assert set(ok.status) == {"ok"}


def test_copied_rows_are_refused():
    runs = pd.concat([_rows()] + [_rows().iloc[:1]] * 20, ignore_index=True)
    base = regress.baseline_frame(_rows())
    with pytest.raises(ValueError, match="share estimator 'e', scenario 's', seed 0"):
        regress.compare(runs, base)


def test_a_fractional_seed_is_refused():
    with pytest.raises(ValueError, match="seed must be a whole number"):
        regress.baseline_frame(_rows(seed=0.5))


def test_a_baseline_cannot_be_written_from_an_infinite_run(tmp_path):
    with pytest.raises(ValueError, match="no finite ate_m"):
        regress.write_baseline(_rows(ate_m=np.inf), tmp_path / "b.csv")
    assert not (tmp_path / "b.csv").exists()


def test_nothing_to_compare_is_an_error():
    other = _rows()
    other["estimator"] = "f"
    with pytest.raises(ValueError, match="compares nothing"):
        regress.compare(other, regress.baseline_frame(_rows()), allow_new=True)


def test_a_header_only_baseline_is_refused(tmp_path):
    path = tmp_path / "b.csv"
    path.write_text(",".join(regress.BASELINE_COLUMNS) + "\n")
    with pytest.raises(ValueError, match="no rows"):
        regress.read_baseline(path)


@pytest.mark.parametrize("column, value, match", [
    ("n_seeds", "2.7", "n_seeds must be an integer"),
    ("value", "maybe", "must be a number, got 'maybe'"),
    ("value", "inf", "must be finite or empty"),
])
def test_damaged_baseline_values_are_refused(tmp_path, column, value, match):
    path = tmp_path / "b.csv"
    regress.write_baseline(_rows(), path)
    frame = pd.read_csv(path, dtype=str, keep_default_na=False)
    row = frame.index[frame.metric == "steps_to_recover"][0]
    frame.loc[row, column] = value
    frame.to_csv(path, index=False)
    with pytest.raises(ValueError, match=match):
        regress.read_baseline(path)


def test_tables_print_an_infinite_error_as_inf():
    cells, _ = display_table(summarise(_rows(ate_m=np.inf)))
    assert cells.filter(like="ATE").iloc[0, 0] == "inf"


def test_a_diverged_run_keeps_its_infinity_through_a_resume_and_fails_the_gate(tmp_path, capsys):
    """A run whose error overflows to inf is stored as inf; a resumed compare keeps it, and the
    gate fails on it instead of averaging the other seed alone."""
    ep = make_episode(n=30, kidnap_step=None, seed=0).save(tmp_path / "ep.npz")
    out = tmp_path / "out"
    good = EstimatorSpec("odometry", label="e")
    run_many([RunSpec(good, str(ep), s) for s in (0, 1)], out, workers=1, progress=False)
    baseline = tmp_path / "baseline.csv"
    assert main(["regress", str(out), "--baseline", str(baseline), "--update"]) == 0

    bad = EstimatorSpec(f"{__name__}:Diverging", label="e")
    seeds = [s for s in range(6)]
    specs = [RunSpec(bad, str(ep), s) for s in seeds]
    run_many(specs, out, workers=1, progress=False)
    first = load_runs(out).set_index("seed").ate_m
    assert np.isinf(first).any() and np.isfinite(first).any()
    run_many(specs, out, workers=1, progress=False)  # a resume: every row read back from run.json
    again = load_runs(out).set_index("seed").ate_m
    assert (np.isinf(again) == np.isinf(first)).all()
    capsys.readouterr()
    # the gate on the first two seeds (as the baseline had), one of which may be inf
    runs = load_runs(out)
    two = [s for s in seeds if np.isinf(again[s])][:1] + [s for s in seeds if np.isfinite(again[s])][:1]
    runs = runs[runs.seed.isin(two)]
    runs["seed"] = [0, 1]
    cmp = regress.compare(runs, regress.read_baseline(baseline))
    assert _status(cmp, "ate_m") == "not finite"
