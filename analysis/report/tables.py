"""Comparison tables from a results folder: Markdown, LaTeX (booktabs) and CSV.

One row per estimator label (one configuration), grouped by scenario. Every numeric cell is the
mean ± sample standard deviation over the seeds of that (estimator, scenario) pair; the number of
seeds is its own column. The best value of each column within a scenario is marked (bold). The
kidnap column counts recovered events over all seeds, ``k/n``.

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

import html
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.evaluate import groups as sensing
from analysis.run.io import atomic_write_text

__all__ = [
    "Column",
    "COLUMNS",
    "MEAN_METRICS",
    "LANDING_COUNTS",
    "summarise",
    "group_summary",
    "display_table",
    "to_markdown",
    "to_latex",
    "markdown_table",
    "grouped_markdown",
    "latex_table",
    "to_csv",
    "to_html",
    "html_table",
    "write_tables",
]


@dataclass(frozen=True)
class Column:
    """A displayed metric column.

    ``key`` is the runs.csv column (or ``"kidnaps"`` for the k-of-n column), ``better`` is
    ``"lower"`` or ``"higher"``.
    """

    key: str
    header: str
    better: str = "lower"

    def __post_init__(self) -> None:
        if self.better not in ("lower", "higher"):
            raise ValueError(f"Column.better must be 'lower' or 'higher', got {self.better!r}")


#: Metrics averaged over seeds (runs.csv columns), in display order.
MEAN_METRICS: tuple[str, ...] = (
    "ate_m",
    "heading_rmse_deg",
    "final_error_m",
    "rpe_m",
    "steps_to_recover",
    "ms_per_step",
)

#: The displayed columns, in order; units in the headers.
COLUMNS: tuple[Column, ...] = (
    Column("ate_m", "ATE (m)"),
    Column("heading_rmse_deg", "Heading RMSE (°)"),
    Column("final_error_m", "Final error (m)"),
    Column("kidnaps", "Kidnaps recovered (k/n)", better="higher"),
    Column("steps_to_recover", "Steps to recover"),
    Column("ms_per_step", "Time (ms/step)"),
)


#: Kidnap counts by landing kind (:mod:`analysis.evaluate.kidnaps`), summed over seeds by :func:`summarise`.
LANDING_COUNTS: tuple[str, ...] = (
    "kidnaps_visited",
    "kidnaps_visited_recovered",
    "kidnaps_unvisited",
    "kidnaps_unvisited_recovered",
)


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
        had a value) for each of :data:`MEAN_METRICS`, then ``kidnaps`` and ``kidnaps_recovered``
        (sums over seeds) and the :data:`LANDING_COUNTS` (sums over the seeds that have them;
        NaN where none has). Scenarios in order of first appearance, estimators in the order of
        ``estimators``.
    """
    missing = [c for c in ("estimator", "scenario", "seed") if c not in runs.columns]
    if missing:
        raise ValueError(
            f"runs table lacks column {missing[0]!r}; columns: {', '.join(runs.columns)}"
        )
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
        for metric in MEAN_METRICS:
            values = (
                pd.to_numeric(group[metric], errors="coerce").dropna().to_numpy(dtype=float)
                if metric in group
                else np.empty(0)
            )
            row[f"{metric}_mean"] = float(values.mean()) if values.size else math.nan
            with np.errstate(invalid="ignore"):  # an infinite value: its std is NaN, quietly
                row[f"{metric}_std"] = float(values.std(ddof=1)) if values.size > 1 else math.nan
            row[f"{metric}_n"] = int(values.size)
        for count in ("kidnaps", "kidnaps_recovered"):
            col = pd.to_numeric(group[count], errors="coerce") if count in group else pd.Series([0])
            row[count] = int(col.fillna(0).sum())
        for count in LANDING_COUNTS:  # NaN where no run of the pair was scored by landing
            col = pd.to_numeric(group[count], errors="coerce") if count in group else pd.Series([np.nan])
            row[count] = float(col.sum(min_count=1))
        rows.append(row)
    columns = ["scenario", "estimator", "n_seeds"]
    for metric in MEAN_METRICS:
        columns += [f"{metric}_mean", f"{metric}_std", f"{metric}_n"]
    columns += ["kidnaps", "kidnaps_recovered", *LANDING_COUNTS]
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


def _label(estimator: object, floor: object) -> str:
    return f"{estimator} (floor)" if bool(floor) else str(estimator)


def _decimals(value: float) -> int:
    """Decimals that show three significant figures of ``value`` (0 to 4)."""
    if not math.isfinite(value) or value == 0:
        return 2
    return int(np.clip(2 - math.floor(math.log10(abs(value))), 0, 4))


def _score(summary: pd.DataFrame, column: Column) -> np.ndarray:
    """The number compared for 'best': the mean, or the recovered fraction for kidnaps."""
    if column.key == "kidnaps":
        n = summary["kidnaps"].to_numpy(dtype=float)
        k = summary["kidnaps_recovered"].to_numpy(dtype=float)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(n > 0, k / np.where(n > 0, n, 1), np.nan)
    return summary[f"{column.key}_mean"].to_numpy(dtype=float)


def display_table(summary: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Formatted cells and the 'best' marks.

    Returns
    -------
    cells : pandas.DataFrame of str
        Columns ``Scenario, Estimator, Seeds`` and one per :data:`COLUMNS` header; ``Group``
        first where ``summary`` has a ``group`` column (:func:`group_summary`).
    best : pandas.DataFrame of bool
        Same shape and labels: True where the cell holds its scenario's (its group and
        scenario's, when grouped) best value of the column
        (equal means are all marked; a column with one row per scenario, or all rows equal, is
        not). Each cell shows three significant figures of its mean, the std to the same decimals.
    """
    grouped = "group" in summary.columns
    headers = ["Group"] * grouped + ["Scenario", "Estimator", "Seeds"] + [c.header for c in COLUMNS]
    cells = pd.DataFrame("", index=summary.index, columns=headers)
    best = pd.DataFrame(False, index=summary.index, columns=headers)
    if grouped:
        cells["Group"] = summary["group"].astype(str)
    cells["Scenario"] = summary["scenario"].astype(str)
    floor = summary["floor"] if "floor" in summary.columns else [False] * len(summary)
    cells["Estimator"] = [_label(e, f) for e, f in zip(summary["estimator"], floor)]
    cells["Seeds"] = summary["n_seeds"].astype(int).astype(str)
    for column in COLUMNS:
        if column.key == "kidnaps":
            cells[column.header] = [
                f"{k}/{n}" if n > 0 else "–"
                for k, n in zip(summary["kidnaps_recovered"], summary["kidnaps"])
            ]
        else:
            means = summary[f"{column.key}_mean"].to_numpy(dtype=float)
            texts = []
            for mean, std, n, seeds in zip(
                means,
                summary[f"{column.key}_std"],
                summary[f"{column.key}_n"],
                summary["n_seeds"],
            ):
                if math.isinf(mean):  # a run whose error diverged: not a missing value
                    texts.append("inf" if mean > 0 else "-inf")
                    continue
                if not math.isfinite(mean):
                    texts.append("–")
                    continue
                decimals = _decimals(mean)  # per cell: errors span decades within a column
                text = f"{mean:.{decimals}f}"
                if math.isfinite(std):
                    text += f" ± {std:.{decimals}f}"
                if n != seeds:  # e.g. steps to recover, averaged over the runs that recovered
                    text += f" (n={n})"
                texts.append(text)
            cells[column.header] = texts
        score = _score(summary, column)
        for idx in _blocks(summary):
            values = score[summary.index.get_indexer(idx)]
            if len(idx) < 2 or not np.isfinite(values).any():
                continue
            if np.isclose(np.nanmin(values), np.nanmax(values), rtol=1e-9, atol=0.0):
                continue  # all equal: nothing stands out
            target = np.nanmin(values) if column.better == "lower" else np.nanmax(values)
            best.loc[idx, column.header] = np.isclose(values, target, rtol=1e-9, atol=0.0)
    return cells, best


def _markdown_escape(text: str) -> str:
    """A table cell safe in Markdown: HTML's special characters as entities, pipes escaped."""
    return html.escape(str(text), quote=False).replace("|", "\\|")


def to_markdown(summary: pd.DataFrame) -> str:
    """A GitHub-flavoured Markdown table; best values in bold, the scenario on its first row.

    Grouped (a ``group`` column): one table per sensing group under a bold line naming it (no
    line where every row's group is unknown).
    """
    cells, best = display_table(summary)
    return grouped_markdown(cells, best, "Scenario")


def grouped_markdown(cells: pd.DataFrame, best: pd.DataFrame, group: str) -> str:
    """:func:`markdown_table` per value of a ``Group`` column (one table without it)."""
    if "Group" not in cells.columns:
        return markdown_table(cells, best, group=group)
    names = list(dict.fromkeys(cells["Group"]))
    if names == [sensing.UNKNOWN]:
        return markdown_table(cells.drop(columns="Group"), best.drop(columns="Group"), group=group)
    parts = []
    for name in names:
        rows = cells["Group"] == name
        table = markdown_table(cells[rows].drop(columns="Group"), best[rows].drop(columns="Group"),
                               group=group)
        parts.append(f"**{_markdown_escape(name)}**\n\n{table}")
    return "\n".join(parts)


def _merge_group(cells: pd.DataFrame, best: pd.DataFrame, group: str):
    """``cells`` and ``best`` with ``Group`` folded into the ``group`` column (``G: value``).

    Where every row's group is unknown the ``Group`` column is dropped, not folded in.
    """
    if "Group" not in cells.columns:
        return cells, best
    if set(cells["Group"]) <= {sensing.UNKNOWN}:
        return cells.drop(columns="Group"), best.drop(columns="Group")
    cells = cells.copy()
    cells[group] = [f"{g}: {v}" for g, v in zip(cells["Group"], cells[group])]
    return cells.drop(columns="Group"), best.drop(columns="Group")


def markdown_table(cells: pd.DataFrame, best: pd.DataFrame, group: str) -> str:
    """Render formatted ``cells`` as Markdown: ``best`` cells bold, ``group`` on its first row.

    The first two columns and the text columns ``Comparison``, ``Metric`` and ``Verdict`` are
    left-aligned, the rest (numbers) right-aligned.
    """
    headers = list(cells.columns)
    words = {"Comparison", "Metric", "Verdict"}
    align = ["---" if k < 2 or h in words else "---:" for k, h in enumerate(headers)]
    lines = [
        "| " + " | ".join(headers) + " |",
        "| " + " | ".join(align) + " |",
    ]
    previous = None
    for i in cells.index:
        out = []
        for h in headers:
            text = _markdown_escape(cells.at[i, h])
            if h == group:
                text = text if text != previous else ""
                previous = cells.at[i, h]
            elif best.at[i, h]:
                text = f"**{text}**"
            out.append(text)
        lines.append("| " + " | ".join(out) + " |")
    return "\n".join(lines) + "\n"


_LATEX_SPECIAL = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
}


def _latex_escape(text: str) -> str:
    text = "".join(_LATEX_SPECIAL.get(ch, ch) for ch in text)
    return text.replace("±", r"$\pm$").replace("°", r"$^\circ$").replace("–", "--")


def to_latex(summary: pd.DataFrame, caption: str | None = None, label: str | None = None) -> str:
    """A booktabs ``table`` environment; one block per scenario, best values in bold.

    Needs ``\\usepackage{booktabs}`` in the preamble.
    """
    cells, best = _merge_group(*display_table(summary), "Scenario")
    return latex_table(cells, best, group="Scenario", caption=caption, label=label)


def latex_table(
    cells: pd.DataFrame,
    best: pd.DataFrame,
    group: str,
    caption: str | None = None,
    label: str | None = None,
) -> str:
    """Render formatted ``cells`` as a booktabs table, one block per value of ``group``."""
    headers = [h for h in cells.columns if h != group]
    ncol = len(headers)
    lines = [
        r"\begin{table}[t]",
        r"\centering",
        r"\begin{tabular}{l" + "r" * (ncol - 1) + "}",
        r"\toprule",
        " & ".join(_latex_escape(h) for h in headers) + r" \\",
    ]
    for name, idx in cells.groupby(group, sort=False).groups.items():
        lines.append(r"\midrule")
        lines.append(rf"\multicolumn{{{ncol}}}{{l}}{{\emph{{{_latex_escape(str(name))}}}}} \\")
        for i in idx:
            out = []
            for h in headers:
                text = _latex_escape(cells.at[i, h])
                out.append(rf"\textbf{{{text}}}" if best.at[i, h] else text)
            lines.append(" & ".join(out) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}"]
    if caption:
        lines.append(rf"\caption{{{_latex_escape(caption)}}}")
    if label:
        lines.append(rf"\label{{{label}}}")
    lines.append(r"\end{table}")
    return "\n".join(lines) + "\n"


def to_csv(summary: pd.DataFrame) -> str:
    """The numeric summary (means, standard deviations, counts, ``best_<metric>`` flags) as CSV."""
    _, best = display_table(summary)
    frame = summary.copy()
    if "group" in frame.columns:  # the group first: a reader filters on it
        frame = frame[["group", "floor"] + [c for c in frame.columns if c not in ("group", "floor")]]
    for column in COLUMNS:
        frame[f"best_{column.key}"] = best[column.header].to_numpy(dtype=bool)
    return frame.to_csv(index=False, float_format="%.10g")


def to_html(summary: pd.DataFrame) -> str:
    """An HTML ``<table>``; best values in ``<strong>``, one header row per scenario (per group
    and scenario when grouped)."""
    return html_table(*_merge_group(*display_table(summary), "Scenario"), group="Scenario")


def html_table(cells: pd.DataFrame, best: pd.DataFrame, group: str) -> str:
    """Render formatted ``cells`` as an HTML ``<table>``: a header row per value of ``group``."""
    escape = html.escape
    headers = [h for h in cells.columns if h != group]
    parts = ['<table class="results">', "<thead><tr>"]
    parts += [f"<th>{escape(h)}</th>" for h in headers]
    parts.append("</tr></thead><tbody>")
    for name, idx in cells.groupby(group, sort=False).groups.items():
        parts.append(
            f'<tr class="group"><th colspan="{len(headers)}">{escape(str(name))}</th></tr>'
        )
        for i in idx:
            parts.append("<tr>")
            for h in headers:
                text = escape(str(cells.at[i, h]))
                tag = "td" if h not in ("Estimator", "Comparison", "Verdict") else 'td class="name"'
                parts.append(
                    f"<{tag}>{'<strong>' + text + '</strong>' if best.at[i, h] else text}</td>"
                )
            parts.append("</tr>")
    parts.append("</tbody></table>")
    return "".join(parts)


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
    from analysis.report.family_tables import family_runs, write_family_tables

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
