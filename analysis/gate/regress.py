"""The regression gate: compare a results folder's metrics with a stored baseline.

The gated metrics, their better direction and default absolute tolerance are the registry's
(:mod:`analysis.evaluate.registry`: the metrics with a ``gate``). A baseline is a CSV file with
one row per (estimator, scenario, metric): the mean of the metric
over the seeds of that pair, the number of seeds and the scenario spec's hash. A metric got
*worse* when it moved in its bad direction by more than its allowance,

.. math::

    \\text{allowance} = \\max(r \\, |b|, a),

with ``b`` the baseline value, ``r`` the relative tolerance and ``a`` the absolute one (in the
metric's unit). Timing (``ms_per_step``) is never gated: it depends on the machine; speed goes into
``ratslam2 bench``. A pair that is in the baseline but missing from the results, or whose scenario
spec or number of seeds changed, fails too: the comparison would not be like for like.

A results table the gate cannot trust is refused before anything is compared
(:func:`check_runs`): two rows of one (estimator, scenario, seed), a seed that is not a whole
number. A pair where any run's value of a metric every run has
(:func:`analysis.evaluate.registry.always_finite`) is not a
finite number (infinite, or lost: NaN) fails as ``not finite``, whatever the other seeds say;
and a gate that compares nothing (a baseline with no rows, or no pair in both) is an error.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.evaluate import registry
from analysis.report.tables import summarise
from analysis.run.checks import check_runs
from analysis.run.io import atomic_write_text

__all__ = [
    "GATED_METRICS",
    "gated_metrics",
    "default_absolute",
    "FAILING",
    "Tolerance",
    "check_runs",
    "baseline_frame",
    "read_baseline",
    "write_baseline",
    "compare",
    "format_comparison",
]


def gated_metrics() -> dict[str, str]:
    """Gated metric -> the direction that is better: the registry's metrics with a gate
    tolerance (:mod:`analysis.evaluate.registry`), in its order. ``recovery_rate`` is kidnaps
    recovered / kidnaps."""
    return {m.column: m.better for m in registry.gated()}


def default_absolute() -> dict[str, float]:
    """Gated metric -> its default absolute tolerance, in the metric's unit (the registry's)."""
    return {m.column: m.gate for m in registry.gated()}


#: The gated metrics of the shipped registry and their better direction (:func:`gated_metrics`).
GATED_METRICS: dict[str, str] = gated_metrics()

#: Statuses that make the gate fail (``new`` too, unless new rows are allowed).
FAILING = frozenset(
    {"worse", "missing", "spec changed", "seeds changed", "lost value", "no baseline value", "new",
     "not finite"}
)

#: Statuses of a check where the baseline and the results both had the pair.
COMPARED = frozenset({"ok", "better", "worse", "lost value", "no baseline value", "not finite",
                      "spec changed", "seeds changed"})

BASELINE_COLUMNS = ["estimator", "scenario", "metric", "value", "n_seeds", "spec_hash"]


@dataclass(frozen=True)
class Tolerance:
    """Allowed worsening: relative (fraction of the baseline) and absolute (metric units)."""

    relative: float = 0.05
    relative_by_metric: Mapping[str, float] = field(default_factory=dict)
    absolute_by_metric: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "relative_by_metric", dict(self.relative_by_metric))
        object.__setattr__(
            self, "absolute_by_metric", {**default_absolute(), **self.absolute_by_metric}
        )
        values = {"relative": self.relative}
        values.update({f"relative[{k}]": v for k, v in self.relative_by_metric.items()})
        values.update({f"absolute[{k}]": v for k, v in self.absolute_by_metric.items()})
        for name, value in values.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"Tolerance.{name} must be a finite number >= 0, got {value!r}")
        gated = gated_metrics()
        for name in (*self.relative_by_metric, *self.absolute_by_metric):
            if name not in gated:
                raise ValueError(
                    f"Tolerance: unknown metric {name!r}; gated metrics: {', '.join(gated)}"
                )

    def allowance(self, metric: str, baseline: float) -> float:
        rel = self.relative_by_metric.get(metric, self.relative)
        return max(rel * abs(baseline), self.absolute_by_metric.get(metric, 0.0))


def _all_finite(runs: pd.DataFrame) -> dict[tuple[str, str, str], bool]:
    """Per (estimator, scenario, metric): whether no run's value is infinite, and, for the
    metrics every run has (:func:`analysis.evaluate.registry.always_finite`), whether every run
    has a value. Ratio metrics (no runs.csv column) are left out."""
    out = {}
    finite = registry.always_finite()
    columns = [m.column for m in registry.gated() if m.source != "ratio"]
    keys = [runs["estimator"].astype(str), runs["scenario"].astype(str)]
    for (estimator, scenario), group in runs.groupby(keys, sort=False):
        for metric in columns:
            if metric not in group:
                out[(estimator, scenario, metric)] = metric not in finite
                continue
            values = pd.to_numeric(group[metric], errors="coerce").to_numpy(dtype=float)
            ok = not np.isinf(values).any()
            if metric in finite:
                ok = ok and bool(np.isfinite(values).all())
            out[(estimator, scenario, metric)] = ok
    return out


def baseline_frame(runs: pd.DataFrame) -> pd.DataFrame:
    """The long table of gated means, one row per (estimator, scenario, metric).

    A column ``finite`` says whether every run of the pair had a finite value of the metric
    (:func:`_all_finite`); the mean is taken over the runs that have one.
    """
    check_runs(runs)
    finite = _all_finite(runs)
    summary = summarise(runs)
    hashes = (
        runs.groupby(["scenario", "estimator"])["spec_hash"].agg(
            lambda s: ";".join(sorted(set(map(str, s))))
        )
        if "spec_hash" in runs
        else None
    )
    rows = []
    for _, row in summary.iterrows():
        spec_hash = "" if hashes is None else hashes.loc[(row.scenario, row.estimator)]
        for gated in registry.gated():
            metric = gated.column
            if gated.ratio_of:
                k, n = (row[c] for c in gated.ratio_of)
                value = k / n if n else math.nan
            else:
                value = row[f"{metric}_mean"]
            ok = finite.get((str(row.estimator), str(row.scenario), metric), True)
            rows.append([row.estimator, row.scenario, metric, value, int(row.n_seeds), spec_hash, ok])
    return pd.DataFrame(rows, columns=[*BASELINE_COLUMNS, "finite"])


def read_baseline(path: str | os.PathLike) -> pd.DataFrame:
    """Read a baseline CSV written by :func:`write_baseline`."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"baseline {path} does not exist (write one with --update)")
    frame = pd.read_csv(
        path,
        dtype={"estimator": str, "scenario": str, "metric": str, "spec_hash": str},
        keep_default_na=False,
        na_values=[""],
    )
    missing = [c for c in BASELINE_COLUMNS if c not in frame.columns]
    if missing:
        raise ValueError(
            f"baseline {path}: missing column {missing[0]!r}; "
            f"expected {', '.join(BASELINE_COLUMNS)}"
        )
    gated = gated_metrics()
    unknown = sorted(set(frame.metric) - set(gated))
    if unknown:
        raise ValueError(
            f"baseline {path}: unknown metric {unknown[0]!r}; known: {', '.join(gated)}"
        )
    frame["spec_hash"] = frame["spec_hash"].fillna("")
    key = ["estimator", "scenario", "metric"]
    dup = frame[frame.duplicated(key, keep=False)]
    if len(dup):
        r = dup.iloc[0]
        raise ValueError(
            f"baseline {path}: duplicate row for estimator {r.estimator!r}, scenario "
            f"{r.scenario!r}, metric {r.metric!r}"
        )
    if frame.empty:
        raise ValueError(f"baseline {path}: no rows (a gate that compares nothing passes anything)")
    values = pd.to_numeric(frame["value"], errors="coerce")
    text = frame["value"].astype(str).str.strip()
    garbled = values.isna() & frame["value"].notna() & ~text.str.lower().isin(["nan", ""])
    if garbled.any():
        r = frame[garbled].iloc[0]
        raise ValueError(
            f"baseline {path}: value of {r.metric} for estimator {r.estimator!r}, scenario "
            f"{r.scenario!r} must be a number, got {r.value!r}")
    infinite = np.isinf(values.to_numpy(float))
    if infinite.any():
        r = frame[infinite].iloc[0]
        raise ValueError(
            f"baseline {path}: value of {r.metric} for estimator {r.estimator!r}, scenario "
            f"{r.scenario!r} must be finite or empty, got {r.value!r}")
    bad = frame[frame.metric.isin(registry.always_finite()) & ~np.isfinite(values.to_numpy(float))]
    if len(bad):
        r = bad.iloc[0]
        raise ValueError(
            f"baseline {path}: value of {r.metric} for estimator {r.estimator!r}, scenario "
            f"{r.scenario!r} must be a finite number, got {frame.loc[r.name, 'value']!r}"
        )
    seeds = pd.to_numeric(frame["n_seeds"], errors="coerce")
    seeds_f = seeds.to_numpy(float)
    if (~np.isfinite(seeds_f) | (seeds_f < 1) | (seeds_f != np.round(seeds_f))).any():
        raise ValueError(f"baseline {path}: n_seeds must be an integer >= 1 in every row")
    frame["n_seeds"] = seeds_f.astype(int)
    frame["value"] = values
    return frame


def write_baseline(runs: pd.DataFrame, path: str | os.PathLike) -> Path:
    """Write the baseline for ``runs`` atomically (a temporary file renamed over ``path``).

    Refused (``ValueError``) when a run's value of a gated metric is not finite: a baseline
    must hold what a good run measures.
    """
    frame = baseline_frame(runs)
    if not frame["finite"].all():
        r = frame[~frame["finite"]].iloc[0]
        raise ValueError(
            f"cannot write a baseline: a run of estimator {r.estimator!r} on scenario "
            f"{r.scenario!r} has no finite {r.metric}")
    frame = frame[BASELINE_COLUMNS]
    return atomic_write_text(path, frame.to_csv(index=False, float_format="%.12g"))


def compare(
    runs: pd.DataFrame,
    baseline: pd.DataFrame,
    tolerance: Tolerance | None = None,
    allow_new: bool = False,
    require_overlap: bool = True,
) -> pd.DataFrame:
    """Compare the runs' means with the baseline.

    Returns
    -------
    pandas.DataFrame
        One row per (estimator, scenario, metric) of the baseline or the results, with
        ``baseline, current, change, change_pct, allowed, status``; ``change`` is signed so that
        positive is worse. ``status`` is one of ``ok``, ``better``, ``worse``, ``lost value``
        (the baseline had a value, the results have none), ``no baseline value`` (the results
        have a value, the baseline none), ``missing`` (not in the results), ``spec changed``,
        ``seeds changed``, ``not finite`` (a run of the pair has an infinite value, or none of a
        metric every run has), ``new`` (not in the baseline: fails) or ``allowed new`` (not in
        the baseline, with ``allow_new``).

    Raises
    ------
    ValueError
        When the runs table is refused by :func:`check_runs`, or (with ``require_overlap``, the
        default) when no (estimator, scenario) pair is in both the baseline and the results:
        nothing would be compared.
    """
    tolerance = tolerance or Tolerance()
    better = gated_metrics()
    current = baseline_frame(runs)
    key = ["estimator", "scenario", "metric"]
    merged = baseline.drop(columns=["finite"], errors="ignore").merge(
        current, on=key, how="outer", suffixes=("_base", "_now"), indicator=True
    )
    out = []
    for _, r in merged.iterrows():
        metric = r.metric
        sign = 1.0 if better[metric] == "lower" else -1.0
        base, now = float(r.value_base), float(r.value_now)
        change = sign * (now - base) if (math.isfinite(base) and math.isfinite(now)) else math.nan
        allowed = tolerance.allowance(metric, base) if math.isfinite(base) else math.nan
        if r._merge == "left_only":
            status = "missing"
        elif r._merge == "right_only":
            status = "allowed new" if allow_new else "new"
        elif str(r.spec_hash_base) != str(r.spec_hash_now):
            status = "spec changed"
        elif int(r.n_seeds_base) != int(r.n_seeds_now):
            status = "seeds changed"
        elif not bool(r.finite):
            status = "not finite"
        elif not math.isfinite(base):
            status = "ok" if not math.isfinite(now) else "no baseline value"
        elif not math.isfinite(now):
            status = "lost value"
        elif change > allowed:
            status = "worse"
        elif change < -allowed:
            status = "better"
        else:
            status = "ok"
        pct = 100.0 * change / abs(base) if math.isfinite(change) and base != 0 else math.nan
        out.append(
            {
                "estimator": r.estimator,
                "scenario": r.scenario,
                "metric": metric,
                "baseline": base,
                "current": now,
                "change": change,
                "change_pct": pct,
                "allowed": allowed,
                "status": status,
            }
        )
    frame = pd.DataFrame(
        out, columns=[*key, "baseline", "current", "change", "change_pct", "allowed", "status"]
    )
    if require_overlap and not frame.status.isin(COMPARED).any():
        raise ValueError(
            "the gate compares nothing: no (estimator, scenario) pair is in both the baseline "
            f"({baseline[['estimator', 'scenario']].drop_duplicates().shape[0]} pairs) and the "
            f"results ({current[['estimator', 'scenario']].drop_duplicates().shape[0]} pairs)")
    return frame.sort_values(key, kind="stable").reset_index(drop=True)


def _num(value: float, digits: int = 4) -> str:
    if np.isinf(value):
        return "inf" if value > 0 else "-inf"
    return "–" if not np.isfinite(value) else f"{value:.{digits}g}"


def format_comparison(comparison: pd.DataFrame, only_failures: bool = True) -> str:
    """A plain-text table (one line per row) and a one-line verdict.

    ``change`` is shown in the metric's bad direction: ``+0.12`` means 0.12 units worse.
    """
    rows = comparison[comparison.status.isin(FAILING)] if only_failures else comparison
    n_fail = int(comparison.status.isin(FAILING).sum())
    n_better = int((comparison.status == "better").sum())
    headers = [
        "estimator",
        "scenario",
        "metric",
        "baseline",
        "current",
        "worse by",
        "worse %",
        "allowed",
        "status",
    ]
    body = [
        [
            r.estimator,
            r.scenario,
            r.metric,
            _num(r.baseline),
            _num(r.current),
            "–" if not np.isfinite(r.change) else f"{r.change:+.4g}",
            "–" if not np.isfinite(r.change_pct) else f"{r.change_pct:+.1f}%",
            _num(r.allowed, 3),
            r.status,
        ]
        for r in rows.itertuples()
    ]
    lines = []
    if body:
        widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(headers)]
        lines.append("  ".join(h.ljust(w) for h, w in zip(headers, widths)))
        lines.append("  ".join("-" * w for w in widths))
        lines += ["  ".join(c.ljust(w) for c, w in zip(b, widths)) for b in body]
    if n_fail:
        lines.append(
            f"regression gate FAILED: {n_fail} of {len(comparison)} checks got worse "
            "or could not be compared"
        )
    else:
        verdict = f"regression gate passed: {len(comparison)} checks within tolerance"
        if n_better:
            verdict += f" ({n_better} better than the baseline: consider --update)"
        lines.append(verdict)
    return "\n".join(lines) + "\n"
