"""Summary figures: a metric per estimator as points (strip plots, boxes, intervals), bars, and a
belief (decoded x-y marginal) heat map.

:func:`plot_metric_strip` shows every value (a seed's, or a world's mean), optionally a box over
them and an interval (e.g. the nested bootstrap interval of :mod:`analysis.evaluate.stats`), estimators
one row each, top to bottom in the order given; the value axis is logarithmic when the values
span more than a decade. :func:`plot_metric_bars` draws grouped bars whose error bars never go
below zero. Every function draws on the axes it is given and returns it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
from matplotlib.ticker import NullFormatter

from analysis.evaluate import registry
from analysis.report.plots.styles import estimator_style

__all__ = ["metric_label", "plot_metric_bars", "plot_metric_strip", "plot_belief"]


def metric_label(metric: str) -> str:
    """The axis label of a runs.csv metric, with its unit (:mod:`analysis.evaluate.registry`);
    the column name for a column the registry does not know."""
    known = registry.by_column()
    return known[metric].axis if metric in known else metric


def plot_metric_bars(
    ax,
    summary: pd.DataFrame,
    metric: str = "ate_m",
    *,
    log: bool = False,
    title: str | None = None,
    colors: Mapping[str, str] | None = None,
):
    """Grouped bars: one group per scenario, one bar per estimator, error bars ±1 std over seeds.

    The lower error bar stops at zero (a mean minus a standard deviation below zero is not an
    error any run had).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    summary : pandas.DataFrame
        From :func:`analysis.report.tables.summarise` (columns ``scenario, estimator, n_seeds,
        <metric>_mean, <metric>_std``).
    metric : str
        A metric the registry averages over seeds (``summary="mean"``,
        :mod:`analysis.evaluate.registry`).
    log : bool
        Logarithmic value axis (for errors spanning decades).
    colors : Mapping, optional
        estimator label -> matplotlib colour (the same colour across figures).

    Returns
    -------
    matplotlib.axes.Axes
    """
    col = f"{metric}_mean"
    if col not in summary.columns:
        raise ValueError(
            f"summary has no {col!r}; metrics: "
            f"{', '.join(c[:-5] for c in summary.columns if c.endswith('_mean'))}"
        )
    scenarios = list(dict.fromkeys(summary["scenario"]))
    estimators = list(dict.fromkeys(summary["estimator"]))
    width = 0.8 / max(len(estimators), 1)
    x = np.arange(len(scenarios))
    for i, est in enumerate(estimators):
        rows = summary[summary["estimator"] == est].set_index("scenario").reindex(scenarios)
        means = rows[col].to_numpy(float)
        stds = np.nan_to_num(rows[f"{metric}_std"].to_numpy(float), nan=0.0)
        seeds = rows["n_seeds"].to_numpy(float)
        n = int(np.nanmax(seeds)) if np.isfinite(seeds).any() else 0
        ax.bar(
            x - 0.4 + (i + 0.5) * width,
            means,
            width,
            yerr=np.vstack([np.minimum(stds, np.nan_to_num(means, nan=0.0).clip(min=0)), stds]),
            capsize=3,
            color=(colors or {}).get(est, estimator_style(est).color),
            label=f"{est} (n={n})",
            error_kw={"lw": 1},
        )
    ax.set_xticks(x)
    ax.set_xticklabels(scenarios, rotation=15 if len(scenarios) > 3 else 0)
    ax.set_ylabel(metric_label(metric) + " — mean ± std over seeds")
    if log:
        ax.set_yscale("log")
    if title:
        ax.set_title(title)
    ax.grid(True, axis="y", alpha=0.3)
    # beside the axes: inside, it hides the bars of whichever scenario it lands on
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return ax


def plot_metric_strip(
    ax,
    values: Mapping[str, Sequence[float]],
    *,
    intervals: Mapping[str, tuple[float, float, float]] | None = None,
    box: bool = False,
    colors: Mapping[str, str] | None = None,
    xlabel: str = "",
    scale: str = "auto",
    title: str | None = None,
    ticklabels: bool = True,
    counts: Mapping[str, int] | None = None,
):
    """One row per estimator: its values as dots, a box over them, and an interval.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    values : Mapping
        label -> values (seeds' or worlds'), rows top to bottom in this order; NaN are left
        out; an empty mapping draws the axes and a note.
    intervals : Mapping, optional
        label -> ``(centre, low, high)``, drawn as a black diamond with a black bar; NaN ends
        draw only the centre.
    box : bool
        A box plot (quartiles, whiskers at 1.5 IQR) behind the dots, where a row has 3 or more.
    scale : {"auto", "linear", "log"}
        ``auto``: logarithmic when the positive values span more than a decade.
    counts : Mapping, optional
        label -> n shown in the tick label (default: the number of finite values).
    ticklabels : bool
        Write the labels on the value axis' side (off for the later panels of a shared row).

    Returns
    -------
    matplotlib.axes.Axes
    """
    if scale not in ("auto", "linear", "log"):
        raise ValueError(f"scale must be auto, linear or log, got {scale!r}")
    labels = list(values)
    data = {k: np.asarray(values[k], dtype=float).reshape(-1) for k in labels}
    data = {k: v[np.isfinite(v)] for k, v in data.items()}
    every = np.concatenate([*data.values(), np.empty(0)])
    for k in intervals or {}:
        every = np.concatenate([every, np.asarray(intervals[k], dtype=float)])
    positive = every[np.isfinite(every) & (every > 0)]
    log = scale == "log" or (
        scale == "auto"
        and positive.size >= 2
        and np.all(every[np.isfinite(every)] > 0)
        and np.log10(positive.max() / positive.min()) > 1.0
    )
    for i, label in enumerate(labels):
        y = -i
        v = data[label]
        color = (colors or {}).get(label, estimator_style(label).color)
        if box and v.size >= 3:
            ax.boxplot(
                v, positions=[y], orientation="horizontal", widths=0.55, showfliers=False,
                patch_artist=True, boxprops={"facecolor": "none", "edgecolor": "0.5"},
                medianprops={"color": "0.3"}, whiskerprops={"color": "0.5"},
                capprops={"color": "0.5"}, manage_ticks=False,
            )
        if v.size:
            offsets = np.linspace(-0.22, 0.22, v.size) if v.size > 1 else np.zeros(1)
            ax.plot(v, y + offsets, "o", color=color, ms=4.5, alpha=0.8, mec="none", zorder=3)
        if intervals and label in intervals:
            centre, low, high = (float(x) for x in intervals[label])
            if math.isfinite(low) and math.isfinite(high):
                ax.plot([low, high], [y + 0.32, y + 0.32], color="k", lw=1.6, zorder=4,
                        solid_capstyle="butt")
            if math.isfinite(centre):
                ax.plot([centre], [y + 0.32], "D", color="k", ms=4.5, zorder=5)
    n = {k: (counts or {}).get(k, data[k].size) for k in labels}
    ax.set_yticks([-i for i in range(len(labels))])
    ax.set_yticklabels([f"{k} (n={n[k]})" for k in labels] if ticklabels else [""] * len(labels))
    ax.set_ylim(-len(labels) + 0.4, 0.6)
    if log:
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())  # labels on decades only: no overlaps
    elif every[np.isfinite(every)].size and np.all(every[np.isfinite(every)] >= 0):
        ax.set_xlim(left=0.0)
    if not labels:
        ax.text(0.5, 0.5, "no runs", transform=ax.transAxes, ha="center", va="center", color="0.4")
    ax.set_xlabel(xlabel + (" (log)" if log else ""))
    if title:
        ax.set_title(title, fontsize="medium")
    ax.grid(True, axis="x", alpha=0.3, which="both" if log else "major")
    return ax


def plot_belief(
    ax,
    marginal,
    bounds: Sequence[float],
    *,
    truth: Sequence[float] | None = None,
    estimate: Sequence[float] | None = None,
    step: int | None = None,
    log: bool = False,
    colorbar: bool = True,
    cmap: str = "magma",
):
    """Draw a belief over position (the decoded x-y marginal) as a heat map over the arena.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    marginal : array_like, shape (ny, nx)
        Non-negative belief mass per cell; row ``j`` is y, column ``i`` is x, both increasing
        from ``bounds``' minimum. It is normalised to sum to 1 for display.
    bounds : (x_min, y_min, x_max, y_max)
        The arena the marginal covers (m).
    truth, estimate : (x, y), optional
        The true and the estimated position, marked on top.
    step : int, optional
        Shown in the title.
    log : bool
        Colour by log10 of the probability, floored six decades below the peak (the tails of a
        peaked belief become visible).

    Returns
    -------
    matplotlib.axes.Axes
    """
    p = np.asarray(marginal, dtype=float)
    if p.ndim != 2 or min(p.shape) < 1:
        raise ValueError(f"marginal must be a 2-D (ny, nx) array, got shape {p.shape}")
    if not np.all(np.isfinite(p)) or np.any(p < 0):
        raise ValueError("marginal must be finite and non-negative")
    total = p.sum()
    if total <= 0:
        raise ValueError("marginal has no mass (sums to 0)")
    x0, y0, x1, y1 = (float(b) for b in bounds)
    if not (x1 > x0 and y1 > y0):
        raise ValueError(f"bounds must be (x_min, y_min, x_max, y_max), got {tuple(bounds)}")
    p = p / total
    shown = np.log10(np.maximum(p, p.max() * 1e-6)) if log else p  # six decades below the peak
    image = ax.imshow(
        shown,
        origin="lower",
        extent=(x0, x1, y0, y1),
        cmap=cmap,
        interpolation="nearest",
        aspect="equal",
    )
    if colorbar:
        ax.figure.colorbar(
            image, ax=ax, fraction=0.046, pad=0.04, label="log10 p" if log else "p (per cell)"
        )
    if truth is not None:
        ax.plot(truth[0], truth[1], marker="+", color="cyan", ms=14, mew=2, ls="", label="truth")
    if estimate is not None:
        ax.plot(
            estimate[0],
            estimate[1],
            marker="x",
            color="lime",
            ms=10,
            mew=2,
            ls="",
            label="estimate",
        )
    if truth is not None or estimate is not None:
        ax.legend(fontsize="small", loc="upper right")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("belief over position" + (f", step {step}" if step is not None else ""))
    return ax
