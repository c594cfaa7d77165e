"""The command line's work from Python (for notebooks): compare, load, draw, report, gate.

Each function does what its command does, without printing, and returns what a notebook works
with: :func:`compare` runs a comparison into a results folder (resuming finished runs) and
returns its runs as a :class:`pandas.DataFrame` (the columns of ``runs.csv``);
:func:`load_results` reads a results folder; :func:`draw` returns one report figure as a
:class:`matplotlib.figure.Figure`; :func:`report` writes the HTML and Markdown report;
:func:`gate` compares a results folder with a regression baseline. Bad input raises the one-line
``ValueError`` the command line prints. ``docs/api_example.py`` runs each of them.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

__all__ = ["FIGURES", "GateResult", "compare", "draw", "gate", "load_results", "report"]

#: The figures :func:`draw` makes (those of the report).
FIGURES = ("summary", "errors", "trajectories")


def compare(
    scenarios: Sequence[str] | None = None,
    estimators: Sequence[str] | None = None,
    *,
    seeds: int = 2,
    out: str | os.PathLike | None = None,
    families: Sequence[str] | None = None,
    split: str = "test",
    worlds: int = 20,
    appearances: Sequence[str] | None = None,
    cameras: Sequence[str] | None = None,
    workers: int | None = None,
    cache: str | os.PathLike | None = None,
    progress: bool = False,
) -> pd.DataFrame:
    """Run ``ratslam2 compare``: every (estimator, scenario, seed), resuming finished runs.

    Parameters are the command's options (``scenarios`` None and no ``families``: the default
    scenarios; ``estimators`` None: the default estimators where each has its sensors; ``out``
    None: ``results/compare``, or ``results/logs`` for recorded data only). The family tables
    (``OUT/families*.{md,tex,csv}``) are written as the command writes them.

    Returns
    -------
    pandas.DataFrame
        The runs asked for, one row per run (the columns of ``OUT/runs.csv``).
    """
    from analysis.commands.compare import plan
    from analysis.report.document import record_order
    from analysis.report.family_tables import family_runs, write_family_tables
    from analysis.run.runner import run_many

    todo = plan(scenarios, estimators, families=families, split=split, worlds=worlds, seeds=seeds,
                appearances=None if appearances is None else list(appearances),
                cameras=None if cameras is None else list(cameras))
    folder = Path(out) if out is not None else todo.out
    table = run_many(list(todo.specs), folder, workers=workers, progress=progress,
                     cache_dir=None if cache is None else Path(cache))
    record_order(folder, todo.labels, todo.scenarios)
    if len(family_runs(table)):
        write_family_tables(table, folder, estimators=list(todo.labels))
    return table.reset_index(drop=True)


def load_results(results: str | os.PathLike) -> pd.DataFrame:
    """``RESULTS/runs.csv`` as a DataFrame (every finished run in the folder)."""
    from analysis.run.results import load_runs

    return load_runs(results)


def draw(results: str | os.PathLike, figure: str = "summary", scenario: str | None = None):
    """One of the report's figures of a results folder, as a matplotlib Figure.

    ``figure`` is ``summary`` (ATE and final error of every run on the fixed scenarios),
    ``errors`` (x, y, θ error over time of ``scenario``, one column per sensing group) or
    ``trajectories`` (``scenario``'s estimates over the arena, one panel per estimator).
    Colours are the estimators' own (:mod:`analysis.report.plots.styles`). No pyplot state is touched:
    show it with ``IPython.display.display(fig)``, save it with ``fig.savefig(path)``.
    """
    from analysis.evaluate import groups as sensing
    from analysis.report.document import estimator_order
    from analysis.report.figures import scenario_labels, summary_figure
    from analysis.report.plots.styles import estimator_colors
    from analysis.report.scenario_figures import error_figure, trajectory_figure
    from analysis.run.rows import family_runs

    if figure not in FIGURES:
        raise ValueError(f"figure must be one of {', '.join(FIGURES)}, got {figure!r}")
    results = Path(results)
    runs = load_results(results)
    order = estimator_order(runs, results)
    colors = estimator_colors(order)
    labels = scenario_labels(runs["scenario"])
    if figure == "summary":
        fixed = runs[~runs["scenario"].isin(set(family_runs(runs)["scenario"]))]
        if fixed.empty:
            raise ValueError(f"{results}: no runs on fixed scenarios to summarise")
        return summary_figure(fixed, labels, order, colors, None)
    known = list(dict.fromkeys(map(str, runs["scenario"])))
    if scenario not in known:
        raise ValueError(f"scenario must be one of the folder's: {', '.join(known)}; got {scenario!r}")
    groups = sensing.estimator_groups(runs, order)
    title = labels.get(scenario, scenario)
    if figure == "errors":
        return error_figure(results, scenario, title, None, colors, groups)
    fig, note = trajectory_figure(results, runs, scenario, title, None, colors, groups)
    if fig is None:
        raise ValueError(f"{scenario}: {note}")
    return fig


def report(results: str | os.PathLike, out: str | os.PathLike | None = None, *,
           title: str | None = None) -> dict[str, Path]:
    """Write ``ratslam2 report``'s HTML and Markdown pages; return their paths (``html``,
    ``markdown``, the table files and ``figures``)."""
    from analysis.report.document import build_report

    return build_report(results, out, title=title)


@dataclass(frozen=True)
class GateResult:
    """The outcome of :func:`gate`: ``passed``, and every check (one row per estimator, scenario
    and metric, with its ``status``) as a DataFrame."""

    passed: bool
    checks: pd.DataFrame


def gate(results: str | os.PathLike, baseline: str | os.PathLike, *, tolerance: float = 0.05,
         allow_new: bool = False) -> GateResult:
    """Run ``ratslam2 regress RESULTS --baseline FILE``: compare the folder's means with the
    baseline's; passed when no check is failing (:data:`analysis.gate.regress.FAILING`)."""
    from analysis.gate.regress import FAILING, Tolerance, read_baseline
    from analysis.gate.regress import compare as compare_with

    checks = compare_with(load_results(results), read_baseline(baseline),
                          Tolerance(relative=tolerance), allow_new=allow_new)
    return GateResult(not checks["status"].isin(FAILING).any(), checks)
