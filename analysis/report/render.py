"""Rendering a formatted result table (cells and 'best' marks) as Markdown, LaTeX and HTML.

The per-scenario, family and paired tables (:mod:`analysis.report.tables`,
:mod:`analysis.report.family_tables`, :mod:`analysis.report.paired_tables`) format their cells
as text and mark the best ones (:func:`mark_best`); the functions here lay such cells out: a
bold best cell, the group column shown on a block's first row (Markdown) or as a block
heading (LaTeX booktabs, HTML), text escaped for each format.
"""

from __future__ import annotations

import html
import math

import numpy as np
import pandas as pd

from analysis.evaluate import groups as sensing

__all__ = [
    "decimals",
    "row_label",
    "family_label",
    "mark_best",
    "markdown_escape",
    "markdown_table",
    "grouped_markdown",
    "merge_group",
    "latex_table",
    "html_table",
]


def row_label(estimator: object, floor: object) -> str:
    """An estimator's row label: ``<label> (floor)`` on a floor row (:mod:`analysis.evaluate.groups`)."""
    return f"{estimator} (floor)" if bool(floor) else str(estimator)


def decimals(value: float) -> int:
    """Decimals that show three significant figures of ``value`` (0 to 4)."""
    if not math.isfinite(value) or value == 0:
        return 2
    return int(np.clip(2 - math.floor(math.log10(abs(value))), 0, 4))


def family_label(family: str, split: str) -> str:
    """A (family, split) as one label: ``family (split)``, or the family alone without a split."""
    return f"{family} ({split})" if split else family


def mark_best(best: pd.DataFrame, header: str, groups, scores: np.ndarray, better: str) -> None:
    """Mark in ``best[header]`` the rows of each index list in ``groups`` whose score is the
    block's best (``better``: ``"lower"`` or ``"higher"``); equal best scores are all marked, and
    a block of one row, without a finite score or with all scores equal marks none."""
    for idx in groups:
        idx = list(idx)
        values = scores[idx]
        if len(idx) < 2 or not np.isfinite(values).any():
            continue
        if np.isclose(np.nanmin(values), np.nanmax(values), rtol=1e-9, atol=0.0):
            continue
        target = np.nanmin(values) if better == "lower" else np.nanmax(values)
        best.loc[idx, header] = np.isclose(values, target, rtol=1e-9, atol=0.0)


def markdown_escape(text: str) -> str:
    """A table cell safe in Markdown: HTML's special characters as entities, pipes escaped."""
    return html.escape(str(text), quote=False).replace("|", "\\|")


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
        parts.append(f"**{markdown_escape(name)}**\n\n{table}")
    return "\n".join(parts)


def merge_group(cells: pd.DataFrame, best: pd.DataFrame, group: str):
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
            text = markdown_escape(cells.at[i, h])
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
