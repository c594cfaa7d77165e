"""Speed of the RatSLAM 2.0 estimator: steps per second of the main loop.

The Table 3 configuration (``ratslam2:report``: modules 5x5x5 and 8x8x8, N_h = 600, iterative
pseudoinverse memory, attractor dynamics, a store every step) and our ``ratslam2`` preset, with
their default sensory sizes, replay a recorded scenario (``square-loop``; ``seed-kidnap`` in quick
mode) after a warm-up. Both wall-clock and CPU-time rates are printed: on a shared machine the
wall clock mostly measures the other processes. BLAS is limited to one thread while timing (the
per-step matrix-vector products are small; threads only add overhead, up to 100x on a loaded
machine).
"""

from __future__ import annotations

import time

from analysis.benchmarks import Benchmark, BenchResult
from analysis.run.threads import single_blas_thread

__all__ = ["BENCHMARKS", "run"]


def _time(preset: str, episode, repeats: int) -> tuple[float, float, float, int]:
    from ratslam2.core.seeds import split_run_seed
    from ratslam2.model.slam import RatSLAM2

    est = RatSLAM2(RatSLAM2.presets[preset])
    t0 = time.perf_counter()
    est.reset(episode.initial_pose, split_run_seed(0).estimator, episode.setup)
    build = time.perf_counter() - t0
    steps = [episode.step(i) for i in range(len(episode))]
    for s in steps[: min(20, len(steps))]:  # warm-up
        est.step(s)
    n = 0
    wall = time.perf_counter()
    cpu = time.process_time()
    for _ in range(repeats):
        for s in steps:
            est.step(s)
            n += 1
    return n / (time.perf_counter() - wall), n / (time.process_time() - cpu), build, est.config.senses.size


def run(quick: bool) -> list[BenchResult]:
    from analysis.run.runner import load_episode

    scenario = "seed-kidnap" if quick else "square-loop"
    episode = load_episode(scenario, 0)
    repeats = 3 if quick else 2
    rows = []
    for preset in ("report", "default"):
        with single_blas_thread():
            wall, cpu, build, n_s = _time(preset, episode, repeats)
        label = f"ratslam2:{preset}" if preset != "default" else "ratslam2"
        note = f"{scenario}, n_s={n_s}, required >= 500, aim 2000"
        rows.append(BenchResult("slam", f"{label}: steps/s (wall)", wall, "steps/s", note))
        rows.append(BenchResult("slam", f"{label}: steps/s (CPU time)", cpu, "steps/s", note))
        rows.append(BenchResult("slam", f"{label}: reset incl. scaffold build", build, "s"))
    return rows


BENCHMARKS = (
    Benchmark("slam", "RatSLAM 2.0 steps per second (Table 3 configuration and the ratslam2 preset)", run),
)
