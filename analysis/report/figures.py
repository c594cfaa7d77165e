"""The figures of the report (:mod:`analysis.report.document`), each with its caption and a note on how to
read it.

:func:`report_figures` makes, from a results folder: the summary figure of the fixed scenarios
(every seed's value of each metric the registry shows in a ``figure``, :mod:`analysis.evaluate.registry`,
per estimator, :func:`analysis.report.plots.summary.plot_metric_strip`);
one figure per scenario family and split (every world's mean, a box over worlds and the 95 %
nested bootstrap interval of :func:`analysis.report.family_tables.summarise_families`); per fixed
scenario, and for the first world of each family, the x, y and heading error over time and the
trajectories (:mod:`analysis.report.scenario_figures`);
and the belief heat maps of runs that saved one. Scenarios are named by their spec's ``name``
(:func:`scenario_labels`); figure files by :func:`ratslam2.core.paths.slug` of that name. Figures are
:class:`matplotlib.figure.Figure` objects: no pyplot state or GUI backend is touched.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.evaluate import registry
from analysis.report.plots.styles import estimator_colors
from analysis.report.scenario_figures import (
    HOW_ERRORS,
    HOW_TRAJECTORIES,
    new_figure,
    scenario_figures,
)
from analysis.run.io import save_figure
from analysis.run.pool import map_calls
from analysis.run.rows import family_runs
from ratslam2.core.paths import slug

__all__ = ["ReportFigure", "report_figures", "scenario_labels", "summary_figure", "summary_sets"]


@dataclass(frozen=True)
class ReportFigure:
    """A figure of the report: its section heading, caption, reading note and PNG file."""

    section: str
    caption: str
    how_to_read: str
    path: Path


_HOW_SUMMARY = (
    "How to read this: one panel per scenario and metric; one row per estimator (the order of "
    "the comparison); each dot is one seed's run, the black diamond the mean over seeds. Lower "
    "is better. The value axis turns logarithmic when the values span more than a decade."
)
_HOW_FAMILY = (
    "How to read this: one row per estimator; each dot is one world's mean over its seeds, the "
    "grey box the quartiles over worlds (with three worlds or more), the black bar and diamond "
    "the mean over worlds with its 95 % nested bootstrap interval (the family table's numbers). "
    "Lower is better; rows that overlap are not told apart by these worlds."
)
_HOW_BELIEF = (
    "How to read this: the estimator's belief over position at a few steps (brighter is more "
    "probable); + is the true position, x the estimate."
)


def scenario_labels(scenarios: Sequence[str]) -> dict[str, str]:
    """Scenario -> the name shown: a spec file's ``name``, an episode file's stem, else itself.

    A name two different scenarios would share keeps the scenario as given instead.
    """
    from scenarios.spec_io import load_spec

    names: dict[str, str] = {}
    for scenario in dict.fromkeys(map(str, scenarios)):
        name = scenario
        if scenario.endswith(".toml"):
            try:
                name = load_spec(scenario).name
            except (ValueError, OSError):
                name = Path(scenario).stem
        elif scenario.endswith(".npz"):
            name = Path(scenario).stem
        names[scenario] = name
    counts = pd.Series(list(names.values())).value_counts()
    return {s: (n if counts[n] == 1 or n == s else s) for s, n in names.items()}


def summary_figure(runs: pd.DataFrame, labels: Mapping[str, str], order, colors, path: Path):
    from analysis.report.plots.summary import metric_label, plot_metric_strip

    scenarios = list(dict.fromkeys(runs["scenario"]))
    metrics = [m.column for m in registry.shown("figure")]
    estimators = [e for e in order if e in set(runs["estimator"])]
    cols = len(scenarios)
    fig = new_figure(min(16.0, 2.6 * cols + 2.2), len(metrics) * (0.32 * len(estimators) + 1.3))
    axes = fig.subplots(len(metrics), cols, squeeze=False)
    for j, scenario in enumerate(scenarios):
        sel = runs[runs["scenario"] == scenario]
        for i, metric in enumerate(metrics):
            values = {
                e: pd.to_numeric(sel.loc[sel["estimator"] == e, metric], errors="coerce").to_numpy()
                for e in estimators
            }
            means = {e: (float(np.nanmean(v)) if np.isfinite(v).any() else np.nan, np.nan, np.nan)
                     for e, v in values.items()}
            plot_metric_strip(
                axes[i, j], values, intervals=means, colors=colors,
                xlabel=metric_label(metric), ticklabels=j == 0,
                title=labels.get(scenario, scenario) if i == 0 else None,
            )
    fig.suptitle("Fixed scenarios: every seed (dots) and the mean over seeds (diamond)")
    return fig if path is None else save_figure(fig, path)


def summary_sets(runs: pd.DataFrame) -> list[list[str]]:
    """The fixed scenarios of ``runs`` grouped by the set of estimators run on them (in order of
    appearance), so a summary figure has no rows of estimators that did not run there."""
    sets: dict[frozenset, list[str]] = {}
    for scenario, block in runs.groupby("scenario", sort=False):
        sets.setdefault(frozenset(map(str, block["estimator"])), []).append(str(scenario))
    return list(sets.values())


def _family_figures(runs: pd.DataFrame, families: pd.DataFrame, order, colors, figures: Path):
    from analysis.report.plots.summary import metric_label, plot_metric_strip

    fam = family_runs(runs)
    out = []
    metrics = [m.column for m in registry.shown("figure")]
    for (family, split), block in fam.groupby(["family", "split"], sort=True):
        estimators = [e for e in order if e in set(block["estimator"])]
        rows = families[(families["family"] == family) & (families["split"] == split)
                        & ~families["floor"].astype(bool)].set_index("estimator")
        fig = new_figure(11, 0.34 * len(estimators) + 1.6)
        axes = fig.subplots(1, len(metrics), squeeze=False)[0]
        for j, metric in enumerate(metrics):
            per_world = (
                block.assign(v=pd.to_numeric(block[metric], errors="coerce"))
                .groupby(["estimator", "world"])["v"].mean()
            )
            values = {e: per_world.loc[e].to_numpy() if e in per_world.index.get_level_values(0)
                      else np.empty(0) for e in estimators}
            intervals = {e: tuple(rows.loc[e, [f"{metric}_mean", f"{metric}_low", f"{metric}_high"]])
                         for e in estimators if e in rows.index}
            plot_metric_strip(
                axes[j], values, intervals=intervals, box=True, colors=colors,
                xlabel=metric_label(metric) + ", mean over seeds per world",
                ticklabels=j == 0,
            )
        n_worlds = int(block["world"].nunique())
        name = f"{family} ({split})"
        fig.suptitle(f"Family {name}: distribution over {n_worlds} worlds")
        out.append((name, save_figure(fig, figures / f"family_{slug(f'{family}-{split}')}.png")))
    return out


def _belief_figures(results: Path, runs: pd.DataFrame, labels, figures: Path):
    """For each run recorded with ``compare --record-belief`` whose belief is a grid (RatSLAM
    2.0's decoded x-y marginal): the belief before and after each kidnap and at the end."""
    from analysis.report.plots.errors import kidnap_steps
    from analysis.report.plots.summary import plot_belief
    from analysis.run.belief_recording import BELIEF_FILE, load_belief
    from analysis.run.results import load_trajectory

    out = []
    for run_id, label, scenario in zip(runs["run_id"], runs["estimator"], runs["scenario"]):
        source = results / "runs" / str(run_id) / BELIEF_FILE
        if not source.is_file():
            continue
        recorded = load_belief(source)
        if recorded.kind != "grid":
            continue  # particles and Gaussians are shown by `ratslam2 animate`
        n = recorded.n_steps
        kidnaps = [int(k) for k in kidnap_steps(results, scenario) if 0 < int(k) < n]
        steps = sorted({s for k in kidnaps for s in (k - 1, min(n - 1, k + 10))} | {n - 1})[:6]
        traj = load_trajectory(results, run_id).set_index("step")
        fig = new_figure(4.2 * len(steps), 4.2)
        axes = np.atleast_1d(fig.subplots(1, len(steps)))
        for ax, step in zip(axes, steps):
            belief = recorded.at(step)
            if belief is None:
                ax.set_axis_off()
                continue
            xe, ye = belief.x_edges, belief.y_edges
            mass = belief.density * np.outer(np.diff(ye), np.diff(xe))
            row = traj.loc[step] if step in traj.index else None
            plot_belief(
                ax, mass, (xe[0], ye[0], xe[-1], ye[-1]), step=step,
                truth=None if row is None else (row["true_x"], row["true_y"]),
                estimate=None if row is None else (row["x"], row["y"]),
            )
        name = f"{label} on {labels.get(scenario, scenario)}"
        fig.suptitle(f"{name}: decoded x-y belief before and after each kidnap, and at the end")
        out.append((name, save_figure(fig, figures / f"belief_{slug(str(run_id))}.png")))
    return out


def _example_scenarios(runs: pd.DataFrame) -> list[str]:
    """The fixed scenarios, then the lowest world of each (family, split), in order of appearance."""
    fam = family_runs(runs)
    on_worlds = set(fam["scenario"])
    fixed = [s for s in dict.fromkeys(map(str, runs["scenario"])) if s not in on_worlds]
    firsts = [
        str(block.sort_values("world")["scenario"].iloc[0])
        for _, block in fam.groupby(["family", "split"], sort=True)
    ]
    return fixed + firsts


def _figure_failure(fn, args, exc: BaseException) -> Exception:
    """A pool task's exception as raised in this process (its message names the scenario)."""
    return ValueError(f"figures of scenario {args[2]!r}: {exc}")


def report_figures(
    results: Path,
    runs: pd.DataFrame,
    order: Sequence[str],
    groups: Mapping[str, str],
    families: pd.DataFrame | None,
    figures: Path,
    progress=None,
    workers: int | None = None,
) -> tuple[list[ReportFigure], list[str]]:
    """Every figure of the report, written under ``figures``, and notes on figures skipped.

    ``order`` is the estimators' order, ``groups`` their sensing groups, ``families`` the family
    summary (None without runs on drawn worlds); each estimator has its colour of
    :mod:`analysis.report.plots.styles`, the same in every figure and report. ``progress``, when
    given, is called with each figure's section heading once it is written. ``workers``
    processes (None: one per core, at most one per example scenario; 1: this process) draw the
    example scenarios' figures.
    """
    labels = scenario_labels(runs["scenario"])
    colors = estimator_colors(order)  # fixed per label: the same in every report
    out: list[ReportFigure] = []
    notes: list[str] = []

    def add(figure: ReportFigure) -> None:
        out.append(figure)
        if progress is not None:
            progress(figure.section)

    on_worlds = set(family_runs(runs)["scenario"])
    fixed = runs[~runs["scenario"].isin(on_worlds)]
    sets = summary_sets(fixed) if len(fixed) else []
    for k, scenarios in enumerate(sets):
        name = "fixed scenarios" if len(sets) == 1 else ", ".join(labels.get(x, x) for x in scenarios)
        add(ReportFigure(
            f"Summary: {name}", "ATE and final error of every run, per scenario and "
            "estimator.", _HOW_SUMMARY,
            summary_figure(fixed[fixed["scenario"].isin(scenarios)], labels, order, colors,
                            figures / ("summary.png" if k == 0 else f"summary-{k + 1}.png"))))
    if families is not None and len(families):
        for name, path in _family_figures(runs, families, order, colors, figures):
            add(ReportFigure(
                f"Family {name}: distribution over worlds",
                f"ATE and final error per world of the family {name}.", _HOW_FAMILY, path))
    examples = _example_scenarios(runs)
    # Each example's two figures are drawn in a process of their own (most of a report's time is
    # matplotlib drawing them); the figures are the same as drawn one after another.
    drawn = map_calls(
        scenario_figures,
        [(results, runs, scenario, labels.get(scenario, scenario), figures, colors, groups)
         for scenario in examples],
        None, workers, failure=_figure_failure)
    for scenario, (errors_path, path, note) in zip(examples, drawn):
        title = labels.get(scenario, scenario)
        example = " (the family's first world, as an example)" if scenario in on_worlds else ""
        add(ReportFigure(
            f"{title}: error per axis", f"Absolute error in x, y (m) and θ (°) per step{example}.",
            HOW_ERRORS, errors_path))
        if path is not None:
            add(ReportFigure(
                f"{title}: trajectories",
                f"Estimated and true trajectories over the arena{example}.", HOW_TRAJECTORIES,
                path))
        elif note:
            notes.append(f"{title}: {note}")
    for name, path in _belief_figures(results, runs, labels, figures):
        add(ReportFigure(f"Belief: {name}", f"Decoded x-y belief of {name}.",
                                _HOW_BELIEF, path))
    return out, notes
