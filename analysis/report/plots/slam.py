"""Figures of the RatSLAM 2.0 experiment (report section 3.5, figures 13-18).

:func:`plot_error_over_time` draws, for a set of configurations, the mean absolute error of one
axis against the time step (a band of one standard deviation over seeds) with the kidnapping
marked, from the per-step table that ``ratslam2 experiment seed-slam`` writes.
:func:`plot_mass_at_truth` draws the belief mass near the true place over time (the quantity
behind the report's explanation of the failure to recover). Both draw on a given axes and return
it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

__all__ = ["AXIS_COLUMNS", "plot_error_over_time", "plot_mass_at_truth"]

#: axis -> (column of the per-step table, label, factor to the unit shown)
AXIS_COLUMNS = {
    "x": ("err_x", "|x error| (m)", 1.0),
    "y": ("err_y", "|y error| (m)", 1.0),
    "theta": ("err_theta", "|θ error| (°)", 180.0 / math.pi),
    "mass": ("mass_at_truth", "belief mass within 1 cell of the true x-y", 1.0),
}


def _curves(steps_df, labels: Sequence[str], column: str, factor: float, absolute: bool):
    out = {}
    for label in labels:
        d = steps_df[steps_df["config"] == label]
        if d.empty:
            continue
        table = d.pivot_table(index="seed", columns="step", values=column, aggfunc="first")
        values = table.to_numpy(float)
        if column == "err_theta":  # wrapped to (-pi, pi] first: |θ error| lies in [0°, 180°]
            values = np.angle(np.exp(1j * values))
        values = values * factor
        out[label] = (table.columns.to_numpy(int), np.abs(values) if absolute else values)
    return out


def plot_error_over_time(
    ax,
    steps_df,
    labels: Sequence[str],
    *,
    axis: str = "y",
    kidnaps: Iterable[int] = (),
    title: str | None = None,
    band: bool = True,
):
    """Mean |error| of ``axis`` per step for each configuration label (figures 13-18).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    steps_df : pandas.DataFrame
        The per-step table (columns ``config``, ``seed``, ``step``, ``err_x``, ``err_y``,
        ``err_theta``, ``mass_at_truth``).
    labels : sequence of str
        Configurations to draw, in legend order.
    axis : {"x", "y", "theta", "mass"}
    kidnaps : iterable of int
        Kidnap steps, drawn as dashed vertical lines (the robot moved just before that step).
    band : bool
        Shade ± one standard deviation over seeds where there are two or more.
    """
    if axis not in AXIS_COLUMNS:
        raise ValueError(f"axis must be one of {', '.join(AXIS_COLUMNS)}, got {axis!r}")
    column, ylabel, factor = AXIS_COLUMNS[axis]
    curves = _curves(steps_df, labels, column, factor, absolute=axis != "mass")
    if not curves:
        raise ValueError("none of the labels is in the table: nothing to plot")
    for label, (steps, values) in curves.items():
        mean = np.nanmean(values, axis=0)
        (line,) = ax.plot(steps, mean, label=label, lw=1.5)
        if band and values.shape[0] > 1:
            sd = np.nanstd(values, axis=0, ddof=1)
            high = mean + sd if axis != "theta" else np.minimum(mean + sd, 180.0)  # |θ| <= 180°
            ax.fill_between(steps, np.maximum(mean - sd, 0.0), high, color=line.get_color(),
                            alpha=0.15, lw=0)
    for k in kidnaps:
        ax.axvline(k - 0.5, color="k", ls="--", lw=1)
    ax.set_xlabel("time step")
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    # beside the axes, so it covers no curve
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    ax.grid(alpha=0.3)
    return ax


def plot_mass_at_truth(ax, steps_df, labels: Sequence[str], *, kidnaps: Iterable[int] = (), title=None):
    """Belief mass within one cell of the true x-y position per step (log scale)."""
    plot_error_over_time(ax, steps_df, labels, axis="mass", kidnaps=kidnaps, title=title, band=False)
    ax.set_yscale("symlog", linthresh=1e-6)
    ax.set_ylim(0, 1.05)
    return ax
