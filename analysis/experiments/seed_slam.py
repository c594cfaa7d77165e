"""``ratslam2 experiment seed-slam``: the report's RatSLAM 2.0 test (section 3.5, figures 13-18).

Protocol: the ``seed-kidnap`` scenario (ten steps forward, a 90 degree right turn in fifteen steps
of 6 degrees, a kidnap back to the start, ten steps forward), replayed to RatSLAM 2.0 in every
configuration of the report's grid, over several seeds (5 by default; each seed a new recording,
new odometry noise and a new scaffold). The grid is ``analysis/sweeps/report-grid.toml``, the
file ``ratslam2 sweep`` runs too (one source): smoothing after each ratshift, on top of the
attractor dynamics (Table 3): softmax at four temperatures, polynomial at three exponents, or
argmax, each with the additive or multiplicative merge; and hard or soft store, store always or
on change, sparsity psi 0.1 (Table 3) or 0.9 (Table 2) on softmax T = 0.1. Beside them, our
``ratslam2`` preset with and without relocalisation. Everything else is Table 3 (the ``report``
preset). ``--quick`` runs every configuration on one seed with a smaller hippocampal layer
(:data:`QUICK_SCAFFOLD`: ``N_h = 200`` and the normal-equations pseudoinverse instead of Table
3's 600 and QR); the grid modules, so the cells a step moves, stay Table 3's.

Outputs in ``args.out``: ``steps.csv`` (configuration columns and, per seed and step, ``err_x``,
``err_y``, ``err_theta``, the belief mass within one cell of the true x-y position,
``relocalised`` and ``familiarity``: the grid loop's recall familiarity, NaN for the
configurations with the experience map, whose loop has no such read-out), ``summary.csv`` (per
configuration: mean |error| over the 25 steps before the kidnap, recovery after it as
:func:`analysis.evaluate.metrics.kidnap_recovery` judges it, the belief mass at the true place
right after the kidnap), and PNG figures like figures 13-18 plus one of the mass at the true
place.

What it reads of an estimator beyond its poses: ``Estimate.info["relocalised"]`` (every
configuration), ``Estimate.info["familiarity"]`` (the grid loop's) and ``belief_xy()`` (the
x-y belief over the coded range, after every step).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from analysis.experiments import Experiment, ExperimentArgs

__all__ = ["EXPERIMENTS", "GRID_FILE", "QUICK_SCAFFOLD", "grid", "run_seed_slam"]

SCENARIO = "seed-kidnap"
#: The report's grid, shared with ``ratslam2 sweep``.
GRID_FILE = Path(__file__).resolve().parent.parent / "sweeps" / "report-grid.toml"
#: ``--quick``'s scaffold fields over every configuration's own: a hippocampal layer of 200 cells
#: (Table 3: 600) whose pseudoinverse comes from ``H H^T`` (Table 3's QR of 64,000 patterns takes
#: minutes). The modules, and so the belief's cells per metre and per radian, are unchanged.
QUICK_SCAFFOLD = {"n_h": 200, "solver": "normal"}


def _columns(cfg) -> dict:
    from ratslam2.model.loop_configs import GridLoopConfig

    grid_loop = isinstance(cfg, GridLoopConfig)  # the map loop neither smooths nor merges
    smoothing = cfg.belief.smoothing if grid_loop else "none"
    parameter = ({"softmax": cfg.belief.temperature, "polynomial": cfg.belief.exponent}.get(smoothing, np.nan)
                 if grid_loop else np.nan)
    return {"smoothing": smoothing, "parameter": float(parameter),
            "merge": cfg.policy.merge if grid_loop else "none",
            "store": cfg.policy.store, "psi": cfg.scaffold.psi, "store_policy": cfg.policy.store_policy,
            "relocalisation": cfg.relocalisation.enabled, "experience_map": not grid_loop}


def _reference(cols: dict) -> bool:
    """The configurations of figure 13's fixed settings: hard store, psi 0.1, store always."""
    return cols["store"] == "hard" and cols["psi"] == 0.1 and cols["store_policy"] == "always"


def grid(quick: bool = False):
    """``(label, columns, spec)`` for every configuration of the experiment (``spec`` an
    :class:`analysis.run.estimators.EstimatorSpec`); ``quick`` puts :data:`QUICK_SCAFFOLD` in
    every one."""
    from analysis.run.estimators import EstimatorSpec
    from analysis.run.sweep import load_grid

    specs = list(load_grid(GRID_FILE).estimators)
    specs += [EstimatorSpec("ratslam2", label="ratslam2 preset"),
              EstimatorSpec("ratslam2", label="ratslam2 preset, no relocalisation",
                            params={"relocalisation": {"enabled": False, "distance": 1.0}})]
    out = []
    for spec in specs:
        if quick:
            params = {k: dict(v) if isinstance(v, dict) else v for k, v in spec.params.items()}
            params["scaffold"] = {**params.get("scaffold", {}), **QUICK_SCAFFOLD}
            spec = replace(spec, params=params)
        out.append((spec.label, _columns(spec.config()), spec))
    return out


def _mass_at_truth(est, truth_xy) -> float:
    xs, ys, p = est.belief_xy()
    cell = float(xs[1] - xs[0])
    ix = np.abs(((xs - truth_xy[0]) + 0.5 * cell * len(xs)) % (cell * len(xs)) - 0.5 * cell * len(xs)) <= 1.01 * cell
    iy = np.abs(((ys - truth_xy[1]) + 0.5 * cell * len(ys)) % (cell * len(ys)) - 0.5 * cell * len(ys)) <= 1.01 * cell
    return float(p[np.ix_(ix, iy)].sum())


def _replay(spec, episode, seed: int):
    from analysis.evaluate import metrics
    from ratslam2.core.seeds import split_run_seed

    est = spec.build()
    est.reset(episode.initial_pose, split_run_seed(seed).estimator, episode.setup)
    n = len(episode)
    poses = np.empty((n, 3))
    mass = np.empty(n)
    rel = np.empty(n)
    fam = np.full(n, np.nan)
    grid_loop = not _columns(spec.config())["experience_map"]  # only it reads out a familiarity
    for i in range(n):
        e = est.step(episode.step(i))
        poses[i] = e.pose.as_array()
        mass[i] = _mass_at_truth(est, episode.truth[i])
        rel[i] = e.info["relocalised"]
        if grid_loop:
            fam[i] = e.info["familiarity"]
    return metrics.error_series(poses, episode.truth), mass, rel, fam


def run_seed_slam(args: ExperimentArgs) -> list[Path]:
    import pandas as pd

    from analysis.evaluate import metrics
    from analysis.run.io import atomic_write_text
    from analysis.run.runner import load_episode
    from analysis.run.threads import single_blas_thread

    runs = args.runs or (1 if args.quick else 5)
    seeds = [args.seed + i for i in range(runs)]
    configs = grid(args.quick)
    out = Path(args.out)
    frames = []
    t0 = time.perf_counter()
    # seeds outermost: each (seed, psi) scaffold is built once and shared (ratslam2.model.recall.scaffold_for);
    # one BLAS thread, as the runner replays (analysis.run.threads)
    with single_blas_thread():
        for seed in seeds:
            episode = load_episode(SCENARIO, seed)
            kidnaps = [k.step for k in episode.kidnaps]
            for label, cols, spec in sorted(configs, key=lambda c: c[1]["psi"]):
                err, mass, rel, fam = _replay(spec, episode, seed)
                frames.append(pd.DataFrame({
                    "config": label, **cols, "seed": seed, "step": np.arange(len(err)),
                    "err_x": err[:, 0], "err_y": err[:, 1], "err_theta": err[:, 2],
                    "mass_at_truth": mass, "relocalised": rel, "familiarity": fam,
                    "kidnap": [int(i in kidnaps) for i in range(len(err))],
                }))
    steps_df = pd.concat(frames, ignore_index=True)
    k = kidnaps[0]
    rows = []
    for label, cols, _ in configs:
        d = steps_df[steps_df["config"] == label]
        before = d[d["step"] < k]
        rec = []
        for _seed, g in d.groupby("seed"):
            g = g.sort_values("step")
            ev = metrics.kidnap_recovery(np.hypot(g["err_x"], g["err_y"]).to_numpy(), g["err_theta"].to_numpy(), [k])
            rec.append(ev[0])
        after = d[d["step"] >= k]
        rows.append({
            "config": label, **cols, "seeds": d["seed"].nunique(),
            "before_abs_err_x_m": before["err_x"].abs().mean(),
            "before_abs_err_y_m": before["err_y"].abs().mean(),
            "before_abs_err_theta_deg": math.degrees(before["err_theta"].abs().mean()),
            "before_pos_err_m": np.hypot(before["err_x"], before["err_y"]).mean(),
            "recovered_fraction": float(np.mean([r.recovered for r in rec])),
            "steps_to_recover_mean": float(np.mean([r.steps_to_recover for r in rec if r.recovered]))
            if any(r.recovered for r in rec) else np.nan,
            "final_pos_err_m": np.hypot(d[d["step"] == d["step"].max()]["err_x"],
                                        d[d["step"] == d["step"].max()]["err_y"]).mean(),
            "mass_at_truth_after_kidnap": d[d["step"] == k]["mass_at_truth"].mean(),
            "max_mass_at_truth_after_kidnap": after.groupby("seed")["mass_at_truth"].max().mean(),
            "relocalisations_per_run": d.groupby("seed")["relocalised"].sum().mean(),
        })
    summary = pd.DataFrame(rows).sort_values("before_pos_err_m")
    paths = [
        atomic_write_text(out / "steps.csv", steps_df.to_csv(index=False)),
        atomic_write_text(out / "summary.csv", summary.to_csv(index=False)),
    ]
    paths += plot_seed_slam(steps_df, out, kidnaps)
    atomic_write_text(out / "timing.txt", f"{len(configs)} configurations x {runs} seeds in "
                                          f"{time.perf_counter() - t0:.1f} s\n")
    return paths


def plot_seed_slam(steps_df, out: Path, kidnaps) -> list[Path]:
    """Figures 13-18 (and the mass at the true place) from the per-step table."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from analysis.report.plots.slam import plot_error_over_time, plot_mass_at_truth
    from analysis.run.io import save_figure

    configs = steps_df.drop_duplicates("config")

    def pick(smoothings, merges):
        """Labels of the reference configurations with these smoothers and merges."""
        d = configs[configs["smoothing"].isin(smoothings) & configs["merge"].isin(merges)
                    & (configs["store"] == "hard") & (configs["psi"] == 0.1)
                    & (configs["store_policy"] == "always") & ~configs["experience_map"]]
        return list(d.drop_duplicates(["smoothing", "parameter", "merge"])["config"])

    groups = {
        "fig13_14_smoothing": (pick(["softmax", "polynomial", "argmax"], ["multiplicative"]),
                               "smoothing methods (multiplicative, hard, psi 0.1, always)"),
        "fig15_16_polynomial": (pick(["polynomial"], ["additive", "multiplicative"]),
                                "polynomial smoothing: additive vs multiplicative"),
        "fig17_18_softmax": (pick(["softmax"], ["additive", "multiplicative"]),
                             "softmax smoothing: additive vs multiplicative"),
    }
    paths = []
    for name, (want, title) in groups.items():
        if not want:
            continue
        fig, axes = plt.subplots(2, 1, figsize=(8, 8), sharex=True)
        plot_error_over_time(axes[0], steps_df, want, axis="y", kidnaps=kidnaps, title=f"y error: {title}")
        plot_error_over_time(axes[1], steps_df, want, axis="theta", kidnaps=kidnaps, title=f"θ error: {title}")
        paths.append(save_figure(fig, out / f"{name}.png"))
        plt.close(fig)
    spread = pick(["softmax", "argmax"], ["additive", "multiplicative"])[:4]
    ours = list(configs[configs["experience_map"]]["config"])
    fig, axes = plt.subplots(2, 1, figsize=(8, 8), sharex=True)
    plot_mass_at_truth(axes[0], steps_df, spread + ours, kidnaps=kidnaps,
                       title="belief mass near the true place (the report's explanation)")
    plot_error_over_time(axes[1], steps_df, spread[:2] + ours, axis="y", kidnaps=kidnaps,
                         title="y error: spread-keeping configurations vs the ratslam2 preset")
    paths.append(save_figure(fig, out / "recovery.png"))
    plt.close(fig)
    return paths


EXPERIMENTS = (
    Experiment("seed-slam", "RatSLAM 2.0 configuration grid on seed-kidnap (report 3.5, figures 13-18)",
               run_seed_slam),
)
