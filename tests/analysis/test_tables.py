"""Comparison tables: aggregation over seeds, best marks, the three formats."""

from __future__ import annotations

import io
import math

import numpy as np
import pandas as pd
import pytest

from analysis.report import tables


def _runs() -> pd.DataFrame:
    rng = np.random.default_rng(3)
    rows = []
    for scenario in ("open", "kidnap"):
        for est, base in (("ekf:map", 0.2), ("odometry", 1.0), ("pf", 0.5)):
            for seed in range(3):
                kidnapped = scenario == "kidnap"
                recovered = kidnapped and est != "odometry" and seed != 2
                rows.append(
                    {
                        "estimator": est,
                        "scenario": scenario,
                        "seed": seed,
                        "ate_m": base + rng.uniform(0, 0.1),
                        "heading_rmse_deg": 10 * base + rng.uniform(),
                        "final_error_m": base * 2 + rng.uniform(),
                        "rpe_m": 0.01,
                        "kidnaps": int(kidnapped),
                        "kidnaps_recovered": int(recovered),
                        "steps_to_recover": 5.0 + seed if recovered else np.nan,
                        "ms_per_step": {"ekf:map": 0.05, "odometry": 0.01, "pf": 1.5}[est],
                    }
                )
    return pd.DataFrame(rows)


def test_summary_mean_std_and_counts_match_numpy():
    runs = _runs()
    summary = tables.summarise(runs)
    assert len(summary) == 6
    row = summary[(summary.scenario == "kidnap") & (summary.estimator == "pf")].iloc[0]
    sel = runs[(runs.scenario == "kidnap") & (runs.estimator == "pf")]
    assert row.n_seeds == 3
    assert row.ate_m_mean == pytest.approx(sel.ate_m.mean())
    assert row.ate_m_std == pytest.approx(np.std(sel.ate_m.to_numpy(), ddof=1))
    assert (row.kidnaps, row.kidnaps_recovered) == (3, 2)
    # steps to recover averages only the runs that recovered
    assert row.steps_to_recover_n == 2
    assert row.steps_to_recover_mean == pytest.approx(5.5)


def test_single_seed_has_no_std():
    runs = _runs()
    summary = tables.summarise(runs[runs.seed == 0])
    assert summary.ate_m_std.isna().all()
    cells, _ = tables.display_table(summary)
    assert not cells["ATE (m)"].str.contains("±").any()


def test_best_marks_lowest_error_and_highest_recovery_per_scenario():
    summary = tables.summarise(_runs())
    cells, best = tables.display_table(summary)
    for scenario in ("open", "kidnap"):
        in_scn = summary.scenario == scenario
        ate = summary.loc[in_scn, "ate_m_mean"]
        assert list(best.loc[in_scn, "ATE (m)"]) == list(ate == ate.min())
        ms = summary.loc[in_scn, "ms_per_step_mean"]
        assert list(best.loc[in_scn, "Time (ms/step)"]) == list(ms == ms.min())
    kid = summary.scenario == "kidnap"
    # ekf and pf both recover 2/3: a tie, both marked; odometry 0/3 not
    marked = set(summary.loc[kid & best["Kidnaps recovered (k/n)"], "estimator"])
    assert marked == {"ekf:map", "pf"}
    assert set(cells.loc[kid, "Kidnaps recovered (k/n)"]) == {"2/3", "0/3"}
    # no kidnaps in 'open': nothing to mark
    assert not best.loc[summary.scenario == "open", "Kidnaps recovered (k/n)"].any()


def test_markdown_has_units_bold_best_and_scenario_groups():
    md = tables.to_markdown(tables.summarise(_runs()))
    lines = md.strip().splitlines()
    assert "ATE (m)" in lines[0] and "Heading RMSE (°)" in lines[0] and "Seeds" in lines[0]
    assert len(lines) == 2 + 6
    assert all(line.count("|") == lines[0].count("|") for line in lines)
    ekf_open = next(line for line in lines if "ekf:map" in line and "open" in line)
    assert ekf_open.split("|")[4].strip().startswith("**")  # ekf has the lowest ATE
    # the scenario name appears on the first row of its group only
    assert sum(" kidnap " in line for line in lines) == 1


def test_latex_is_booktabs_with_escaped_names():
    runs = _runs()
    runs.loc[runs.estimator == "pf", "estimator"] = "pf_50%"
    tex = tables.to_latex(tables.summarise(runs), caption="Results", label="tab:r")
    for token in (r"\toprule", r"\midrule", r"\bottomrule", r"\begin{tabular}", r"\label{tab:r}"):
        assert token in tex
    assert r"pf\_50\%" in tex and "pf_50%" not in tex
    assert r"$\pm$" in tex and r"\textbf{" in tex
    body = [line for line in tex.splitlines() if line.endswith(r"\\") and "multicolumn" not in line]
    assert all(line.count("&") == body[0].count("&") for line in body)


def test_csv_round_trips_the_numbers():
    summary = tables.summarise(_runs())
    back = pd.read_csv(io.StringIO(tables.to_csv(summary)))
    assert np.allclose(back.ate_m_mean, summary.ate_m_mean, rtol=1e-9)
    assert back.best_ate_m.sum() == 2  # one best per scenario
    assert set(back.columns) >= {"n_seeds", "kidnaps", "kidnaps_recovered", "ms_per_step_std"}


def test_write_tables_from_results_folder(results_factory, tmp_path):
    root = results_factory(
        [
            {
                "estimator": "a",
                "scenario": "s",
                "seed": 0,
                "ate_m": 1.0,
                "heading_rmse_deg": 1.0,
                "final_error_m": 1.0,
            },
            {
                "estimator": "a",
                "scenario": "s",
                "seed": 1,
                "ate_m": 3.0,
                "heading_rmse_deg": 1.0,
                "final_error_m": 1.0,
            },
        ]
    )
    runs = pd.read_csv(root / "runs.csv")
    paths = tables.write_tables(runs, tmp_path / "t")
    assert {p.suffix for p in paths.values()} == {".md", ".tex", ".csv"}
    assert "2.00 ± 1.41" in paths["markdown"].read_text()  # mean 2, std sqrt(2)
    assert math.isclose(pd.read_csv(paths["csv"]).ate_m_std[0], math.sqrt(2))


def test_missing_column_is_a_clear_error():
    with pytest.raises(ValueError, match="scenario"):
        tables.summarise(pd.DataFrame({"estimator": ["a"], "seed": [0]}))


# ------------------------------------------------------------------ scenario families

from analysis.report import family_tables  # noqa: E402


def _family_runs(n_worlds: int = 12) -> pd.DataFrame:
    """Runs on drawn worlds: 'good' beats 'bad' by 0.5 m everywhere, 'twin' ties with 'good'."""
    rng = np.random.default_rng(11)
    rows = []
    for family in ("rooms", "kidnap"):
        for world in range(n_worlds):
            hard = rng.gamma(2.0, 0.5)
            for seed in range(2):
                base = hard + rng.normal(0, 0.02)
                for est, shift in (("good", 0.0), ("bad", 0.5), ("twin", 0.0)):
                    kid = family == "kidnap"
                    rows.append({
                        "estimator": est, "scenario": f"{family}:test:{world}", "seed": seed,
                        "family": family, "split": "test", "world": world,
                        "ate_m": base + shift + rng.normal(0, 0.02),
                        "heading_rmse_deg": 5.0 + shift, "final_error_m": base + shift,
                        "kidnaps": int(kid), "kidnaps_recovered": int(kid and (est != "bad" or world < 3)),
                        "false_jumps": 2 if (est == "bad" and world % 4 == 0) else 0,
                        "false_relocalisations": 1.0 if est == "twin" and world == 0 else
                        (0.0 if est == "twin" else np.nan),
                        "divergences": 0,
                    })
    return pd.DataFrame(rows)


def test_family_summary_means_over_worlds_with_intervals_rates_and_counts():
    runs = _family_runs()
    summary = family_tables.summarise_families(runs, np.random.default_rng(0), ["good", "bad", "twin"])
    assert list(summary.estimator[:3]) == ["good", "bad", "twin"]
    assert list(summary.family.unique()) == ["kidnap", "rooms"]
    row = summary[(summary.family == "rooms") & (summary.estimator == "bad")].iloc[0]
    sel = runs[(runs.family == "rooms") & (runs.estimator == "bad")]
    assert (row.n_worlds, row.n_runs) == (12, 24)
    assert row.ate_m_mean == pytest.approx(sel.groupby("world").ate_m.mean().mean())
    assert row.ate_m_low < row.ate_m_mean < row.ate_m_high
    assert row.false_jumps == 2 * 2 * 3 and row.false_jumps_runs == 6 and row.false_jumps_n == 24
    assert math.isnan(row.false_relocalisations) and row.false_relocalisations_n == 0
    kid = summary[(summary.family == "kidnap") & (summary.estimator == "bad")].iloc[0]
    assert (kid.kidnaps, kid.kidnaps_recovered) == (24, 6)
    assert kid.recovery_low < 0.25 < kid.recovery_high
    cells, best = family_tables.family_display_table(summary)
    rooms = cells[cells.Family == "rooms (test)"].set_index("Estimator")
    assert rooms.loc["bad", "False jumps"] == "12 in 6/24"
    assert rooms.loc["bad", "False relocalisations"] == "–"
    assert rooms.loc["twin", "False relocalisations"] == "2 in 2/24"  # world 0, both seeds
    assert rooms.loc["good", "Kidnaps recovered"] == "–"
    assert "[" in rooms.loc["good", "ATE (m)"]
    marked = best[cells.Family == "kidnap (test)"].set_index(cells.Estimator[cells.Family == "kidnap (test)"])
    assert not marked.loc["bad", "ATE (m)"] and marked.loc["bad", "False relocalisations"] == False  # noqa: E712
    assert set(marked.index[marked["Kidnaps recovered"]]) == {"good", "twin"}


def test_paired_table_calls_the_planted_difference_and_not_the_tie():
    paired = family_tables.paired_table(_family_runs(), np.random.default_rng(0), ["good", "bad", "twin"])
    # recovery is compared in the family with kidnaps only
    assert set(paired.metric) == {"ate_m", "final_error_m", "recovery_rate"}
    assert set(paired.metric[paired.family == "rooms"]) == {"ate_m", "final_error_m"}
    rec = paired[(paired.family == "kidnap") & (paired.metric == "recovery_rate")].set_index(["a", "b"])
    assert rec.loc[("good", "bad"), "winner"] == "good"  # 12 of 12 worlds against 3 of 12
    ate = paired[(paired.family == "rooms") & (paired.metric == "ate_m")].set_index(["a", "b"])
    assert ate.loc[("good", "bad"), "winner"] == "good"
    assert ate.loc[("bad", "twin"), "winner"] == "twin"
    assert ate.loc[("good", "twin"), "winner"] == ""
    cells, best = family_tables.paired_display_table(paired)
    verdicts = set(cells.Verdict)
    assert "good beats bad on ATE" in verdicts and "twin beats bad on ATE" in verdicts
    assert "no clear difference" in verdicts
    assert (best.Verdict == (paired.winner != "")).all()


def test_family_tables_render_markdown_latex_and_csv(tmp_path):
    runs = _family_runs(n_worlds=6)
    fixed = _runs()
    paths = tables.write_tables(pd.concat([fixed, runs], ignore_index=True), tmp_path, stem="t")
    assert {"family_markdown", "family_latex", "family_csv", "paired_markdown", "paired_latex",
            "paired_csv"} <= set(paths)
    text = paths["family_markdown"].read_text()
    md = [line for line in text.strip().splitlines() if line.startswith("|")]
    assert "ATE (m)" in md[0] and "False jumps" in md[0]
    assert len(md) == 2 + 2 * 3 and all(line.count("|") == md[0].count("|") for line in md)
    assert "6 worlds cannot give a verdict" in text  # three pairs need 7
    tex = paths["paired_latex"].read_text()
    assert r"\toprule" in tex and r"\emph{rooms (test)}" in tex
    back = pd.read_csv(paths["family_csv"])
    assert {"ate_m_low", "ate_m_high", "recovery_rate", "false_jumps_runs"} <= set(back.columns)
    paired = pd.read_csv(paths["paired_csv"])
    assert {"p_holm", "winner", "ci_low"} <= set(paired.columns)
    # Fixed scenarios alone: today's three files, no family tables.
    assert set(tables.write_tables(fixed, tmp_path / "fixed")) == {"markdown", "latex", "csv"}


def test_world_columns_are_derived_from_the_scenario_when_missing(monkeypatch):
    import sys
    import types
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class WorldRef:
        family: str
        split: str
        world: int

    def parse_world_ref(text):
        parts = text.split(":")
        if len(parts) != 3 or not parts[2].isdigit():
            return None
        return WorldRef(parts[0], parts[1], int(parts[2]))

    fake = types.ModuleType("scenarios.family")
    fake.parse_world_ref = parse_world_ref
    monkeypatch.setitem(sys.modules, "scenarios.family", fake)
    runs = pd.DataFrame({"scenario": ["rooms:test:3", "square-loop"], "estimator": ["a", "a"]})
    out = family_tables.with_world_columns(runs)
    assert list(out.family) == ["rooms", ""] and list(out.split) == ["test", ""]
    assert out.world[0] == 3 and math.isnan(out.world[1])
    assert len(family_tables.family_runs(runs)) == 1


def test_a_family_table_of_two_worlds_carries_the_power_note(tmp_path):
    from analysis.evaluate import stats

    runs = _family_runs(n_worlds=2)  # 'good' beats 'bad' by 0.5 m on both worlds
    paths = family_tables.write_family_tables(runs, tmp_path, estimators=["good", "bad", "twin"])
    paired = family_tables.paired_table(runs, np.random.default_rng(0), ["good", "bad", "twin"])
    assert not paired["decidable"].any() and (paired["winner"] == "").all()
    # three pairs per metric: 3 * 2 / 2**n < 0.05 first holds at n = 7
    assert stats.worlds_for_verdict(3) == 7
    assert stats.smallest_wilcoxon_p(2) == 0.5
    for key in ("family_markdown", "paired_markdown"):
        text = paths[key].read_text()
        assert "rooms (test): 2 worlds cannot give a verdict" in text
        assert "needs at least 7 worlds" in text
    cells, _ = family_tables.paired_display_table(paired)
    assert set(cells.Verdict) == {"too few worlds"}
    from analysis.commands.compare import format_family_tables

    printed = format_family_tables(runs, ["good", "bad", "twin"])
    assert printed.count("cannot give a verdict") == 2  # one line per family: rooms and kidnap


def test_enough_worlds_carry_no_power_note(tmp_path):
    runs = _family_runs(n_worlds=7)
    paired = family_tables.paired_table(runs, np.random.default_rng(0), ["good", "bad", "twin"])
    assert paired["decidable"].all()
    assert family_tables.power_notes(paired) == []
    ate = paired[(paired.family == "rooms") & (paired.metric == "ate_m")].set_index(["a", "b"])
    assert ate.loc[("good", "bad"), "winner"] == "good"
