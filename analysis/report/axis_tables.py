"""The paired effect of a world's appearance or camera on each estimator.

A family run under both values of an axis (``compare --appearance plain textured`` or
``--camera forward panoramic``) draws every world index with the same geometry, route,
odometry noise and kidnaps under either value (``scenarios.world_spec``), so what the axis does
to an estimator is a paired comparison over worlds. Per (family, split, axis, the other axis's
value, metric), each estimator's per-world difference *B − A* (``textured − plain``,
``panoramic − forward``) is compared by :func:`analysis.evaluate.stats.paired_comparison` (a
nested bootstrap interval, a Wilcoxon signed-rank p-value), Holm-corrected over the estimators
of the block. The metrics are the registry's shown ``paired`` (:mod:`analysis.evaluate.registry`);
ratio metrics (the recovery rate) where the block has kidnaps.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.evaluate import registry, stats
from analysis.report.paired_tables import difference_texts, p_text, with_ratios
from analysis.report.render import family_label, grouped_markdown
from analysis.run.io import atomic_write_text
from analysis.run.rows import family_runs, numbers

__all__ = ["AXES", "split_family", "axis_table", "axis_display_table", "axis_to_markdown",
           "write_axis_tables"]

#: Each paired axis and its two values, in the order compared (*B − A*: the second minus the first).
AXES = {"appearance": ("plain", "textured"), "camera": ("forward", "panoramic")}
_OTHER = {"appearance": "camera", "camera": "appearance"}
_SEP = "\x1f"  # joins an estimator's label and an axis value into one paired_comparison label
_COLUMNS = ["family", "split", "axis", "held", "estimator", "a", "b", "metric", "n_worlds",
            "mean_diff", "ci_low", "ci_high", "p_value", "p_holm", "winner", "decidable"]


def split_family(label: str) -> tuple[str, str, str]:
    """A family label of ``runs.csv`` (``"rooms+textured+panoramic"``) as (family, appearance,
    camera); the defaults where the label names none."""
    base, *suffixes = str(label).split("+")
    axes = {"appearance": "plain", "camera": "forward"}
    for suffix in suffixes:
        for axis, values in AXES.items():
            if suffix in values:
                axes[axis] = suffix
    return base, axes["appearance"], axes["camera"]


def axis_table(runs: pd.DataFrame, rng: np.random.Generator, metrics=None,
               recovery: bool = True) -> pd.DataFrame:
    """Each estimator's paired difference between the two values of each axis, per family.

    Parameters
    ----------
    runs : pandas.DataFrame
        ``runs.csv`` rows; only runs on drawn worlds count.
    rng : numpy.random.Generator
        For the bootstrap intervals (see :func:`analysis.evaluate.stats.paired_comparison`).
    metrics : sequence of str, optional
        ``runs.csv`` columns (default: the registry's shown ``paired`` that have a column and a
        value in ``runs``).
    recovery : bool
        Also compare the registry's ratio metrics shown ``paired`` where the block has kidnaps.

    Returns
    -------
    pandas.DataFrame
        One row per (family, split, axis, held, estimator, metric): ``held`` is the other axis's
        value, ``a``/``b`` the axis's two values (``mean_diff`` is b − a), ``winner`` the better
        value where the Holm-corrected test calls it, and the other columns of
        :func:`analysis.evaluate.stats.paired_comparison`. Empty where no family ran under
        both values of an axis.
    """
    paired = registry.shown("paired")
    ratios = [m for m in paired if m.source == "ratio"]
    if metrics is None:  # a table written before a metric was has no value of it
        metrics = [m.column for m in paired if m.source != "ratio" and numbers(runs, m.column).notna().any()]
    known = registry.by_column()
    fam = family_runs(runs)
    if fam.empty:
        return pd.DataFrame(columns=_COLUMNS)
    parts = pd.DataFrame([split_family(f) for f in fam["family"]],
                         columns=["base", "appearance", "camera"], index=fam.index)
    fam = with_ratios(fam.join(parts), ratios)
    out = []
    for (base, split), block in fam.groupby(["base", "split"], sort=True):
        chosen = list(metrics)
        if recovery:
            chosen += [m.column for m in ratios if numbers(block, m.ratio_of[1]).fillna(0).sum() > 0]
        for axis, (a, b) in AXES.items():
            other = _OTHER[axis]
            for held, sub in block.groupby(other, sort=False):
                both = [e for e, g in sub.groupby("estimator", sort=False)
                        if {a, b} <= set(g[axis])]
                if not both:
                    continue
                sub = sub.assign(estimator=sub["estimator"].astype(str) + _SEP + sub[axis])
                pairs = [(f"{e}{_SEP}{b}", f"{e}{_SEP}{a}") for e in both]
                for metric in chosen:
                    better = (known[metric].better if metric in known else None) or "lower"
                    t = stats.paired_comparison(sub, metric, rng, pairs=pairs, better=better)
                    t["estimator"] = [s.split(_SEP)[0] for s in t["a"]]
                    t["winner"] = [s.split(_SEP)[1] if s else "" for s in t["winner"]]
                    out.append(t.assign(family=base, split=split, axis=axis, held=held, a=a, b=b))
    if not out:
        return pd.DataFrame(columns=_COLUMNS)
    return pd.concat(out, ignore_index=True)[_COLUMNS]


def axis_display_table(table: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Formatted cells of :func:`axis_table` and where a called verdict is (bold).

    Columns ``Family, Effect, Estimator, Metric, Worlds, Mean B − A, 95 % interval, p (Holm),
    Verdict``; the effect reads ``panoramic − forward (textured)``.
    """
    table = table.reset_index(drop=True)
    headers = ["Family", "Effect", "Estimator", "Metric", "Worlds", "Mean B − A", "95 % interval",
               "p (Holm)", "Verdict"]
    cells = pd.DataFrame("", index=table.index, columns=headers)
    best = pd.DataFrame(False, index=table.index, columns=headers)
    names = {m.column: m.name for m in registry.METRICS}
    for i, r in table.iterrows():
        metric = names.get(r["metric"], str(r["metric"]))
        cells.loc[i] = [
            family_label(r["family"], r["split"]),
            f"{r['b']} − {r['a']} ({r['held']})",
            str(r["estimator"]),
            metric,
            str(int(r["n_worlds"])),
            *difference_texts(r["mean_diff"], r["ci_low"], r["ci_high"]),
            p_text(r["p_holm"]),
            (f"{r['winner']} better" if r["winner"] else "no clear difference"
             if bool(r["decidable"]) else "too few worlds"),
        ]
        best.loc[i, "Verdict"] = bool(r["winner"])
    return cells, best


def axis_to_markdown(table: pd.DataFrame) -> str:
    """:func:`axis_table` as Markdown, one block per (family, split); called verdicts bold."""
    return grouped_markdown(*axis_display_table(table), "Family")


def write_axis_tables(runs: pd.DataFrame, out_dir: str | os.PathLike, seed: int,
                      stem: str = "families-axes") -> dict[str, Path]:
    """Write ``<stem>.md`` and ``<stem>.csv`` of :func:`axis_table` (bootstrap from
    ``numpy.random.default_rng(seed)``); nothing (an empty dict) where no family ran under both
    values of an axis."""
    table = axis_table(runs, np.random.default_rng(seed))
    if table.empty:
        return {}
    out = Path(out_dir)
    return {"axes_markdown": atomic_write_text(out / f"{stem}.md", axis_to_markdown(table)),
            "axes_csv": atomic_write_text(out / f"{stem}.csv",
                                          table.to_csv(index=False, float_format="%.10g"))}
