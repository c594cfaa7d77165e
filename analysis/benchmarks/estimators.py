"""Speed of every default estimator: milliseconds per ``step`` on a recorded scenario.

The episode is recorded (or loaded from the cache) first, so only the estimator is timed, exactly
as the runner times it (:func:`analysis.run.runner.replay`); the mean is what ``runs.csv`` reports,
the median and 95th percentile show how much of it is a few slow steps (or a busy machine). Quick mode uses ``seed-kidnap``
(35 steps), the full run ``long-tour`` (thousands of steps).
"""

from __future__ import annotations

import time

import numpy as np

from analysis.benchmarks import Benchmark, BenchResult

__all__ = ["BENCHMARKS", "run"]


def run(quick: bool) -> list[BenchResult]:
    from analysis.evaluate import metrics
    from analysis.run.estimators import DEFAULT_ESTIMATORS, parse_estimator
    from analysis.run.runner import load_episode, replay

    scenario = "seed-kidnap" if quick else "long-tour"
    t0 = time.perf_counter()
    episode = load_episode(scenario, 0)
    load_s = time.perf_counter() - t0
    rows = [BenchResult("estimators", f"{scenario}: load or record episode", load_s, "s",
                        f"{len(episode)} steps")]
    for text in DEFAULT_ESTIMATORS:
        try:
            spec = parse_estimator(text)
            poses, durations, _ = replay(spec, episode, 0, text)
        except ValueError as exc:
            rows.append(BenchResult("estimators", f"{text}: ms/step", float("nan"), "ms",
                                    " ".join(str(exc).split())[:80]))
            continue
        ate = metrics.ate(poses, episode.truth)
        rows.append(BenchResult("estimators", f"{text}: ms/step (mean)", 1e3 * float(durations.mean()), "ms",
                                f"ATE {ate:.3f} m"))
        for q in (50, 95):
            rows.append(BenchResult("estimators", f"{text}: ms/step (p{q})",
                                    1e3 * float(np.percentile(durations, q)), "ms"))
    return rows


BENCHMARKS = (
    Benchmark("estimators", "ms/step of each default estimator on a recorded scenario", run),
)
