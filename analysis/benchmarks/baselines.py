"""Cost of the classic baselines: per-step time of each, how it scales, and iSAM2's growth.

- ``baselines``: ms per ``step`` of every EKF / MCL / factor-graph preset, MCL against its
  particle count, and EKF SLAM against the number of landmarks in its state (synthetic worlds, so
  the size is controlled).
- ``isam2-growth``: ms per step of the factor graph in consecutive windows of a long run
  (``long-tour``; a synthetic 600-step run in quick mode), showing how an iSAM2 update plus the
  marginal of the newest pose grows with the graph.
"""

from __future__ import annotations

import time

import numpy as np

from analysis.benchmarks import Benchmark, BenchResult

__all__ = ["BENCHMARKS"]


def _time_steps(estimator, initial_pose, setup, steps, seed=0) -> np.ndarray:
    estimator.reset(initial_pose, np.random.SeedSequence(seed), setup)
    out = np.empty(len(steps))
    for i, s in enumerate(steps):
        t0 = time.perf_counter()
        estimator.step(s)
        out[i] = time.perf_counter() - t0
    return out


def run_baselines(quick: bool) -> list[BenchResult]:
    from analysis.run.estimators import EstimatorSpec
    from baselines.ekf import EKF
    from baselines.mcl import MCL, MCLConfig
    from ratslam2.core.contract import synthetic_episode

    n = 150 if quick else 600
    ep = synthetic_episode(n, 0)
    rows = []
    for label in ("ekf", "ekf:map", "mcl", "mcl:augmented", "factor-graph", "factor-graph:robust"):
        name, _, preset = label.partition(":")
        est = EstimatorSpec(name, preset or None).build()
        d = _time_steps(est, ep.initial_pose, ep.setup, ep.steps)
        rows.append(BenchResult("baselines", f"{label}: ms/step (mean)", 1e3 * d.mean(), "ms",
                                f"synthetic, {n} steps, 12 landmarks"))
    for m in ((100, 1000) if quick else (100, 1000, 10_000)):
        est = MCL(MCLConfig(n_particles=m))
        d = _time_steps(est, ep.initial_pose, ep.setup, ep.steps)
        rows.append(BenchResult("baselines", f"mcl, {m} particles: ms/step", 1e3 * d.mean(), "ms"))
    # filterpy's update is dense: the Joseph form costs O(n^3) per reading for a state of size n.
    # (A stacked update per step is cheaper but diverged on long-tour: after a turn the heading
    # prior is poor and sequential updates relinearise between readings; so they stay sequential.)
    for n_lm in ((10, 40) if quick else (10, 20, 40, 60)):
        world = synthetic_episode(100, 1, arena=10.0, n_landmarks=n_lm)
        d = _time_steps(EKF(), world.initial_pose, world.setup, world.steps)
        rows.append(BenchResult("baselines", f"ekf slam, {n_lm} landmarks: ms/step (last 50)",
                                1e3 * d[-50:].mean(), "ms", f"state dimension {3 + 2 * n_lm}, "
                                f"{np.mean([len(s.landmarks) for s in world.steps]):.1f} readings/step"))
    return rows


def run_isam2_growth(quick: bool) -> list[BenchResult]:
    from baselines.factor_graph import FactorGraph
    from ratslam2.core.contract import synthetic_episode

    if quick:
        ep = synthetic_episode(600, 0)
        initial, setup, steps, label = ep.initial_pose, ep.setup, ep.steps, "synthetic"
    else:
        from analysis.run.runner import load_episode

        episode = load_episode("long-tour", 0)
        initial, setup, label = episode.initial_pose, episode.setup, "long-tour"
        steps = [episode.step(i) for i in range(len(episode))]
    rows = []
    for preset in ("default", "robust"):
        d = _time_steps(FactorGraph(FactorGraph.presets[preset]), initial, setup, steps)
        windows = np.array_split(np.arange(len(d)), 5)
        for w in windows:
            rows.append(BenchResult("isam2-growth", f"factor-graph:{preset} steps {w[0]}-{w[-1]}: ms/step",
                                    1e3 * d[w].mean(), "ms", label))
        rows.append(BenchResult("isam2-growth", f"factor-graph:{preset} last/first window", 
                                d[windows[-1]].mean() / d[windows[0]].mean(), "x", label))
    return rows


BENCHMARKS = (
    Benchmark("baselines", "ms/step of the EKF, MCL and factor-graph presets and how they scale", run_baselines),
    Benchmark("isam2-growth", "iSAM2 ms/step in windows of a long run (cost growth with graph size)",
              run_isam2_growth),
)
