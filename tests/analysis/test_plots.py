"""Figures: each function draws what it claims on the axes it is given."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from analysis.report.plots.errors import error_curves, kidnap_steps, plot_axis_error  # noqa: E402
from analysis.report.plots.summary import plot_belief, plot_metric_bars  # noqa: E402
from analysis.report.tables import summarise  # noqa: E402


def _ax():
    return Figure().subplots()


def _rows():
    rows = []
    for est, base in (("a", 0.5), ("b", 1.0)):
        for seed in range(3):
            rows.append(
                {
                    "estimator": est,
                    "scenario": "s",
                    "seed": seed,
                    "ate_m": base + 0.1 * seed,
                    "heading_rmse_deg": 1.0,
                    "final_error_m": 1.0,
                    "kidnaps": 1,
                    "kidnaps_recovered": 0,
                    "err": base * (1 + 0.5 * seed),
                }
            )
    return rows


def test_error_curves_read_each_seed_and_axis(results_factory):
    root = results_factory(_rows(), n_steps=25, kidnap_step=10)
    curves = error_curves(root, "s", "y")
    steps, errors = curves["b"]
    assert errors.shape == (3, 25) and np.array_equal(steps, np.arange(25))
    assert np.allclose(errors[:, 0], [1.0, 1.5, 2.0])  # |err_y| of seeds 0, 1, 2
    _, theta = error_curves(root, "s", "theta")["a"]
    assert np.allclose(theta[0], math.degrees(0.05))  # err/10 rad, shown in degrees
    _, signed = error_curves(root, "s", "y", absolute=False)["a"]
    assert np.all(signed < 0)
    _, pos = error_curves(root, "s", "position")["a"]
    assert np.allclose(pos[0], math.hypot(0.5, 0.5))
    assert kidnap_steps(root, "s") == [10]


def test_axis_error_plot_draws_mean_band_and_kidnap(results_factory):
    root = results_factory(_rows(), n_steps=25, kidnap_step=10)
    ax = plot_axis_error(_ax(), error_curves(root, "s", "y"), axis="y", kidnaps=[10])
    lines = {line.get_label(): line for line in ax.get_lines()}
    assert np.allclose(lines["b (n=3)"].get_ydata(), 1.5)  # mean over seeds
    assert np.allclose(lines["kidnap"].get_xdata(), 10)
    band = ax.collections[1].get_paths()[0].vertices[:, 1]  # b's band: mean ± std
    assert band.min() == pytest.approx(1.0) and band.max() == pytest.approx(2.0)
    assert "(m)" in ax.get_ylabel()


def test_axis_error_rejects_mismatched_shapes():
    with pytest.raises(ValueError, match="steps"):
        plot_axis_error(_ax(), {"a": (np.arange(3), np.ones((2, 4)))})


def test_metric_bars_heights_and_error_bars_match_the_summary():
    summary = summarise(pd.DataFrame(_rows()))
    ax = plot_metric_bars(_ax(), summary, "ate_m")
    heights = sorted(p.get_height() for p in ax.patches)
    assert heights == pytest.approx([0.6, 1.1])
    caps = [c for c in ax.containers if hasattr(c, "errorbar") and c.errorbar is not None]
    segs = caps[0].errorbar.lines[2][0].get_segments()[0]
    assert abs(segs[1][1] - segs[0][1]) == pytest.approx(2 * 0.1)  # ±1 std (0.1)
    with pytest.raises(ValueError, match="no 'nope_mean'"):
        plot_metric_bars(_ax(), summary, "nope")


def test_belief_heat_map_places_mass_in_world_coordinates():
    p = np.zeros((10, 20))  # ny=10 over y in [0, 5], nx=20 over x in [0, 10]
    p[8, 3] = 3.0  # cell centre x = 1.75, y = 4.25
    ax = plot_belief(_ax(), p, (0, 0, 10, 5), truth=(1.75, 4.25), step=7)
    image = ax.get_images()[0]
    assert image.get_extent() == [0, 10, 0, 5]
    data = np.asarray(image.get_array())
    assert data.sum() == pytest.approx(1.0) and data[8, 3] == pytest.approx(1.0)  # normalised
    assert image.origin == "lower" and "step 7" in ax.get_title()
    with pytest.raises(ValueError, match="non-negative"):
        plot_belief(_ax(), -p, (0, 0, 10, 5))
    with pytest.raises(ValueError, match="2-D"):
        plot_belief(_ax(), np.ones(4), (0, 0, 1, 1))


def test_a_log_error_axis_is_not_stretched_by_an_error_zero_to_rounding():
    from analysis.report.plots.errors import bin_steps, log_floor

    steps = np.arange(100)
    curves = {"good": (steps, np.full((1, 100), 0.02)), "bad": (steps, np.full((1, 100), 3.0)),
              "exact": (steps, np.full((1, 100), 1e-13))}  # equals the truth to rounding
    assert log_floor(curves) == pytest.approx(1e-4)  # four decades below the top (3.0 -> 1e0)
    assert log_floor({k: curves[k] for k in ("good", "bad")}) == pytest.approx(1e-2)
    # a long run is averaged over bins of consecutive steps, per seed
    long_steps = np.arange(1000)
    errors = np.vstack([long_steps % 2, np.ones(1000)]).astype(float)
    s, e = bin_steps(long_steps, errors, max_points=400)
    assert len(s) == 334 and s[1] == 3 and e.shape == (2, 334)
    np.testing.assert_allclose(e[1], 1.0)
    assert e[0, 0] == pytest.approx(1 / 3)  # steps 0, 1, 2 of seed 0: 0, 1, 0
