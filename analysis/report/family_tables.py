"""Tables over scenario families: intervals over worlds, kidnaps by landing, robustness counts.

Runs on drawn worlds (``runs.csv`` rows whose ``family`` is set, see
:func:`analysis.run.rows.world_fields`) are grouped by (family, split). Per estimator the table
shows the mean over worlds of the metrics :mod:`analysis.evaluate.registry` shows in the
``family`` table (ATE, heading RMSE, final error) with a 95 % nested bootstrap interval
(:func:`analysis.evaluate.stats.nested_bootstrap_mean`: worlds resampled, seeds inside them), the
kidnap recovery rate with its Wilson interval, the kidnaps by where they landed
(:mod:`analysis.evaluate.kidnaps`, :data:`LANDING_HEADERS`), and the robustness counts it shows
(``count``: false jumps, false relocalisations, divergences: the total over runs and the runs
with at least one). Grouped by sensing (:mod:`analysis.evaluate.groups`): each group's rows with
dead reckoning repeated as its floor, best marked within a family, split and group. Markdown,
LaTeX (booktabs) and CSV (:mod:`analysis.report.render`).

:func:`write_family_tables` writes this table and the paired comparison
(:mod:`analysis.report.paired_tables`, whose names are importable from here too), with the
line of :func:`power_notes` where a family has too few worlds for a verdict.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.evaluate import groups as sensing
from analysis.evaluate import registry, stats
from analysis.report.paired_tables import (
    RECOVERY_METRIC,
    group_pairs,
    paired_display_table,
    paired_table,
    paired_to_latex,
    paired_to_markdown,
    power_notes,
)
from analysis.report.render import (
    decimals,
    family_label,
    grouped_markdown,
    latex_table,
    mark_best,
    merge_group,
    row_label,
)
from analysis.run.io import atomic_write_text
from analysis.run.rows import family_runs, numbers, with_world_columns

__all__ = [
    "BOOTSTRAP_SEED",
    "LANDING_HEADERS",
    "LANDING_COLUMNS",
    "summarise_families",
    "family_display_table",
    "family_to_markdown",
    "family_to_latex",
    "write_family_tables",
    # the paired table (analysis.report.paired_tables) and the world columns (analysis.run.rows),
    # which the family tables are written and read with
    "RECOVERY_METRIC",
    "group_pairs",
    "paired_table",
    "paired_display_table",
    "paired_to_markdown",
    "paired_to_latex",
    "power_notes",
    "with_world_columns",
    "family_runs",
]

#: Seed of the bootstrap generator of the written tables (so a table is reproducible).
BOOTSTRAP_SEED = 0

_LANDING_METRICS = {"visited": "kidnaps_visited_recovered", "after": "steps_after_familiar_visited",
                    "unvisited": "kidnaps_unvisited_recovered", "wrong": "unvisited_relocalisations"}

#: Kidnap columns by landing kind (:mod:`analysis.evaluate.kidnaps`) of the family table, headed
#: by their registry labels: visited landings recovered (``k/n, rate [low, high]``), the median
#: over runs of the mean steps after the first familiar view of the visited landings recovered
#: (``steps_after_familiar_visited``; a run holds one or two kidnaps), unvisited landings
#: recovered once back on familiar ground (``k/n``) and the relocalisation flags raised in
#: unvisited ground.
LANDING_HEADERS: dict[str, str] = {
    key: registry.by_column()[column].label for key, column in _LANDING_METRICS.items()
}


def summarise_families(
    runs: pd.DataFrame, rng: np.random.Generator, estimators: Sequence[str] | None = None
) -> pd.DataFrame:
    """One row per (family, split, estimator) of the family runs in ``runs``.

    Returns
    -------
    pandas.DataFrame
        ``family, split, estimator, n_worlds, n_runs``; per metric the registry shows in the
        ``family`` table (:mod:`analysis.evaluate.registry`) ``<m>_mean, <m>_low, <m>_high``;
        ``kidnaps, kidnaps_recovered, recovery_rate, recovery_low, recovery_high``; the
        :data:`LANDING_COLUMNS`; per count it shows (``count``) ``<c>`` (total), ``<c>_runs`` (runs with one or more) and ``<c>_n`` (runs that report
        it). Families and splits sorted, estimators in the order of ``estimators`` (default:
        sorted).

    Notes
    -----
    One seed is drawn from ``rng`` and every row's bootstrap restarts from it (common random
    numbers), so two estimators with the same results get the same interval.
    """
    fam = family_runs(runs)
    interval, counts = [m.column for m in registry.shown("family")], registry.shown("count")
    names = list(dict.fromkeys([*(estimators or []), *map(str, fam["estimator"])]))
    rank = {e: i for i, e in enumerate(names)}
    common = int(rng.integers(2**63))  # one stream for every row: equal data, equal interval
    rows = []
    for (family, split), block in fam.groupby(["family", "split"], sort=True):
        for estimator in sorted(set(block["estimator"]), key=lambda e: (rank.get(e, len(rank)), e)):
            group = block[block["estimator"] == estimator]
            row: dict[str, object] = {
                "family": family, "split": split, "estimator": estimator,
                "n_worlds": int(group["world"].nunique()), "n_runs": len(group),
            }
            for metric in interval:
                values = numbers(group, metric)
                ci = stats.nested_bootstrap_mean(values.to_numpy(), group["world"].to_numpy(),
                                                 np.random.default_rng(common))
                row.update({f"{metric}_mean": ci.value, f"{metric}_low": ci.low,
                            f"{metric}_high": ci.high})
            n = int(numbers(group, "kidnaps").fillna(0).sum())
            k = int(numbers(group, "kidnaps_recovered").fillna(0).sum())
            rate = stats.wilson_interval(k, n)
            row.update({"kidnaps": n, "kidnaps_recovered": k, "recovery_rate": rate.value,
                        "recovery_low": rate.low, "recovery_high": rate.high})
            row.update(_landings(group))
            for count in (m.column for m in counts):
                reported = numbers(group, count).dropna()
                row[count] = float(reported.sum()) if len(reported) else math.nan
                row[f"{count}_runs"] = int((reported > 0).sum())
                row[f"{count}_n"] = int(len(reported))
            rows.append(row)
    columns = ["family", "split", "estimator", "n_worlds", "n_runs"]
    for metric in interval:
        columns += [f"{metric}_mean", f"{metric}_low", f"{metric}_high"]
    columns += ["kidnaps", "kidnaps_recovered", "recovery_rate", "recovery_low", "recovery_high"]
    columns += LANDING_COLUMNS
    for count in (m.column for m in counts):
        columns += [count, f"{count}_runs", f"{count}_n"]
    summary = pd.DataFrame(rows, columns=columns)
    return sensing.expand_groups(summary, sensing.estimator_groups(fam, names), ["family", "split"])


#: The kidnap columns by landing kind (:mod:`analysis.evaluate.kidnaps`) of :func:`summarise_families`.
LANDING_COLUMNS = ["kidnaps_visited", "kidnaps_visited_recovered", "visited_rate", "visited_low",
                   "visited_high", "visited_steps_median", "kidnaps_unvisited",
                   "kidnaps_unvisited_recovered", "unvisited_relocalisations", "unvisited_false_jumps"]


def _landings(group: pd.DataFrame) -> dict[str, float]:
    """Visited landings recovered (with a Wilson interval), the median over runs of their mean
    steps after the first familiar view, and the unvisited landings' recoveries, relocalisation
    flags and false jumps; NaN where no run was scored by landing."""
    def total(column):
        return float(numbers(group, column).sum(min_count=1))

    n, k = total("kidnaps_visited"), total("kidnaps_visited_recovered")
    rate = stats.wilson_interval(int(k), int(n)) if n > 0 else None
    after = numbers(group, "steps_after_familiar_visited").dropna()
    return {
        "kidnaps_visited": n, "kidnaps_visited_recovered": k,
        "visited_rate": rate.value if rate else math.nan,
        "visited_low": rate.low if rate else math.nan,
        "visited_high": rate.high if rate else math.nan,
        "visited_steps_median": float(after.median()) if len(after) else math.nan,
        **{c: total(c) for c in ("kidnaps_unvisited", "kidnaps_unvisited_recovered",
                                 "unvisited_relocalisations", "unvisited_false_jumps")},
    }


def _interval_text(value: float, low: float, high: float) -> str:
    if not math.isfinite(value):
        return "–"
    d = decimals(value)
    return f"{value:.{d}f} [{low:.{d}f}, {high:.{d}f}]"


def family_display_table(summary: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Formatted cells and 'best' marks of :func:`summarise_families` output.

    Columns ``Family, Estimator, Worlds, Runs``, one per metric shown in the ``family`` table
    (``mean [low, high]``), ``Kidnaps recovered`` (``k/n, rate [low, high]``), the
    :data:`LANDING_HEADERS` and one per ``count`` (``total in runs-with-any/runs``), each headed
    by its registry label (:mod:`analysis.evaluate.registry`).
    Best: the lowest mean, the highest rate, the fewest per run, within a (family, split) and,
    where ``summary`` has a ``group`` column, a sensing group (then ``Group`` comes first and
    the floor rows read ``<label> (floor)``).
    """
    summary = summary.reset_index(drop=True)
    grouped = "group" in summary.columns
    interval, counts = registry.shown("family"), registry.shown("count")
    recovered = registry.by_column()["kidnaps_recovered"].label
    headers = ["Group"] * grouped + ["Family", "Estimator", "Worlds", "Runs"]
    headers += [m.label for m in interval]
    headers += [recovered] + list(LANDING_HEADERS.values()) + [m.label for m in counts]
    cells = pd.DataFrame("", index=summary.index, columns=headers)
    best = pd.DataFrame(False, index=summary.index, columns=headers)
    if grouped:
        cells["Group"] = summary["group"].astype(str)
    cells["Family"] = [family_label(f, s) for f, s in zip(summary["family"], summary["split"])]
    floor = summary["floor"] if "floor" in summary.columns else [False] * len(summary)
    cells["Estimator"] = [row_label(e, f) for e, f in zip(summary["estimator"], floor)]
    cells["Worlds"] = summary["n_worlds"].astype(int).astype(str)
    cells["Runs"] = summary["n_runs"].astype(int).astype(str)
    keys = ["group", "family", "split"] if grouped else ["family", "split"]
    groups = [list(i) for i in summary.groupby(keys, sort=False).groups.values()]
    for metric in interval:
        c = metric.column
        cells[metric.label] = [_interval_text(v, lo, hi) for v, lo, hi in zip(
            summary[f"{c}_mean"], summary[f"{c}_low"], summary[f"{c}_high"])]
        mark_best(best, metric.label, groups, summary[f"{c}_mean"].to_numpy(dtype=float),
                  metric.better or "lower")
    rate = summary["recovery_rate"].to_numpy(dtype=float)
    cells[recovered] = [
        f"{k}/{n}, {_interval_text(r, lo, hi)}" if n > 0 else "–"
        for k, n, r, lo, hi in zip(summary["kidnaps_recovered"], summary["kidnaps"], rate,
                                   summary["recovery_low"], summary["recovery_high"])
    ]
    mark_best(best, recovered, groups, rate, "higher")
    _landing_cells(summary, cells, best, groups)
    for metric in counts:
        count, header = metric.column, metric.label
        total = summary[count].to_numpy(dtype=float)
        cells[header] = [
            f"{int(t)} in {r}/{n}" if math.isfinite(t) else "–"
            for t, r, n in zip(total, summary[f"{count}_runs"], summary[f"{count}_n"])
        ]
        with np.errstate(invalid="ignore", divide="ignore"):
            per_run = total / summary[f"{count}_n"].to_numpy(dtype=float)
        mark_best(best, header, groups, per_run, metric.better or "lower")
    return cells, best


def _count(v: float) -> str:
    return str(int(v)) if math.isfinite(v) else "–"


def _landing_cells(summary: pd.DataFrame, cells: pd.DataFrame, best: pd.DataFrame, groups) -> None:
    """Fill the :data:`LANDING_HEADERS` cells (``–`` where the runs were not scored by landing)."""
    h = LANDING_HEADERS
    vn, vk = summary["kidnaps_visited"], summary["kidnaps_visited_recovered"]
    cells[h["visited"]] = [
        f"{_count(k)}/{_count(n)}, {_interval_text(r, lo, hi)}" if n > 0 else "–"
        for k, n, r, lo, hi in zip(vk, vn, summary["visited_rate"], summary["visited_low"],
                                   summary["visited_high"])]
    mark_best(best, h["visited"], groups, summary["visited_rate"].to_numpy(dtype=float), "higher")
    median = summary["visited_steps_median"].to_numpy(dtype=float)
    cells[h["after"]] = [f"{v:g}" if math.isfinite(v) else "–" for v in median]
    mark_best(best, h["after"], groups, median, "lower")
    un = summary["kidnaps_unvisited"]
    cells[h["unvisited"]] = [f"{_count(k)}/{_count(n)}" if n > 0 else "–"
                             for k, n in zip(summary["kidnaps_unvisited_recovered"], un)]
    cells[h["wrong"]] = [_count(v) if n > 0 else "–"
                         for v, n in zip(summary["unvisited_relocalisations"], un)]


def family_to_markdown(summary: pd.DataFrame) -> str:
    """The family summary as Markdown (best values bold)."""
    return grouped_markdown(*family_display_table(summary), "Family")


def family_to_latex(summary: pd.DataFrame, caption: str | None = None, label: str | None = None) -> str:
    """The family summary as a booktabs table, one block per (family, split)."""
    cells, best = merge_group(*family_display_table(summary), "Family")
    return latex_table(cells, best, group="Family", caption=caption, label=label)


def write_family_tables(
    runs: pd.DataFrame,
    out_dir: str | os.PathLike,
    stem: str = "families",
    estimators: Sequence[str] | None = None,
    seed: int = BOOTSTRAP_SEED,
) -> dict[str, Path]:
    """Write ``<stem>.{md,tex,csv}`` and ``<stem>-paired.{md,tex,csv}``; return their paths.

    The bootstrap draws from ``numpy.random.default_rng(seed)``. Nothing is written (an empty
    dict) when ``runs`` holds no run on a drawn world.
    """
    if family_runs(runs).empty:
        return {}
    rng = np.random.default_rng(seed)
    summary = summarise_families(runs, rng, estimators)
    paired = paired_table(runs, rng, estimators)
    out = Path(out_dir)

    def csv(frame: pd.DataFrame) -> str:
        return frame.to_csv(index=False, float_format="%.10g")

    notes = "".join(f"\n*{line}*\n" for line in power_notes(paired))
    return {
        "family_markdown": atomic_write_text(out / f"{stem}.md", family_to_markdown(summary) + notes),
        "family_latex": atomic_write_text(out / f"{stem}.tex", family_to_latex(summary)),
        "family_csv": atomic_write_text(out / f"{stem}.csv", csv(summary)),
        "paired_markdown": atomic_write_text(out / f"{stem}-paired.md",
                                             paired_to_markdown(paired) + notes),
        "paired_latex": atomic_write_text(out / f"{stem}-paired.tex", paired_to_latex(paired)),
        "paired_csv": atomic_write_text(out / f"{stem}-paired.csv", csv(paired)),
    }
