"""Hippocampal-sensory memory experiments: the report's figures 6-12 (sections 3.3-3.4).

Protocol, per run (10 by default): build a scaffold with Table 2's hyperparameters
(``ratslam2.model.grid_scaffold``, a fresh random ``W_hg`` each run); draw ``n_max`` distinct places (grid
fixed points, without replacement) and ``n_max`` distinct images from the whitened pool; learn the
pairs ``(s_i, h_i)`` one by one; after ``n`` pairs, for ``n`` on a log-spaced schedule (which
always includes ``N_h``), measure with ``s_hat_i = recall_s(h_i)``:

``l2_all``
    mean over the ``n`` learned images of the mean squared error per sensory neuron,
    ``mean_i ||s_hat_i - s_i||^2 / n_s`` (the report's "L2 error per neuron");
``l1_first`` / ``l1_last``
    mean absolute error per neuron of the first (stability) and of the latest (plasticity) image;
``*_mean_baseline``
    the same errors when the mean image of the pool is given as the recall;
``h_l2_all``
    mean squared error per hippocampal neuron of ``recall_h(s_i)`` (the direction RatSLAM 2.0
    uses to recognise places), with ``h_l2_mean_baseline`` for the mean fixed point;
``w_sh_norm``, ``w_hs_norm``, ``s_hat_norm``
    Frobenius norms of the weights and the mean norm of the recalled images (does it explode?).

Seeds: run ``r`` splits ``SeedSequence(seed).spawn(runs)[r]`` with
:func:`ratslam2.core.seeds.split_run_seed`: its ``world`` stream draws the scaffold, ``sensors`` the
images and ``estimator`` the places.

Options (``--set KEY=VALUE``): ``source`` (``digits`` default, ``camera:NAME``; ``--mnist DIR``
selects MNIST), ``whiten`` (``zca`` default, ``standardise``, ``none``), ``n_max`` (default
``2 N_h``), ``points`` (schedule length, default 40), ``h_mean`` (``closed-form`` default: the
rectified-normal mean of ERRATA 4 with the normal approximation of eq. 14; ``empirical``: the mean
of h over all fixed points of the run's scaffold).
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from analysis.experiments import Experiment, ExperimentArgs
from analysis.run.threads import single_blas_thread
from ratslam2.model.memory import MemoryConfig, hippocampal_mean, make_learner

__all__ = [
    "EXPERIMENTS",
    "PINV_LEARNERS",
    "HEBBIAN_LEARNERS",
    "log_schedule",
    "h_mean_closed_form",
    "memory_curves",
    "summarise",
]

#: figure 6/9 learners: label -> config (Table 1 hyperparameters for the iterative ones)
PINV_LEARNERS: dict[str, MemoryConfig] = {
    "analytic-pinv": MemoryConfig(kind="analytic-pinv"),
    "iterative-pinv": MemoryConfig(kind="iterative-pinv"),
    "iterative-pinv-eps1e-3": MemoryConfig(kind="iterative-pinv", epsilon_hs=1e-3, epsilon_sh=1e-3),
    "iterative-pinv-forgetting": MemoryConfig(kind="iterative-pinv", forgetting=True),
    "analytic-pinv-zero-padded": MemoryConfig(kind="analytic-pinv", analytic_reading="zero-padded"),
}

#: figures 7, 8, 10-12 learners (h_mean of the centred kinds is filled in per run)
HEBBIAN_LEARNERS: dict[str, MemoryConfig] = {
    "hebbian": MemoryConfig(kind="hebbian"),
    "hebbian-centred": MemoryConfig(kind="hebbian-centred", h_mean=0.0),
    "hebbian-reinforced": MemoryConfig(kind="hebbian-reinforced"),
    "hebbian-centred-reinforced": MemoryConfig(kind="hebbian-centred-reinforced", h_mean=0.0),
    "hebbian-reinforced-literal": MemoryConfig(kind="hebbian-reinforced", reinforcement="literal"),
}

COLUMNS = (
    "learner", "run", "n_stored", "l2_all", "l1_first", "l1_last", "l2_mean_baseline",
    "l1_first_mean_baseline", "l1_last_mean_baseline", "h_l2_all", "h_l2_mean_baseline",
    "w_sh_norm", "w_hs_norm", "s_hat_norm", "h_mean", "active_fraction", "seconds",
)


def log_schedule(n_max: int, points: int = 40, extra=()) -> tuple[int, ...]:
    """Log-spaced integers in [1, n_max] (about ``points`` of them) plus ``extra`` ones."""
    if n_max < 1:
        raise ValueError(f"n_max must be >= 1, got {n_max}")
    base = np.unique(np.round(np.geomspace(1, n_max, max(points, 2))).astype(int))
    more = [int(e) for e in extra if 1 <= e <= n_max]
    return tuple(sorted(set(base.tolist()) | set(more) | {n_max}))


def h_mean_closed_form(scaffold) -> float:
    """h-bar of ERRATA 4 for a built scaffold (:func:`ratslam2.model.memory.hippocampal_mean`)."""
    from ratslam2.model.scaffold_threshold import mu_mean

    cfg = scaffold.config
    m = scaffold.modules.n_modules
    mu = mu_mean(m, cfg.sigma, cfg.psi) if cfg.init == "mean" else 0.0
    return hippocampal_mean(m, scaffold.theta, init=cfg.init, gamma=cfg.gamma, mu=mu, sigma=cfg.sigma)


def _metrics(learner, s, h, k, s_mean, h_mean_vec) -> dict[str, float]:
    s_k, h_k = s[:k], h[:k]
    s_hat = learner.recall_s(h_k)
    err = s_hat - s_k
    h_hat = learner.recall_h(s_k)
    return {
        "l2_all": float(np.mean(err**2)),
        "l1_first": float(np.mean(np.abs(err[0]))),
        "l1_last": float(np.mean(np.abs(err[k - 1]))),
        "l2_mean_baseline": float(np.mean((s_mean - s_k) ** 2)),
        "l1_first_mean_baseline": float(np.mean(np.abs(s_mean - s_k[0]))),
        "l1_last_mean_baseline": float(np.mean(np.abs(s_mean - s_k[k - 1]))),
        "h_l2_all": float(np.mean((h_hat - h_k) ** 2)),
        "h_l2_mean_baseline": float(np.mean((h_mean_vec - h_k) ** 2)),
        "w_sh_norm": float(np.linalg.norm(learner.weights_sh)),
        "w_hs_norm": float(np.linalg.norm(learner.weights_hs)),
        "s_hat_norm": float(np.mean(np.linalg.norm(s_hat, axis=1))),
    }


def memory_curves(
    pool: np.ndarray,
    learners: Mapping[str, MemoryConfig],
    scaffold_config,
    n_max: int,
    schedule,
    runs: int,
    seed: int = 0,
    h_mean_source: str = "closed-form",
    progress=None,
) -> list[dict]:
    """Learn ``n_max`` (image, place) pairs one by one per run and learner; metrics on ``schedule``.

    Parameters
    ----------
    pool : ndarray, shape (n_images, n_s)
        Whitened sensory vectors to draw from (``n_images >= n_max``).
    learners : mapping label -> MemoryConfig
        Centred kinds get their ``h_mean`` per run (``h_mean_source``).
    scaffold_config : ratslam2.model.grid_scaffold.ScaffoldConfig
    n_max : int
        Pairs learned per run (<= the scaffold's number of fixed points).
    schedule : iterable of int
        Numbers of stored pairs after which the metrics are taken.

    Returns
    -------
    list of dict
        One row per (learner, run, n_stored) with the keys of :data:`COLUMNS`.
    """
    if h_mean_source not in ("closed-form", "empirical"):
        raise ValueError(f"h_mean must be 'closed-form' or 'empirical', got {h_mean_source!r}")
    pool = np.asarray(pool, dtype=float)
    if n_max > pool.shape[0]:
        raise ValueError(f"n_max={n_max} exceeds the {pool.shape[0]} images of the dataset")
    schedule = sorted({int(k) for k in schedule if 1 <= k <= n_max})
    s_mean = pool.mean(axis=0)
    rows: list[dict] = []
    with single_blas_thread():
        _curves(rows, pool, s_mean, learners, scaffold_config, n_max, schedule, runs, seed,
                h_mean_source, progress)
    return rows


def _curves(rows, pool, s_mean, learners, scaffold_config, n_max, schedule, runs, seed,
            h_mean_source, progress):
    from ratslam2.core.seeds import split_run_seed
    from ratslam2.model.grid_scaffold import Scaffold

    for r, child in enumerate(np.random.SeedSequence(seed).spawn(runs)):
        streams = split_run_seed(child)
        world, sensors, places = (np.random.default_rng(c) for c in (
            streams.world, streams.sensors, streams.estimator))
        scaffold = Scaffold.build(scaffold_config, world)
        n_patts = scaffold.modules.n_patterns
        if n_max > n_patts:
            raise ValueError(f"n_max={n_max} exceeds the scaffold's {n_patts} fixed points")
        all_h = scaffold.hippocampal(scaffold.modules.grid_state(
            scaffold.modules.pattern_positions(np.arange(n_patts))))
        chosen = places.choice(n_patts, size=n_max, replace=False)
        h = all_h[chosen]
        s = pool[sensors.choice(pool.shape[0], size=n_max, replace=False)]
        h_mean_vec = all_h.mean(axis=0)
        hbar = h_mean_closed_form(scaffold) if h_mean_source == "closed-form" else float(all_h.mean())
        for label, cfg in learners.items():
            if "centred" in cfg.kind:
                cfg = dataclasses.replace(cfg, h_mean=hbar)
            fixed = all_h.T if cfg.analytic_reading == "zero-padded" and cfg.kind == "analytic-pinv" else None
            learner = make_learner(cfg, s.shape[1], h.shape[1], fixed_points=fixed)
            t0 = time.perf_counter()
            done = 0
            for k in schedule:
                learner.learn_sequence(s[done:k], h[done:k])
                done = k
                row = {"learner": label, "run": r, "n_stored": k}
                row.update(_metrics(learner, s, h, k, s_mean, h_mean_vec))
                row.update(h_mean=hbar, active_fraction=scaffold.active_fraction,
                           seconds=time.perf_counter() - t0)
                rows.append(row)
            if progress is not None:
                progress(f"run {r} {label}: {time.perf_counter() - t0:.2f} s")


def summarise(df, n_h: int) -> dict:
    """The figures the issue asks for, per learner, from the curves' mean over runs."""
    out: dict = {"n_h": n_h, "runs": int(df["run"].nunique()), "learners": {}}
    for learner in df["learner"].unique():
        sub = df[df["learner"] == learner]
        g = sub.groupby("n_stored")
        m = g.mean(numeric_only=True)
        sd = g.std(ddof=1, numeric_only=True)
        ratio = m["l2_all"] / m["l2_mean_baseline"]
        first_ratio = m["l1_first"] / m["l1_first_mean_baseline"]
        # first n at which the first image is recalled no better than the mean image
        lost = first_ratio[first_ratio >= 1.0]
        near_zero = ratio[ratio > 0.01]
        at = m.index[m.index >= n_h]
        info = {
            "max_l2_over_baseline": float(ratio.max()),
            "n_at_max_l2_over_baseline": int(ratio.idxmax()),
            "first_n_l2_above_1pct_of_baseline": int(near_zero.index[0]) if len(near_zero) else None,
            "first_n_first_image_lost": int(lost.index[0]) if len(lost) else None,
            "final_n": int(m.index[-1]),
            "final_l2_over_baseline": float(ratio.iloc[-1]),
            "final_l1_first": float(m["l1_first"].iloc[-1]),
            "final_l1_first_baseline": float(m["l1_first_mean_baseline"].iloc[-1]),
            "w_sh_norm_at_10": float(m["w_sh_norm"].loc[m.index[m.index >= 10][0]]) if (m.index >= 10).any() else None,
            "w_sh_norm_final": float(m["w_sh_norm"].iloc[-1]),
            "s_hat_norm_final": float(m["s_hat_norm"].iloc[-1]),
        }
        if len(at):
            k = int(at[0])
            info.update({
                "at_n_h": k,
                "l2_all_at_n_h": float(m.loc[k, "l2_all"]),
                "l2_baseline_at_n_h": float(m.loc[k, "l2_mean_baseline"]),
                "l1_first_at_n_h": float(m.loc[k, "l1_first"]),
                "l1_first_sd_at_n_h": float(sd.loc[k, "l1_first"]) if out["runs"] > 1 else 0.0,
                "l1_first_baseline_at_n_h": float(m.loc[k, "l1_first_mean_baseline"]),
                "l1_last_at_n_h": float(m.loc[k, "l1_last"]),
                "l1_last_baseline_at_n_h": float(m.loc[k, "l1_last_mean_baseline"]),
                "h_l2_at_n_h": float(m.loc[k, "h_l2_all"]),
            })
        # growth exponent of the weight norm over the second half of the (log) schedule
        idx = m.index[m.index >= max(2, m.index[-1] // 8)]
        if len(idx) >= 2:
            slope = np.polyfit(np.log(idx.to_numpy(float)), np.log(m.loc[idx, "w_sh_norm"] + 1e-300), 1)[0]
            info["w_sh_norm_loglog_slope"] = float(slope)
        info["seconds_per_run"] = float(sub.groupby("run")["seconds"].max().mean())
        out["learners"][learner] = info
    return out


# ------------------------------------------------------------------------------------------------
# The two experiments
# ------------------------------------------------------------------------------------------------


#: The memory experiments' ``--set`` options.
MEMORY_OPTIONS = frozenset({"source", "whiten", "n_max", "points", "h_mean", "n_h"})


def _options(args: ExperimentArgs) -> dict:
    allowed = MEMORY_OPTIONS
    unknown = sorted(set(args.options) - allowed)
    if unknown:
        raise ValueError(f"unknown option {unknown[0]!r} for the memory experiments; allowed: {', '.join(sorted(allowed))}")
    return dict(args.options)


def _prepare(args: ExperimentArgs):
    from analysis.experiments.datasets import load_sensory, whiten
    from ratslam2.model.grid_scaffold import ScaffoldConfig

    opts = _options(args)
    n_h = int(opts.get("n_h", 50 if args.quick else 400))
    scaffold_config = ScaffoldConfig(modules=((3, 3, 3), (4, 4, 4)), n_h=n_h, init="sparse",
                                     psi=0.9, gamma=0.1)  # Table 2
    dataset = load_sensory(str(opts.get("source", "digits")), mnist=args.mnist, seed=args.seed)
    pool = whiten(dataset.vectors, str(opts.get("whiten", "zca")))
    n_max = int(opts.get("n_max", 2 * n_h))
    n_max = min(n_max, pool.shape[0])
    points = int(opts.get("points", 12 if args.quick else 40))
    runs = args.runs if args.runs is not None else (2 if args.quick else 10)
    schedule = log_schedule(n_max, points, extra=(n_h, n_h // 2, 3 * n_h // 4))
    return opts, scaffold_config, dataset, pool, n_max, schedule, runs


def _run(args: ExperimentArgs, name: str, learners: Mapping[str, MemoryConfig], figures) -> list[Path]:
    import pandas as pd

    from analysis.run.io import atomic_write_text

    opts, scaffold_config, dataset, pool, n_max, schedule, runs = _prepare(args)
    t0 = time.perf_counter()
    rows = memory_curves(pool, learners, scaffold_config, n_max, schedule, runs, args.seed,
                         str(opts.get("h_mean", "closed-form")))
    df = pd.DataFrame(rows, columns=list(COLUMNS))
    out = Path(args.out)
    paths = [atomic_write_text(out / "curves.csv", df.to_csv(index=False))]
    summary = summarise(df, scaffold_config.n_h)
    summary.update(
        experiment=name, dataset=dataset.name, n_s=int(pool.shape[1]), n_max=n_max,
        whiten=str(opts.get("whiten", "zca")), h_mean_source=str(opts.get("h_mean", "closed-form")),
        h_mean=float(df["h_mean"].mean()), active_fraction=float(df["active_fraction"].mean()),
        scaffold=dataclasses.asdict(scaffold_config), seed=args.seed,
        wall_seconds=time.perf_counter() - t0,
    )
    paths.append(atomic_write_text(out / "summary.json", json.dumps(summary, indent=2, default=str)))
    label = f"{dataset.name}, whitening {opts.get('whiten', 'zca')}, h-bar {summary['h_mean_source']}"
    paths.extend(figures(df, out, scaffold_config.n_h, label))
    return paths


def _figure(df, path, n_h, dataset, metric, baseline, title, ylabel, logy=False, ylim=None, xlim=None,
            logx=True, learners=None, baseline_label="mean image (baseline)"):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from analysis.report.plots.memory import plot_memory_curves
    from analysis.run.io import save_figure

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    plot_memory_curves(ax, df, metric, baseline=baseline, n_h=n_h, logy=logy, logx=logx,
                       ylim=ylim, xlim=xlim, learners=learners, baseline_label=baseline_label)
    ax.set_title(f"{title}\n({dataset}; N_h={n_h}, {df['run'].nunique()} runs, mean ± 1 sd)", fontsize=9)
    ax.set_ylabel(ylabel)
    saved = save_figure(fig, path)
    plt.close(fig)
    return saved


def _pinv_figures(df, out, n_h, dataset):
    return [
        _figure(df, out / "fig06_l2_all.png", n_h, dataset, "l2_all", "l2_mean_baseline",
                "Fig. 6: error over all learned images, pseudoinverse learners",
                "mean squared error per neuron"),
        _figure(df, out / "fig06_l2_all_linear.png", n_h, dataset, "l2_all", "l2_mean_baseline",
                "Fig. 6 (linear axes)", "mean squared error per neuron", logx=False),
        _figure(df, out / "fig09_l1_first.png", n_h, dataset, "l1_first", "l1_first_mean_baseline",
                "Fig. 9: L1 error of the first image, pseudoinverse learners",
                "mean absolute error per neuron"),
        _figure(df, out / "fig09b_h_l2_all.png", n_h, dataset, "h_l2_all", "h_l2_mean_baseline",
                "Recall of h from s over all learned pairs", "mean squared error per h neuron",
                baseline_label="mean fixed point (baseline)"),
    ]


def _ylim_around(df, baseline, factor=3.0):
    top = float(df[baseline].mean()) * factor
    return (0.0, top)


def _hebbian_figures(df, out, n_h, dataset):
    # The report's four variants in figures 7-12; the literal reading of its reinforcement formula
    # diverges by orders of magnitude and gets a figure of its own (fig07c).
    main = [n for n in ("hebbian", "hebbian-centred", "hebbian-reinforced", "hebbian-centred-reinforced")
            if n in set(df["learner"])]
    return [
        _figure(df, out / "fig07_l2_all.png", n_h, dataset, "l2_all", "l2_mean_baseline",
                "Fig. 7: error over all learned images, Hebbian variants", "mean squared error per neuron",
                logy=True, ylim=(1e-4, None), learners=main),
        _figure(df, out / "fig07b_weight_norm.png", n_h, dataset, "w_sh_norm", None,
                "Norm of W_sh (do the weights explode?)", "||W_sh||_F", logy=True, learners=main),
        _figure(df, out / "fig07c_literal_reinforcement.png", n_h, dataset, "l2_all", "l2_mean_baseline",
                "The report's printed reinforcement rule, taken literally", "mean squared error per neuron",
                logy=True, ylim=(1e-4, None)),
        _figure(df, out / "fig08_l2_all_zoom.png", n_h, dataset, "l2_all", "l2_mean_baseline",
                "Fig. 8: as Fig. 7, zoomed in on y", "mean squared error per neuron",
                ylim=_ylim_around(df, "l2_mean_baseline"), learners=main),
        _figure(df, out / "fig10_l1_first.png", n_h, dataset, "l1_first", "l1_first_mean_baseline",
                "Fig. 10: L1 error of the first image, Hebbian variants (zoom on y)",
                "mean absolute error per neuron", ylim=_ylim_around(df, "l1_first_mean_baseline"),
                learners=main),
        _figure(df, out / "fig11_l1_first_zoom.png", n_h, dataset, "l1_first", "l1_first_mean_baseline",
                "Fig. 11: as Fig. 10, zoomed in on x and y", "mean absolute error per neuron",
                ylim=_ylim_around(df, "l1_first_mean_baseline", 1.6), xlim=(1, max(2, n_h // 4)),
                logx=False, learners=main),
        _figure(df, out / "fig12_l1_last.png", n_h, dataset, "l1_last", "l1_last_mean_baseline",
                "Fig. 12: L1 error of the last-learned image, Hebbian variants",
                "mean absolute error per neuron", ylim=_ylim_around(df, "l1_last_mean_baseline", 1.6),
                learners=main),
    ]


def run_pinv(args: ExperimentArgs) -> list[Path]:
    return _run(args, "memory-pinv", PINV_LEARNERS, _pinv_figures)


def run_hebbian(args: ExperimentArgs) -> list[Path]:
    return _run(args, "memory-hebbian", HEBBIAN_LEARNERS, _hebbian_figures)


EXPERIMENTS = (
    Experiment("memory-pinv", "figures 6, 9: analytic vs iterative pseudoinverse hippocampal-sensory memory", run_pinv,
               MEMORY_OPTIONS),
    Experiment("memory-hebbian", "figures 7, 8, 10-12: Hebbian variants of hippocampal-sensory memory", run_hebbian,
               MEMORY_OPTIONS),
)
