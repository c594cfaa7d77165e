"""Scaffold experiments: the report's figures 1-5 (sections 3.1-3.2).

Protocol of one point (one configuration, init, ``W_gh`` rule, number of patterns ``n``, ``N_h``
and run): draw a scaffold (:class:`ratslam2.model.grid_scaffold.Scaffold`), learn ``W_gh`` over ``n``
patterns drawn without replacement from all ``N_patts`` grid codes (all of them when
``n = N_patts``), and run one recall ``g -> h -> W_gh h -> denoise -> h'`` for each learned
pattern. Recorded (columns of the CSV):

``frac_recovered``
    fraction whose winner-take-all recall is the pattern itself (a fixed point);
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
- ``scaffold-modules`` (Figures 4-5): ``N_h`` needed for every pattern (and for 99 % of them) to
  be a fixed point of ``g -> denoise(W_gh h(g))``, against the module sizes (M = 2; 2-D, 3-D, and
  1-D up to (61, 64)) and against the number of modules (1-D modules of sizes 5, 7, 9, 11, 13),
  in three setups (``variant``):

  ``report``
      Table 2: sparse init, ``gamma = 0.1``, ``psi = 0.9`` (10 % active), closed-form ``theta``,
      pseudoinverse ``W_gh``.
  ``vectorhash``
      FieteLab/VectorHaSH's capacity code (``capacity_gcpc_vectorized`` in
      ``notebooks/src/assoc_utils_np.py``): ``N(0, 1)`` weights masked to density
      ``exp(-0.4) = 0.67``, fixed threshold ``theta = 0.5`` for every M (30-39 % of h active),
      Hebbian ``W_gh = (1/N) G H^T``, all patterns learned (:func:`vectorhash_config`).
  ``vectorhash-pinv``
      the same init with the pseudoinverse ``W_gh`` (which of the two changes matters).

  ``N_h`` is scanned upward on a fixed grid and the scan stops after two consecutive full
  recoveries; the figure is the start of the final run of full recoveries (``>= 99 %``: the
  same on the same scan). Measured (3 runs, seed 0; ``results/experiments/scaffold-modules``):
  only ``vectorhash`` at 99 % shows the claim "grows with M, not with the sizes": M = 2 levels
  off at 190-235 from 675 to 9,801 patterns, while M = 2, 3, 4, 5 (35 to 45,045 patterns) needs
  117, 213, 331, 405 (M = 4, 3,465 patterns: 331, against 192-235 for M = 2 at 3,904-3,969).
  Asking for *every* pattern adds a growth with log N_patts in every setup (the worst of N
  patterns; ``vectorhash`` M = 2: 75 -> 405 for 12 -> 9,801 patterns), and the ``report`` and
  ``vectorhash-pinv`` setups grow with log N_patts whichever adds the patterns, modules or sizes.

Options (``options`` dict): ``inits`` (comma list; init and shape); ``variants`` (comma list of
:data:`MODULE_VARIANTS`; modules).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from analysis.experiments import Experiment, ExperimentArgs
from analysis.run.io import atomic_write_text, save_figure
from ratslam2.model.grid import GridModules
from ratslam2.model.grid_scaffold import Scaffold, ScaffoldConfig

__all__ = [
    "EXPERIMENTS", "sweep", "run_init", "run_shape", "run_modules", "plot_shape", "plot_modules",
    "vectorhash_config", "MODULE_VARIANTS",
]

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

    from analysis.report.plots.scaffold import (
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
    from analysis.report.plots.scaffold import plot_error_vs_nh, plot_recovered_vs_nh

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


# --- scaffold-modules: Figures 4-5 ----------------------------------------------------------
NH_GRID = [8, 12, 16, 24, 32, 40, 48, 64, 80, 96, 112, 128, 144, 160, 192, 224, 256, 288, 320,
           384, 448, 512, 640, 768, 1024, 1280, 1536]

#: Density of VectorHaSH's grid -> hippocampus mask: ``0.4 N_h N_g`` entries zeroed at random
#: *with replacement* ("connection probability" 0.6), which keeps ``exp(-0.4)`` of them.
VH_GAMMA = math.exp(-0.4)
#: VectorHaSH's fixed threshold: ``h = ReLU(W_hg g - 0.5)`` for every ``M``.
VH_THETA = 0.5


def vectorhash_config(modules: GridModules, theta: float = VH_THETA, gamma: float = VH_GAMMA,
                      w_gh: str = "hebbian") -> ScaffoldConfig:
    """The scaffold of VectorHaSH's capacity code, as a :class:`ScaffoldConfig`.

    Sparse init with density ``gamma`` and the fixed threshold ``theta``; ``psi`` is the value for
    which eq. 15 gives exactly ``theta`` (``psi = Phi(theta / sqrt(M gamma))``), so the
    threshold does not move with ``M`` while the active fraction does (about 30 % at M = 2, 39 %
    at M = 5). ``W_gh`` Hebbian, ``(1/N) G H^T``, as in their code.
    """
    psi = float(stats.norm.cdf(theta / math.sqrt(modules.n_modules * gamma)))
    # a Hebbian W_gh needs only G H^T: "normal" skips the chunked QR that "qr" would do for nothing
    return ScaffoldConfig(modules=modules.sizes, init="sparse", gamma=gamma, psi=psi, w_gh=w_gh,
                          solver="normal" if w_gh == "hebbian" else "qr")


#: name -> (init variant, W_gh rule, base config or callable); "report" is Table 2.
MODULE_VARIANTS = {
    "report": ("sparse", "pinv", None),
    "vectorhash": ("sparse", "hebbian", vectorhash_config),
    "vectorhash-pinv": ("sparse", "pinv", lambda gm: vectorhash_config(gm, w_gh="pinv")),
}

_SIZES_2D = [((2, 2), (3, 3)), ((3, 3), (4, 4)), ((4, 4), (5, 5)), ((5, 5), (7, 7)),
             ((7, 7), (9, 9)), ((9, 9), (11, 11))]
_SIZES_3D = [((2, 2, 2), (3, 3, 3)), ((3, 3, 3), (4, 4, 4)), ((4, 4, 4), (5, 5, 5))]
_SIZES_1D = [((3,), (4,)), ((5,), (6,)), ((7,), (8,)), ((11,), (13,)), ((16,), (17,)),
             ((25,), (27,)), ((31,), (32,)), ((61,), (64,))]
_MODULES_1D = [((5,), (7,)), ((5,), (7,), (9,)), ((5,), (7,), (9,), (11,)),
               ((5,), (7,), (9,), (11,), (13,))]


def _module_configs(quick: bool):
    if quick:
        return [("sizes, M=2, 2-D", ((2, 2), (3, 3))), ("sizes, M=2, 2-D", ((3, 3), (4, 5))),
                ("modules, 1-D", ((5,), (7,))), ("modules, 1-D", ((5,), (7,), (9,)))]
    return ([("sizes, M=2, 2-D", c) for c in _SIZES_2D]
            + [("sizes, M=2, 3-D", c) for c in _SIZES_3D]
            + [("sizes, M=2, 1-D", c) for c in _SIZES_1D]
            + [("modules, 1-D", c) for c in _MODULES_1D])


def run_modules(args: ExperimentArgs) -> list[Path]:
    runs = args.runs or (1 if args.quick else 3)
    raw = args.options.get("variants")
    variants = tuple(raw.split(",")) if isinstance(raw, str) else tuple(raw or MODULE_VARIANTS)
    for v in variants:
        if v not in MODULE_VARIANTS:
            raise ValueError(f"variants: {v!r} is not one of {tuple(MODULE_VARIANTS)}")
    configs = _module_configs(args.quick)
    t0 = time.perf_counter()
    rows = []
    for v in variants:
        init, w_gh, base = MODULE_VARIANTS[v]
        for ci, config in enumerate(configs):
            rows += sweep([config], NH_GRID, [None], [init], [w_gh], runs, args.seed,
                          stop_after=2, base=base, variant=v, config_index=ci)
    df = pd.DataFrame(rows, columns=COLUMNS)
    out = Path(args.out)
    csv = _write_csv(df, out / "scaffold-modules.csv")

    paths = plot_modules(df, out)
    summary = out / "scaffold-modules-summary.txt"
    needed = pd.read_csv(out / "scaffold-modules-needed.csv")
    agg = needed.groupby(["variant", "sweep", "modules", "n_modules", "n_patterns"], sort=False)[
        ["nh_needed", "nh_needed_99"]]
    text = agg.agg(["mean", "std", "min", "max"]).round(1).to_string()
    act = df.groupby(["variant", "n_modules"])["active_fraction"].mean().round(3).to_string()
    atomic_write_text(summary, f"N_h needed (all / >=99 % fixed points), {runs} runs, "
                               f"{time.perf_counter() - t0:.0f} s\n{text}\n\n"
                               f"mean active fraction of h\n{act}\n")
    return [csv, *paths, summary]


def plot_modules(df: pd.DataFrame, out: Path) -> list[Path]:
    """Figures 4-5 from the ``scaffold-modules`` table; writes the N_h-needed CSV and the PNG.

    One column a variant. Row 1: N_h needed for *every* pattern to be a fixed point against
    N_patts (log), one line a sweep; row 2: the same for 99 % of the patterns. Row 3: N_h needed
    against M for the module sweep (lines; solid every pattern, dashed 99 %) with every M = 2
    configuration of the size sweeps beside it (points at M = 2), and the fraction of fixed
    points against N_h for the VectorHaSH-faithful variant.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from analysis.report.plots.scaffold import nh_needed_table, plot_nh_needed, plot_recovered_vs_nh

    out = Path(out)
    needed = nh_needed_table(df)
    needed["nh_needed_99"] = nh_needed_table(df, level=0.99)["nh_needed"].to_numpy()
    needed_csv = _write_csv(needed, out / "scaffold-modules-needed.csv")
    variants = list(dict.fromkeys(needed["variant"]))
    ncols = max(len(variants), 2)
    fig, grid = plt.subplots(3, ncols, figsize=(5.0 * ncols, 12.0), squeeze=False)
    top = needed[["nh_needed", "nh_needed_99"]].max().max()
    ymax = float(top) * 1.1 if np.isfinite(top) else 1.0
    for j, v in enumerate(variants):
        sub = needed[needed.variant == v]
        for i, (col, what) in enumerate((("nh_needed", "every pattern"), ("nh_needed_99", "99 %"))):
            plot_nh_needed(grid[i, j], sub, x="n_patterns", column=col,
                           title=f"{v}: N_h needed ({what}) vs N_patts",
                           xlabel="patterns N_patts (log)")
            grid[i, j].set_xscale("log")
            grid[i, j].set_ylim(0, ymax)
    ax = grid[2, 0]
    mods = needed[needed.sweep.str.startswith("modules")]
    for i, v in enumerate(variants):
        for col, ls in (("nh_needed", "-"), ("nh_needed_99", "--")):
            agg = mods[mods.variant == v].groupby("n_modules")[col].agg(["mean", "std"]).fillna(0.0)
            ax.errorbar(agg.index, agg["mean"], yerr=agg["std"], color=f"C{i}", marker="o",
                        capsize=3, linestyle=ls, label=f"{v} ({'all' if ls == '-' else '99 %'})")
        m2 = needed[(needed.variant == v) & needed.sweep.str.startswith("sizes")]
        m2 = m2.groupby("modules")[["nh_needed", "nh_needed_99"]].mean()
        off = 1.75 + 0.08 * i
        ax.scatter(np.full(len(m2), off), m2["nh_needed"], color=f"C{i}", s=10, marker="^")
        ax.scatter(np.full(len(m2), off), m2["nh_needed_99"], color=f"C{i}", s=10, marker="v",
                   facecolors="none")
    ax.set_xlabel("modules M (line: 1-D 5,7,9,11,13; triangles left of M=2: every M=2 size)")
    ax.set_ylabel("$N_h$ needed")
    ax.set_title("N_h needed vs M (solid: every pattern, dashed: 99 %)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6)
    vh = df[df.variant == ("vectorhash" if "vectorhash" in variants else variants[0])]
    plot_recovered_vs_nh(grid[2, 1], vh, group="modules",
                         title=f"{vh.variant.iloc[0]}: fixed points vs N_h")
    grid[2, 1].set_xscale("log")
    grid[2, 1].legend(fontsize=5, ncol=2, title="modules", title_fontsize=6)
    for extra in grid[2, 2:]:
        extra.axis("off")
    fig.tight_layout()
    png = save_figure(fig, out / "scaffold-modules.png")
    plt.close(fig)
    return [needed_csv, png]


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
    Experiment("scaffold-modules", "Figs. 4-5: N_h needed for full recovery vs modules and sizes "
               "(report and VectorHaSH setups)",
               run_modules, frozenset({"variants"})),
)
