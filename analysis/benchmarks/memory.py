"""``ratslam2 bench memory``: per-update cost of the iterative pseudoinverse (Greville/OPIUM) for
n = 768 and n = 3,072 sensory inputs, and the cost of recall, for every learner kind.

Timings use one BLAS thread (the estimator's setting on a shared machine) and the median of
several repetitions; the figure is wall-clock time, never asserted.
"""

from __future__ import annotations

import time

import numpy as np

from analysis.benchmarks import Benchmark, BenchResult
from analysis.run.threads import single_blas_thread
from ratslam2.model.memory import MemoryConfig, make_learner

__all__ = ["BENCHMARKS"]


def _median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def run(quick: bool) -> list[BenchResult]:
    rng = np.random.default_rng(0)
    n_h = 400  # Table 2
    sizes = (768,) if quick else (768, 3072)
    n_updates = 10 if quick else 40
    rows: list[BenchResult] = []
    with single_blas_thread():
        for n_s in sizes:
            s = rng.normal(size=(n_updates + 50, n_s))
            h = np.maximum(rng.normal(size=(n_updates + 50, n_h)) - 1.6, 0.0)
            for label, cfg in (
                ("iterative-pinv", MemoryConfig(kind="iterative-pinv")),
                ("iterative-pinv forgetting", MemoryConfig(kind="iterative-pinv", forgetting=True)),
                ("iterative-pinv float32", MemoryConfig(kind="iterative-pinv", dtype="float32")),
                ("hebbian-reinforced", MemoryConfig(kind="hebbian-reinforced")),
            ):
                learner = make_learner(cfg, n_s, n_h)
                learner.learn_sequence(s[:50], h[:50])  # warm, Theta no longer diagonal
                it = iter(range(50, 50 + n_updates))

                def one():
                    i = next(it)
                    learner.learn(s[i], h[i])

                t = _median_time(one, n_updates)
                rows.append(BenchResult("memory", f"{label} learn, n_s={n_s}, n_h={n_h}", t * 1e3, "ms",
                                        "per pair, both maps"))
                t = _median_time(lambda: learner.recall_h(s[0]), 20)
                rows.append(BenchResult("memory", f"{label} recall_h, n_s={n_s}", t * 1e6, "us"))
            # analytic: learning appends; the cost is the SVD on the next recall
            an = make_learner(MemoryConfig(kind="analytic-pinv"), n_s, n_h)
            k = 200 if quick else 400
            big_s = rng.normal(size=(k, n_s))
            big_h = np.maximum(rng.normal(size=(k, n_h)) - 1.6, 0.0)
            an.learn_sequence(big_s, big_h)
            t0 = time.perf_counter()
            an.recall_h(big_s[0])
            rows.append(BenchResult("memory", f"analytic-pinv solve, n_s={n_s}, {k} pairs",
                                    (time.perf_counter() - t0) * 1e3, "ms", "two SVDs, on first recall"))
            t = _median_time(lambda: an.recall_s(big_h), 10)
            rows.append(BenchResult("memory", f"analytic-pinv recall_s batch of {k}, n_s={n_s}",
                                    t * 1e3, "ms"))
            # memory held by the iterative learner: two weights and two inhibitions
            mb = (2 * n_s * n_h + n_s * n_s + n_h * n_h) * 8 / 2**20
            rows.append(BenchResult("memory", f"iterative-pinv state, n_s={n_s}", mb, "MiB", "float64"))
    return rows


BENCHMARKS = (Benchmark("memory", "hippocampal-sensory learners: update and recall cost", run),)
