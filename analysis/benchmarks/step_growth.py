"""How the costliest estimators' steps, and the camera place recognizer's, grow with the length
of an episode.

- ``step-growth`` replays one long episode to each of the costliest estimators (as the runner
does: :func:`analysis.run.episode_memo.steps` restricted to the estimator's ``uses``, BLAS on one
thread) and times every ``step`` call twice: the process's CPU time (``time.process_time``, less
sensitive to a busy machine) and the wall time (``time.perf_counter``, what ``runs.csv``
reports). Per estimator the rows give the median and 95th percentile of CPU ms per step, the
median wall ms per step, the mean CPU ms per step in :data:`WINDOWS` consecutive windows of the
run (first fifth ... last fifth) and the last window over the first: near 1 is flat, above it the
cost grows with what the estimator has kept so far.

Episodes (read from the cache, recorded the first time, which is not timed): the shipped
``long-tour`` (2,000 steps, forward camera and landmarks) for :data:`LONG`, and the camera
estimators of :data:`PANORAMIC` on ``long+panoramic:test:4`` (2,315 steps); quick mode replays
``square-loop`` (391 steps) to :data:`QUICK`.
- ``place-recognition``: the camera place recognizer of ``visual-graph`` alone
  (:class:`baselines.place_recognition.PlaceRecognizer`: each view described and compared with
  every stored one), CPU ms per view in the same windows, BLAS on one thread; on ``long:test:0``
  (``square-loop`` in quick mode).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from analysis.benchmarks import Benchmark, BenchResult

__all__ = ["BENCHMARKS", "LONG", "PANORAMIC", "QUICK", "WINDOWS", "StepCosts", "step_costs", "windows",
           "growth_rows", "recognizer_rows"]

#: The costliest estimators of a family comparison, costliest first, on the long forward episode.
LONG = ("visual-graph", "factor-graph:robust", "ratslam", "ratslam:colour", "factor-graph:nn",
        "factor-graph", "ratslam2:report", "ekf:jcbb", "mcl:augmented-nn")
#: The camera estimators whose panoramic steps cost most, on the long panoramic episode.
PANORAMIC = ("ratslam", "visual-graph")
#: Quick mode's estimators (``square-loop``).
QUICK = ("visual-graph", "factor-graph:robust", "ratslam")
WINDOWS = 5


@dataclass(frozen=True)
class StepCosts:
    """Per-step cost of one replay: ``cpu`` and ``wall`` seconds of each ``step`` call."""

    cpu: np.ndarray
    wall: np.ndarray


def step_costs(build: Callable[[], object], episode, seed: int = 0) -> StepCosts:
    """Replay ``episode`` to a fresh estimator from ``build()`` and time each ``step`` call.

    The estimator is reset as the runner resets it (the ``estimator`` stream of ``seed``) and
    fed the steps the runner hands it, with BLAS on one thread.
    """
    from analysis.run import episode_memo
    from analysis.run.threads import single_blas_thread
    from ratslam2.core.seeds import split_run_seed

    n = len(episode)
    cpu, wall = np.empty(n), np.empty(n)
    with single_blas_thread():
        est = build()
        est.reset(episode.initial_pose, split_run_seed(seed).estimator, episode.setup)
        steps = episode_memo.steps(episode, est.uses)
        process, clock = time.process_time, time.perf_counter
        for i in range(n):
            step = steps[i]
            c0, w0 = process(), clock()
            est.step(step)
            wall[i], cpu[i] = clock() - w0, process() - c0
    return StepCosts(cpu, wall)


def windows(costs: np.ndarray, count: int = WINDOWS) -> np.ndarray:
    """Mean of ``costs`` over ``count`` consecutive windows of (nearly) equal length, in order."""
    costs = np.asarray(costs, dtype=float)
    if count < 1 or len(costs) < count:
        raise ValueError(f"windows: need at least {count} >= 1 costs, got {len(costs)}")
    return np.array([float(costs[w].mean()) for w in np.array_split(np.arange(len(costs)), count)])


def growth_rows(label: str, costs: StepCosts, note: str) -> list[BenchResult]:
    """The benchmark's rows for one estimator's replay (milliseconds)."""
    cpu = 1e3 * costs.cpu
    per_window = windows(cpu)
    rows = [BenchResult("step-growth", f"{label}: CPU ms/step median", float(np.median(cpu)), "ms", note),
            BenchResult("step-growth", f"{label}: CPU ms/step p95", float(np.percentile(cpu, 95)), "ms"),
            BenchResult("step-growth", f"{label}: wall ms/step median", 1e3 * float(np.median(costs.wall)),
                        "ms")]
    rows += [BenchResult("step-growth", f"{label}: window {i + 1}/{WINDOWS} CPU ms/step", float(v), "ms")
             for i, v in enumerate(per_window)]
    ratio = per_window[-1] / per_window[0] if per_window[0] > 0 else float("nan")
    rows.append(BenchResult("step-growth", f"{label}: last/first window", ratio, "x"))
    return rows


def measure(scenario: str, labels: Sequence[str], seed: int = 0) -> list[BenchResult]:
    """:func:`growth_rows` of each estimator in ``labels`` replaying seed ``seed`` of ``scenario``."""
    from analysis.run.estimators import parse_estimator
    from analysis.run.replay import load_episode

    episode = load_episode(scenario, seed)
    note = f"{scenario}, seed {seed}, {len(episode)} steps"
    rows: list[BenchResult] = []
    for label in labels:
        rows += growth_rows(label, step_costs(parse_estimator(label).build, episode, seed), note)
    return rows


def run(quick: bool) -> list[BenchResult]:
    if quick:
        return measure("square-loop", QUICK)
    return measure("long-tour", LONG) + measure("long+panoramic:test:4", PANORAMIC)


def recognizer_rows(scenario: str, seed: int = 0) -> list[BenchResult]:
    """``place-recognition``: CPU ms per view of ``visual-graph``'s recognizer alone on seed
    ``seed`` of ``scenario``, overall and in :data:`WINDOWS` windows of the run."""
    from analysis.run.replay import load_episode
    from analysis.run.threads import single_blas_thread
    from baselines.place_recognition import PlaceRecognitionConfig, PlaceRecognizer

    episode = load_episode(scenario, seed)
    images = [im for im in (episode.step(i).image for i in range(len(episode))) if im is not None]
    cam = episode.setup.camera
    recognizer = PlaceRecognizer(PlaceRecognitionConfig(), (cam.height, cam.width), cam.field_of_view)
    cost = np.empty(len(images))
    matches = 0
    with single_blas_thread():  # as the runner replays
        for i, image in enumerate(images):
            t0 = time.process_time()
            matches += recognizer.add(image) is not None
            cost[i] = time.process_time() - t0
    note = f"{scenario}, {len(images)} views, {matches} recognised"
    rows = [BenchResult("place-recognition", "ms/view (mean, CPU)", 1e3 * float(cost.mean()), "ms", note)]
    rows += [BenchResult("place-recognition", f"window {i + 1}/{WINDOWS} ms/view (CPU)", float(v), "ms")
             for i, v in enumerate(windows(1e3 * cost))]
    return rows


BENCHMARKS = (
    Benchmark("step-growth", "CPU ms per step of the costliest estimators in five windows of a long "
              "episode (forward and panoramic): flat or growing", run),
    Benchmark("place-recognition", "the camera place recognizer's ms per view in windows of a "
              "long run (descriptor and comparison with every stored view)",
              lambda quick: recognizer_rows("square-loop" if quick else "long:test:0")),
)
