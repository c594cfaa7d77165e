"""Statistics over worlds: bootstrap intervals, recovery-rate intervals, paired comparisons.

Results over a scenario family have two levels of variation: the worlds (drawn from the family)
and the seeds inside each world (sensor noise, the estimator's own randomness). A world is the
unit of replication, so the intervals here resample worlds, and the seeds of each resampled world
inside it (a two-stage, nested bootstrap; Davison & Hinkley 1997, section 3.8). The mean over a
family is the mean of the per-world means, each world weighted equally.

Paired comparisons take two estimators on the same worlds and seeds (the same recorded episodes):
the differences ``a - b`` of each (world, seed) get a nested bootstrap interval, and the per-world
mean differences a two-sided Wilcoxon signed-rank test (:func:`scipy.stats.wilcoxon`). The
p-values of all pairs compared in one family are Holm-corrected (Holm 1979), which controls the
family-wise error rate without assuming independence. A difference is called only when both
agree: the interval excludes zero and the corrected p-value is below ``alpha``.

Few worlds cannot reach a verdict at all: the exact two-sided signed-rank p-value of ``n``
differences is at least ``2 / 2**n`` (all of one sign; :func:`smallest_wilcoxon_p`), and Holm
multiplies the smallest of ``m`` p-values by ``m``. A comparison is *decidable* when
``m * 2 / 2**n < alpha``; :func:`worlds_for_verdict` is the fewest worlds that allow it.

Every resampling draws from a seeded :class:`numpy.random.Generator` the caller passes in.

References
----------
Davison, A. C. & Hinkley, D. V. (1997). Bootstrap Methods and their Application. CUP.
Holm, S. (1979). A simple sequentially rejective multiple test procedure. Scand. J. Stat. 6, 65-70.
Wilson, E. B. (1927). Probable inference, the law of succession, and statistical inference.
JASA 22, 209-212.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats as sps

__all__ = [
    "LEVEL",
    "N_BOOT",
    "ALPHA",
    "Interval",
    "nested_bootstrap_mean",
    "wilson_interval",
    "holm",
    "paired_comparison",
    "smallest_wilcoxon_p",
    "worlds_for_verdict",
]

#: Confidence level of every interval.
LEVEL = 0.95
#: Bootstrap resamples.
N_BOOT = 2000
#: Significance level of a paired comparison, after the Holm correction.
ALPHA = 0.05


@dataclass(frozen=True)
class Interval:
    """A point estimate with a confidence interval (NaN where there is nothing to estimate).

    Attributes
    ----------
    value : float
        The estimate (a mean, or a rate in [0, 1]).
    low, high : float
        The interval's ends, in the unit of ``value``.
    n : int
        Worlds (for a mean) or trials (for a rate) it rests on.
    """

    value: float
    low: float
    high: float
    n: int

    def excludes(self, x: float = 0.0) -> bool:
        """Whether ``x`` lies outside the closed interval (False when the interval is NaN)."""
        return bool(self.low > x or self.high < x)


_NAN = Interval(math.nan, math.nan, math.nan, 0)


def _check(rng, n_boot: int, level: float) -> None:
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    if isinstance(n_boot, bool) or not isinstance(n_boot, (int, np.integer)) or n_boot < 1:
        raise ValueError(f"n_boot must be an integer >= 1, got {n_boot!r}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level!r}")


def _ragged(values, groups) -> np.ndarray:
    """Finite values as a (groups, max per group) matrix padded with NaN, groups in sorted order."""
    v = np.asarray(values, dtype=float).reshape(-1)
    g = pd.Series(np.asarray(groups).reshape(-1))
    if len(g) != len(v):
        raise ValueError(f"groups must have one label per value ({len(v)}), got {len(g)}")
    keep = np.isfinite(v)
    frame = pd.DataFrame({"g": g[keep].to_numpy(), "v": v[keep]})
    if frame.empty:
        return np.empty((0, 0))
    frame["i"] = frame.groupby("g", sort=True).cumcount()
    return frame.pivot(index="g", columns="i", values="v").to_numpy(dtype=float)


def nested_bootstrap_mean(
    values, worlds, rng: np.random.Generator, *, n_boot: int = N_BOOT, level: float = LEVEL
) -> Interval:
    """Mean over worlds of the per-world mean, with a nested percentile bootstrap interval.

    Each resample draws the worlds with replacement and, inside each drawn world, its values
    (its seeds) with replacement; the interval is the central ``level`` quantile range of the
    resampled means. NaN values are left out; a world without a finite value is left out.

    Parameters
    ----------
    values : array_like, shape (n,)
        One value per run.
    worlds : array_like, shape (n,)
        The world of each run (any hashable labels).
    rng : numpy.random.Generator
    n_boot : int
        Resamples (>= 1).
    level : float
        Confidence level in (0, 1).

    Returns
    -------
    Interval
        ``n`` is the number of worlds; with one world the interval is that world's seeds'
        bootstrap interval, with one value in all it collapses to the value.
    """
    _check(rng, n_boot, level)
    table = _ragged(values, worlds)
    n_worlds = table.shape[0]
    if n_worlds == 0:
        return _NAN
    counts = np.isfinite(table).sum(axis=1)
    point = float(np.nanmean(table, axis=1).mean())
    pick = rng.integers(0, n_worlds, size=(n_boot, n_worlds))
    width = table.shape[1]
    inner = np.floor(rng.random((n_boot, n_worlds, width)) * counts[pick][..., None]).astype(int)
    drawn = np.take_along_axis(table[pick], inner, axis=2)  # (n_boot, worlds, width)
    used = np.arange(width) < counts[pick][..., None]
    world_means = np.where(used, drawn, 0.0).sum(axis=2) / counts[pick]
    means = world_means.mean(axis=1)
    tail = 100.0 * (1.0 - level) / 2.0
    low, high = np.percentile(means, [tail, 100.0 - tail])
    return Interval(point, float(low), float(high), int(n_worlds))


def wilson_interval(k: int, n: int, level: float = LEVEL) -> Interval:
    """A rate ``k / n`` with its Wilson score interval (:meth:`scipy.stats.binomtest`).

    The trials are taken as independent (kidnaps of one world are pooled with the others);
    ``n = 0`` gives NaN.
    """
    k, n = int(k), int(n)
    if n < 0 or not 0 <= k <= max(n, 0):
        raise ValueError(f"need 0 <= k <= n, got k={k}, n={n}")
    if n == 0:
        return _NAN
    ci = sps.binomtest(k, n).proportion_ci(confidence_level=level, method="wilson")
    return Interval(k / n, float(ci.low), float(ci.high), n)


def holm(pvalues) -> np.ndarray:
    """Holm's step-down adjusted p-values, in the input order (NaN stays NaN, not counted).

    Sorted ascending, the ``i``-th (0-based) of ``m`` p-values becomes
    ``max_{j <= i} min(1, (m - j) p_(j))``.
    """
    p = np.asarray(pvalues, dtype=float).reshape(-1)
    out = np.full(p.shape, np.nan)
    ok = np.flatnonzero(np.isfinite(p))
    if ok.size == 0:
        return out
    if np.any((p[ok] < 0) | (p[ok] > 1)):
        raise ValueError("p-values must lie in [0, 1]")
    order = ok[np.argsort(p[ok], kind="stable")]
    m = len(order)
    scaled = np.minimum(1.0, (m - np.arange(m)) * p[order])
    out[order] = np.maximum.accumulate(scaled)
    return out


def smallest_wilcoxon_p(n: int) -> float:
    """The smallest two-sided p-value the exact Wilcoxon signed-rank test gives ``n`` nonzero
    differences: ``2 / 2**n`` (every difference of one sign); 1 for ``n <= 0``."""
    return 1.0 if n <= 0 else min(1.0, 2.0 ** (1 - int(n)))


def worlds_for_verdict(n_pairs: int, alpha: float = ALPHA) -> int:
    """The fewest worlds with which one of ``n_pairs`` Holm-corrected comparisons can be called:
    the smallest ``n`` with ``n_pairs * smallest_wilcoxon_p(n) < alpha``."""
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha!r}")
    m = max(1, int(n_pairs))
    return max(1, math.floor(math.log2(2.0 * m / alpha)) + 1)


def _wilcoxon(diffs: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p-value of per-world differences (1 when all are zero)."""
    nonzero = diffs[diffs != 0]
    if nonzero.size == 0:
        return 1.0
    return float(sps.wilcoxon(nonzero).pvalue)


def paired_comparison(
    runs: pd.DataFrame,
    metric: str,
    rng: np.random.Generator,
    *,
    estimators: Sequence[str] | None = None,
    pairs: Sequence[tuple[str, str]] | None = None,
    better: str = "lower",
    n_boot: int = N_BOOT,
    level: float = LEVEL,
    alpha: float = ALPHA,
) -> pd.DataFrame:
    """Every pair of estimators compared on ``metric`` over the worlds both were run on.

    Parameters
    ----------
    runs : pandas.DataFrame
        One row per run with columns ``estimator``, ``world``, ``seed`` and ``metric``; the
        runs of one family (the pairs and the Holm correction are within this table).
    metric : str
        The column compared.
    rng : numpy.random.Generator
        For the bootstrap intervals: one seed is drawn from it and each pair's bootstrap
        restarts from that seed (common random numbers across pairs).
    estimators : sequence of str, optional
        The estimators and their order (default: first appearance in ``runs``).
    pairs : sequence of (str, str), optional
        The pairs ``(a, b)`` to compare (default: every pair of ``estimators``, ``a`` first in
        their order); the Holm correction is over these pairs.
    better : {"lower", "higher"}
        Which direction of ``metric`` is better.
    n_boot, level :
        See :func:`nested_bootstrap_mean`.
    alpha : float
        Significance level of the Holm-corrected p-values, in (0, 1).

    Returns
    -------
    pandas.DataFrame
        One row per pair ``(a, b)`` (of ``pairs``, or ``a`` before ``b`` in the estimators'
        order): ``a, b,
        metric, n_worlds`` (worlds with a finite value of both on some seed), ``mean_diff`` (mean
        over worlds of ``a - b``), ``ci_low, ci_high`` (nested bootstrap), ``p_value`` (Wilcoxon
        on per-world mean differences), ``p_holm``, and ``winner``: the better estimator's label
        where the interval excludes zero and ``p_holm < alpha``, else ``""``; ``decidable``:
        whether ``n_worlds`` could give a verdict at all among these pairs
        (``len(pairs) * smallest_wilcoxon_p(n_worlds) < alpha``).
    """
    if better not in ("lower", "higher"):
        raise ValueError(f"better must be 'lower' or 'higher', got {better!r}")
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha!r}")
    missing = [c for c in ("estimator", "world", "seed", metric) if c not in runs.columns]
    if missing:
        raise ValueError(f"runs table lacks column {missing[0]!r}")
    _check(rng, n_boot, level)
    names = list(dict.fromkeys(estimators if estimators is not None else runs["estimator"]))
    wide = runs.assign(_v=pd.to_numeric(runs[metric], errors="coerce")).pivot_table(
        index=["world", "seed"], columns="estimator", values="_v", aggfunc="mean"
    )
    common = int(rng.integers(2**63))  # each pair resamples from the same stream
    rows = []
    chosen = list(dict.fromkeys(map(tuple, pairs))) if pairs is not None else None
    for a, b in chosen if chosen is not None else itertools.combinations(names, 2):
        if a not in wide or b not in wide:
            diff = pd.Series(dtype=float)
        else:
            diff = (wide[a] - wide[b]).dropna()
        worlds = diff.index.get_level_values("world") if len(diff) else []
        ci = nested_bootstrap_mean(diff.to_numpy(), worlds, np.random.default_rng(common),
                                   n_boot=n_boot, level=level)
        per_world = diff.groupby(level="world").mean().to_numpy() if len(diff) else np.empty(0)
        p = _wilcoxon(per_world) if per_world.size else math.nan
        rows.append({"a": a, "b": b, "metric": metric, "n_worlds": int(per_world.size),
                     "mean_diff": ci.value, "ci_low": ci.low, "ci_high": ci.high, "p_value": p})
    out = pd.DataFrame(rows, columns=["a", "b", "metric", "n_worlds", "mean_diff", "ci_low",
                                      "ci_high", "p_value"])
    out["p_holm"] = holm(out["p_value"].to_numpy(dtype=float))
    winners = []
    for r in out.itertuples():
        significant = r.p_holm < alpha and (r.ci_low > 0 or r.ci_high < 0)
        a_lower = r.ci_high < 0
        winners.append("" if not significant else (r.a if a_lower == (better == "lower") else r.b))
    out["winner"] = winners
    out["decidable"] = [len(out) * smallest_wilcoxon_p(int(n)) < alpha for n in out["n_worlds"]]
    return out
