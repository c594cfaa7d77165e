"""Statistics over worlds: nested bootstrap, Wilson intervals, Holm, paired comparisons."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from analysis.evaluate import stats


def test_bootstrap_interval_matches_the_normal_interval_of_a_mean():
    # One value per world: the bootstrap interval approaches mean +- 1.96 s / sqrt(n).
    rng = np.random.default_rng(0)
    values = rng.normal(3.0, 1.0, 400)
    ci = stats.nested_bootstrap_mean(values, np.arange(400), np.random.default_rng(1), n_boot=4000)
    half = 1.959964 * values.std(ddof=1) / math.sqrt(400)
    assert ci.value == pytest.approx(values.mean())
    assert ci.low == pytest.approx(values.mean() - half, abs=0.2 * half)
    assert ci.high == pytest.approx(values.mean() + half, abs=0.2 * half)
    assert ci.n == 400 and not ci.excludes(3.0)


def test_bootstrap_interval_covers_the_known_mean_about_95_percent_of_the_time():
    # Worlds with their own offset (sd 1) and two seeds each (sd 0.5) around a known mean of 2.
    rng = np.random.default_rng(2)
    boot = np.random.default_rng(3)
    covered = 0
    trials = 300
    for _ in range(trials):
        offsets = rng.normal(2.0, 1.0, 30)
        values = np.repeat(offsets, 2) + rng.normal(0.0, 0.5, 60)
        ci = stats.nested_bootstrap_mean(values, np.repeat(np.arange(30), 2), boot, n_boot=400)
        covered += ci.low <= 2.0 <= ci.high
    assert 0.89 <= covered / trials <= 0.99


def test_bootstrap_weights_worlds_equally_and_skips_nan():
    # World 0 has three seeds, world 1 one; the mean is of the two world means.
    ci = stats.nested_bootstrap_mean([1.0, 1.0, 1.0, 3.0, np.nan], [0, 0, 0, 1, 2],
                                     np.random.default_rng(0), n_boot=200)
    assert ci.value == pytest.approx(2.0) and ci.n == 2
    assert 1.0 <= ci.low <= ci.high <= 3.0
    empty = stats.nested_bootstrap_mean([np.nan], [0], np.random.default_rng(0))
    assert math.isnan(empty.value) and empty.n == 0
    with pytest.raises(ValueError, match="Generator"):
        stats.nested_bootstrap_mean([1.0], [0], 0)


def test_bootstrap_is_reproducible_from_the_seed():
    values, worlds = np.arange(10.0), np.repeat(np.arange(5), 2)
    a = stats.nested_bootstrap_mean(values, worlds, np.random.default_rng(7), n_boot=100)
    b = stats.nested_bootstrap_mean(values, worlds, np.random.default_rng(7), n_boot=100)
    assert a == b


def test_wilson_interval_by_hand():
    # k = 8, n = 10, z = 1.959964: centre (k + z^2/2) / (n + z^2), half-width z/(n+z^2) sqrt(k(n-k)/n + z^2/4)
    z = 1.959963985
    centre = (8 + z * z / 2) / (10 + z * z)
    half = z / (10 + z * z) * math.sqrt(8 * 2 / 10 + z * z / 4)
    ci = stats.wilson_interval(8, 10)
    assert ci.value == 0.8
    assert ci.low == pytest.approx(centre - half, abs=1e-6)
    assert ci.high == pytest.approx(centre + half, abs=1e-6)
    assert math.isnan(stats.wilson_interval(0, 0).value)
    with pytest.raises(ValueError):
        stats.wilson_interval(3, 2)


def test_holm_against_a_hand_computation():
    # Sorted: 0.01 (x4 = 0.04), 0.02 (x3 = 0.06), 0.03 (x2 = 0.06), 0.5 (x1 = 0.5)
    adjusted = stats.holm([0.03, 0.5, 0.01, 0.02])
    np.testing.assert_allclose(adjusted, [0.06, 0.5, 0.04, 0.06])
    # Monotone step-down: a later scaled value smaller than an earlier one is raised to it.
    # Sorted: 0.01 (x2 = 0.02), 0.012 (x1 = 0.012, raised to 0.02).
    np.testing.assert_allclose(stats.holm([0.012, 0.01]), [0.02, 0.02])
    # NaN is not counted (m = 2): 0.6 x 2 capped at 1, then 0.9 raised to 1.
    np.testing.assert_allclose(stats.holm([0.6, np.nan, 0.9]), [1.0, np.nan, 1.0])


def _paired_runs(shift_b: float, n_worlds: int = 20, seed: int = 0) -> pd.DataFrame:
    """Three estimators on the same worlds: b = a + shift_b, c = a (a tie) plus seed noise."""
    rng = np.random.default_rng(seed)
    rows = []
    for world in range(n_worlds):
        difficulty = rng.gamma(2.0, 1.0)  # worlds differ much more than estimators
        for s in range(2):
            base = difficulty + rng.normal(0.0, 0.05)
            rows += [
                {"estimator": "a", "world": world, "seed": s, "ate_m": base + rng.normal(0, 0.05)},
                {"estimator": "b", "world": world, "seed": s, "ate_m": base + shift_b + rng.normal(0, 0.05)},
                {"estimator": "c", "world": world, "seed": s, "ate_m": base + rng.normal(0, 0.05)},
            ]
    return pd.DataFrame(rows)


def test_paired_comparison_finds_a_planted_difference_and_not_a_planted_tie():
    table = stats.paired_comparison(_paired_runs(0.2), "ate_m", np.random.default_rng(0), n_boot=1000)
    assert list(zip(table.a, table.b)) == [("a", "b"), ("a", "c"), ("b", "c")]
    ab, ac, bc = (table.iloc[i] for i in range(3))
    assert ab.n_worlds == 20
    assert ab.mean_diff == pytest.approx(-0.2, abs=0.05) and ab.ci_high < 0
    assert ab.winner == "a" and bc.winner == "c"
    assert ac.winner == "" and ac.ci_low < 0 < ac.ci_high
    assert (table.p_holm >= table.p_value).all()
    # Higher is better: the same data crowns b.
    higher = stats.paired_comparison(_paired_runs(0.2), "ate_m", np.random.default_rng(0),
                                     better="higher", n_boot=200)
    assert higher.winner.iloc[0] == "b"


def test_paired_comparison_needs_enough_worlds_to_call_a_difference():
    # Five worlds: even a consistent difference cannot reach p < 0.05 two-sided (exact p = 0.0625).
    table = stats.paired_comparison(_paired_runs(0.5, n_worlds=5), "ate_m", np.random.default_rng(0),
                                    estimators=["a", "b"], n_boot=200)
    (row,) = table.itertuples()
    assert row.ci_high < 0 and row.p_value == pytest.approx(0.0625)
    assert row.winner == ""


def test_paired_comparison_pairs_only_shared_worlds():
    runs = _paired_runs(0.2, n_worlds=6)
    runs = runs[~((runs.estimator == "b") & (runs.world >= 4))]
    table = stats.paired_comparison(runs, "ate_m", np.random.default_rng(0), estimators=["a", "b", "z"],
                                    n_boot=100)
    assert table.set_index(["a", "b"]).loc[("a", "b"), "n_worlds"] == 4
    missing = table.set_index(["a", "b"]).loc[("a", "z")]
    assert missing.n_worlds == 0 and math.isnan(missing.p_value) and missing.winner == ""
    with pytest.raises(ValueError, match="world"):
        stats.paired_comparison(runs.drop(columns="world"), "ate_m", np.random.default_rng(0))


def test_paired_comparison_of_given_pairs_corrects_over_those_pairs_only():
    runs = _paired_runs(0.2)
    every = stats.paired_comparison(runs, "ate_m", np.random.default_rng(0), n_boot=200)
    chosen = stats.paired_comparison(runs, "ate_m", np.random.default_rng(0), n_boot=200,
                                     pairs=[("b", "a"), ("c", "a")])
    assert list(zip(chosen.a, chosen.b)) == [("b", "a"), ("c", "a")]
    np.testing.assert_allclose(chosen.p_holm, stats.holm(chosen.p_value))
    assert chosen.winner.tolist() == ["a", ""]  # b is worse; c ties with a
    assert chosen.mean_diff.iloc[0] == pytest.approx(-every.mean_diff.iloc[0])
