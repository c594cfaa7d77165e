"""The kidnap-recovery operating curve rendered: its figure and its Markdown table.

Reads the points of :func:`analysis.evaluate.kidnap_curve.curve_points` (``curve.csv`` of ``ratslam2
experiment kidnap-curve``) and the chosen values (``chosen.csv``). :func:`draw_curves` draws one
panel per split, recovery of kidnaps to visited places against the share of no-kidnap runs with a
false relocalisation, each swept value a point with its Wilson intervals, the chosen value ringed
and the preset's marked; :func:`curve_table_markdown` is the table of the chosen points.
:func:`report_blocks` is the report's section (``RESULTS/kidnap-curve/``, see
:data:`analysis.report.document.REPORT_SECTIONS`) and :func:`section_markdown` the same as Markdown, for a
folder that holds the experiment's output.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["draw_curves", "curve_table_markdown", "curve_table_rows", "report_blocks",
           "section_markdown", "TABLE_HEADERS"]

#: The headers of :func:`curve_table_markdown`.
TABLE_HEADERS = ("estimator", "knob", "chosen on tune", "preset", "split", "visited kidnaps recovered",
                 "median steps after familiar", "no-kidnap runs with a false relocalisation",
                 "flags / 100 runs", "false jumps / km")


def _pct(v, lo, hi) -> str:
    if not np.isfinite(v):
        return "-"
    return f"{100 * v:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"


def _num(v, fmt: str = ".2f") -> str:
    return "-" if not np.isfinite(float(v)) else format(float(v), fmt)


def curve_table_rows(points: pd.DataFrame, chosen: dict) -> list[list[str]]:
    """The rows of :data:`TABLE_HEADERS`: for each estimator and split, the point of its chosen
    value."""
    rows = []
    for (label, split), d in points.groupby(["estimator", "split"], sort=False):
        pick = d[np.isclose(d["value"].astype(float), float(chosen.get(label, np.nan)))]
        if pick.empty:
            continue
        r = pick.iloc[0]
        rows.append([
            str(label), str(r["knob"]), f"{float(r['value']):g}", f"{float(r['preset_value']):g}",
            str(split),
            f"{int(r['recovered'])} of {int(r['visited'])}: "
            + _pct(r["recovery"], r["recovery_lo"], r["recovery_hi"]),
            _num(r["median_steps_after_familiar"], ".0f"),
            f"{int(r['false_runs'])} of {int(r['clean_runs'])}: "
            + (_num(r["false_per_100"], ".1f") + f" / 100 [{r['false_per_100_lo']:.1f}, "
               f"{r['false_per_100_hi']:.1f}]" if r["clean_runs"] else "-"),
            _num(r["flags_per_100"], ".1f"), _num(r["false_jumps_per_km"]),
        ])
    return rows


def curve_table_markdown(points: pd.DataFrame, chosen: dict) -> str:
    """:func:`curve_table_rows` as a Markdown table."""
    lines = ["| " + " | ".join(TABLE_HEADERS) + " |", "|" + "---|" * len(TABLE_HEADERS)]
    lines += ["| " + " | ".join(row) + " |" for row in curve_table_rows(points, chosen)]
    return "\n".join(lines) + "\n"


def draw_curves(points: pd.DataFrame, chosen: dict, axes_for=None):
    """The curves, one panel per split (``tune``, ``test``), as a matplotlib figure.

    Each estimator's swept values are joined in the knob's order; a dot is a value, with the
    Wilson intervals of both rates as bars; the chosen value (on tune) is ringed, the preset's
    own value drawn as a square."""
    import matplotlib.pyplot as plt

    from analysis.report.plots.styles import estimator_style

    splits = list(dict.fromkeys(points["split"]))
    fig, axes = plt.subplots(1, len(splits), figsize=(6.0 * len(splits), 4.6), squeeze=False)
    labels = list(dict.fromkeys(points["estimator"]))
    for ax, split in zip(axes[0], splits):
        for label in labels:
            d = points[(points["estimator"] == label) & (points["split"] == split)]
            if d.empty:
                continue
            c = estimator_style(str(label)).color
            x, y = d["false_per_100"].to_numpy(float), 100 * d["recovery"].to_numpy(float)
            ax.errorbar(x, y, xerr=[x - d["false_per_100_lo"], d["false_per_100_hi"] - x],
                        yerr=[y - 100 * d["recovery_lo"], 100 * d["recovery_hi"] - y],
                        fmt="o-", color=c, ms=4, lw=1.2, elinewidth=0.6, capsize=0, alpha=0.85,
                        label=f"{label} ({d['knob'].iloc[0]})")
            for _, r in d.iterrows():
                ax.annotate(f"{float(r['value']):g}", (r["false_per_100"], 100 * r["recovery"]),
                            xytext=(3, 3), textcoords="offset points", fontsize=6, color=c)
            own = d[np.isclose(d["value"].astype(float), float(d["preset_value"].iloc[0]))]
            ax.plot(own["false_per_100"], 100 * own["recovery"], "s", ms=9, mfc="none", mec=c)
            pick = d[np.isclose(d["value"].astype(float), float(chosen.get(label, np.nan)))]
            ax.plot(pick["false_per_100"], 100 * pick["recovery"], "o", ms=13, mfc="none", mec=c, mew=2)
        n_k = points.loc[points["split"] == split, "visited"].max()
        n_c = points.loc[points["split"] == split, "clean_runs"].max()
        ax.set_xlabel(f"no-kidnap runs with a false relocalisation (per 100; {n_c} runs)")
        ax.set_ylabel(f"kidnaps to visited places recovered (%; {n_k} kidnaps)")
        ax.set_title(f"{split}: ringed = chosen on tune, square = preset")
        ax.set_xlim(-3, max(10.0, float(points["false_per_100_hi"].max()) + 3))
        ax.set_ylim(-3, 103)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="x-small", loc="lower right")
    fig.suptitle("Kidnap recovery vs false relocalisation, each estimator's knob swept")
    fig.tight_layout()
    return fig


def _read(folder: Path) -> tuple[pd.DataFrame, dict] | None:
    if not (folder / "curve.csv").is_file() or not (folder / "chosen.csv").is_file():
        return None
    points = pd.read_csv(folder / "curve.csv")
    chosen = dict(pd.read_csv(folder / "chosen.csv")[["estimator", "value"]].itertuples(index=False))
    return points, chosen


_ABOUT = ("Each camera-only estimator's relocalisation knob swept; the value chosen on `tune` "
          "(the most recovery at no more false relocalisations than the preset's) and scored "
          "on `test`.")


def section_markdown(folder: str | Path) -> str | None:
    """The section for ``folder`` (``curve.csv``, ``chosen.csv``, ``kidnap_curve.png`` of the
    experiment) as Markdown, or None when it holds no curve."""
    read = _read(Path(folder))
    if read is None:
        return None
    out = ["## Kidnap recovery as an operating curve", "", _ABOUT, "", curve_table_markdown(*read)]
    if (Path(folder) / "kidnap_curve.png").is_file():
        out += ["", "![kidnap curve](kidnap_curve.png)"]
    return "\n".join(out) + "\n"


def report_blocks(folder: str | Path, out: str | Path) -> list[tuple[str, object]]:
    """The report's section (:data:`analysis.report.document.REPORT_SECTIONS`) for ``folder``: blocks of
    :mod:`analysis.report.markdown` (heading, paragraph, table, the figure copied to
    ``out/figures/``), or ``[]`` when it holds no curve."""
    from analysis.run.io import atomic_write_bytes

    folder = Path(folder)
    read = _read(folder)
    if read is None:
        return []
    blocks: list[tuple[str, object]] = [("h2", "Kidnap recovery as an operating curve"),
                                        ("p", _ABOUT), ("table", (list(TABLE_HEADERS), curve_table_rows(*read)))]
    figure = folder / "kidnap_curve.png"
    if figure.is_file():
        target = atomic_write_bytes(Path(out) / "figures" / "kidnap_curve.png", figure.read_bytes())
        blocks.append(("figure", (target, "Kidnap recovery against false relocalisations, each knob swept")))
    return blocks
