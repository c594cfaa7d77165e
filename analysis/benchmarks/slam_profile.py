"""Where a step of the ``ratslam2`` preset goes: a profile of the map loop by part.

The preset replays ``square-loop`` (``seed-kidnap`` in quick mode) twice after 20 warm-up steps,
with one BLAS thread, under :mod:`cProfile` (the work ``ratslam2 bench slam`` times); each row
is the cumulative time of one part of the step (the functions named in :data:`PARTS`) per step,
and the profiled total. The profiler slows every call alike, so the parts' shares, not their
absolute values, are what to compare; run it in two checkouts to compare two versions
(``ratslam2 bench slam`` gives the unprofiled speed).
"""

from __future__ import annotations

import cProfile
import pstats

from analysis.benchmarks import Benchmark, BenchResult
from analysis.run.threads import single_blas_thread

__all__ = ["BENCHMARKS", "PARTS", "run"]

#: Each part of a step: the (module file, function) pairs whose cumulative times add up to it.
PARTS = {
    "pose-graph solve": (("core/pose_graph.py", "solve_pose_graph"),),
    "memory learning at a store": (("model/learner_base.py", "learn"),),
    "recall and proposal": (("model/map_loop.py", "_propose"),),
    "drift gate": (("model/map_loop.py", "_gated"),),
    "senses": (("model/senses.py", "vector"),),
    "drift propagation": (("model/map_tracker.py", "propagate"),),
}


def run(quick: bool) -> list[BenchResult]:
    from analysis.run.runner import load_episode
    from ratslam2.core.seeds import split_run_seed
    from ratslam2.model.slam import RatSLAM2

    scenario = "seed-kidnap" if quick else "square-loop"
    episode = load_episode(scenario, 0)
    steps = [episode.step(i) for i in range(len(episode))]
    est = RatSLAM2(RatSLAM2.presets["default"])
    profile = cProfile.Profile()
    with single_blas_thread():
        est.reset(episode.initial_pose, split_run_seed(0).estimator, episode.setup)
        for s in steps[:20]:  # warm-up, as the slam benchmark's
            est.step(s)
        profile.enable()
        for _ in range(2):
            for s in steps:
                est.step(s)
        profile.disable()
    stats = pstats.Stats(profile)
    n = 2 * len(steps)
    spent = dict.fromkeys(PARTS, 0.0)
    for (path, _, name), (_, _, _, cumulative, _) in stats.stats.items():
        for part, keys in PARTS.items():
            if any(path.endswith(f) and name == fn for f, fn in keys):
                spent[part] += cumulative
    note = f"{scenario}, profiled"
    rows = [BenchResult("slam-profile", f"ratslam2: {part}", 1e3 * t / n, "ms/step",
                        f"{100 * t / stats.total_tt:.0f} % of the step")
            for part, t in spent.items()]
    rest = stats.total_tt - sum(spent.values())
    rows.append(BenchResult("slam-profile", "ratslam2: everything else", 1e3 * rest / n, "ms/step",
                            f"{100 * rest / stats.total_tt:.0f} % of the step"))
    rows.append(BenchResult("slam-profile", "ratslam2: whole step", 1e3 * stats.total_tt / n, "ms/step", note))
    return rows


BENCHMARKS = (
    Benchmark("slam-profile", "Where a step of the ratslam2 preset goes (cProfile, by part)", run),
)
