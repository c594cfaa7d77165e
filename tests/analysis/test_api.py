"""The Python API (analysis.api) and its runnable example in docs/."""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

import pytest

from analysis import api

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "api_example.py"


def test_the_api_example_runs_and_writes_what_it_says(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", [str(EXAMPLE), str(tmp_path / "ex")])
    runpy.run_path(str(EXAMPLE), run_name="__main__")
    text = capsys.readouterr().out
    assert "gate passed: True" in text
    assert (tmp_path / "ex" / "tiny-errors.png").stat().st_size > 10_000
    assert (tmp_path / "ex" / "compare" / "report" / "report.html").is_file()
    runs = api.load_results(tmp_path / "ex" / "compare")
    assert set(runs["estimator"]) == {"odometry", "ekf:map"} and set(runs["seed"]) == {0, 1}
    # the landmark EKF beats dead reckoning on tiny; the example prints both means
    means = runs.groupby("estimator")["ate_m"].mean()
    assert means["ekf:map"] < means["odometry"]
    assert f"{means['odometry']:.3f}" in text


def test_the_api_refuses_bad_input_in_one_line(tmp_path):
    with pytest.raises(ValueError, match="seeds"):
        api.compare(scenarios=["tiny"], estimators=["odometry"], seeds=0, out=tmp_path / "x")
    assert not (tmp_path / "x").exists()
    with pytest.raises(ValueError, match="figure must be one of summary, errors, trajectories"):
        api.draw(tmp_path, "pie")


def test_a_gate_fails_when_a_metric_got_worse(tmp_path):
    from analysis.gate.regress import write_baseline

    runs = api.compare(scenarios=["tiny"], estimators=["odometry"], seeds=1, out=tmp_path / "r")
    better = runs.assign(ate_m=runs["ate_m"] / 2)  # a baseline twice as accurate as the runs
    write_baseline(better, tmp_path / "b.csv")
    result = api.gate(tmp_path / "r", tmp_path / "b.csv")
    assert not result.passed
    assert (result.checks.loc[result.checks["metric"] == "ate_m", "status"] == "worse").all()


def _line_colours(fig) -> dict[str, str]:
    """label (without the " (n=…)" suffix) -> colour of each labelled line of the figure."""
    from matplotlib.colors import to_hex

    out = {}
    for ax in fig.axes:
        for line in ax.get_lines():
            label = line.get_label().split(" (n=")[0]
            if not label.startswith("_"):
                out.setdefault(label, (to_hex(line.get_color()), line.get_linestyle()))
    return out


def test_an_estimator_has_the_same_colour_in_reports_of_different_estimator_sets(tmp_path):
    from analysis.report.plots.styles import BUILTIN_STYLES, estimator_style

    mine = tmp_path / "mine.toml"
    mine.write_text('estimator = "ekf"\npreset = "map"\nlabel = "my-ekf"\n')
    api.compare(scenarios=["tiny"], estimators=["odometry", "ekf:map", str(mine)], seeds=1,
                out=tmp_path / "a")
    api.compare(scenarios=["tiny"], estimators=[str(mine), "mcl", "ekf:map"], seeds=1,
                out=tmp_path / "b")
    a = _line_colours(api.draw(tmp_path / "a", "errors", scenario="tiny"))
    b = _line_colours(api.draw(tmp_path / "b", "errors", scenario="tiny"))
    assert a["ekf:map"] == b["ekf:map"] == (BUILTIN_STYLES["ekf:map"].color, "--")
    style = estimator_style("my-ekf")  # not built in: derived from the label alone
    assert a["my-ekf"] == b["my-ekf"] == (style.color, style.linestyle)
    # (by position in the comparison, ekf:map was the 2nd colour in a and the 3rd in b)
    # the built-in styles are distinct pairs of colour and line style
    pairs = [(s.color, s.linestyle) for s in BUILTIN_STYLES.values()]
    assert len(set(pairs)) == len(pairs)
