"""Comparison tables from a results folder: Markdown, LaTeX (booktabs) and CSV.

One row per estimator label (one configuration), grouped by scenario; one column per metric
:mod:`analysis.evaluate.registry` shows in the ``table``, headed by its label. Every numeric cell
is the mean ± sample standard deviation over the seeds of that (estimator, scenario) pair; the
number of seeds is its own column. The best value of each column within a scenario is marked
(bold). The kidnap column counts recovered events over all seeds, ``k/n``. Rendered by
:mod:`analysis.report.render`.

The input is the ``runs.csv`` table of a results folder (:func:`analysis.run.results.load_runs`), one
row per run with the columns ``estimator, scenario, seed, ate_m, heading_rmse_deg, final_error_m,
rpe_m, kidnaps, kidnaps_recovered, steps_to_recover, ms_per_step, sensors, ...``.

Grouped by sensing (:mod:`analysis.evaluate.groups`, :func:`group_summary`): the rows of each sensing
group, dead reckoning repeated as its floor row (shown as ``<label> (floor)``), best values
marked within a (group, scenario); Markdown shows one table per group under a bold group line,
LaTeX and HTML one block per (group, scenario), CSV adds the ``group`` and ``floor`` columns.
Estimators keep the order given (default: first appearance in the runs table).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.evaluate import groups as sensing
from analysis.evaluate import registry
from analysis.report.family_tables import family_runs, write_family_tables
from analysis.report.render import (
    decimals,
    grouped_markdown,
    html_table,
    latex_table,
    markdown_escape,
    markdown_table,
    merge_group,
    row_label,
)
from analysis.run.io import atomic_write_text

__all__ = [
    "summarise",
    "group_summary",
    "table_metrics",
    "display_table",
    "to_markdown",
    "to_latex",
    "to_csv",
    "to_html",
    "write_tables",
]


def summarise(runs: pd.DataFrame, estimators: Sequence[str] | None = None) -> pd.DataFrame:
    """Aggregate runs over seeds: one row per (scenario, estimator).

    Parameters
    ----------
    runs : pandas.DataFrame
        The runs table (one row per run).
    estimators : sequence of str, optional
        The estimators' order (default: first appearance in ``runs``; others follow).

    Returns
    -------
    pandas.DataFrame
        Columns ``scenario, estimator, n_seeds``, then ``<metric>_mean``, ``<metric>_std``
        (sample standard deviation, ddof=1; NaN for one value) and ``<metric>_n`` (how many runs
        had a value) for each metric the registry averages (:mod:`analysis.evaluate.registry`,
        ``summary="mean"``), then its counts: the ``sum`` ones summed over seeds (a missing value
        as 0), the ``sum_or_nan`` ones summed over the seeds that have them (NaN where none has). Scenarios in order of first appearance, estimators in the order of
        ``estimators``.
    """
    missing = [c for c in ("estimator", "scenario", "seed") if c not in runs.columns]
    if missing:
        raise ValueError(
            f"runs table lacks column {missing[0]!r}; columns: {', '.join(runs.columns)}"
        )
    means, counts = registry.summarised("mean"), registry.counted()
    kind = {m.column: m.summary for m in registry.METRICS}
    order = list(dict.fromkeys([*(estimators or []), *map(str, runs["estimator"])]))
    scenarios = list(dict.fromkeys(map(str, runs["scenario"])))
    rows = []
    keys = [runs["scenario"].astype(str), runs["estimator"].astype(str)]
    keyed = dict(list(runs.groupby(keys, sort=False)))
    pairs = [(sc, e) for sc in scenarios for e in order if (sc, e) in keyed]
    for (scenario, estimator), group in ((key, keyed[key]) for key in pairs):
        row: dict[str, object] = {
            "scenario": scenario,
            "estimator": estimator,
            "n_seeds": int(group["seed"].nunique()),
        }
        for metric in means:
            values = (
                pd.to_numeric(group[metric], errors="coerce").dropna().to_numpy(dtype=float)
                if metric in group
                else np.empty(0)
            )
            row[f"{metric}_mean"] = float(values.mean()) if values.size else math.nan
            with np.errstate(invalid="ignore"):  # an infinite value: its std is NaN, quietly
                row[f"{metric}_std"] = float(values.std(ddof=1)) if values.size > 1 else math.nan
            row[f"{metric}_n"] = int(values.size)
        for count in counts:
            col = pd.to_numeric(group[count], errors="coerce") if count in group else None
            if kind[count] == "sum":
                row[count] = 0 if col is None else int(col.fillna(0).sum())
            else:  # NaN where no run of the pair has the count (not scored by landing)
                row[count] = np.nan if col is None else float(col.sum(min_count=1))
        rows.append(row)
    columns = ["scenario", "estimator", "n_seeds"]
    for metric in means:
        columns += [f"{metric}_mean", f"{metric}_std", f"{metric}_n"]
    columns += list(counts)
    return pd.DataFrame(rows, columns=columns)


def group_summary(runs: pd.DataFrame, estimators: Sequence[str] | None = None) -> pd.DataFrame:
    """:func:`summarise` laid out by sensing group (:func:`analysis.evaluate.groups.expand_groups`).

    Adds ``group`` and ``floor`` (True on the dead-reckoning rows repeated in another group).
    """
    summary = summarise(runs, estimators)
    return sensing.expand_groups(summary, sensing.estimator_groups(runs, estimators), ["scenario"])


def _blocks(summary: pd.DataFrame) -> list[list]:
    """Index lists of the rows compared for 'best': one per (group, scenario), or per scenario."""
    keys = ["group", "scenario"] if "group" in summary.columns else "scenario"
    return [list(i) for i in summary.groupby(keys, sort=False).groups.values()]


def _score(summary: pd.DataFrame, metric: registry.Metric) -> np.ndarray:
    """The number compared for 'best': the mean, or the rate ``k/n`` of a count shown so."""
    if metric.ratio_of:
        k = summary[metric.ratio_of[0]].to_numpy(dtype=float)
        n = summary[metric.ratio_of[1]].to_numpy(dtype=float)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(n > 0, k / np.where(n > 0, n, 1), np.nan)
    return summary[f"{metric.column}_mean"].to_numpy(dtype=float)


def table_metrics(summary: pd.DataFrame, group: str | None = None) -> tuple:
    """The metrics shown as columns of the per-scenario table of ``summary``: the registry's
    ``table`` metrics, those kept to some sensing groups (:attr:`~analysis.evaluate.registry.Metric.groups`)
    only where ``summary`` holds rows of one of them (its ``group`` column, or ``group``)."""
    present = set(map(str, summary["group"])) if "group" in summary.columns else set()
    if group is not None:
        present.add(str(group))
    return tuple(m for m in registry.shown("table") if not m.groups or m.groups & present)


def display_table(summary: pd.DataFrame, group: str | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Formatted cells and the 'best' marks.

    ``group`` names the sensing group of the rows of a ``summary`` without a ``group`` column
    (one group's rows, as the report lays them out), so its own columns are shown
    (:func:`table_metrics`).

    Returns
    -------
    cells : pandas.DataFrame of str
        Columns ``Scenario, Estimator, Seeds`` and one per metric shown in the ``table``
        (:func:`analysis.evaluate.registry.shown`), headed by its label; ``Group``
        first where ``summary`` has a ``group`` column (:func:`group_summary`).
    best : pandas.DataFrame of bool
        Same shape and labels: True where the cell holds its scenario's (its group and
        scenario's, when grouped) best value of the column
        (equal means are all marked; a column with one row per scenario, or all rows equal, is
        not). Each cell shows three significant figures of its mean, the std to the same decimals.
    """
    grouped = "group" in summary.columns
    shown = table_metrics(summary, group)
    headers = ["Group"] * grouped + ["Scenario", "Estimator", "Seeds"] + [m.label for m in shown]
    cells = pd.DataFrame("", index=summary.index, columns=headers)
    best = pd.DataFrame(False, index=summary.index, columns=headers)
    if grouped:
        cells["Group"] = summary["group"].astype(str)
    cells["Scenario"] = summary["scenario"].astype(str)
    floor = summary["floor"] if "floor" in summary.columns else [False] * len(summary)
    cells["Estimator"] = [row_label(e, f) for e, f in zip(summary["estimator"], floor)]
    cells["Seeds"] = summary["n_seeds"].astype(int).astype(str)
    for metric in shown:
        if metric.ratio_of:
            cells[metric.label] = [
                f"{k}/{n}" if n > 0 else "–"
                for k, n in zip(summary[metric.ratio_of[0]], summary[metric.ratio_of[1]])
            ]
        else:
            means = summary[f"{metric.column}_mean"].to_numpy(dtype=float)
            texts = []
            for mean, std, n, seeds in zip(
                means,
                summary[f"{metric.column}_std"],
                summary[f"{metric.column}_n"],
                summary["n_seeds"],
            ):
                if math.isinf(mean):  # a run whose error diverged: not a missing value
                    texts.append("inf" if mean > 0 else "-inf")
                    continue
                if not math.isfinite(mean):
                    texts.append("–")
                    continue
                digits = decimals(mean)  # per cell: errors span decades within a column
                text = f"{mean:.{digits}f}"
                if math.isfinite(std):
                    text += f" ± {std:.{digits}f}"
                if n != seeds:  # e.g. steps to recover, averaged over the runs that recovered
                    text += f" (n={n})"
                texts.append(text)
            cells[metric.label] = texts
        if metric.better is None:
            continue  # a count with no better direction: nothing to mark
        score = _score(summary, metric)
        for idx in _blocks(summary):
            values = score[summary.index.get_indexer(idx)]
            if len(idx) < 2 or not np.isfinite(values).any():
                continue
            if np.isclose(np.nanmin(values), np.nanmax(values), rtol=1e-9, atol=0.0):
                continue  # all equal: nothing stands out
            target = np.nanmin(values) if metric.better == "lower" else np.nanmax(values)
            best.loc[idx, metric.label] = np.isclose(values, target, rtol=1e-9, atol=0.0)
    return cells, best


def to_markdown(summary: pd.DataFrame) -> str:
    """A GitHub-flavoured Markdown table; best values in bold, the scenario on its first row.

    Grouped (a ``group`` column): one table per sensing group under a bold line naming it (no
    line where every row's group is unknown), each with the columns of its group
    (:func:`table_metrics`).
    """
    if "group" not in summary.columns or set(summary["group"]) <= {sensing.UNKNOWN}:
        return grouped_markdown(*display_table(summary), "Scenario")
    parts = []
    for name in dict.fromkeys(map(str, summary["group"])):  # each group with its own columns
        cells, best = display_table(summary[summary["group"] == name].reset_index(drop=True))
        table = markdown_table(cells.drop(columns="Group"), best.drop(columns="Group"), "Scenario")
        parts.append(f"**{markdown_escape(name)}**\n\n{table}")
    return "\n".join(parts)


def to_latex(summary: pd.DataFrame, caption: str | None = None, label: str | None = None) -> str:
    """A booktabs ``table`` environment; one block per scenario, best values in bold.

    Needs ``\\usepackage{booktabs}`` in the preamble.
    """
    cells, best = merge_group(*display_table(summary), "Scenario")
    return latex_table(cells, best, group="Scenario", caption=caption, label=label)


def to_csv(summary: pd.DataFrame) -> str:
    """The numeric summary (means, standard deviations, counts, ``best_<metric>`` flags) as CSV."""
    _, best = display_table(summary)
    frame = summary.copy()
    if "group" in frame.columns:  # the group first: a reader filters on it
        frame = frame[["group", "floor"] + [c for c in frame.columns if c not in ("group", "floor")]]
    for metric in table_metrics(summary):
        frame[f"best_{metric.column}"] = best[metric.label].to_numpy(dtype=bool)
    return frame.to_csv(index=False, float_format="%.10g")


def to_html(summary: pd.DataFrame) -> str:
    """An HTML ``<table>``; best values in ``<strong>``, one header row per scenario (per group
    and scenario when grouped)."""
    return html_table(*merge_group(*display_table(summary), "Scenario"), group="Scenario")


def write_tables(
    runs: pd.DataFrame,
    out_dir: str | os.PathLike,
    stem: str = "table",
    caption: str | None = None,
    estimators: Sequence[str] | None = None,
) -> dict[str, Path]:
    """Write ``<stem>.md``, ``<stem>.tex`` and ``<stem>.csv`` atomically; return their paths.

    Where ``runs`` holds runs on drawn worlds of scenario families, the family tables are written
    beside them (:func:`analysis.report.family_tables.write_family_tables`, stem ``<stem>-families``)
    and their paths added under the ``family_*`` and ``paired_*`` keys. Rows are grouped by
    sensing (:func:`group_summary`), estimators in the order of ``estimators``. The per-scenario
    files hold the runs that are not on drawn worlds (all runs when none is).
    """
    out = Path(out_dir)
    on_worlds = set(family_runs(runs)["scenario"])
    fixed = runs[~runs["scenario"].isin(on_worlds)]
    summary = group_summary(fixed if len(fixed) else runs, estimators)
    return {
        "markdown": atomic_write_text(out / f"{stem}.md", to_markdown(summary)),
        "latex": atomic_write_text(out / f"{stem}.tex", to_latex(summary, caption=caption)),
        "csv": atomic_write_text(out / f"{stem}.csv", to_csv(summary)),
        **write_family_tables(runs, out, stem=f"{stem}-families", estimators=estimators),
    }
