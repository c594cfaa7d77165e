"""Comparison tables from a results folder: Markdown, LaTeX (booktabs) and CSV.

One row per estimator label (one configuration), grouped by scenario. Every numeric cell is the
mean ± sample standard deviation over the seeds of that (estimator, scenario) pair; the number of
seeds is its own column. The best value of each column within a scenario is marked (bold). The
kidnap column counts recovered events over all seeds, ``k/n``.

The input is the ``runs.csv`` table of a results folder (:func:`analysis.results.load_runs`), one
row per run with the columns ``estimator, scenario, seed, ate_m, heading_rmse_deg, final_error_m,
rpe_m, kidnaps, kidnaps_recovered, steps_to_recover, ms_per_step, ...``.
"""

from __future__ import annotations

import html

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.io import atomic_write_text

__all__ = [
    "Column",
    "COLUMNS",
    "MEAN_METRICS",
    "summarise",
    "display_table",
    "to_markdown",
    "to_latex",
    "markdown_table",
    "latex_table",
    "to_csv",
    "to_html",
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


def summarise(runs: pd.DataFrame) -> pd.DataFrame:
    """Aggregate runs over seeds: one row per (scenario, estimator).

    Parameters
    ----------
    runs : pandas.DataFrame
        The runs table (one row per run).

    Returns
    -------
    pandas.DataFrame
        Columns ``scenario, estimator, n_seeds``, then ``<metric>_mean``, ``<metric>_std``
        (sample standard deviation, ddof=1; NaN for one value) and ``<metric>_n`` (how many runs
        had a value) for each of :data:`MEAN_METRICS`, then ``kidnaps`` and ``kidnaps_recovered``
        (sums over seeds). Sorted by scenario, then estimator.
    """
    missing = [c for c in ("estimator", "scenario", "seed") if c not in runs.columns]
    if missing:
        raise ValueError(
            f"runs table lacks column {missing[0]!r}; columns: {', '.join(runs.columns)}"
        )
    rows = []
    for (scenario, estimator), group in runs.groupby(["scenario", "estimator"], sort=True):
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
            row[f"{metric}_std"] = float(values.std(ddof=1)) if values.size > 1 else math.nan
            row[f"{metric}_n"] = int(values.size)
        for count in ("kidnaps", "kidnaps_recovered"):
            col = pd.to_numeric(group[count], errors="coerce") if count in group else pd.Series([0])
            row[count] = int(col.fillna(0).sum())
        rows.append(row)
    columns = ["scenario", "estimator", "n_seeds"]
    for metric in MEAN_METRICS:
        columns += [f"{metric}_mean", f"{metric}_std", f"{metric}_n"]
    columns += ["kidnaps", "kidnaps_recovered"]
    return pd.DataFrame(rows, columns=columns)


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
        Columns ``Scenario, Estimator, Seeds`` and one per :data:`COLUMNS` header.
    best : pandas.DataFrame of bool
        Same shape and labels: True where the cell holds its scenario's best value of the column
        (equal means are all marked; a column with one row per scenario, or all rows equal, is
        not). Each cell shows three significant figures of its mean, the std to the same decimals.
    """
    headers = ["Scenario", "Estimator", "Seeds"] + [c.header for c in COLUMNS]
    cells = pd.DataFrame("", index=summary.index, columns=headers)
    best = pd.DataFrame(False, index=summary.index, columns=headers)
    cells["Scenario"] = summary["scenario"].astype(str)
    cells["Estimator"] = summary["estimator"].astype(str)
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
        for _, idx in summary.groupby("scenario", sort=False).groups.items():
            idx = list(idx)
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
    """A GitHub-flavoured Markdown table; best values in bold, the scenario on its first row."""
    return markdown_table(*display_table(summary), group="Scenario")


def markdown_table(cells: pd.DataFrame, best: pd.DataFrame, group: str) -> str:
    """Render formatted ``cells`` as Markdown: ``best`` cells bold, ``group`` on its first row.

    The first two columns are left-aligned, the rest right-aligned.
    """
    headers = list(cells.columns)
    lines = [
        "| " + " | ".join(headers) + " |",
        "| " + " | ".join(["---", "---"] + ["---:"] * (len(headers) - 2)) + " |",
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
    return latex_table(*display_table(summary), group="Scenario", caption=caption, label=label)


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
    for column in COLUMNS:
        frame[f"best_{column.key}"] = best[column.header].to_numpy(dtype=bool)
    return frame.to_csv(index=False, float_format="%.10g")


def to_html(summary: pd.DataFrame) -> str:
    """An HTML ``<table>``; best values in ``<strong>``, one header row per scenario."""
    from html import escape

    cells, best = display_table(summary)
    headers = [h for h in cells.columns if h != "Scenario"]
    parts = ['<table class="results">', "<thead><tr>"]
    parts += [f"<th>{escape(h)}</th>" for h in headers]
    parts.append("</tr></thead><tbody>")
    for scenario, idx in cells.groupby("Scenario", sort=False).groups.items():
        parts.append(
            f'<tr class="group"><th colspan="{len(headers)}">{escape(str(scenario))}</th></tr>'
        )
        for i in idx:
            parts.append("<tr>")
            for h in headers:
                text = escape(cells.at[i, h])
                tag = "td" if h != "Estimator" else 'td class="name"'
                parts.append(
                    f"<{tag}>{'<strong>' + text + '</strong>' if best.at[i, h] else text}</td>"
                )
            parts.append("</tr>")
    parts.append("</tbody></table>")
    return "".join(parts)


def write_tables(
    runs: pd.DataFrame, out_dir: str | os.PathLike, stem: str = "table", caption: str | None = None
) -> dict[str, Path]:
    """Write ``<stem>.md``, ``<stem>.tex`` and ``<stem>.csv`` atomically; return their paths.

    Where ``runs`` holds runs on drawn worlds of scenario families, the family tables are written
    beside them (:func:`analysis.family_tables.write_family_tables`, stem ``<stem>-families``)
    and their paths added under the ``family_*`` and ``paired_*`` keys.
    """
    from analysis.family_tables import write_family_tables

    out = Path(out_dir)
    summary = summarise(runs)
    return {
        "markdown": atomic_write_text(out / f"{stem}.md", to_markdown(summary)),
        "latex": atomic_write_text(out / f"{stem}.tex", to_latex(summary, caption=caption)),
        "csv": atomic_write_text(out / f"{stem}.csv", to_csv(summary)),
        **write_family_tables(runs, out, stem=f"{stem}-families"),
    }
