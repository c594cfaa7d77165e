"""Figures and pages a reader trusts: scales, bands, coverage, order, names, unique headings."""

from __future__ import annotations

import json
import math
import re

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from analysis.cli import main  # noqa: E402
from analysis.report.document import estimator_order, record_order  # noqa: E402
from analysis.report.markdown import heading_ids, unique_headings  # noqa: E402
from analysis.report.plots.errors import error_curves, plot_axis_error, spans_decades  # noqa: E402
from analysis.report.plots.summary import plot_metric_bars, plot_metric_strip  # noqa: E402
from analysis.report.plots.trajectories import (  # noqa: E402
    covering_limits,
    plot_seed_paths,
    plot_trajectory_panels,
)
from analysis.report.tables import summarise  # noqa: E402
from scenarios.spec_io import load_spec  # noqa: E402


def _ax():
    return Figure().subplots()


def _row(est, scenario, seed, ate, **extra):
    return {"estimator": est, "scenario": scenario, "seed": seed, "ate_m": ate,
            "heading_rmse_deg": 1.0, "final_error_m": ate, "kidnaps": 0,
            "kidnaps_recovered": 0, **extra}


# ---------------------------------------------------------------- error over time


def _band_tops(ax) -> np.ndarray:
    polys = [c for c in ax.collections if isinstance(c, PolyCollection)]
    return np.concatenate([p.get_paths()[0].vertices[:, 1] for p in polys])


def test_heading_band_stays_inside_0_to_180_degrees():
    steps = np.arange(5)
    errors = np.vstack([np.full(5, 179.0), np.full(5, 120.0), np.full(5, 178.0)])
    ax = plot_axis_error(_ax(), {"a": (steps, errors)}, axis="theta", yscale="linear")
    ys = _band_tops(ax)
    assert ys.max() <= 180.0 and ys.min() >= 0.0
    assert ax.get_ylim()[1] <= 180.0 * 1.02


def test_heading_error_is_wrapped_before_its_absolute_value(results_factory):
    root = results_factory([_row("a", "s", 0, 0.5)], n_steps=6, kidnap_step=None)
    path = root / "runs" / "a__s__s0" / "trajectory.csv"
    traj = pd.read_csv(path)
    traj["err_theta"] = 2 * math.pi - 0.1  # the same heading as -0.1 rad
    traj.to_csv(path, index=False)
    _, theta = error_curves(root, "s", "theta")["a"]
    assert np.allclose(theta, math.degrees(0.1))


def test_log_axis_when_the_curves_span_more_than_a_decade():
    steps = np.arange(10)
    wide = {"good": (steps, np.full((2, 10), 0.01)), "bad": (steps, np.full((2, 10), 5.0))}
    narrow = {"a": (steps, np.full((2, 10), 0.5)), "b": (steps, np.full((2, 10), 1.0))}
    assert spans_decades(wide) and not spans_decades(narrow)
    assert plot_axis_error(_ax(), wide, axis="x").get_yscale() == "log"
    assert plot_axis_error(_ax(), narrow, axis="x").get_yscale() == "linear"
    assert plot_axis_error(_ax(), narrow, axis="x", yscale="log").get_yscale() == "log"


def test_error_legend_lies_outside_the_axes():
    steps = np.arange(4)
    ax = plot_axis_error(_ax(), {"a": (steps, np.ones((2, 4)))}, axis="y")
    anchor = ax.get_legend().get_bbox_to_anchor().transformed(ax.transAxes.inverted())
    assert anchor.x0 >= 1.0  # anchored right of the axes, not over the curves


def test_equal_curves_of_two_estimators_get_different_line_styles():
    steps = np.arange(4)
    same = (steps, np.ones((1, 4)))
    ax = plot_axis_error(_ax(), {"a": same, "b": same}, axis="y")
    a, b = ax.get_lines()[:2]
    assert (a.get_linestyle(), a.get_linewidth()) != (b.get_linestyle(), b.get_linewidth())


def test_error_plot_of_nothing_and_of_one_seed():
    assert plot_axis_error(_ax(), {}, axis="y") is not None
    ax = plot_axis_error(_ax(), {"a": (np.arange(3), np.ones((1, 3)))}, axis="y")
    assert not [c for c in ax.collections if isinstance(c, PolyCollection)]  # no band for n=1


# ---------------------------------------------------------------- summaries


def test_metric_bars_never_reach_below_zero():
    rows = [_row("a", "s", seed, ate) for seed, ate in enumerate((0.05, 0.1, 2.0))]
    summary = summarise(pd.DataFrame(rows))
    ax = plot_metric_bars(_ax(), summary, "ate_m")
    lows = [seg[:, 1].min() for c in ax.collections for seg in c.get_segments()]
    assert lows and min(lows) >= 0.0


def test_strip_plot_draws_every_value_in_the_given_order():
    values = {"z": [3.0, 4.0], "a": [1.0]}
    ax = plot_metric_strip(_ax(), values, intervals={"z": (3.5, 3.0, 4.0)})
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert labels == ["z (n=2)", "a (n=1)"]
    dots = np.concatenate([line.get_xdata() for line in ax.get_lines() if line.get_marker() == "o"])
    assert sorted(dots) == [1.0, 3.0, 4.0]
    assert ax.get_xscale() == "linear" and ax.get_xlim()[0] == 0.0


def test_strip_plot_goes_logarithmic_over_decades_and_draws_nothing_without_error():
    ax = plot_metric_strip(_ax(), {"a": [0.01, 0.02], "b": [5.0]}, box=True)
    assert ax.get_xscale() == "log"
    assert plot_metric_strip(_ax(), {}) is not None
    assert plot_metric_strip(_ax(), {"a": [np.nan]}) is not None


# ---------------------------------------------------------------- trajectories


def test_trajectory_axes_cover_the_arena_and_a_diverging_estimate():
    spec = load_spec("seed-kidnap")
    truth = np.column_stack([np.linspace(1, 5, 20), np.full(20, 5.0)])
    gone = np.column_stack([np.linspace(1, 40, 20), np.linspace(5, -25, 20)])
    ax = plot_seed_paths(_ax(), spec, {0: truth + 0.1, 1: gone}, truth={0: truth}, breaks=[10])
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    assert x0 <= 0 and x1 >= 40 and y0 <= -25 and y1 >= spec.world.height
    # every seed drawn, the highlighted one (the lowest) thickest
    widths = sorted(line.get_linewidth() for line in ax.get_lines() if line.get_linestyle() == "-")
    assert len(widths) >= 2 and widths[-1] > widths[0]


def test_covering_limits_keep_the_ratio_asked_for():
    (x0, x1), (y0, y1) = covering_limits((0, 10), (0, 10), [np.array([[0.0, 0.0], [30.0, 5.0]])],
                                         ratio=1.0)
    assert x0 <= 0 and x1 >= 30 and math.isclose(x1 - x0, y1 - y0)


def test_trajectory_panels_one_per_estimator_and_for_no_runs():
    spec = load_spec("seed-kidnap")
    path = np.column_stack([np.arange(5.0), np.arange(5.0)])
    fig = Figure(layout="constrained")
    axes = plot_trajectory_panels(fig, spec, {"a": {0: path}, "b": {0: path, 1: path},
                                              "c": {}}, truth={0: path}, highlight=0)
    assert [ax.get_title() for ax in axes] == ["a", "b", "c"]
    assert len(plot_trajectory_panels(Figure(), spec, {})) == 1


# ---------------------------------------------------------------- the report


def test_error_figure_has_a_column_per_sensing_group_with_the_floor_in_each():
    from analysis.report.scenario_figures import error_columns

    groups = {"odometry": "odometry", "ekf": "odometry + landmarks (ids)",
              "ratslam2": "odometry + camera", "mcl": "odometry + landmarks (ids)"}
    columns = error_columns(groups, ["mcl", "ratslam2", "odometry", "ekf"])
    assert columns == [("odometry + camera", ["ratslam2", "odometry"]),
                       ("odometry + landmarks (ids)", ["ekf", "mcl", "odometry"])]
    assert error_columns({"odometry": "odometry"}, ["odometry"]) == [("odometry", ["odometry"])]
    assert error_columns({}, ["x"]) == [("unknown", ["x"])]


def test_headings_are_made_unique_and_anchors_too():
    blocks = [("h1", "R"), ("h2", "Provenance"), ("h3", "Provenance"), ("h3", "Provenance (2)"),
              ("h3", "x y"), ("h3", "x-y")]
    out = unique_headings(blocks)
    texts = [p for _, p in out]
    assert len(set(texts)) == len(texts)
    ids = heading_ids(out)
    assert len(set(ids.values())) == len(ids)


def _report(root, tmp_path, name="rep"):
    out = tmp_path / name
    assert main(["report", str(root), "--out", str(out)]) == 0
    return out


def test_report_headings_unique_when_a_label_repeats_a_section(results_factory, tmp_path):
    rows = [_row(e, s, seed, 0.5) for s in ("open", "loop") for e in ("Provenance", "odometry")
            for seed in (0, 1)]
    out = _report(results_factory(rows), tmp_path)
    md = (out / "report.md").read_text()
    headings = re.findall(r"^#+ (.+)$", md, flags=re.M)
    assert len(headings) == len(set(headings)) and "Provenance" in headings
    html = (out / "report.html").read_text()
    ids = re.findall(r"<h\d id='([^']+)'>", html)
    assert len(ids) == len(set(ids)) and len(ids) == len(headings)
    assert html.count("How to read this") >= 2  # a note under every figure


def test_report_keeps_the_order_compare_recorded(results_factory, tmp_path):
    rows = [_row(e, "open", seed, 0.5) for e in ("zeta", "alpha", "mid") for seed in (0, 1)]
    root = results_factory(rows)
    runs = pd.read_csv(root / "runs.csv")
    assert estimator_order(runs, root) == ["zeta", "alpha", "mid"]  # runs.csv's order
    record_order(root, ["mid", "zeta", "alpha"], ["open"])
    assert estimator_order(runs, root) == ["mid", "zeta", "alpha"]
    md = (_report(root, tmp_path) / "report.md").read_text()
    table = md[md.index("fixed scenarios"):]
    assert table.index("| mid ") < table.index("| zeta ") < table.index("| alpha ")
    config = md[md.index("# Configurations"):]
    assert config.index("### mid") < config.index("### zeta") < config.index("### alpha")
    # a later comparison's order comes first; labels only the earlier one had follow
    record_order(root, ["alpha"], ["open"])
    assert json.loads((root / "comparison.json").read_text())["estimators"] == [
        "alpha", "mid", "zeta"]


def test_a_scenario_file_is_named_by_its_spec(results_factory, tmp_path):
    spec_file = tmp_path / "holdout-hall.toml"
    assert main(["scenarios", "draw", "rooms", "--split", "test", "--world", "0",
                 "--out", str(spec_file)]) == 0
    name = load_spec(spec_file).name
    rows = [_row(e, "holdout", seed, 0.5) for e in ("a", "b") for seed in (0, 1)]
    root = results_factory(rows)
    runs = pd.read_csv(root / "runs.csv")
    runs.assign(scenario=str(spec_file)).to_csv(root / "runs.csv", index=False)  # given as a file
    for record in root.glob("runs/*/run.json"):
        data = json.loads(record.read_text())
        record.write_text(json.dumps({**data, "scenario": str(spec_file)}))
    out = _report(root, tmp_path)
    names = {p.name for p in (out / "figures").iterdir()}
    assert f"errors_{name}.png" in names and f"trajectories_{name}.png" in names
    assert not any(".toml" in n for n in names)
    table = (out / "table.md").read_text()
    assert name in table and str(spec_file) not in table


def test_family_figure_shows_every_world(results_factory, tmp_path):
    rows = [
        _row(e, f"rooms:test:{w}", seed, 0.2 * (w + 1) * (1 if e == "a" else 3),
             family="rooms", split="test", world=w)
        for e in ("a", "b") for w in range(3) for seed in (0, 1)
    ]
    out = _report(results_factory(rows), tmp_path)
    figure = out / "figures" / "family_rooms-test.png"
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (out / "report.md").read_text()
    assert "Family rooms (test): distribution over worlds" in md
    # the per-world figures only for the family's first world, as an example
    assert "errors_rooms-test-0.png" in md and "errors_rooms-test-1.png" not in md


def test_report_draws_runs_with_info_columns_and_one_seed(results_factory, tmp_path):
    rows = [_row("ekf", "open", 0, 0.5, sensors="landmarks+odometry"),
            _row("ratslam2", "open", 0, 0.7, sensors="camera+odometry")]
    root = results_factory(rows)
    for run, extra in (("ekf__open__s0", {"info_nis": 1.0, "info_n_gated": 0.0}),
                       ("ratslam2__open__s0", {"info_certainty": 0.9, "info_relocalised": 0.0})):
        path = root / "runs" / run / "trajectory.csv"
        pd.read_csv(path).assign(**extra).to_csv(path, index=False)
    out = _report(root, tmp_path)
    assert (out / "figures" / "summary.png").is_file()
    assert (out / "figures" / "errors_open.png").is_file()


# ---------------------------------------------------------------- the CLI


def test_scenarios_list_explains_the_steps_of_waypoint_routes(capsys):
    assert main(["scenarios", "list"]) == 0
    out = capsys.readouterr().out
    square = next(line for line in out.splitlines() if line.startswith("square-loop"))
    assert "≥" in square and "~" not in square
    assert "waypoint route" in out and "depend" in out


def test_estimators_list_has_no_self_preset_and_no_rest_markup(capsys):
    from analysis.commands.estimators import plain_text

    assert main(["estimators", "list"]) == 0
    out = capsys.readouterr().out
    assert "ratslam2:ratslam2" not in out
    assert not re.search(r":[a-z]+:`|``", out)
    assert plain_text("a :class:`ratslam2.core.interface.Estimator` b") == "a ratslam2.core.interface.Estimator b"
    assert plain_text(":func:`~a.b.c` and ``mode=\"x\"``") == 'c and mode="x"'


def test_scenarios_show_writes_under_results_by_default(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["scenarios", "show", "seed-kidnap", "--cache", str(tmp_path / "cache")]) == 0
    written = tmp_path / "results" / "scenarios" / "seed-kidnap-s0.png"
    assert written.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob("*.png"))


_USER_MODULE = '''
from ratslam2.core.interface import Estimate, Sensor

class Mine:
    name = "mine"
    uses = frozenset({Sensor.ODOMETRY})
    config_class = None
    presets = {}

    def reset(self, initial_pose, seed, setup):
        self.pose = initial_pose

    def step(self, step):
        self.pose = self.pose.compose(step.odometry)
        return Estimate(self.pose)
'''


def test_a_user_module_in_the_current_directory_imports_by_its_dotted_path(tmp_path, monkeypatch):
    import os
    import sys

    from analysis.run.estimators import parse_estimator

    package = tmp_path / "r17a_userpkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "estimators.py").write_text(_USER_MODULE)
    monkeypatch.chdir(tmp_path)
    # as the installed `ratslam2` script runs: the current directory not on the search path
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", os.getcwd())])
    monkeypatch.delitem(sys.modules, "r17a_userpkg", raising=False)
    monkeypatch.delitem(sys.modules, "r17a_userpkg.estimators", raising=False)
    spec = parse_estimator("r17a_userpkg.estimators:Mine")
    assert spec.label == "mine" and spec.build().name == "mine"
    with pytest.raises(ValueError, match="cannot import module 'r17a_nowhere.mod'"):
        parse_estimator("r17a_nowhere.mod:Cls")


def test_experiment_error_plot_wraps_the_heading_and_keeps_its_legend_outside():
    from analysis.report.plots.slam import plot_error_over_time

    steps_df = pd.DataFrame({"config": "c", "seed": [0, 0, 1, 1], "step": [0, 1, 0, 1],
                             "err_x": 0.0, "err_y": 0.0, "mass_at_truth": 0.5,
                             "err_theta": [2 * math.pi - 0.1, 0.1, 3.1, -3.1]})
    ax = plot_error_over_time(_ax(), steps_df, ["c"], axis="theta")
    mean = ax.get_lines()[0].get_ydata()
    assert np.allclose(mean, [math.degrees((0.1 + 3.1) / 2)] * 2)
    assert _band_tops(ax).max() <= 180.0
    anchor = ax.get_legend().get_bbox_to_anchor().transformed(ax.transAxes.inverted())
    assert anchor.x0 >= 1.0
