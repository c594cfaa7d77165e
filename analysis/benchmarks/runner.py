"""The runner's own work around the estimators, each measured the old way and the new in one run.

- ``run-overhead``: :func:`analysis.run.runner.run_one` of dead reckoning (its ``step`` is about
  0.1 ms, so the runner's work shows) on a long recorded world (``long:test:0``; quick mode
  ``square-loop``): CPU ms per step of the whole run (best of three), with the worker's episode memo emptied
  before every run (reading the episode and building its steps each time, as every run did
  before :mod:`analysis.run.episode_memo`) and kept (the later runs of one episode in a worker).
- ``runs-csv``: the main process's CPU time keeping ``runs.csv`` up to date for a synthetic
  batch (3,680 runs, one every 0.33 s of simulated time; quick mode 460): one merge per run
  (:func:`analysis.run.results.update_runs_csv` after each) against
  :class:`analysis.run.runs_writer.RunsCsvWriter`; the per-run figure is measured on the first
  quarter of the batch and scaled by 16 (the merges grow with the table, so the whole costs 16
  times its first quarter).
- ``record-seeds``: CPU seconds to record two seeds of a family world of fixed route
  (``rooms:test:0``; quick mode ``tiny``) into an empty cache: each seed simulated, against the
  second made from the first's kept trace (:mod:`scenarios.trace`).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from analysis.benchmarks import Benchmark, BenchResult

__all__ = ["BENCHMARKS"]


def run_overhead(quick: bool) -> list[BenchResult]:
    from analysis.run import episode_memo
    from analysis.run.estimators import parse_estimator
    from analysis.run.runner import RunSpec, run_one

    scenario = "square-loop" if quick else "long:test:0"
    spec = RunSpec(parse_estimator("odometry"), scenario, 0)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        run_one(spec, Path(tmp))  # recorded (if need be) and warmed, not timed
        per_step = {}
        for kept in (False, True):
            cpu, steps = [], 0
            for _ in range(3):
                if not kept:
                    episode_memo.clear()
                t0 = time.process_time()
                row = run_one(spec, Path(tmp))
                cpu.append(time.process_time() - t0)
                steps = int(row["n_steps"])
            how = "episode memo kept" if kept else "episode read and steps built per run"
            per_step[kept] = 1e3 * min(cpu) / steps
            rows.append(BenchResult("run-overhead", f"CPU ms/step, whole run ({how})",
                                    per_step[kept], "ms", f"{scenario}, {steps} steps, odometry"))
        rows.append(BenchResult("run-overhead", "CPU ms/step the memo saves",
                                per_step[False] - per_step[True], "ms", "the step calls are the same"))
    episode_memo.clear()
    return rows


def _runs_rows(out: Path, n: int) -> list[dict]:
    import numpy as np

    from analysis.run.rows import RUNS_COLUMNS

    rows = []
    for k in range(n):
        run_id = f"est{k % 23}__rooms-test-{k // 23}__s{k % 2}"
        (out / "runs" / run_id).mkdir(parents=True)
        (out / "runs" / run_id / "run.json").write_text("{}")
        row = {c: float(k) for c in RUNS_COLUMNS}
        row.update(run_id=run_id, estimator=f"est{k % 23}", scenario=f"rooms:test:{k // 23}",
                   seed=k % 2, spec_hash="h", git_commit="g", family="rooms", split="test",
                   world=np.float64(k // 23), sensors="camera")
        rows.append(row)
    return rows


def run_runs_csv(quick: bool) -> list[BenchResult]:
    from analysis.run.results import update_runs_csv
    from analysis.run.runs_writer import RunsCsvWriter

    n = 460 if quick else 3680
    every = 1200.0 / 3680  # s between runs: 3,680 runs in 20 minutes
    with tempfile.TemporaryDirectory() as tmp:
        old, new = Path(tmp) / "old", Path(tmp) / "new"
        rows = _runs_rows(old, n)
        _runs_rows(new, n)
        t0 = time.process_time()
        for row in rows[: n // 4]:
            update_runs_csv(old, [row])
        per_run = 16 * (time.process_time() - t0)
        state = {"fake": 0.0}
        start = time.perf_counter()
        writer = RunsCsvWriter(new, clock=lambda: state["fake"] + time.perf_counter() - start)
        t0 = time.process_time()
        for row in rows:
            state["fake"] += every
            writer.add([row])
        writer.flush()
        batched = time.process_time() - t0
    note = f"{n} runs, one every {every:.2f} s"
    return [BenchResult("runs-csv", "main-process CPU s, a merge per run", per_run, "s",
                        note + "; 16 x the first quarter"),
            BenchResult("runs-csv", "main-process CPU s, merged in batches", batched, "s",
                        f"{writer.merges} merges")]


def run_record_seeds(quick: bool) -> list[BenchResult]:
    from scenarios.record import episode_for, record
    from scenarios.spec_io import load_spec

    name = "tiny" if quick else "rooms:test:0"
    spec = load_spec(name)
    t0 = time.process_time()
    for seed in (0, 1):
        record(spec, seed)
    simulated = time.process_time() - t0
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.process_time()
        episode_for(name, 0, Path(tmp))
        first = time.process_time() - t0
        t0 = time.process_time()
        episode = episode_for(name, 1, Path(tmp))
        second = time.process_time() - t0
    note = f"{name}, {len(episode)} steps"
    return [BenchResult("record-seeds", "CPU s, two seeds simulated (not saved)", simulated, "s", note),
            BenchResult("record-seeds", "CPU s, seed 0 recorded, saved, trace kept", first, "s"),
            BenchResult("record-seeds", "CPU s, seed 1 from the trace, saved", second, "s")]


BENCHMARKS = (
    Benchmark("run-overhead", "the runner's CPU ms per step outside step, episode read per run "
              "against kept by the worker", run_overhead),
    Benchmark("runs-csv", "main-process CPU keeping runs.csv of a 3,680-run batch: a merge per "
              "run against batched merges", run_runs_csv),
    Benchmark("record-seeds", "recording two seeds of a fixed-route family world: both simulated "
              "against the second from the kept trace", run_record_seeds),
)
