"""Tables over scenario families: intervals over worlds, robustness counts, paired comparisons.

Runs on drawn worlds (``runs.csv`` rows whose ``family`` is set, see
:func:`analysis.run.results.world_fields`) are grouped by (family, split). Per estimator the table
shows the mean over worlds of ATE, heading RMSE and final error with a 95 % nested bootstrap
interval (:func:`analysis.evaluate.stats.nested_bootstrap_mean`: worlds resampled, seeds inside them), the
kidnap recovery rate with its Wilson interval, and the robustness counts of
:func:`analysis.evaluate.metrics.robustness` (false jumps, false relocalisations, divergences: the total
over runs and the runs with at least one). The paired table compares every pair of estimators on
the worlds both ran (:func:`analysis.evaluate.stats.paired_comparison`) and says "A beats B" only where
the interval excludes zero and the Holm-corrected Wilcoxon p-value is below 0.05. Markdown,
LaTeX (booktabs) and CSV, rendered as :mod:`analysis.report.tables` renders the per-scenario tables.

Both tables are grouped by sensing (:mod:`analysis.evaluate.groups`): the summary lays each group's rows
out with dead reckoning repeated as its floor (best marked within a family, split and group),
and the paired table compares the members of one group with each other and each member with the
floor, never an estimator with one of another group; the Holm correction is over the pairs of
one (family, split, group, metric). Where a (family, split) has kidnaps, the per-run kidnap
recovery rate (:data:`RECOVERY_METRIC`, recovered / kidnaps) is compared beside ATE. The kidnaps
are also shown by where they landed (:mod:`analysis.evaluate.kidnaps`, :data:`LANDING_HEADERS`).

Where a family has too few worlds for any verdict (:func:`analysis.evaluate.stats.worlds_for_verdict`),
the verdict reads "too few worlds" and :func:`power_notes` gives one line per (family, split)
saying so and how many worlds would be needed; the written tables carry that line.
"""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.evaluate import groups as sensing
from analysis.evaluate import stats
from analysis.report.tables import _decimals, _label, _merge_group, grouped_markdown, latex_table
from analysis.run.io import atomic_write_text
from analysis.run.results import WORLD_COLUMNS, world_fields

__all__ = [
    "BOOTSTRAP_SEED",
    "FAMILY_METRICS",
    "COUNTS",
    "LANDING_HEADERS",
    "LANDING_COLUMNS",
    "PAIRED_METRICS",
    "RECOVERY_METRIC",
    "group_pairs",
    "with_world_columns",
    "family_runs",
    "summarise_families",
    "family_display_table",
    "paired_table",
    "paired_display_table",
    "family_to_markdown",
    "family_to_latex",
    "paired_to_markdown",
    "paired_to_latex",
    "power_notes",
    "write_family_tables",
]

#: Seed of the bootstrap generator of the written tables (so a table is reproducible).
BOOTSTRAP_SEED = 0

#: runs.csv column -> (header with unit, better direction) of the metrics shown with intervals.
FAMILY_METRICS: dict[str, tuple[str, str]] = {
    "ate_m": ("ATE (m)", "lower"),
    "heading_rmse_deg": ("Heading RMSE (°)", "lower"),
    "final_error_m": ("Final error (m)", "lower"),
}

#: runs.csv column -> header of the robustness counts (lower is better).
COUNTS: dict[str, str] = {
    "false_jumps": "False jumps",
    "false_relocalisations": "False relocalisations",
    "divergences": "Divergences",
}

#: Kidnap columns by landing kind (:mod:`analysis.evaluate.kidnaps`) of the family table: visited
#: landings recovered (``k/n, rate [low, high]``), the median over runs of the mean steps after
#: the first familiar view of the visited landings recovered (``steps_after_familiar_visited``;
#: a run holds one or two kidnaps), unvisited landings recovered
#: once back on familiar ground (``k/n``) and the relocalisation flags raised in unvisited ground.
LANDING_HEADERS: dict[str, str] = {
    "visited": "Visited recovered",
    "after": "Visited: steps after familiar (median)",
    "unvisited": "Unvisited recovered",
    "wrong": "Wrong relocalisations (unvisited)",
}

#: The metrics of the paired comparison table.
PAIRED_METRICS: tuple[str, ...] = ("ate_m", "final_error_m")

#: The per-run kidnap recovery rate (recovered / kidnaps; NaN without kidnaps), higher is better;
#: compared in the paired table of a (family, split) with kidnaps.
RECOVERY_METRIC = "recovery_rate"

_METRIC_NAMES = {"ate_m": "ATE", "heading_rmse_deg": "Heading RMSE",
                 "final_error_m": "Final error", RECOVERY_METRIC: "Recovery rate"}


def with_world_columns(runs: pd.DataFrame) -> pd.DataFrame:
    """``runs`` with ``family``, ``split`` and ``world`` (derived from ``scenario`` if missing)."""
    if all(c in runs.columns for c in WORLD_COLUMNS):
        out = runs.copy()
    else:
        derived = pd.DataFrame([world_fields(s) for s in runs["scenario"]], index=runs.index)
        out = runs.drop(columns=[c for c in derived.columns if c in runs.columns]).join(derived)
    for column in ("family", "split"):
        out[column] = ["" if pd.isna(v) else str(v) for v in out[column]]
    return out


def family_runs(runs: pd.DataFrame) -> pd.DataFrame:
    """The rows of ``runs`` on drawn worlds (a non-empty ``family``), with the world columns."""
    out = with_world_columns(runs)
    return out[out["family"] != ""].reset_index(drop=True)


def _numbers(frame: pd.DataFrame, column: str) -> pd.Series:
    """``frame[column]`` as floats (NaN where missing or not a number, all NaN without the column)."""
    if column not in frame.columns:
        return pd.Series(np.nan, index=frame.index, dtype=float)
    return pd.to_numeric(frame[column], errors="coerce").astype(float)


def _group_label(family: str, split: str) -> str:
    return f"{family} ({split})" if split else family


def summarise_families(
    runs: pd.DataFrame, rng: np.random.Generator, estimators: Sequence[str] | None = None
) -> pd.DataFrame:
    """One row per (family, split, estimator) of the family runs in ``runs``.

    Returns
    -------
    pandas.DataFrame
        ``family, split, estimator, n_worlds, n_runs``; per :data:`FAMILY_METRICS` key
        ``<m>_mean, <m>_low, <m>_high``; ``kidnaps, kidnaps_recovered, recovery_rate,
        recovery_low, recovery_high``; the :data:`LANDING_COLUMNS`; per :data:`COUNTS` key
        ``<c>`` (total), ``<c>_runs`` (runs with one or more) and ``<c>_n`` (runs that report
        it). Families and splits sorted, estimators in the order of ``estimators`` (default:
        sorted).

    Notes
    -----
    One seed is drawn from ``rng`` and every row's bootstrap restarts from it (common random
    numbers), so two estimators with the same results get the same interval.
    """
    fam = family_runs(runs)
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
            for metric in FAMILY_METRICS:
                values = _numbers(group, metric)
                ci = stats.nested_bootstrap_mean(values.to_numpy(), group["world"].to_numpy(),
                                                 np.random.default_rng(common))
                row.update({f"{metric}_mean": ci.value, f"{metric}_low": ci.low,
                            f"{metric}_high": ci.high})
            n = int(_numbers(group, "kidnaps").fillna(0).sum())
            k = int(_numbers(group, "kidnaps_recovered").fillna(0).sum())
            rate = stats.wilson_interval(k, n)
            row.update({"kidnaps": n, "kidnaps_recovered": k, "recovery_rate": rate.value,
                        "recovery_low": rate.low, "recovery_high": rate.high})
            row.update(_landings(group))
            for count in COUNTS:
                reported = _numbers(group, count).dropna()
                row[count] = float(reported.sum()) if len(reported) else math.nan
                row[f"{count}_runs"] = int((reported > 0).sum())
                row[f"{count}_n"] = int(len(reported))
            rows.append(row)
    columns = ["family", "split", "estimator", "n_worlds", "n_runs"]
    for metric in FAMILY_METRICS:
        columns += [f"{metric}_mean", f"{metric}_low", f"{metric}_high"]
    columns += ["kidnaps", "kidnaps_recovered", "recovery_rate", "recovery_low", "recovery_high"]
    columns += LANDING_COLUMNS
    for count in COUNTS:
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
        return float(_numbers(group, column).sum(min_count=1))

    n, k = total("kidnaps_visited"), total("kidnaps_visited_recovered")
    rate = stats.wilson_interval(int(k), int(n)) if n > 0 else None
    after = _numbers(group, "steps_after_familiar_visited").dropna()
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
    d = _decimals(value)
    return f"{value:.{d}f} [{low:.{d}f}, {high:.{d}f}]"


def _mark_best(best: pd.DataFrame, header: str, groups, scores: np.ndarray, better: str) -> None:
    for idx in groups:
        idx = list(idx)
        values = scores[idx]
        if len(idx) < 2 or not np.isfinite(values).any():
            continue
        if np.isclose(np.nanmin(values), np.nanmax(values), rtol=1e-9, atol=0.0):
            continue
        target = np.nanmin(values) if better == "lower" else np.nanmax(values)
        best.loc[idx, header] = np.isclose(values, target, rtol=1e-9, atol=0.0)


def family_display_table(summary: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Formatted cells and 'best' marks of :func:`summarise_families` output.

    Columns ``Family, Estimator, Worlds, Runs``, one per metric (``mean [low, high]``), ``Kidnaps
    recovered`` (``k/n, rate [low, high]``), the :data:`LANDING_HEADERS` and one per count
    (``total in runs-with-any/runs``).
    Best: the lowest mean, the highest rate, the fewest per run, within a (family, split) and,
    where ``summary`` has a ``group`` column, a sensing group (then ``Group`` comes first and
    the floor rows read ``<label> (floor)``).
    """
    summary = summary.reset_index(drop=True)
    grouped = "group" in summary.columns
    headers = ["Group"] * grouped + ["Family", "Estimator", "Worlds", "Runs"]
    headers += [h for h, _ in FAMILY_METRICS.values()]
    headers += ["Kidnaps recovered"] + list(LANDING_HEADERS.values()) + list(COUNTS.values())
    cells = pd.DataFrame("", index=summary.index, columns=headers)
    best = pd.DataFrame(False, index=summary.index, columns=headers)
    if grouped:
        cells["Group"] = summary["group"].astype(str)
    cells["Family"] = [_group_label(f, s) for f, s in zip(summary["family"], summary["split"])]
    floor = summary["floor"] if "floor" in summary.columns else [False] * len(summary)
    cells["Estimator"] = [_label(e, f) for e, f in zip(summary["estimator"], floor)]
    cells["Worlds"] = summary["n_worlds"].astype(int).astype(str)
    cells["Runs"] = summary["n_runs"].astype(int).astype(str)
    keys = ["group", "family", "split"] if grouped else ["family", "split"]
    groups = [list(i) for i in summary.groupby(keys, sort=False).groups.values()]
    for metric, (header, better) in FAMILY_METRICS.items():
        cells[header] = [_interval_text(v, lo, hi) for v, lo, hi in zip(
            summary[f"{metric}_mean"], summary[f"{metric}_low"], summary[f"{metric}_high"])]
        _mark_best(best, header, groups, summary[f"{metric}_mean"].to_numpy(dtype=float), better)
    rate = summary["recovery_rate"].to_numpy(dtype=float)
    cells["Kidnaps recovered"] = [
        f"{k}/{n}, {_interval_text(r, lo, hi)}" if n > 0 else "–"
        for k, n, r, lo, hi in zip(summary["kidnaps_recovered"], summary["kidnaps"], rate,
                                   summary["recovery_low"], summary["recovery_high"])
    ]
    _mark_best(best, "Kidnaps recovered", groups, rate, "higher")
    _landing_cells(summary, cells, best, groups)
    for count, header in COUNTS.items():
        total = summary[count].to_numpy(dtype=float)
        cells[header] = [
            f"{int(t)} in {r}/{n}" if math.isfinite(t) else "–"
            for t, r, n in zip(total, summary[f"{count}_runs"], summary[f"{count}_n"])
        ]
        with np.errstate(invalid="ignore", divide="ignore"):
            per_run = total / summary[f"{count}_n"].to_numpy(dtype=float)
        _mark_best(best, header, groups, per_run, "lower")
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
    _mark_best(best, h["visited"], groups, summary["visited_rate"].to_numpy(dtype=float), "higher")
    median = summary["visited_steps_median"].to_numpy(dtype=float)
    cells[h["after"]] = [f"{v:g}" if math.isfinite(v) else "–" for v in median]
    _mark_best(best, h["after"], groups, median, "lower")
    un = summary["kidnaps_unvisited"]
    cells[h["unvisited"]] = [f"{_count(k)}/{_count(n)}" if n > 0 else "–"
                             for k, n in zip(summary["kidnaps_unvisited_recovered"], un)]
    cells[h["wrong"]] = [_count(v) if n > 0 else "–"
                         for v, n in zip(summary["unvisited_relocalisations"], un)]


def group_pairs(
    groups: dict[str, str], present: Sequence[str]
) -> list[tuple[str, list[tuple[str, str]]]]:
    """The pairs compared per sensing group: ``(group, [(a, b), ...])`` in the groups' order.

    Within a group every two members (``a`` before ``b`` in the order of ``groups``), then each
    member against each floor estimator (``b`` the floor); only estimators in ``present``.
    """
    out = []
    for name, members, floor in sensing.group_layout(groups):
        members = [e for e in members if e in present]
        floor = [e for e in floor if e in present]
        pairs = list(itertools.combinations(members, 2)) + [(a, b) for a in members for b in floor]
        if pairs:
            out.append((name, pairs))
    return out


def _with_recovery(block: pd.DataFrame) -> pd.DataFrame:
    kidnaps = _numbers(block, "kidnaps")
    recovered = _numbers(block, "kidnaps_recovered")
    return block.assign(**{RECOVERY_METRIC: (recovered / kidnaps).where(kidnaps > 0)})


def paired_table(
    runs: pd.DataFrame,
    rng: np.random.Generator,
    estimators: Sequence[str] | None = None,
    metrics: Sequence[str] = PAIRED_METRICS,
    recovery: bool = True,
) -> pd.DataFrame:
    """:func:`analysis.evaluate.stats.paired_comparison` per (family, split), sensing group and metric.

    The pairs of a group are :func:`group_pairs`; Holm's correction is over the pairs of one
    (family, split, group) and metric. With ``recovery``, :data:`RECOVERY_METRIC` (higher is
    better) is compared too where the (family, split) has kidnaps. Columns ``family, split,
    group`` then those of :func:`analysis.evaluate.stats.paired_comparison`.
    """
    fam = family_runs(runs)
    names = list(dict.fromkeys([*(estimators or []), *map(str, fam["estimator"])]))
    groups = sensing.estimator_groups(fam, names)
    parts = []
    for (family, split), block in fam.groupby(["family", "split"], sort=True):
        present = set(map(str, block["estimator"]))
        chosen = list(metrics)
        if recovery and _numbers(block, "kidnaps").fillna(0).sum() > 0:
            chosen.append(RECOVERY_METRIC)
        block = _with_recovery(block)
        for group, pairs in group_pairs(groups, present):
            for metric in chosen:
                better = "higher" if metric == RECOVERY_METRIC else FAMILY_METRICS.get(
                    metric, (metric, "lower"))[1]
                table = stats.paired_comparison(block, metric, rng, pairs=pairs, better=better)
                parts.append(table.assign(family=family, split=split, group=group))
    lead = ["family", "split", "group"]
    if not parts:
        return pd.DataFrame(columns=lead + ["a", "b", "metric", "n_worlds", "mean_diff",
                                            "ci_low", "ci_high", "p_value", "p_holm", "winner",
                                            "decidable"])
    out = pd.concat(parts, ignore_index=True)
    return out[lead + [c for c in out.columns if c not in lead]]


def _p_text(p: float) -> str:
    if not math.isfinite(p):
        return "–"
    return "< 0.001" if p < 0.001 else f"{p:.3f}"


def paired_display_table(paired: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Formatted cells of :func:`paired_table`; the verdict names the winner or says no difference.

    Columns ``Family, Comparison, Metric, Worlds, Mean A − B, 95 % interval, p (Wilcoxon),
    p (Holm), Verdict`` (``Group`` first where ``paired`` has a ``group`` column); the verdict is
    bold where a winner is called.
    """
    paired = paired.reset_index(drop=True)
    grouped = "group" in paired.columns
    headers = ["Group"] * grouped + ["Family", "Comparison", "Metric", "Worlds", "Mean A − B", "95 % interval",
               "p (Wilcoxon)", "p (Holm)", "Verdict"]
    cells = pd.DataFrame("", index=paired.index, columns=headers)
    best = pd.DataFrame(False, index=paired.index, columns=headers)
    names = _METRIC_NAMES
    for i, r in paired.iterrows():
        metric = names.get(r["metric"], str(r["metric"]))
        d = _decimals(r["mean_diff"])
        finite = math.isfinite(r["mean_diff"])
        cells.loc[i] = ([str(r["group"])] if grouped else []) + [
            _group_label(r["family"], r["split"]),
            f"A = {r['a']}, B = {r['b']}",
            metric,
            str(int(r["n_worlds"])),
            f"{r['mean_diff']:+.{d}f}" if finite else "–",
            f"[{r['ci_low']:+.{d}f}, {r['ci_high']:+.{d}f}]" if finite else "–",
            _p_text(r["p_value"]),
            _p_text(r["p_holm"]),
            (f"{r['winner']} beats {r['b'] if r['winner'] == r['a'] else r['a']} on {metric}"
             if r["winner"] else "no clear difference" if r.get("decidable", True)
             else "too few worlds"),
        ]
        best.loc[i, "Verdict"] = bool(r["winner"])
    return cells, best


def power_notes(paired: pd.DataFrame, alpha: float = stats.ALPHA) -> list[str]:
    """One line per (family, split) of ``paired`` whose worlds are too few for some verdict.

    The line names the worlds there are, the smallest p-value they allow and the worlds the
    largest set of pairs Holm corrects over would need (:func:`analysis.evaluate.stats.worlds_for_verdict`).
    """
    if paired.empty or "decidable" not in paired.columns:
        return []
    lines = []
    for (family, split), block in paired.groupby(["family", "split"], sort=True):
        if block["decidable"].astype(bool).all():
            continue
        sets = block.groupby([c for c in ("group", "metric") if c in block.columns]).size()
        m = int(sets.max())
        n = int(block["n_worlds"].min())
        need = stats.worlds_for_verdict(m, alpha)
        lines.append(
            f"{_group_label(family, split)}: {n} world{'s' * (n != 1)} cannot give a verdict "
            f"(smallest Wilcoxon p {stats.smallest_wilcoxon_p(n):.3g}, times up to {m} pairs by "
            f"Holm); a verdict at α = {alpha:g} needs at least {need} worlds (--worlds {need})."
        )
    return lines


def family_to_markdown(summary: pd.DataFrame) -> str:
    """The family summary as Markdown (best values bold)."""
    return grouped_markdown(*family_display_table(summary), "Family")


def family_to_latex(summary: pd.DataFrame, caption: str | None = None, label: str | None = None) -> str:
    """The family summary as a booktabs table, one block per (family, split)."""
    cells, best = _merge_group(*family_display_table(summary), "Family")
    return latex_table(cells, best, group="Family", caption=caption, label=label)


def paired_to_markdown(paired: pd.DataFrame) -> str:
    """The paired comparisons as Markdown (called verdicts bold)."""
    return grouped_markdown(*paired_display_table(paired), "Family")


def paired_to_latex(paired: pd.DataFrame, caption: str | None = None, label: str | None = None) -> str:
    """The paired comparisons as a booktabs table, one block per (family, split)."""
    cells, best = _merge_group(*paired_display_table(paired), "Family")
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
