"""Summary figures: ATE bars with error bars, and a belief (decoded x-y marginal) heat map."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

__all__ = ["plot_metric_bars", "plot_belief"]

_LABELS = {
    "ate_m": "ATE (m)",
    "heading_rmse_deg": "heading RMSE (°)",
    "final_error_m": "final error (m)",
    "rpe_m": "RPE (m)",
    "ms_per_step": "time (ms/step)",
}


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

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    summary : pandas.DataFrame
        From :func:`analysis.tables.summarise` (columns ``scenario, estimator, n_seeds,
        <metric>_mean, <metric>_std``).
    metric : str
        A metric of :data:`analysis.tables.MEAN_METRICS`.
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
            yerr=stds,
            capsize=3,
            color=(colors or {}).get(est, f"C{i % 10}"),
            label=f"{est} (n={n})",
            error_kw={"lw": 1},
        )
    ax.set_xticks(x)
    ax.set_xticklabels(scenarios, rotation=15 if len(scenarios) > 3 else 0)
    ax.set_ylabel(_LABELS.get(metric, metric) + " — mean ± std over seeds")
    if log:
        ax.set_yscale("log")
    if title:
        ax.set_title(title)
    ax.grid(True, axis="y", alpha=0.3)
    # beside the axes: inside, it hides the bars of whichever scenario it lands on
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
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
