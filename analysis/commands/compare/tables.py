"""The tables ``ratslam2 compare`` prints: per sensing group, per scenario or per family.

:func:`format_tables` prints the fixed scenarios' runs (mean ± std over seeds), and
:func:`format_family_tables` the family runs (:mod:`analysis.report.family_tables`: means over
worlds with bootstrap intervals, and the paired comparisons within each sensing group); dead
reckoning is each group's floor row.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["TERMINAL_LEFT_OUT", "table_width", "format_tables", "format_family_tables"]


#: Columns of the family table left out of the printed one (all are in OUT/families.md).
TERMINAL_LEFT_OUT = ("Runs", "Visited recovered", "Visited: steps after familiar (median)",
                     "Unvisited recovered", "Wrong relocalisations (unvisited)",
                     "False relocalisations")


def table_width() -> int:
    """Characters a printed table may take before its columns wrap: the terminal's width
    (``$COLUMNS``; 120 when it is not known), at least 80."""
    import shutil

    return max(80, shutil.get_terminal_size((120, 24)).columns)


def _group_heading(group: str, floor) -> str:
    """The line above a sensing group's tables (none for runs whose sensors are unknown)."""
    from analysis.evaluate.groups import UNKNOWN

    if group == UNKNOWN:
        return "== sensors unknown (runs recorded without them): not grouped =="
    text = f"== sensing group: {group}"
    if len(floor):
        text += f"; floor row: {', '.join(dict.fromkeys(floor))} (dead reckoning)"
    return text + " =="


def format_family_tables(table: pd.DataFrame, estimators: list[str] | None = None, seed: int = 0) -> str:
    """Plain-text tables of the family runs in ``table``, per sensing group then (family, split).

    Each block is the group's summary (dead reckoning as the floor row), then the group's paired
    comparisons on ATE and, where the family has kidnaps, on the recovery rate; ``seed`` seeds
    the bootstrap (as in the written tables).
    """
    import numpy as np

    from analysis.report.family_tables import (
        RECOVERY_METRIC,
        family_display_table,
        paired_display_table,
        paired_table,
        power_notes,
        summarise_families,
    )

    rng = np.random.default_rng(seed)
    summary = summarise_families(table, rng, estimators)
    if summary.empty:
        return ""
    every_pair = paired_table(table, rng, estimators, metrics=("ate_m",))
    paired = every_pair[every_pair["decidable"].astype(bool)].reset_index(drop=True)
    cells, _ = family_display_table(summary)
    pairs, _ = paired_display_table(paired)
    blocks = []
    for group in dict.fromkeys(cells["Group"]):
        in_group = cells["Group"] == group
        floor = summary.loc[in_group & summary["floor"].to_numpy(dtype=bool), "estimator"]
        texts = []
        for family in dict.fromkeys(cells.loc[in_group, "Family"]):
            block = cells[in_group & (cells["Family"] == family)].drop(columns=["Group", "Family"])
            block = block.drop(columns=[c for c in TERMINAL_LEFT_OUT if c in block.columns])
            text = f"{family}\n{block.to_string(index=False, line_width=table_width())}"
            mine = (pairs["Group"] == group) & (pairs["Family"] == family)
            comparisons = pairs[mine].drop(columns=["Group", "Family"])
            if not comparisons.empty:
                recovery = (paired.loc[mine, "metric"] == RECOVERY_METRIC).any()
                text += (f"\n\n{family}: paired comparisons on ATE"
                         f"{' and recovery rate' if recovery else ''} within {group} "
                         "(A − B per world; Holm over the pairs)\n")
                text += comparisons.to_string(index=False, line_width=table_width())
            texts.append(text)
        blocks.append(_group_heading(group, floor) + "\n" + "\n\n".join(texts))
    blocks += power_notes(every_pair)  # one line for the comparisons too few worlds cannot decide
    return "\n\n".join(blocks)


def format_tables(table: pd.DataFrame, scenarios: list[str] | None = None, estimators: list[str] | None = None) -> str:
    """Plain-text tables of a runs table (``runs.csv`` rows): per sensing group, per scenario.

    Each sensing group (:mod:`analysis.evaluate.groups`) has a heading line and one table per scenario,
    dead reckoning repeated as its floor row. Rows and blocks follow the order of
    ``estimators`` and ``scenarios`` (first appearance in ``table`` where not given).
    """
    from analysis.report.tables import display_table, group_summary

    summary = group_summary(table, estimators)
    scenarios = list(dict.fromkeys(scenarios or table["scenario"]))
    blocks = []
    for group in dict.fromkeys(summary["group"].astype(str)):
        rows = summary[summary["group"].astype(str) == group]
        cells, _ = display_table(rows.drop(columns="group"), group)  # the group's own columns
        floor = rows.loc[rows["floor"].to_numpy(dtype=bool), "estimator"]
        texts = []
        for scenario in scenarios:
            block = cells[cells["Scenario"] == scenario].drop(columns=["Scenario"])
            if not block.empty:
                texts.append(f"{scenario}\n{block.to_string(index=False)}")
        if texts:
            blocks.append(_group_heading(group, floor) + "\n" + "\n\n".join(texts))
    return "\n\n".join(blocks)
