"""The paired axis tables: an appearance's or a camera's effect on each estimator, over worlds."""

import numpy as np
import pandas as pd
import pytest

from analysis.report.axis_tables import (
    axis_table,
    axis_to_markdown,
    split_family,
    write_axis_tables,
)

WORLDS = 12


def _runs(effect: dict[str, float], axis_suffix: str = "+textured", noise: float = 0.05) -> pd.DataFrame:
    """Runs of each estimator on rooms:test:0..11 and on the same worlds with ``axis_suffix``;
    the ATE there is the plain one plus ``effect[estimator]`` plus small noise."""
    rng = np.random.default_rng(3)
    rows = []
    for est, shift in effect.items():
        for w in range(WORLDS):
            base = 1.0 + 0.5 * rng.random()
            for suffix, value in (("", base), (axis_suffix, base + shift + noise * rng.normal())):
                rows.append({"run_id": f"{est}-{w}-{suffix}", "estimator": est,
                             "scenario": f"rooms{suffix}:test:{w}", "seed": 0,
                             "ate_m": value, "final_error_m": value, "kidnaps": 0,
                             "kidnaps_recovered": 0})
    return pd.DataFrame(rows)


def test_split_family_reads_both_axes_in_any_order():
    assert split_family("rooms") == ("rooms", "plain", "forward")
    assert split_family("rooms+panoramic+textured") == ("rooms", "textured", "panoramic")
    assert split_family("long+panoramic") == ("long", "plain", "panoramic")


def test_a_planted_effect_is_called_and_no_effect_is_not():
    table = axis_table(_runs({"helped": -0.8, "unmoved": 0.0}), np.random.default_rng(0),
                       metrics=["ate_m"])
    assert set(table["axis"]) == {"appearance"}
    assert set(table["held"]) == {"forward"}
    by = table.set_index("estimator")
    assert by.loc["helped", "a"] == "plain" and by.loc["helped", "b"] == "textured"
    assert by.loc["helped", "mean_diff"] == pytest.approx(-0.8, abs=0.05)
    assert by.loc["helped", "ci_high"] < 0
    assert by.loc["helped", "winner"] == "textured"
    assert by.loc["unmoved", "winner"] == ""
    assert by.loc["unmoved", "ci_low"] < 0 < by.loc["unmoved", "ci_high"]
    assert (table["n_worlds"] == WORLDS).all()


def test_a_worse_camera_is_called_for_the_other_value():
    table = axis_table(_runs({"hurt": 0.6}, axis_suffix="+panoramic"), np.random.default_rng(0),
                       metrics=["ate_m"])
    row = table.iloc[0]
    assert (row["axis"], row["a"], row["b"], row["held"]) == ("camera", "forward", "panoramic", "plain")
    assert row["winner"] == "forward"


def test_holm_is_over_the_estimators_of_a_block():
    effect = {f"e{i}": 0.0 for i in range(6)}
    table = axis_table(_runs(effect), np.random.default_rng(0), metrics=["ate_m"])
    raw = np.sort(table["p_value"].to_numpy())
    holm = table.set_index("p_value").loc[raw, "p_holm"].to_numpy()
    assert holm[0] == pytest.approx(min(1.0, 6 * raw[0]))


def test_one_value_only_gives_no_rows_and_writes_nothing(tmp_path):
    runs = _runs({"x": 0.1})
    plain = runs[~runs["scenario"].str.contains(r"\+")]
    assert axis_table(plain, np.random.default_rng(0)).empty
    assert write_axis_tables(plain, tmp_path, seed=0) == {}
    assert not any(tmp_path.iterdir())


def test_markdown_names_the_effect_and_the_verdict(tmp_path):
    runs = _runs({"helped": -0.8})
    text = axis_to_markdown(axis_table(runs, np.random.default_rng(0), metrics=["ate_m"]))
    assert "textured − plain (forward)" in text
    assert "**textured better**" in text
    paths = write_axis_tables(runs, tmp_path, seed=0)
    assert paths["axes_markdown"].read_text().startswith(text.splitlines()[0][:10])
    assert len(pd.read_csv(paths["axes_csv"])) >= 1


def test_the_report_section_shows_the_ate_rows_and_is_left_out_without_both_values(tmp_path):
    from analysis.report.document import REPORT_SECTIONS, SectionInput

    section = next(s for s in REPORT_SECTIONS if s.__name__ == "_axis_section")
    runs = _runs({"helped": -0.8, "unmoved": 0.0})
    blocks = section(SectionInput(tmp_path, runs, ("helped", "unmoved"), tmp_path))
    assert blocks[0] == ("h2", "What the appearance and the camera change")
    cells, best, group = dict(blocks)["cells"]
    assert group == "Family"
    assert set(cells["Metric"]) == {"ATE"}
    assert list(cells["Estimator"]) == ["helped", "unmoved"]
    assert list(best["Verdict"]) == [True, False]
    plain = runs[~runs["scenario"].str.contains(r"\+")]
    assert section(SectionInput(tmp_path, plain, ("helped",), tmp_path)) == []


def test_a_results_folder_with_both_appearances_renders_its_report_section(tmp_path):
    from analysis.report.document import REPORT_SECTIONS, SectionInput
    from analysis.report.markdown import render_html, render_markdown

    section = next(s for s in REPORT_SECTIONS if s.__name__ == "_axis_section")
    blocks = section(SectionInput(tmp_path, _runs({"helped": -0.8}), ("helped",), tmp_path))
    text = render_markdown(blocks, tmp_path)
    assert "textured − plain (forward)" in text and "**textured better**" in text
    html = render_html([("h1", "Results"), *blocks], tmp_path)
    assert "<table" in html and "textured better" in html


def test_the_report_section_leaves_out_estimators_the_axis_cannot_move(tmp_path):
    from analysis.report.document import REPORT_SECTIONS, SectionInput

    section = next(s for s in REPORT_SECTIONS if s.__name__ == "_axis_section")
    blocks = section(SectionInput(tmp_path, _runs({"helped": -0.8, "blind": 0.0}, noise=0.0),
                                  ("helped", "blind"), tmp_path))
    cells, _, _ = dict(blocks)["cells"]
    assert list(cells["Estimator"]) == ["helped"]
    assert "Left out: blind" in dict(blocks)["p"]
