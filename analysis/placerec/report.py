"""The place-recognition benchmark's table, figure and report section.

:func:`write_outputs` writes, into the benchmark's folder, ``worlds.csv`` (one row per world and
descriptor), ``summary.csv`` (means and 95 % intervals over worlds), ``curves.csv`` (mean
interpolated precision per recall), ``table.md`` and ``place_recognition.png`` (precision-recall
curves, one panel per family and camera/appearance). :func:`report_blocks` turns a folder so
written into blocks of :func:`analysis.report.markdown.render_markdown` for ``ratslam2 report``.
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from analysis.run.io import atomic_write_bytes, atomic_write_text, save_figure

__all__ = ["write_outputs", "table_rows", "markdown_table", "draw_curves", "report_blocks", "HEADERS"]

#: Columns of the table: the group, then each measure as a percentage with its interval.
HEADERS = ["front end", "camera", "family", "appearance", "worlds", "AUC (AP)", "recall at 100 % precision",
           "recall at 0.1 % false matches", "false matches at 50 % recall"]
_SHOWN = ("ap", "recall_p100", "recall_fm", "false_at_half")


def _cell(row, m: str) -> str:
    v, lo, hi = row[m], row[f"{m}_low"], row[f"{m}_high"]
    if not math.isfinite(v):
        return "n/a"
    digits = 2 if m == "false_at_half" else 1
    return f"{100 * v:.{digits}f} [{100 * lo:.{digits}f}, {100 * hi:.{digits}f}]"


def table_rows(summary: pd.DataFrame) -> list[list[str]]:
    """The rows of :data:`HEADERS` (percentages, 95 % intervals over worlds in brackets)."""
    return [[str(r["descriptor"]), str(r["camera"]), str(r["family"]), str(r["appearance"]),
             str(int(r["worlds"]))] + [_cell(r, m) for m in _SHOWN] for _, r in summary.iterrows()]


def markdown_table(summary: pd.DataFrame) -> str:
    lines = ["| " + " | ".join(HEADERS) + " |", "|" + "---|" * len(HEADERS)]
    lines += ["| " + " | ".join(row) + " |" for row in table_rows(summary)]
    return "\n".join(lines) + "\n"


def draw_curves(curves: pd.DataFrame):
    """A figure of mean precision against recall: rows families, columns camera and appearance."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from analysis.report.plots.styles import estimator_style

    families = list(dict.fromkeys(curves["family"]))
    panels = list(dict.fromkeys(zip(curves["camera"], curves["appearance"])))
    fig, axes = plt.subplots(len(families), len(panels), figsize=(3.4 * len(panels), 2.9 * len(families)),
                             squeeze=False, sharex=True, sharey=True)
    for i, family in enumerate(families):
        for j, (camera, appearance) in enumerate(panels):
            ax = axes[i, j]
            part = curves[(curves["family"] == family) & (curves["camera"] == camera)
                          & (curves["appearance"] == appearance)]
            for name, line in part.groupby("descriptor", sort=False):
                style = estimator_style(str(name))  # a front end is drawn as its estimator is
                ax.plot(line["recall"], line["precision"], label=str(name), lw=1.4,
                        color=style.color, linestyle=style.linestyle)
            ax.set_title(f"{family}, {appearance}, {camera}", fontsize=9)
            ax.set_xlim(0, 1)
            ax.set_ylim(0, 1.02)
            ax.grid(alpha=0.3)
            if i == len(families) - 1:
                ax.set_xlabel("recall (same-place pairs)")
            if j == 0:
                ax.set_ylabel("precision")
    axes[0, 0].legend(fontsize=8, loc="lower left")
    fig.suptitle("Place recognition: mean interpolated precision over worlds", fontsize=10)
    fig.tight_layout()
    return fig


def write_outputs(out: Path, worlds: pd.DataFrame, summary: pd.DataFrame, curves: pd.DataFrame) -> list[Path]:
    """Write the CSVs, the table and the figure into ``out``; their paths."""
    import matplotlib.pyplot as plt

    out = Path(out)
    flat = worlds.drop(columns=["precision"])
    paths = [atomic_write_text(out / "worlds.csv", flat.to_csv(index=False)),
             atomic_write_text(out / "summary.csv", summary.to_csv(index=False)),
             atomic_write_text(out / "curves.csv", curves.to_csv(index=False)),
             atomic_write_text(out / "table.md", markdown_table(summary))]
    fig = draw_curves(curves)
    try:
        paths.append(save_figure(fig, out / "place_recognition.png"))
    finally:
        plt.close(fig)
    return paths


def report_blocks(folder: Path, out: Path) -> list[tuple[str, object]]:
    """The report section of a benchmark folder (empty when it holds no ``summary.csv``).

    Blocks for :func:`analysis.report.markdown.render_markdown` and ``render_html``: a heading,
    a paragraph, the table and the figure (copied to ``out/figures/``).
    """
    folder = Path(folder)
    summary_csv = folder / "summary.csv"
    if not summary_csv.is_file():
        return []
    summary = pd.read_csv(summary_csv)
    blocks: list[tuple[str, object]] = [
        ("h2", "Place recognition"),
        ("p", "How well each camera front end tells a place from its views alone: pairs of views more "
              "than 50 steps apart are the same place within 0.5 m (and 30 degrees for the forward "
              "camera), different beyond 2 m. Percentages; 95 % bootstrap intervals over worlds."),
        ("table", (HEADERS, table_rows(summary))),
    ]
    figure = folder / "place_recognition.png"
    if figure.is_file():
        target = atomic_write_bytes(Path(out) / "figures" / "place_recognition.png", figure.read_bytes())
        blocks.append(("figure", (target, "Mean interpolated precision against recall, per front end")))
    return blocks

