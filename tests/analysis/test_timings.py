"""``ratslam2 timings``: per-estimator ms per step over runs, before and after, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.cli import main
from analysis.commands.timings import timings
from analysis.run.results import write_runs_csv
from analysis.run.rows import RUNS_COLUMNS


def _folder(path, ms_and_steps):
    rows = []
    for k, (label, ms, steps) in enumerate(ms_and_steps):
        row = {c: 0.0 for c in RUNS_COLUMNS}
        row.update(run_id=f"{label}__w{k}__s0", estimator=label, scenario=f"w{k}", seed=0,
                   ms_per_step=ms, n_steps=steps, spec_hash="h", git_commit="g", family="",
                   split="", world=np.nan, sensors="odometry")
        rows.append(row)
    write_runs_csv(path, rows)
    return path


def test_the_table_holds_median_p95_and_total_of_each_estimator(tmp_path):
    out = _folder(tmp_path / "a", [("ekf", 1.0, 10), ("ekf", 2.0, 10), ("ekf", 3.0, 20),
                                   ("ekf", 4.0, 20), ("odometry", 0.1, 1000)])
    table = timings(out)
    ekf = table.loc["ekf"]
    assert ekf.runs == 4 and ekf.steps == 60
    assert ekf.median_ms == pytest.approx(2.5)
    assert ekf.p95_ms == pytest.approx(3.85)  # between the two largest, 95 % of the way
    assert ekf.total_s == pytest.approx((10 + 20 + 60 + 80) / 1e3)
    assert table.loc["odometry"].total_s == pytest.approx(0.1)
    assert list(table.index) == ["ekf", "odometry"]  # the costliest first


def test_before_and_after_stand_side_by_side_with_the_ratio(tmp_path, capsys):
    before = _folder(tmp_path / "b", [("ekf", 2.0, 100), ("ratslam", 5.0, 100)])
    after = _folder(tmp_path / "a", [("ekf", 1.0, 100), ("visual-graph", 3.0, 100)])
    assert main(["timings", str(after), "--before", str(before)]) == 0
    text = capsys.readouterr().out
    lines = {line.split()[0]: line.split() for line in text.splitlines()[1:-1]}
    assert lines["ekf"][-1] == "0.5"  # 0.1 s after against 0.2 s before
    assert lines["ratslam"][-1] == "-" and lines["visual-graph"][-1] == "-"
    assert "0.7 s of step calls before (2 runs), 0.4 s after (2 runs)" in text


@pytest.mark.parametrize("make", ["missing", "no_column", "empty"])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, make):
    out = tmp_path / "r"
    if make == "no_column":
        out.mkdir()
        (out / "runs.csv").write_text("run_id,estimator,scenario,seed,ate_m\nx,ekf,tiny,0,1.0\n")
    elif make == "empty":
        _folder(out, [])
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(["timings", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("ratslam2: error:") and str(out) in err
    assert sorted(p.name for p in tmp_path.iterdir()) == before
