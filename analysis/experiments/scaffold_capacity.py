"""The scaffold's capacity: ``N_h`` needed for full recovery, the report's figures 4-5 (section 3.2).

``scaffold-modules``: ``N_h`` needed for every pattern (and for 99 % of them) to be a fixed point
of ``g -> denoise(W_gh h(g))``, against the module sizes (M = 2; 2-D, 3-D, and 1-D up to
(61, 64)) and against the number of modules (1-D modules of sizes 5, 7, 9, 11, 13), in three
setups (``variant``):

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
recoveries; the figure is the start of the final run of full recoveries (``>= 99 %``: the same
on the same scan). Points are :func:`analysis.experiments.scaffold_recall.sweep`'s, with its
columns and seeds.

Options (``options`` dict): ``variants`` (comma list of :data:`MODULE_VARIANTS`).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from analysis.experiments import Experiment, ExperimentArgs
from analysis.experiments.scaffold_recall import COLUMNS, sweep
from analysis.run.io import atomic_write_text, save_figure
from ratslam2.model.grid import GridModules
from ratslam2.model.grid_scaffold import ScaffoldConfig

__all__ = ["EXPERIMENTS", "MODULE_VARIANTS", "plot_modules", "run_modules", "vectorhash_config"]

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

    from analysis.report.plots.scaffold_capacity import nh_needed_table, plot_nh_needed, plot_recovered_vs_nh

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


def _write_csv(df: pd.DataFrame, path: Path) -> Path:
    return atomic_write_text(path, df.to_csv(index=False))


EXPERIMENTS = (
    Experiment("scaffold-modules", "Figs. 4-5: N_h needed for full recovery vs modules and sizes "
               "(report and VectorHaSH setups)",
               run_modules, frozenset({"variants"})),
)
