"""Scaffold construction: the streamed, structured ``W_gh = G H^+`` against the dense textbook
``G @ pinv(H)``, on the report's Table 3 scaffold ([(5,5,5),(8,8,8)], N_h = 600, 64,000 patterns,
sparse init, psi = 0.1, gamma = 0.1), measured in the same run.

Peak memory is the tracemalloc peak of the construction (numpy reports its buffers to
tracemalloc). BLAS runs on one thread for all variants (threadpoolctl), so the
comparison is not swamped by thread oversubscription on a shared machine.
"""

from __future__ import annotations

import time
import tracemalloc

import numpy as np

from analysis.benchmarks import Benchmark, BenchResult
from analysis.run.threads import single_blas_thread
from ratslam2.model.grid import GridModules
from ratslam2.model.grid_scaffold import (
    ScaffoldConfig,
    dense_pinv_w_gh,
    init_w_hg,
    pinv_from_statistics,
    scaffold_statistics,
)
from ratslam2.model.scaffold_recall import recall

__all__ = ["BENCHMARKS", "run_build"]


def _measure(fn):
    tracemalloc.start()
    t0 = time.perf_counter()
    out = fn()
    seconds = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return out, seconds, peak / 2**20


def run_build(quick: bool) -> list[BenchResult]:
    if quick:
        cfg = ScaffoldConfig(modules=((3, 3, 3), (4, 4, 4)), n_h=400, psi=0.9)
    else:
        cfg = ScaffoldConfig(modules=((5, 5, 5), (8, 8, 8)), n_h=600, psi=0.1, gamma=0.1)
    gm = GridModules(cfg.modules)
    W, theta = init_w_hg(cfg, np.random.default_rng(0))
    name = "scaffold-build"
    tag = f"{gm.label()} N_h={cfg.n_h} N_patts={gm.n_patterns}"
    rows = []
    with single_blas_thread():
        results = {}
        for solver in ("qr", "normal"):
            W_gh, sec, mib = _measure(lambda: pinv_from_statistics(
                scaffold_statistics(gm, W, theta, solver=solver, chunk=cfg.chunk)))
            results[solver] = (W_gh, sec, mib)
        dense, dsec, dmib = _measure(lambda: dense_pinv_w_gh(gm, W, theta))
        for solver, (W_gh, sec, mib) in results.items():
            err = np.abs(W_gh - dense).max() / np.abs(dense).max()
            rows.append(BenchResult(name, f"structured {solver}: build time", sec, "s", tag))
            rows.append(BenchResult(name, f"structured {solver}: peak memory", mib, "MiB",
                                    f"max rel. diff to dense {err:.1e}"))
            rows.append(BenchResult(name, f"structured {solver}: speed-up vs dense", dsec / sec, "x"))
            rows.append(BenchResult(name, f"structured {solver}: memory saving vs dense", dmib / mib, "x"))
        rows.append(BenchResult(name, "dense G @ pinv(H): build time", dsec, "s", tag))
        rows.append(BenchResult(name, "dense G @ pinv(H): peak memory", dmib, "MiB"))
        res = recall(gm, W, theta, results["qr"][0])
        rows.append(BenchResult(name, "fixed points (WTA), structured qr", res["frac_recovered"],
                                "fraction", f"of {gm.n_patterns}"))
    return rows


BENCHMARKS = (
    Benchmark("scaffold-build", "Table 3 scaffold: streamed structured pinv vs dense G @ pinv(H)",
              run_build),
)
