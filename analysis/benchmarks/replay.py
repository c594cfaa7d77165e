"""Where a comparison's replay time goes: the slowest estimators' ms per step through a long run.

- ``replay-growth``: each of the slowest estimators replayed as the runner replays it
  (:func:`analysis.run.runner.replay`) on a long recorded world (``long:test:0``, 2,000-odd
  steps; quick mode ``square-loop``), its ms per step in five consecutive windows of the run
  (wall time of ``step``, what ``runs.csv`` reports) and the whole replay's CPU time per step
  (``time.process_time``: the runner's own work included, and less sensitive to a busy machine
  than the wall time), the wall time spent outside ``step`` (building and resetting the
  estimator, and the runner's own work on each step), and how the last window compares with the
  first (cost growth with the length of the episode).
- ``place-recognition``: the camera place recognizer of ``visual-graph`` alone
  (:class:`baselines.place_recognition.PlaceRecognizer`, describing each view and comparing it
  with every stored one), ms per view (CPU time) in the same windows, BLAS on one thread as in
  the runner.

Both read the episode from the cache (recording it the first time, which is not timed).
"""

from __future__ import annotations

import time

import numpy as np

from analysis.benchmarks import Benchmark, BenchResult

__all__ = ["BENCHMARKS", "SLOWEST"]

#: The estimators that take most of a family comparison's replay time, slowest first.
SLOWEST = ("visual-graph", "factor-graph:robust", "ratslam", "ratslam2:report", "factor-graph",
           "mcl:augmented-nn", "ratslam2", "odometry")

WINDOWS = 5


def _scenario(quick: bool) -> str:
    return "square-loop" if quick else "long:test:0"


def run_replay_growth(quick: bool) -> list[BenchResult]:
    from analysis.run.estimators import parse_estimator
    from analysis.run.runner import load_episode, replay

    scenario = _scenario(quick)
    episode = load_episode(scenario, 0)
    note = f"{scenario}, {len(episode)} steps"
    rows = []
    for label in SLOWEST:
        cpu = time.process_time()
        wall = time.perf_counter()
        _, durations, _ = replay(parse_estimator(label), episode, 0, label)
        cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
        windows = [1e3 * float(durations[w].mean())
                   for w in np.array_split(np.arange(len(durations)), WINDOWS)]
        rows.append(BenchResult("replay-growth", f"{label}: ms/step (median)",
                                1e3 * float(np.median(durations)), "ms", note))
        rows.append(BenchResult("replay-growth", f"{label}: CPU ms/step (whole replay)",
                                1e3 * cpu / len(episode), "ms", "runner's work included"))
        rows.append(BenchResult("replay-growth", f"{label}: ms/step outside step (wall)",
                                1e3 * (wall - float(durations.sum())) / len(episode), "ms",
                                "build, reset and the runner's own work"))
        for i, value in enumerate(windows):
            rows.append(BenchResult("replay-growth", f"{label}: window {i + 1}/{WINDOWS} ms/step",
                                    value, "ms"))
        rows.append(BenchResult("replay-growth", f"{label}: last/first window", windows[-1] / windows[0],
                                "x"))
    return rows


def run_place_recognition(quick: bool) -> list[BenchResult]:
    from analysis.run.runner import load_episode
    from analysis.run.threads import single_blas_thread
    from baselines.place_recognition import PlaceRecognitionConfig, PlaceRecognizer

    scenario = _scenario(quick)
    episode = load_episode(scenario, 0)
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
    windows = [1e3 * float(cost[w].mean()) for w in np.array_split(np.arange(len(cost)), WINDOWS)]
    for i, value in enumerate(windows):
        rows.append(BenchResult("place-recognition", f"window {i + 1}/{WINDOWS} ms/view (CPU)", value, "ms"))
    return rows


BENCHMARKS = (
    Benchmark("replay-growth", "ms/step of the slowest estimators in windows of a long run, "
              "and the time outside step", run_replay_growth),
    Benchmark("place-recognition", "the camera place recognizer's ms per view in windows of a "
              "long run (descriptor and comparison with every stored view)", run_place_recognition),
)
