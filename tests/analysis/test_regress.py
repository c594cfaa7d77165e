"""The regression gate: comparisons, tolerances, the CLI's exit codes, the shipped quick suite."""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources

import numpy as np
import pandas as pd
import pytest

from analysis.cli import main
from analysis.gate import regress
from analysis.run.estimators import EstimatorSpec
from analysis.run.runner import RunSpec, run_many
from ratslam2.core.interface import Estimate, Odometry, Sensor


@dataclass(frozen=True)
class BiasedOdometryConfig:
    bias: float = 0.0  # rad added to every heading increment: a deliberate degradation

    def __post_init__(self) -> None:
        if not math.isfinite(self.bias):
            raise ValueError(f"BiasedOdometryConfig.bias must be finite, got {self.bias!r}")


class BiasedOdometry:
    """Dead reckoning that can be made worse on purpose."""

    config_class = BiasedOdometryConfig
    presets = {"default": BiasedOdometryConfig()}
    name = "biased-odometry"
    uses = frozenset({Sensor.ODOMETRY})

    def __init__(self, config: BiasedOdometryConfig | None = None) -> None:
        self.config = config or BiasedOdometryConfig()

    def reset(self, initial_pose, seed, setup) -> None:
        self._pose = initial_pose

    def step(self, step) -> Estimate:
        o = step.odometry
        self._pose = self._pose.compose(Odometry(o.dx, o.dy, o.dtheta + self.config.bias, o.dt))
        return Estimate(self._pose)


CLASS = f"{BiasedOdometry.__module__}:BiasedOdometry"


def _runs(rows):
    base = {
        "rpe_m": 0.01,
        "kidnaps": 1,
        "kidnaps_recovered": 1,
        "steps_to_recover": 4.0,
        "ms_per_step": 0.1,
        "spec_hash": "h",
    }
    return pd.DataFrame([{**base, **r} for r in rows])


def _two_seeds(**metrics):
    return _runs(
        [
            {
                "estimator": "e",
                "scenario": "s",
                "seed": s,
                "ate_m": 1.0,
                "heading_rmse_deg": 5.0,
                "final_error_m": 2.0,
                **metrics,
            }
            for s in (0, 1)
        ]
    )


def test_identical_results_pass():
    runs = _two_seeds()
    cmp = regress.compare(runs, regress.baseline_frame(runs))
    assert set(cmp.status) == {"ok"}
    assert len(cmp) == len(regress.GATED_METRICS)


def test_worse_beyond_tolerance_fails_with_the_amount():
    base = regress.baseline_frame(_two_seeds())
    cmp = regress.compare(_two_seeds(ate_m=1.2), base, regress.Tolerance(relative=0.05))
    row = cmp[cmp.metric == "ate_m"].iloc[0]
    assert row.status == "worse"
    assert row.change == pytest.approx(0.2) and row.change_pct == pytest.approx(20.0)
    assert row.allowed == pytest.approx(0.05)
    text = regress.format_comparison(cmp)
    assert "FAILED" in text and "ate_m" in text and "+0.2" in text and "+20.0%" in text
    assert "heading_rmse_deg" not in text  # only what got worse is listed


def test_within_tolerance_and_better_pass():
    base = regress.baseline_frame(_two_seeds())
    assert regress.compare(_two_seeds(ate_m=1.04), base).set_index("metric").status["ate_m"] == "ok"
    cmp = regress.compare(_two_seeds(ate_m=0.5), base)
    assert cmp.set_index("metric").status["ate_m"] == "better"
    assert "passed" in regress.format_comparison(cmp) and "--update" in regress.format_comparison(
        cmp
    )


def test_lost_recoveries_fail_higher_is_better():
    base = regress.baseline_frame(_two_seeds())
    cmp = regress.compare(_two_seeds(kidnaps_recovered=0, steps_to_recover=np.nan), base).set_index(
        "metric"
    )
    assert cmp.status["recovery_rate"] == "worse"
    assert cmp.change["recovery_rate"] == pytest.approx(1.0)  # positive = worse
    assert cmp.status["steps_to_recover"] == "lost value"


def test_missing_pair_spec_change_and_seed_change_fail():
    base = regress.baseline_frame(_two_seeds())
    other = _two_seeds()
    other["estimator"] = "f"
    with pytest.raises(ValueError, match="compares nothing"):
        regress.compare(other, base)  # no pair in both: the gate would pass anything
    cmp = regress.compare(other, base, require_overlap=False)
    assert set(cmp[cmp.estimator == "e"].status) == {"missing"}
    assert set(cmp[cmp.estimator == "f"].status) == {"new"}
    changed = _two_seeds()
    changed["spec_hash"] = "h2"
    assert set(regress.compare(changed, base).status) == {"spec changed"}
    assert set(regress.compare(_two_seeds().iloc[:1], base).status) == {"seeds changed"}


def test_per_metric_tolerances_and_validation():
    base = regress.baseline_frame(_two_seeds())
    loose = regress.Tolerance(relative=0.05, relative_by_metric={"ate_m": 0.5})
    assert (
        regress.compare(_two_seeds(ate_m=1.3), base, loose).set_index("metric").status["ate_m"]
        == "ok"
    )
    with pytest.raises(ValueError, match="unknown metric 'ate'"):
        regress.Tolerance(relative_by_metric={"ate": 0.1})
    with pytest.raises(ValueError, match=">= 0"):
        regress.Tolerance(relative=-1.0)


def test_baseline_round_trips_through_its_file(tmp_path):
    runs = _two_seeds(steps_to_recover=np.nan, kidnaps_recovered=0)
    path = regress.write_baseline(runs, tmp_path / "b.csv")
    back = regress.read_baseline(path)
    assert set(regress.compare(runs, back).status) == {"ok"}


def test_gate_fails_when_an_estimator_is_made_worse(tiny_episodes, tmp_path, capsys):
    """Write a baseline from a run, then degrade the estimator under the same label: exit 1."""

    def sweep(out, bias):
        spec = EstimatorSpec(CLASS, params={"bias": bias}, label="mine")
        run_many(
            [RunSpec(spec, str(p), s) for p in tiny_episodes for s in (0, 1)],
            out,
            workers=1,
            progress=False,
        )

    baseline = tmp_path / "baseline.csv"
    sweep(tmp_path / "good", 0.0)
    assert main(["regress", str(tmp_path / "good"), "--baseline", str(baseline), "--update"]) == 0
    assert baseline.is_file()
    assert main(["regress", str(tmp_path / "good"), "--baseline", str(baseline)]) == 0
    capsys.readouterr()

    sweep(tmp_path / "bad", 0.01)  # 0.01 rad per step of heading drift
    assert main(["regress", str(tmp_path / "bad"), "--baseline", str(baseline)]) == 1
    out = capsys.readouterr().out
    assert "FAILED" in out and "mine" in out and "heading_rmse_deg" in out and "worse" in out
    # a tolerance wide enough lets it through; --update accepts the new numbers atomically
    assert (
        main(["regress", str(tmp_path / "bad"), "--baseline", str(baseline), "--tolerance", "100"])
        == 0
    )
    assert main(["regress", str(tmp_path / "bad"), "--baseline", str(baseline), "--update"]) == 0
    assert main(["regress", str(tmp_path / "bad"), "--baseline", str(baseline)]) == 0
    assert not list(tmp_path.glob(".baseline.csv.*"))


def test_bad_tolerance_is_a_usage_error(tmp_path, capsys):
    assert (
        main(["regress", str(tmp_path), "--baseline", str(tmp_path / "b.csv"), "--tolerance", "x"])
        == 2
    )
    assert "--tolerance must be a number" in capsys.readouterr().err


@pytest.mark.slow
def test_shipped_quick_suite_passes_its_baseline(tmp_path):
    gate = resources.files("analysis") / "gate"
    out = tmp_path / "gate"
    options = ["--out", str(out), "--workers", "2", "--no-progress", "--cache", str(tmp_path)]
    assert main(["sweep", str(gate / "quick.toml"), *options]) == 0
    assert main(["regress", str(out), "--baseline", str(gate / "baseline.csv")]) == 0


def test_a_nan_baseline_value_cannot_let_a_worse_result_through(tmp_path):
    runs = _two_seeds(ate_m=5.0)
    base = regress.baseline_frame(_two_seeds(ate_m=0.047))
    base.loc[base.metric == "ate_m", "value"] = np.nan
    assert regress.compare(runs, base).set_index("metric").status["ate_m"] == "no baseline value"
    path = tmp_path / "b.csv"
    base.to_csv(path, index=False)
    with pytest.raises(ValueError, match="value of ate_m .* must be a finite number"):
        regress.read_baseline(path)


def test_a_cut_baseline_fails_on_the_rows_it_lost_unless_new_rows_are_allowed():
    runs = _two_seeds()
    cut = regress.baseline_frame(runs).iloc[:1]
    cmp = regress.compare(runs, cut)
    assert (cmp.status == "new").sum() == len(regress.GATED_METRICS) - 1
    assert "FAILED" in regress.format_comparison(cmp)
    allowed = regress.compare(runs, cut, allow_new=True)
    assert not allowed.status.isin(regress.FAILING).any()


def test_duplicate_baseline_rows_are_refused(tmp_path):
    base = regress.baseline_frame(_two_seeds())
    path = tmp_path / "b.csv"
    pd.concat([base, base.iloc[:1]]).to_csv(path, index=False)
    with pytest.raises(ValueError, match="duplicate row for estimator 'e', scenario 's'"):
        regress.read_baseline(path)


def test_the_cli_fails_on_new_rows_and_passes_with_allow_new(tiny_episodes, tmp_path, capsys):
    spec = EstimatorSpec(CLASS, label="mine")
    out = tmp_path / "runs"
    run_many([RunSpec(spec, str(p), 0) for p in tiny_episodes], out, workers=1, progress=False)
    baseline = tmp_path / "baseline.csv"
    assert main(["regress", str(out), "--baseline", str(baseline), "--update"]) == 0
    frame = pd.read_csv(baseline)
    frame[frame.scenario != frame.scenario.iloc[0]].to_csv(baseline, index=False)
    capsys.readouterr()
    assert main(["regress", str(out), "--baseline", str(baseline)]) == 1
    assert "new" in capsys.readouterr().out
    assert main(["regress", str(out), "--baseline", str(baseline), "--allow-new"]) == 0
