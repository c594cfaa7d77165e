"""The report's figures of one scenario: the error per axis over time and the trajectories.

:func:`error_figure` draws the x, y and heading error over time of a scenario (one column per
sensing group, :func:`error_columns`), :func:`trajectory_figure` the trajectories as small
multiples (one panel per estimator, every seed, the lowest highlighted); :func:`scenario_figures`
writes both for :func:`analysis.report.figures.report_figures` (a pool task). Figures are
:class:`matplotlib.figure.Figure` objects: no pyplot state or GUI backend is touched.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.run.io import save_figure
from ratslam2.core.paths import slug

__all__ = ["HOW_ERRORS", "HOW_TRAJECTORIES", "new_figure", "error_columns", "error_figure",
           "trajectory_figure", "scenario_figures"]

HOW_ERRORS = (
    "How to read this: one column per sensing group, dead reckoning repeated in each as the "
    "floor (drawn last, with a thinner line); rows share their scale. Each estimator keeps its "
    "colour and line style in every figure. The line is the mean absolute error over seeds at "
    "each step (runs over 400 steps: over bins of steps), the band one standard deviation (kept "
    "inside the error's range, 0-180° for the heading, whose error is wrapped); wide "
    "translucent crimson bands mark kidnaps. A logarithmic axis (marked 'log') is used when the "
    "curves span more than a decade, so accurate estimators do not collapse onto zero; it starts "
    "at the decade below the curves' 5th percentile (at most four decades below their top), "
    "and values below it are drawn on it."
)
HOW_TRAJECTORIES = (
    "How to read this: one panel per estimator over the arena (walls, landmark pillars). The "
    "thick line is the lowest seed's estimate, the faint lines the other seeds', the dashed black "
    "line the true path of the lowest seed; crimson arrows and crosses mark kidnaps. Each panel's "
    "axes cover the arena and every estimate, so one that leaves the arena stays in view."
)

def new_figure(width: float, height: float):
    """A matplotlib Figure of that size (inches), laid out by its constrained layout."""
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout="constrained")


def _arena(scenario: str, seed: int):
    """What the arena is drawn from: the spec, or a saved episode or robot log (which carry
    their setup and, for an episode, its spec)."""
    from scenarios.plaza import is_log, load_log

    if scenario.endswith(".npz"):
        from analysis.run.runner import load_episode

        return load_episode(scenario, seed)
    if is_log(scenario):
        return load_log(scenario, seed)
    from scenarios.spec_io import load_spec

    return load_spec(scenario)


def error_columns(groups: Mapping[str, str], present: Sequence[str]) -> list[tuple[str, list[str]]]:
    """``(group, estimators)`` per column of the error figure: one column per sensing group.

    Each column holds the group's estimators of ``present`` in the order of ``groups`` and the
    dead-reckoning floor after them; the floor group has no column of its own when another group
    is shown (its estimators are in every column). Estimators without a group share one column.
    """
    from analysis.evaluate import groups as sensing

    shown = {e: groups.get(e, sensing.UNKNOWN) for e in groups if e in set(present)}
    shown.update({e: sensing.UNKNOWN for e in present if e not in shown})
    layout = [(g, m, f) for g, m, f in sensing.group_layout(shown) if m]
    if len(layout) > 1:
        layout = [(g, m, f) for g, m, f in layout if g != sensing.FLOOR_GROUP]
    return [(g, [*m, *f]) for g, m, f in layout]


def error_figure(results: Path, scenario: str, title: str, path: Path | None, colors, groups):
    """The error figure of ``scenario``, saved to ``path`` (returned), or returned as a Figure
    when ``path`` is None; so are the trajectory and summary figures."""
    from analysis.report.plots.errors import (
        error_curves,
        kidnap_steps,
        plot_axis_error,
        spans_decades,
    )

    kid = kidnap_steps(results, scenario)
    curves = {axis: error_curves(results, scenario, axis) for axis in ("x", "y", "theta")}
    columns = error_columns(groups, list(curves["x"]))
    n = max(1, len(columns))
    fig = new_figure(min(14.0, max(7.0, 3.6 * n + 0.8)), 9.0)  # wide enough for the title
    axes = fig.subplots(3, n, sharex=True, sharey="row", squeeze=False)
    for j, (group, members) in enumerate(columns):
        for i, axis in enumerate(("x", "y", "theta")):
            ax = axes[i, j]
            shown = {k: curves[axis][k] for k in members if k in curves[axis]}
            plot_axis_error(ax, shown, axis=axis, kidnaps=kid, colors=colors, legend=False,
                            yscale="log" if spans_decades(curves[axis]) else "linear")
            if i < 2:
                ax.set_xlabel("")
            if j:
                ax.set_ylabel("")
        axes[0, j].set_title(group, fontsize="medium")
        handles, labels = axes[0, j].get_legend_handles_labels()
        axes[2, j].legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.3),
                          ncols=1, fontsize="medium", frameon=False)
    fig.suptitle(f"{title}: absolute error per axis and sensing group, mean ± 1 std over seeds")
    return fig if path is None else save_figure(fig, path)


def trajectory_figure(
    results: Path, runs: pd.DataFrame, scenario: str, title: str, path: Path, colors, groups
) -> tuple[Path | None, str]:
    """The trajectory figure of ``scenario`` (saved to ``path``, or a Figure when ``path`` is
    None) and an empty note; ``(None, note)`` where the scenario cannot be loaded here."""
    from analysis.report.plots.errors import kidnap_steps
    from analysis.report.plots.trajectories import plot_trajectory_panels
    from analysis.run.results import load_trajectory
    from scenarios.spec_io import parse_spec

    sel = runs[runs["scenario"] == scenario]
    seed = int(sel["seed"].min())
    try:
        arena = _arena(scenario, seed)
    except Exception as exc:  # a scenario that cannot be loaded here still gets its other figures
        return None, f"trajectory figure skipped: cannot load the scenario ({' '.join(str(exc).split())})"
    panels: dict[str, dict[int, np.ndarray]] = {}
    truth: dict[int, np.ndarray] = {}
    labels = [e for e in colors if e in set(sel["estimator"])]
    for label in labels:
        for r in sel[sel["estimator"] == label].itertuples():
            traj = load_trajectory(results, r.run_id)
            panels.setdefault(label, {})[int(r.seed)] = traj[["x", "y"]].to_numpy(float)
            truth.setdefault(int(r.seed), traj[["true_x", "true_y"]].to_numpy(float))
    n = max(1, len(panels))
    rows = -(-n // 4)
    cols = -(-n // rows)  # rows as full as they can be: 5 panels as 3 + 2, not 4 + 1
    if getattr(arena, "from_log", False):  # a robot's log: its setup's bounds, no world
        x0, y0, x1, y1 = arena.setup.bounds
        ratio = (x1 - x0) / (y1 - y0)
    else:
        world = getattr(arena, "world", None) or parse_spec(arena.spec).world  # a spec or an episode
        ratio = world.width / world.height
    # tall enough for the equal-aspect panels, their two-line titles and the legend below
    fig = new_figure(3.3 * cols + 0.4, rows * (2.8 / ratio + 1.2) + 0.8)
    titles = {e: f"{e}\n({groups.get(e, '?')})" for e in panels}
    plot_trajectory_panels(
        fig, arena, panels, truth=truth, highlight=seed, breaks=kidnap_steps(results, scenario),
        colors=colors, titles=titles, ncols=cols,
    )
    fig.suptitle(f"{title}: trajectories of every seed (seed {seed} highlighted)")
    return (fig if path is None else save_figure(fig, path)), ""


def scenario_figures(results: Path, runs: pd.DataFrame, scenario: str, title: str,
                      figures: Path, colors, groups) -> tuple[Path, Path | None, str]:
    """The error and trajectory figures of one scenario (a pool task of :func:`report_figures`):
    their paths, and the note of a trajectory figure skipped."""
    stem = slug(title)
    errors = error_figure(results, scenario, title, figures / f"errors_{stem}.png", colors, groups)
    path, note = trajectory_figure(results, runs, scenario, title,
                                    figures / f"trajectories_{stem}.png", colors, groups)
    return errors, path, note
