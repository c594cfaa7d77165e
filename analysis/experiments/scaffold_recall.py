"""The scaffold's recall of grid patterns: the report's figures 1-3 (sections 3.1-3.2).

Protocol of one point (one configuration, init, ``W_gh`` rule, number of patterns ``n``, ``N_h``
and run): draw a scaffold (:class:`ratslam2.model.grid_scaffold.Scaffold`), learn ``W_gh`` over ``n``
patterns drawn without replacement from all ``N_patts`` grid codes (all of them when
``n = N_patts``), and run one recall ``g -> h -> W_gh h -> denoise -> h'`` for each learned
pattern (:func:`sweep`, shared with :mod:`analysis.experiments.scaffold_capacity`). Recorded
(columns of the CSV):
``frac_recovered_l1``
    the report's criterion of Figures 3/5, ``||g - W_gh h||_1 < 0.02`` (no denoising);
``mean_abs_h_error``
    mean of ``|h - h'|`` over patterns and cells (Figures 1, 2, 4); ``rel_h_error`` divides it by
    the mean of ``|h|`` (the two inits give h of different scales);
``active_fraction`` / ``expected_active_fraction``
    realised fraction of active h cells over the learned patterns, and its exact expectation
    (ERRATA 2; the target is ``1 - psi``);

plus ``modules`` (e.g. ``3x3x3,4x4x4``), ``dims``, ``n_modules``, ``init``, ``calibration``,
``variant`` (``init`` or ``init:exact``), ``w_gh``, ``n_h``,
``n_patterns`` (learned), ``n_patterns_total``, ``mean_l1_g_error``, ``build_seconds``, ``run``,
``sweep``.

Seeds: the point's generator is ``default_rng(SeedSequence(seed, spawn_key=(config, init,
w_gh, n_index, N_h, run)))``; it draws the pattern subset, then ``W_hg``.

- ``scaffold-init`` (Figure 1): [(3,3,3),(4,4,4)], both inits (and the sparse init with the exact
  calibration), ``n`` in {100, 400, 1000, 1728}, ``N_h`` from 10 to 400, pseudoinverse ``W_gh``
  (and Hebbian at ``n = 1728`` for comparison).
- ``scaffold-shape`` (Figures 2-3): 1-D [(27),(64)] and 3-D [(3,3,3),(4,4,4)] (1,728 patterns,
  both ``N_g = 91``) and 2-D [(5,5),(9,9)] (2,025), ``n`` in {1000, all}, ``N_h`` up to 2,400 so
  the L1 criterion is reached.

Options (``options`` dict): ``inits`` (comma list).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.experiments import Experiment, ExperimentArgs
from analysis.run.io import atomic_write_text, save_figure
from ratslam2.model.grid import GridModules
from ratslam2.model.grid_scaffold import Scaffold, ScaffoldConfig

__all__ = ["COLUMNS", "EXPERIMENTS", "plot_shape", "run_init", "run_shape", "sweep"]

COLUMNS = [
    "sweep", "modules", "dims", "n_modules", "init", "calibration", "variant", "w_gh", "n_h",
    "n_patterns", "n_patterns_total", "frac_recovered", "frac_recovered_l1", "mean_abs_h_error",
    "rel_h_error", "mean_l1_g_error", "active_fraction", "expected_active_fraction", "build_seconds", "run",
]


def sweep(configs, n_h_grid, n_patterns_list, inits, w_ghs, runs: int, seed: int,
          stop_after: int | None = None, base=None, variant: str | None = None,
          config_index: int = 0) -> list[dict]:
    """Evaluate every point of the sweep; returns rows (dicts with :data:`COLUMNS`).

    Parameters
    ----------
    configs : list of (sweep_tag, sizes)
    inits : list of str
        ``"sparse"``, ``"mean"`` (closed-form calibration) or ``"INIT:exact"`` (exact
        calibration, ERRATA 2); the string is kept as the ``variant`` column.
    n_patterns_list : list of int or None
        Patterns learned; ``None`` means all ``N_patts``; values above ``N_patts`` are skipped.
    stop_after : int, optional
        Stop scanning ``N_h`` upward after this many consecutive full recoveries.
    base : ScaffoldConfig or callable, optional
        Fields other than modules, ``n_h``, init, ``w_gh`` and calibration; a callable takes the
        :class:`GridModules` and returns the config (e.g. a threshold that depends on ``M``).
    variant : str, optional
        Label of the ``variant`` column (default: the init string).
    config_index : int
        Added to the configuration's index in the seed's spawn key.
    """
    base_of = base if callable(base) else (lambda gm, b=base or ScaffoldConfig(): b)
    label = variant
    rows = []
    for ci, (tag, sizes) in enumerate(configs, start=config_index):
        gm = GridModules(sizes)
        base_cfg = base_of(gm)
        for ii, variant in enumerate(inits):
            init, _, calibration = variant.partition(":")
            calibration = calibration or "closed-form"
            for wi, w_gh in enumerate(w_ghs):
                for ni, n_pat in enumerate(n_patterns_list):
                    n = gm.n_patterns if n_pat is None else int(n_pat)
                    if n > gm.n_patterns:
                        continue
                    for run in range(runs):
                        streak = 0
                        for n_h in n_h_grid:
                            ss = np.random.SeedSequence(seed, spawn_key=(ci, ii, wi, ni, int(n_h), run))
                            rng = np.random.default_rng(ss)
                            pats = None if n == gm.n_patterns else np.sort(
                                rng.choice(gm.n_patterns, n, replace=False))
                            cfg = ScaffoldConfig(**{**base_cfg.__dict__, "modules": gm.sizes,
                                                    "n_h": int(n_h), "init": init, "w_gh": w_gh,
                                                    "calibration": calibration})
                            sc = Scaffold.build(cfg, rng, patterns=pats)
                            res = sc.evaluate()
                            rows.append({
                                "sweep": tag, "modules": gm.label(), "dims": gm.dims,
                                "n_modules": gm.n_modules, "init": init,
                                "calibration": calibration, "variant": label or variant,
                                "w_gh": w_gh,
                                "n_h": int(n_h), "n_patterns": n, "n_patterns_total": gm.n_patterns,
                                "frac_recovered": res["frac_recovered"],
                                "frac_recovered_l1": res["frac_recovered_l1"],
                                "mean_abs_h_error": res["mean_abs_h_error"],
                                "rel_h_error": res["mean_abs_h_error"] / res["mean_abs_h"]
                                if res["mean_abs_h"] > 0 else 0.0,
                                "mean_l1_g_error": res["mean_l1_g_error"],
                                "active_fraction": sc.active_fraction,
                                "expected_active_fraction": sc.expected_active_fraction,
                                "build_seconds": sc.build_seconds, "run": run,
                            })
                            streak = streak + 1 if res["frac_recovered"] == 1.0 else 0
                            if stop_after is not None and streak >= stop_after:
                                break
    return rows


def _write_csv(df: pd.DataFrame, path: Path) -> Path:
    return atomic_write_text(path, df.to_csv(index=False))


def _figure(ncols: int, width: float = 5.0):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, ncols, figsize=(width * ncols, 4.0))
    return fig, np.atleast_1d(axes)


def _inits(args: ExperimentArgs, default=("sparse", "mean")) -> tuple[str, ...]:
    raw = args.options.get("inits")
    return tuple(raw.split(",")) if isinstance(raw, str) else tuple(raw or default)


# --- scaffold-init: Figure 1 ----------------------------------------------------------------
def run_init(args: ExperimentArgs) -> list[Path]:
    runs = args.runs or (1 if args.quick else 5)
    if args.quick:
        sizes, grid, npats = ((3, 3), (4, 5)), [10, 30, 80], [50, None]
    else:
        sizes = ((3, 3, 3), (4, 4, 4))
        grid = [10, 20, 30, 40, 60, 80, 100, 130, 160, 200, 250, 300, 400]
        npats = [100, 400, 1000, None]
    t0 = time.perf_counter()
    inits = _inits(args, ("sparse", "mean", "sparse:exact"))
    rows = sweep([("init", sizes)], grid, npats, inits, ["pinv"], runs, args.seed)
    rows += sweep([("init", sizes)], grid, [None], inits, ["hebbian"], runs, args.seed)
    df = pd.DataFrame(rows, columns=COLUMNS)
    out = Path(args.out)
    csv = _write_csv(df, out / "scaffold-init.csv")

    from analysis.report.plots.scaffold_capacity import (
        plot_error_vs_nh,
        plot_recovered_vs_nh,
        plot_w_gh_comparison,
    )

    fig, axes = _figure(4, width=4.6)
    pinv = df[(df.w_gh == "pinv") & (df.variant != "sparse:exact")]
    plot_error_vs_nh(axes[0], pinv, group="n_patterns", style_by="init",
                     title="Fig. 1: h error (pinv; solid sparse, dashed mean)")
    plot_recovered_vs_nh(axes[1], pinv, group="n_patterns", style_by="init",
                         title="patterns recovered (winner-take-all)")
    full = df[df.n_patterns == df.n_patterns_total]
    plot_recovered_vs_nh(axes[2], full[full.w_gh == "pinv"], group="variant", style_by=None,
                         title=f"all {full.n_patterns_total.iloc[0]}: inits and calibration")
    plot_w_gh_comparison(axes[3], full[full.variant != "sparse:exact"], column="frac_recovered",
                         title="pinv vs Hebbian W_gh")
    png = save_figure(fig, out / "scaffold-init.png")
    _summary(df, out / "scaffold-init-summary.txt", time.perf_counter() - t0)
    return [csv, png, out / "scaffold-init-summary.txt"]


# --- scaffold-shape: Figures 2-3 ------------------------------------------------------------
def run_shape(args: ExperimentArgs) -> list[Path]:
    runs = args.runs or (1 if args.quick else 3)
    if args.quick:
        configs = [("1-D", ((12,), (5,))), ("2-D", ((3, 4), (4, 5)))]
        grid, npats = [10, 30, 80], [None]
    else:
        configs = [("1-D", ((27,), (64,))), ("3-D", ((3, 3, 3), (4, 4, 4))), ("2-D", ((5, 5), (9, 9)))]
        grid = [20, 40, 60, 80, 100, 130, 160, 200, 250, 300, 400, 600, 1000, 1400, 1800, 2400]
        npats = [1000, None]
    t0 = time.perf_counter()
    rows = sweep(configs, grid, npats, _inits(args, ("sparse",)), ["pinv"], runs, args.seed)
    df = pd.DataFrame(rows, columns=COLUMNS)
    out = Path(args.out)
    csv = _write_csv(df, out / "scaffold-shape.csv")

    png = plot_shape(df, out)
    _summary(df, out / "scaffold-shape-summary.txt", time.perf_counter() - t0)
    return [csv, png, out / "scaffold-shape-summary.txt"]


def plot_shape(df: pd.DataFrame, out: Path) -> Path:
    """Figures 2-3 from the ``scaffold-shape`` table; writes the PNG."""
    from analysis.report.plots.scaffold_capacity import plot_error_vs_nh, plot_recovered_vs_nh

    fig, axes = _figure(3)
    full = df[df.n_patterns == df.n_patterns_total]
    plot_error_vs_nh(axes[0], full, group="modules", style_by=None,
                     title="Fig. 2: h error, all patterns, 1-D/2-D/3-D")
    plot_recovered_vs_nh(axes[1], full, group="modules", column="frac_recovered",
                         title="Fig. 3: all patterns, winner-take-all")
    plot_recovered_vs_nh(axes[2], df, group="n_patterns", style_by=None,
                         column="frac_recovered_l1",
                         title="Fig. 3, report's L1 < 0.02, by patterns")
    for ax in axes:
        ax.set_xscale("log")
    return save_figure(fig, Path(out) / "scaffold-shape.png")


def _summary(df: pd.DataFrame, path: Path, seconds: float) -> Path:
    keys = ["modules", "variant", "w_gh", "n_patterns", "n_h"]
    agg = df.groupby(keys)[["frac_recovered", "frac_recovered_l1", "mean_abs_h_error",
                            "rel_h_error", "active_fraction"]].agg(["mean", "std"])
    return atomic_write_text(path, f"{len(df)} points in {seconds:.0f} s\n{agg.to_string()}\n")


EXPERIMENTS = (
    Experiment("scaffold-init", "Fig. 1: hippocampal error vs N_h and patterns, sparse vs mean init",
               run_init, frozenset({"inits"})),
    Experiment("scaffold-shape", "Figs. 2-3: 1-D/2-D/3-D modules of similar capacity vs N_h",
               run_shape, frozenset({"inits"})),
)
