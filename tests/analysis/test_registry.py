"""The registry of metrics: the layouts it fixes, its checks, and a new entry flowing everywhere."""

from __future__ import annotations

import io

import numpy as np
import pandas as pd
import pytest

from analysis.evaluate import registry
from analysis.evaluate.registry import Metric
from analysis.gate import regress
from analysis.report import family_tables, tables
from analysis.run import results, rows

# The runs.csv layout scripts and the gate read, written out by hand.
SHIPPED_RUNS_COLUMNS = [
    "run_id", "estimator", "scenario", "seed", "ate_m", "final_ate_m", "heading_rmse_deg", "final_error_m",
    "rpe_m", "kidnaps", "kidnaps_recovered", "steps_to_recover", "kidnaps_map_form",
    "kidnaps_visited", "kidnaps_visited_recovered", "kidnaps_unvisited",
    "kidnaps_unvisited_recovered", "steps_after_familiar", "steps_after_familiar_visited",
    "unvisited_relocalisations", "unvisited_false_jumps", "ms_per_step", "n_steps", "spec_hash",
    "git_commit", "false_jumps", "false_relocalisations", "relocalisations", "divergences",
    "family", "split", "world", "sensors",
]


def test_the_shipped_layouts_are_the_documented_ones():
    assert list(results.RUNS_COLUMNS) == SHIPPED_RUNS_COLUMNS
    assert regress.gated_metrics() == {
        "ate_m": "lower", "heading_rmse_deg": "lower", "final_error_m": "lower",
        "rpe_m": "lower", "recovery_rate": "higher", "steps_to_recover": "lower"}
    assert regress.default_absolute() == {
        "ate_m": 1e-3, "heading_rmse_deg": 0.05, "final_error_m": 2e-3, "rpe_m": 1e-4,
        "recovery_rate": 1e-9, "steps_to_recover": 0.5}
    assert registry.always_finite() == ("ate_m", "heading_rmse_deg", "final_error_m", "rpe_m")
    assert [m.label for m in registry.shown("table") if not m.groups] == [
        "ATE (m)", "Final ATE (m)", "Heading RMSE (°)", "Final error (m)", "Kidnaps recovered (k/n)",
        "Steps to recover", "Time (ms/step)"]
    assert [(m.label, set(m.groups)) for m in registry.shown("table") if m.groups] == [
        ("Relocalisations (per run)", {"odometry + camera"}),
        ("Loop closures (per run)", {"odometry + camera"})]
    assert [m.column for m in registry.shown("family")] == [
        "ate_m", "final_ate_m", "heading_rmse_deg", "final_error_m"]
    assert [m.label for m in registry.shown("count")] == [
        "False jumps", "False relocalisations", "Divergences"]
    assert [m.column for m in registry.shown("paired")] == [
        "ate_m", "final_ate_m", "final_error_m", "recovery_rate"]
    assert [m.axis for m in registry.shown("figure")] == ["ATE (m)", "final error (m)"]


def test_every_column_is_one_entry():
    names = [m.column for m in registry.METRICS]
    assert len(names) == len(set(names))


@pytest.mark.parametrize("kwargs, field", [
    ({"better": "up"}, "better"),
    ({"summary": "median"}, "summary"),
    ({"shown": {"sidebar"}}, "shown"),
    ({"source": "guess"}, "source"),
    ({"block": "middle"}, "block"),
    ({"gate": 0.1}, "gate"),  # a gated metric must be averaged
    ({"gate": -1.0, "summary": "mean"}, "tolerance"),
    ({"source": "ratio"}, "ratio"),
    ({"ratio_of": ("a", "b"), "summary": "mean"}, "ratio_of"),
])
def test_a_bad_entry_is_refused_naming_what_is_wrong(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Metric("toy_m", "Toy (m)", "m", **kwargs)


def test_name_and_axis_default_to_the_label():
    toy = Metric("toy_m", "Toy error (m)", "m")
    assert (toy.name, toy.axis) == ("Toy error", "Toy error (m)")


# ------------------------------------------------------------------------- a new metric, end to end

TOY = Metric("toy_score", "Toy score (pts)", "pts", gate=0.25, summary="mean",
             shown={"table", "family"})


@pytest.fixture
def toy(monkeypatch):
    monkeypatch.setattr(registry, "METRICS", registry.METRICS + (TOY,))
    return TOY


def _record(estimator: str, scenario: str, seed: int, ate: float, score: float) -> dict:
    return {
        "run_id": f"{estimator}__{scenario.replace(':', '-')}__s{seed}",
        "estimator": {"label": estimator, "uses": ["odometry"]},
        "scenario": scenario,
        "seed": seed,
        "spec_hash": f"hash-{scenario}",
        "metrics": {"ate_m": ate, "heading_rmse_deg": 1.0, "final_error_m": ate, "rpe_m": 0.01,
                    "ms_per_step": 0.1, "n_steps": 50, "toy_score": score},
        "kidnap_events": [],
        "provenance": {"git_commit": "abc"},
    }


def _runs(tmp_path, records) -> pd.DataFrame:
    results.write_runs_csv(tmp_path, [rows.row_from_record(r) for r in records])
    return results.load_runs(tmp_path)


def test_a_new_entry_reaches_runs_csv_the_tables_and_the_gate(toy, tmp_path):
    records = [_record(e, "square", s, ate=1.0, score=v)
               for e, values in (("good", (2.0, 4.0)), ("bad", (10.0, 10.0)))
               for s, v in enumerate(values)]
    runs = _runs(tmp_path, records)
    # runs.csv: after every named column
    header = (tmp_path / "runs.csv").read_text().splitlines()[0].split(",")
    assert header[: len(SHIPPED_RUNS_COLUMNS)] == SHIPPED_RUNS_COLUMNS
    assert header[-1] == "toy_score"
    assert sorted(runs["toy_score"]) == [2.0, 4.0, 10.0, 10.0]
    # the per-scenario table: mean ± std over seeds, the lower marked best
    summary = tables.summarise(runs)
    assert summary.set_index("estimator").loc["good", "toy_score_mean"] == pytest.approx(3.0)
    cells, best = tables.display_table(summary)
    by = cells.set_index("Estimator")
    assert by.loc["good", "Toy score (pts)"] == "3.00 ± 1.41"
    assert by.loc["bad", "Toy score (pts)"] == "10.0 ± 0.0"
    assert best.loc[cells["Estimator"] == "good", "Toy score (pts)"].all()
    assert "best_toy_score" in pd.read_csv(io.StringIO(tables.to_csv(summary))).columns
    # the gate: a row per pair, and a worsening beyond the tolerance fails
    base = regress.baseline_frame(runs)
    toy_rows = base[base.metric == "toy_score"].set_index("estimator")
    assert toy_rows.loc["good", "value"] == pytest.approx(3.0)
    worse = base.drop(columns="finite").copy()
    good = (worse.metric == "toy_score") & (worse.estimator == "good")

    def status(baseline_value):
        worse.loc[good, "value"] = baseline_value
        cmp = regress.compare(runs, worse, regress.Tolerance(relative=0.0))
        return cmp.set_index(["estimator", "metric"])["status"]

    assert status(2.9)[("good", "toy_score")] == "ok"  # 0.1 worse: within the entry's 0.25
    assert status(2.0)[("good", "toy_score")] == "worse"  # 1.0 worse
    assert status(2.0)[("bad", "toy_score")] == "ok"


def test_a_new_entry_reaches_the_family_table(toy, tmp_path):
    records = [_record(e, f"rooms:test:{w}", 0, ate=1.0 + w, score=v + w)
               for e, v in (("good", 1.0), ("bad", 5.0)) for w in range(3)]
    runs = _runs(tmp_path, records)
    summary = family_tables.summarise_families(runs, np.random.default_rng(0))
    row = summary[~summary["floor"].astype(bool)].set_index("estimator").loc["good"]
    assert row["toy_score_mean"] == pytest.approx(2.0)  # worlds 0, 1, 2: 1 + w
    assert row["toy_score_low"] <= 2.0 <= row["toy_score_high"]
    cells, best = family_tables.family_display_table(summary)
    assert cells.loc[cells["Estimator"] == "good", "Toy score (pts)"].iloc[0].startswith("2.00 [")
    assert best.loc[cells["Estimator"] == "good", "Toy score (pts)"].all()


def test_without_the_entry_nothing_carries_the_column(tmp_path):
    runs = _runs(tmp_path, [_record("a", "square", 0, ate=1.0, score=3.0)])
    assert "toy_score" not in runs.columns
    assert "toy_score" not in set(regress.baseline_frame(runs).metric)


# ------------------------------------------------------------------------- the final trajectory's ATE


def test_the_final_ate_reaches_runs_csv_and_every_table_beside_the_ate(tmp_path):
    records = []
    for e, finals in (("mapper", (0.2, 0.4)), ("tracker", (1.0, 1.0))):
        for w in range(3):
            r = _record(e, f"rooms:test:{w}", 0, ate=1.0, score=0.0)
            r["metrics"]["final_ate_m"] = finals[w % 2] + 0.01 * w
            records.append(r)
    runs = _runs(tmp_path, records)
    header = (tmp_path / "runs.csv").read_text().splitlines()[0].split(",")
    assert header[4:6] == ["ate_m", "final_ate_m"]
    assert sorted(runs["final_ate_m"]) == pytest.approx([0.2, 0.22, 0.41, 1.0, 1.01, 1.02])
    cells, best = tables.display_table(tables.summarise(runs[runs.scenario == "rooms:test:0"]))
    columns = list(cells.columns)
    assert columns.index("Final ATE (m)") == columns.index("ATE (m)") + 1
    assert cells.set_index("Estimator").loc["mapper", "Final ATE (m)"] == "0.200"
    assert best.loc[cells["Estimator"] == "mapper", "Final ATE (m)"].all()
    fam = family_tables.summarise_families(runs, np.random.default_rng(0))
    row = fam[~fam["floor"].astype(bool)].set_index("estimator").loc["mapper"]
    assert row["final_ate_m_mean"] == pytest.approx((0.2 + 0.41 + 0.22) / 3)
    fcells, _ = family_tables.family_display_table(fam)
    assert "Final ATE (m)" in fcells.columns
    paired = family_tables.paired_table(runs, np.random.default_rng(0), ["mapper", "tracker"])
    final = paired[paired.metric == "final_ate_m"]
    assert len(final) == 1 and final.iloc[0]["n_worlds"] == 3
    sign = 1.0 if final.iloc[0]["a"] == "mapper" else -1.0  # the mean of a less b over worlds
    assert final.iloc[0]["mean_diff"] == pytest.approx(sign * (-0.8 - 0.6 - 0.8) / 3)


def test_runs_scored_before_the_final_ate_have_none_and_still_make_every_table(tmp_path):
    records = [_record(e, f"rooms:test:{w}", 0, ate=1.0 + w, score=0.0)
               for e in ("a", "b") for w in range(3)]
    runs = _runs(tmp_path, records)
    assert runs["final_ate_m"].isna().all()
    cells, _ = tables.display_table(tables.summarise(runs))
    assert "ATE (m)" in cells.columns
    fam = family_tables.summarise_families(runs, np.random.default_rng(0))
    assert fam["final_ate_m_mean"].isna().all()
    family_tables.family_display_table(fam)
    paired = family_tables.paired_table(runs, np.random.default_rng(0), ["a", "b"])
    assert "ate_m" in set(paired.metric) and "final_ate_m" not in set(paired.metric)  # no values: no row
    assert "final_ate_m" not in set(regress.baseline_frame(runs).metric)  # not gated yet
    old = runs.drop(columns="final_ate_m")  # a runs.csv written before the column was
    cells, _ = tables.display_table(tables.summarise(old))
    assert "ATE (m)" in cells.columns
    family_tables.family_display_table(family_tables.summarise_families(old, np.random.default_rng(0)))
    assert "final_ate_m" not in set(family_tables.paired_table(old, np.random.default_rng(0), ["a", "b"]).metric)


# ------------------------------------------------- the camera group's loop closures and relocalisations


def test_closures_are_counted_from_either_estimators_flag():
    from analysis.evaluate.scoring import closure_count

    assert closure_count([{"loop_closure": 0.0}, {"loop_closure": 1.0}, {"loop_closure": 1.0}, {}]) == 2.0
    assert closure_count([{"closure": 1.0, "n_poses": 3.0}, {"closure": 0.0}]) == 1.0
    assert closure_count([{"n_poses": 1.0}, {}]) is None


def _sensing_runs(tmp_path) -> pd.DataFrame:
    records = []
    for estimator, uses, closures, relocs in (("vg", ["camera", "odometry"], (3.0, 5.0), (1.0, 0.0)),
                                              ("ekf", ["landmarks", "odometry"], (None, None), (None, None)),
                                              ("odo", ["odometry"], (None, None), (None, None))):
        for seed in range(2):
            r = _record(estimator, "square", seed, ate=1.0 + seed, score=0.0)
            r["estimator"]["uses"] = uses
            r["metrics"]["loop_closures"] = closures[seed]
            r["metrics"]["relocalisations"] = relocs[seed]
            records.append(r)
    return _runs(tmp_path, records)


def test_only_the_camera_groups_table_shows_closures_and_relocalisations(tmp_path):
    runs = _sensing_runs(tmp_path)
    assert list(pd.read_csv(tmp_path / "runs.csv").columns)[-1] == "loop_closures"
    md = tables.to_markdown(tables.group_summary(runs))
    camera, landmarks = md.split("**odometry + landmarks (ids)**")
    assert "| Relocalisations (per run) | Loop closures (per run) |" in camera  # registry order
    vg = next(line for line in camera.splitlines() if "| vg |" in line)
    assert "4.00 ± 1.41" in vg and "0.500 ± 0.707" in vg and "**4.00" not in vg  # no better: no bold
    assert "Loop closures" not in landmarks and "Relocalisations" not in landmarks


def test_the_report_layout_gives_one_groups_rows_their_columns(tmp_path):
    summary = tables.group_summary(_sensing_runs(tmp_path))
    rows = summary[summary["group"] == "odometry + camera"].drop(columns="group")
    cells, _ = tables.display_table(rows.reset_index(drop=True), "odometry + camera")
    assert "Loop closures (per run)" in cells.columns
    other = summary[summary["group"] == "odometry + landmarks (ids)"].drop(columns="group")
    cells, _ = tables.display_table(other.reset_index(drop=True), "odometry + landmarks (ids)")
    assert "Loop closures (per run)" not in cells.columns
