"""Range-only SLAM on the Plaza logs: our iSAM2 range graph beside GTSAM's example setting.

``plaza-reference`` replays each Plaza log (:mod:`scenarios.plaza`) to three estimators: dead
reckoning, ``range-graph`` (ours: beacons trilaterated from several poses, nominal noise
calibrated on Plaza1, Huber kernel, the graph solved every step) and ``range-graph:reference``
(the setting of GTSAM's ``RangeISAMExample_plaza2``: random beacon starts, a batch solve after
150 ranges, iSAM2 every 25, its noise models; :mod:`baselines.range_graph`). A fourth row,
``range-graph+reference-odometry``, is ours with the reference's odometry sigmas, to separate
the initialisation from the noise model. It writes ``plaza_reference.csv`` (ATE, final error,
heading RMSE, ms per step, mean beacon error against the surveyed positions) and a figure of
the trajectories, and prints the ATEs.

``--quick`` replays the first 1,500 steps of Plaza2 only; ``--set steps=N`` replays the first
``N`` steps (N >= 2) of each log replayed.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from analysis.experiments import Experiment, ExperimentArgs

LOGS = ("plaza1", "plaza2")


def _estimators():
    from analysis.run.estimators import EstimatorSpec

    return [
        EstimatorSpec("odometry"),
        EstimatorSpec("range-graph"),
        EstimatorSpec("range-graph", "reference"),
        EstimatorSpec("range-graph", params={"odometry_sigmas": [0.05, 0.01, 0.2], "factorization": "qr"},
                      label="range-graph+reference-odometry"),
    ]


def _replay(spec, episode, seed: int):
    """Poses, per-step seconds and the beacon estimates (None for one that has none)."""
    from analysis.run.threads import single_blas_thread
    from ratslam2.core.interface import restrict_step
    from ratslam2.core.seeds import split_run_seed

    est = spec.build()
    est.reset(episode.initial_pose, split_run_seed(seed).estimator, episode.setup)
    poses = np.empty((len(episode), 3))
    durations = np.empty(len(episode))
    with single_blas_thread():
        for i in range(len(episode)):
            step = restrict_step(episode.step(i), est.uses)
            t0 = time.perf_counter()
            e = est.step(step)
            durations[i] = time.perf_counter() - t0
            poses[i] = e.pose.as_array()
    beacons = est.beacon_estimates() if hasattr(est, "beacon_estimates") else None
    return poses, durations, beacons


def run_plaza_reference(args: ExperimentArgs) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    from analysis.evaluate import metrics
    from analysis.run.io import atomic_write_text, save_figure
    from scenarios.plaza import load_log

    out = Path(args.out)
    logs = ("plaza2",) if args.quick else LOGS
    steps = args.options.get("steps", 1500 if args.quick else None)
    if steps is not None:
        try:
            steps = int(steps)
        except (TypeError, ValueError):
            raise ValueError(f"plaza-reference: --set steps must be an integer, got {steps!r}") from None
        if steps < 2:
            raise ValueError(f"plaza-reference: --set steps must be >= 2, got {steps}")
    rows = []
    fig, axes = plt.subplots(1, len(logs), figsize=(6 * len(logs), 6), squeeze=False)
    for ax, name in zip(axes[0], logs):
        episode = load_log(name, args.seed)
        if steps is not None and steps < len(episode):
            n = steps
            episode = replace(episode, times=episode.times[:n], odometry=episode.odometry[:n],
                              truth=episode.truth[:n],
                              ranges=episode.ranges[episode.ranges[:, 0] < n])
        ax.plot(episode.truth[:, 0], episode.truth[:, 1], "k-", lw=2, label="ground truth")
        surveyed = episode.setup.beacon_map
        for spec in _estimators():
            poses, durations, beacons = _replay(spec, episode, args.seed)
            beacon_error = (float(np.mean([np.hypot(*(beacons[j] - np.array(surveyed[j])))
                                            for j in beacons if j in surveyed]))
                            if beacons else float("nan"))
            rows.append({
                "log": name, "estimator": spec.label, "steps": len(episode),
                "ate_m": metrics.ate(poses, episode.truth),
                "final_error_m": metrics.final_error(poses, episode.truth),
                "heading_rmse_deg": float(np.degrees(metrics.heading_rmse(poses, episode.truth))),
                "ms_per_step": 1e3 * float(durations.mean()),
                "beacon_error_m": beacon_error,
            })
            ax.plot(poses[:, 0], poses[:, 1], lw=1, label=spec.label)
            print(f"{name}: {spec.label:32s} ATE {rows[-1]['ate_m']:6.2f} m  beacons off by "
                  f"{beacon_error:5.2f} m  {rows[-1]['ms_per_step']:.2f} ms/step", flush=True)
        xy = np.array(list(surveyed.values()))
        ax.plot(xy[:, 0], xy[:, 1], "k*", ms=12, label="surveyed beacons")
        ax.set_title(name)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.legend(fontsize=7)
    table = pd.DataFrame(rows)
    csv = atomic_write_text(out / "plaza_reference.csv", table.to_csv(index=False, float_format="%.4f"))
    png = save_figure(fig, out / "plaza_reference.png")
    plt.close(fig)
    return [csv, png]


EXPERIMENTS = (
    Experiment("plaza-reference", "range-only iSAM2 SLAM on Plaza1/2: ours beside GTSAM's "
               "RangeISAMExample_plaza2 setting", run_plaza_reference, frozenset({"steps"})),
)
