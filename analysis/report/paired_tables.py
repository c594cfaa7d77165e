"""The paired comparison of estimators over the worlds of a scenario family.

Every pair of estimators of one sensing group (:mod:`analysis.evaluate.groups`), and each member
against the dead-reckoning floor, is compared on the worlds both ran
(:func:`analysis.evaluate.stats.paired_comparison`: the per-world difference with a bootstrap
interval and a Wilcoxon signed-rank p-value, Holm-corrected over the pairs of one (family,
split, group, metric)); "A beats B" only where the interval excludes zero and the corrected
p-value is below 0.05. The metrics are the registry's shown ``paired``
(:mod:`analysis.evaluate.registry`): ATE and final error, and where a (family, split) has
kidnaps the per-run recovery rate (:data:`RECOVERY_METRIC`). Where a family has too few worlds for
any verdict (:func:`analysis.evaluate.stats.worlds_for_verdict`), the verdict reads "too few
worlds" and :func:`power_notes` says how many would be needed.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from analysis.evaluate import groups as sensing
from analysis.evaluate import registry, stats
from analysis.report.render import (
    decimals,
    family_label,
    grouped_markdown,
    latex_table,
    merge_group,
)
from analysis.run.rows import family_runs, numbers

__all__ = [
    "RECOVERY_METRIC",
    "group_pairs",
    "with_ratios",
    "p_text",
    "difference_texts",
    "paired_table",
    "paired_display_table",
    "power_notes",
    "paired_to_markdown",
    "paired_to_latex",
]

#: The per-run kidnap recovery rate (recovered / kidnaps; NaN without kidnaps), higher is better;
#: compared where a (family, split) has kidnaps.
RECOVERY_METRIC = registry.RECOVERY_RATE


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


def with_ratios(block: pd.DataFrame, ratios) -> pd.DataFrame:
    """``block`` with a column per ratio metric: numerator / denominator per run (NaN where the
    denominator is 0 or missing)."""
    values = {}
    for metric in ratios:
        k, n = (numbers(block, c) for c in metric.ratio_of)
        values[metric.column] = (k / n).where(n > 0)
    return block.assign(**values)


def paired_table(
    runs: pd.DataFrame,
    rng: np.random.Generator,
    estimators: Sequence[str] | None = None,
    metrics: Sequence[str] | None = None,
    recovery: bool = True,
) -> pd.DataFrame:
    """:func:`analysis.evaluate.stats.paired_comparison` per (family, split), sensing group and metric.

    ``metrics`` are runs.csv columns (default: the registry's metrics shown ``paired`` that
    have a column, :mod:`analysis.evaluate.registry`, and a value in ``runs``), each compared in its better direction
    (lower where the registry has none). The pairs of a group are :func:`group_pairs`; Holm's
    correction is over the pairs of one (family, split, group) and metric. With ``recovery``,
    the registry's ratio metrics shown ``paired`` (:data:`RECOVERY_METRIC`, higher is better)
    are compared too, per run, where the (family, split) has a denominator above 0 (kidnaps).
    Columns ``family, split, group`` then those of
    :func:`analysis.evaluate.stats.paired_comparison`.
    """
    paired = registry.shown("paired")
    ratios = [m for m in paired if m.source == "ratio"]
    if metrics is None:  # a table written before a metric was has no value of it
        metrics = [m.column for m in paired if m.source != "ratio" and numbers(runs, m.column).notna().any()]
    known = registry.by_column()
    fam = family_runs(runs)
    names = list(dict.fromkeys([*(estimators or []), *map(str, fam["estimator"])]))
    groups = sensing.estimator_groups(fam, names)
    parts = []
    for (family, split), block in fam.groupby(["family", "split"], sort=True):
        present = set(map(str, block["estimator"]))
        chosen = list(metrics)
        if recovery:
            chosen += [m.column for m in ratios if numbers(block, m.ratio_of[1]).fillna(0).sum() > 0]
        block = with_ratios(block, ratios)
        for group, pairs in group_pairs(groups, present):
            for metric in chosen:
                better = known[metric].better if metric in known else None
                table = stats.paired_comparison(block, metric, rng, pairs=pairs,
                                                better=better or "lower")
                parts.append(table.assign(family=family, split=split, group=group))
    lead = ["family", "split", "group"]
    if not parts:
        return pd.DataFrame(columns=lead + ["a", "b", "metric", "n_worlds", "mean_diff",
                                            "ci_low", "ci_high", "p_value", "p_holm", "winner",
                                            "decidable"])
    out = pd.concat(parts, ignore_index=True)
    return out[lead + [c for c in out.columns if c not in lead]]


def p_text(p: float) -> str:
    """A p-value as a table cell: ``–`` where there is none, ``< 0.001``, else three decimals."""
    if not math.isfinite(p):
        return "–"
    return "< 0.001" if p < 0.001 else f"{p:.3f}"


def difference_texts(mean: float, low: float, high: float) -> tuple[str, str]:
    """A mean difference and its interval as table cells (signed, at the mean's precision;
    ``–`` where the mean is not finite)."""
    if not math.isfinite(mean):
        return "–", "–"
    d = decimals(mean)
    return f"{mean:+.{d}f}", f"[{low:+.{d}f}, {high:+.{d}f}]"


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
    names = {m.column: m.name for m in registry.METRICS}
    for i, r in paired.iterrows():
        metric = names.get(r["metric"], str(r["metric"]))
        cells.loc[i] = ([str(r["group"])] if grouped else []) + [
            family_label(r["family"], r["split"]),
            f"A = {r['a']}, B = {r['b']}",
            metric,
            str(int(r["n_worlds"])),
            *difference_texts(r["mean_diff"], r["ci_low"], r["ci_high"]),
            p_text(r["p_value"]),
            p_text(r["p_holm"]),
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
            f"{family_label(family, split)}: {n} world{'s' * (n != 1)} cannot give a verdict "
            f"(smallest Wilcoxon p {stats.smallest_wilcoxon_p(n):.3g}, times up to {m} pairs by "
            f"Holm); a verdict at α = {alpha:g} needs at least {need} worlds (--worlds {need})."
        )
    return lines


def paired_to_markdown(paired: pd.DataFrame) -> str:
    """The paired comparisons as Markdown (called verdicts bold)."""
    return grouped_markdown(*paired_display_table(paired), "Family")


def paired_to_latex(paired: pd.DataFrame, caption: str | None = None, label: str | None = None) -> str:
    """The paired comparisons as a booktabs table, one block per (family, split)."""
    cells, best = merge_group(*paired_display_table(paired), "Family")
    return latex_table(cells, best, group="Family", caption=caption, label=label)
