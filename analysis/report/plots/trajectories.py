"""Estimated trajectories as small multiples: one panel per estimator, every seed drawn.

:func:`plot_seed_paths` draws, on the axes it is given, the arena (:func:`analysis.report.plots.arena.
plot_arena`), the true path of the highlighted seed (black, dashed), the estimate of every seed
(thin, faint) and of the highlighted seed (thick), each cut where a kidnap jumps. The axes cover
the arena and every finite estimate, so a diverging estimate stays in the frame.
:func:`plot_trajectory_panels` lays one such panel per estimator on a figure, with one legend
beside the panels.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.lines import Line2D

from analysis.report.plots.arena import plot_arena, plot_trajectory
from analysis.report.plots.styles import KIDNAP_COLOR, estimator_style

__all__ = ["covering_limits", "plot_seed_paths", "plot_trajectory_panels"]

#: Fraction of the covered span added on every side.
_MARGIN = 0.03


def covering_limits(
    xlim: tuple[float, float],
    ylim: tuple[float, float],
    paths: Sequence[np.ndarray],
    ratio: float | None = None,
) -> tuple[tuple[float, float], tuple[float, float]]:
    """``(xlim, ylim)`` that hold the given limits and every finite point of ``paths`` (n, 2+).

    With ``ratio``, the shorter side is widened (about its centre) until width / height equals
    it.
    """
    x0, x1 = xlim
    y0, y1 = ylim
    for p in paths:
        p = np.asarray(p, dtype=float)
        if p.ndim != 2 or p.shape[1] < 2:
            continue
        xy = p[:, :2][np.all(np.isfinite(p[:, :2]), axis=1)]
        if len(xy):
            x0, x1 = min(x0, float(xy[:, 0].min())), max(x1, float(xy[:, 0].max()))
            y0, y1 = min(y0, float(xy[:, 1].min())), max(y1, float(xy[:, 1].max()))
    dx, dy = (x1 - x0) * _MARGIN, (y1 - y0) * _MARGIN
    x0, x1, y0, y1 = x0 - dx, x1 + dx, y0 - dy, y1 + dy
    if ratio is not None and ratio > 0 and x1 > x0 and y1 > y0:
        width, height = x1 - x0, y1 - y0
        if width / height < ratio:
            grow = (ratio * height - width) / 2
            x0, x1 = x0 - grow, x1 + grow
        else:
            grow = (width / ratio - height) / 2
            y0, y1 = y0 - grow, y1 + grow
    return (x0, x1), (y0, y1)


def _mark_jumps(ax, truth: np.ndarray, steps: Sequence[int]) -> None:
    for k in sorted(set(int(s) for s in steps)):
        if not 0 < k < len(truth):
            continue
        ax.annotate("", xy=tuple(truth[k, :2]), xytext=tuple(truth[k - 1, :2]),
                    arrowprops=dict(arrowstyle="->", ls="--", color=KIDNAP_COLOR, lw=1.2), zorder=6)
        ax.plot([truth[k, 0]], [truth[k, 1]], marker="X", color=KIDNAP_COLOR, ms=7, ls="none",
                zorder=6)


def plot_seed_paths(
    ax,
    arena,
    paths: Mapping[int, np.ndarray],
    *,
    truth: Mapping[int, np.ndarray] | None = None,
    highlight: int | None = None,
    breaks: Sequence[int] = (),
    color: str = "C0",
    title: str | None = None,
):
    """Draw the estimates of several seeds of one estimator over the arena.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    arena : ScenarioSpec, SensorSetup, Episode or spec mapping
        What :func:`~analysis.report.plots.arena.plot_arena` draws.
    paths : Mapping
        seed -> estimated path, shape ``(n, 2)`` or more columns (x, y first, m); empty draws the
        arena and a note.
    truth : Mapping, optional
        seed -> true path; the highlighted seed's is drawn.
    highlight : int, optional
        The seed drawn thick (default: the lowest in ``paths``).
    breaks : sequence of int
        Kidnap steps: the lines are cut there (the jump is not a path) and, on the highlighted
        seed's true path, each jump is drawn as a dashed crimson arrow ending in a cross.
    color : str
        The estimator's colour.

    Returns
    -------
    matplotlib.axes.Axes
    """
    plot_arena(ax, arena, landmark_labels=False)
    arena_x, arena_y = ax.get_xlim(), ax.get_ylim()
    seeds = sorted(paths)
    if highlight is None and seeds:
        highlight = seeds[0]
    for seed in seeds:
        if seed == highlight:
            continue
        plot_trajectory(ax, paths[seed], breaks=breaks, color=color, lw=0.8, alpha=0.35)
    shown = [paths[s] for s in seeds]
    if truth is not None and highlight in truth:
        plot_trajectory(ax, truth[highlight], breaks=breaks, color="k", lw=1.2, ls="--", zorder=4)
        shown.append(truth[highlight])
    if highlight in paths:
        plot_trajectory(ax, paths[highlight], breaks=breaks, color=color, lw=1.6, zorder=5)
    if truth is not None and highlight in truth:
        _mark_jumps(ax, np.asarray(truth[highlight], dtype=float), breaks)
    if not seeds:
        ax.text(0.5, 0.5, "no runs", transform=ax.transAxes, ha="center", va="center", color="0.4")
    # widened to the arena's width:height, so every panel of a figure has one shape and size
    ratio = (arena_x[1] - arena_x[0]) / (arena_y[1] - arena_y[0])
    xlim, ylim = covering_limits(arena_x, arena_y, shown, ratio=ratio)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal")
    if title is not None:
        ax.set_title(title, fontsize="medium")
    return ax


def plot_trajectory_panels(
    fig,
    arena,
    panels: Mapping[str, Mapping[int, np.ndarray]],
    *,
    truth: Mapping[int, np.ndarray] | None = None,
    highlight: int | None = None,
    breaks: Sequence[int] = (),
    colors: Mapping[str, str] | None = None,
    titles: Mapping[str, str] | None = None,
    ncols: int | None = None,
):
    """One :func:`plot_seed_paths` panel per estimator on ``fig``, and one legend beside them.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    panels : Mapping
        estimator label -> (seed -> estimated path), in panel order; empty gives one panel
        with the arena and a note.
    titles : Mapping, optional
        label -> panel title (default the label).
    ncols : int, optional
        Panels per row (default: up to 4).

    Returns
    -------
    numpy.ndarray of matplotlib.axes.Axes
        The panels used, in order.
    """
    labels = list(panels) or [""]
    n = len(labels)
    cols = ncols or min(4, n)
    rows = math.ceil(n / cols)
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False).ravel())
    for i, (ax, label) in enumerate(zip(axes, labels)):
        plot_seed_paths(
            ax,
            arena,
            panels.get(label, {}),
            truth=truth,
            highlight=highlight,
            breaks=breaks,
            color=(colors or {}).get(label, estimator_style(label).color),
            title=(titles or {}).get(label, label),
        )
        if i % cols:
            ax.set_ylabel("")
        if i < n - cols:
            ax.set_xlabel("")
    for ax in axes[n:]:
        ax.set_visible(False)
    seed = f"seed {highlight}" if highlight is not None else "highlighted seed"
    handles = [
        Line2D([], [], color="0.3", lw=1.6, label=f"estimate, {seed}"),
        Line2D([], [], color="0.3", lw=0.8, alpha=0.35, label="estimate, other seeds"),
        Line2D([], [], color="k", lw=1.2, ls="--", label=f"truth, {seed}"),
    ]
    if len(breaks):
        handles.append(Line2D([], [], color=KIDNAP_COLOR, marker="X", ls="none", label="kidnap"))
    outside = fig.get_layout_engine() is not None  # "outside" needs a layout engine
    fig.legend(handles=handles, loc="outside lower center" if outside else "lower center",
               ncols=len(handles), fontsize="small")
    return axes[:n]
