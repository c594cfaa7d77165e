"""Running estimators on recorded scenarios: one run, or many in a pool, resumable.

A run is (estimator configuration, scenario, seed), a :class:`RunSpec`. :func:`run_one` replays the
scenario's recorded episode to a fresh estimator (each step restricted to the sensors in the
estimator's ``uses``), times each ``step``, scores the trajectory
(:mod:`analysis.evaluate.scoring`) and writes the run folder (:mod:`analysis.run.results`).
:func:`run_many` records every needed episode once, beside the runs on episodes already recorded,
skips runs already finished with the same configuration and made by the same code
(:mod:`analysis.run.code_key`), and makes the rest, the costliest first
(:mod:`analysis.run.schedule`), in a process pool (or any ``concurrent.futures.Executor``, a Dask
``Client.get_executor()`` included; :mod:`analysis.run.pool`) with a progress bar, adding the
runs to ``runs.csv`` as they finish, in batches (:mod:`analysis.run.runs_writer`).

Seeding: the run seed is split by :func:`ratslam2.core.seeds.split_run_seed`; the estimator gets its
``estimator`` stream (the ``world`` and ``sensors`` streams drove the recording of the episode).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import hashlib
import json
import os
import shutil
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.evaluate.scoring import METRIC_SETTINGS, score_run
from analysis.run import episode_memo
from analysis.run.belief_recording import BELIEF_FILE, BeliefRecorder
from analysis.run.code_key import code_key
from analysis.run.estimators import EstimatorSpec
from analysis.run.pool import drain, progress_bar
from analysis.run.replay import load_episode, one_line, replay, replay_gathered
from analysis.run.results import (
    finished_record,
    folder_lock,
    load_runs,
    remove_stale_temporaries,
    row_from_record,
    tum_text,
    write_run,
    write_runs_csv,
)
from analysis.run.runs_writer import RunsCsvWriter
from analysis.run.schedule import RunQueue
from ratslam2.core.paths import slug

__all__ = ["RunSpec", "config_key", "run_one", "run_many", "replay", "load_episode"]


def _scenario_slug(scenario: str) -> str:
    """A folder-safe name: a shipped name as is; a path as its stem plus a hash of the path."""
    if "/" in scenario or os.sep in scenario or scenario.endswith((".toml", ".npz")):
        digest = hashlib.sha256(str(Path(scenario).expanduser().resolve()).encode()).hexdigest()[:6]
        return f"{slug(Path(scenario).stem)}-{digest}"
    return slug(scenario)


@dataclass(frozen=True)
class RunSpec:
    """One run: an estimator configuration on a scenario (a shipped name or a path) with a seed."""

    estimator: EstimatorSpec
    scenario: str
    seed: int

    def __post_init__(self) -> None:
        if not isinstance(self.estimator, EstimatorSpec):
            raise ValueError(f"RunSpec.estimator must be an EstimatorSpec, got {type(self.estimator).__name__}")
        if not isinstance(self.scenario, str) or not self.scenario:
            raise ValueError(f"RunSpec.scenario must be a non-empty string, got {self.scenario!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ValueError(f"RunSpec.seed must be an integer >= 0, got {self.seed!r}")
        object.__setattr__(self, "seed", int(self.seed))

    @property
    def run_id(self) -> str:
        """Folder-safe id, e.g. ``ekf-map__long-tour__s0``."""
        return f"{slug(self.estimator.label)}__{_scenario_slug(self.scenario)}__s{self.seed}"


def config_key(spec: RunSpec, spec_hash: str) -> str:
    """Hash of everything that determines a run's result (resolved estimator config, scenario, seed)."""
    payload = {
        "estimator": spec.estimator.to_dict(),
        "scenario": spec.scenario,
        "spec_hash": spec_hash,
        "seed": spec.seed,
        "metrics": METRIC_SETTINGS,
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()[:20]


def _prepare(scenario: str, seed: int, cache_dir: Path | None) -> tuple[str, int]:
    """Record (or load) one episode so it is cached (and kept by this process's
    :mod:`analysis.run.episode_memo`); return its spec hash and its steps."""
    episode = episode_memo.episode(scenario, seed, cache_dir, load_episode)
    return str(episode.spec_hash), len(episode)


def run_one(spec: RunSpec, out_dir: Path, cache_dir: Path | None = None,
            record_belief: bool = False) -> dict[str, Any]:
    """Replay one scenario to one estimator, score it, and write ``OUT/runs/<run_id>/``.

    With ``record_belief`` the belief of every step is written beside the trajectory
    (``belief.npz``, :mod:`analysis.run.belief_recording`), read after each timed ``step``; the run's record
    and metrics are the same either way.

    Returns the run's ``runs.csv`` row. Any failure raises ``ValueError`` (one line, naming the run
    and the step) and writes nothing.
    """
    out_dir = Path(out_dir)
    run_id = spec.run_id
    try:
        episode = episode_memo.episode(spec.scenario, spec.seed, cache_dir, load_episode)
    except Exception as exc:
        raise ValueError(f"run {run_id}: scenario {spec.scenario!r}: {one_line(exc)}") from exc
    n = len(episode)
    if n == 0:
        raise ValueError(f"run {run_id}: the episode has no steps")
    recorder = BeliefRecorder(n, episode.setup.bounds) if record_belief else None
    poses, durations, infos, uses, associations, final = replay_gathered(
        spec.estimator, episode, spec.seed, run_id, recorder)
    truth = np.asarray(episode.truth, dtype=float)
    key = config_key(spec, str(episode.spec_hash))
    record, trajectory = score_run(
        spec, episode, poses, truth, durations, infos, uses, associations, config_key=key, final=final)
    record["code_key"] = code_key(spec.estimator.class_path)
    extra = None
    if recorder is not None:
        meta = {"estimator": spec.estimator.label,
                "episode_cache": "" if cache_dir is None else str(Path(cache_dir).resolve())}
        extra = {BELIEF_FILE: recorder.to_bytes(meta)}
    write_run(
        out_dir,
        record,
        trajectory,
        tum_text(episode.times, poses),
        tum_text(episode.times, truth),
        extra,
        final_tum=tum_text(episode.times, poses if final is None else final),
    )
    return row_from_record(record)


def run_many(
    specs: Iterable[RunSpec],
    out_dir: Path,
    *,
    executor: cf.Executor | None = None,
    workers: int | None = None,
    progress: bool = True,
    cache_dir: Path | None = None,
    record_belief: bool = False,
    rerun: bool = False,
    report=None,
) -> pd.DataFrame:
    """Run every spec (skipping finished ones) and return the ``runs.csv`` rows of all of them.

    Parameters
    ----------
    specs : iterable of RunSpec
        The runs; duplicates are run once. Two different specs with one run id are an error.
    out_dir : Path
        The results folder.
    executor : concurrent.futures.Executor, optional
        Where to run (for instance a Dask ``Client.get_executor()``); it is not shut down here.
    workers : int, optional
        Size of the process pool made when no executor is given (default ``min(cpu, runs)``);
        1 runs in this process.
    progress : bool
        Show a tqdm progress bar on stderr.
    cache_dir : Path, optional
        The episode cache (default: the scenarios package's own).
    record_belief : bool
        Write each run's belief per step (``belief.npz``, :func:`run_one`); a finished run
        without one is run again.
    rerun : bool
        Run every spec again, finished or not.
    report : callable, optional
        Called once, when every episode is recorded, with a line saying how many runs are
        reused and why the others run (``compare`` prints it).

    Notes
    -----
    A finished run is reused when its configuration key (:func:`config_key`) and its code key
    (:func:`analysis.run.code_key.code_key`: the package version and the estimator's source) are
    those of the spec. A run recorded before runs carried a code key is run again: which code
    made it cannot be told. Runs are made in the order of :class:`analysis.run.schedule.RunQueue`
    (the first guess of each estimator's cost is its mean ms per step in ``runs.csv``); the
    runs this call made are listed in ``runs.csv`` after the others, in request order.

    Returns
    -------
    pandas.DataFrame
        One row per requested run, in request order, as read back from ``runs.csv``.

    Raises
    ------
    ValueError
        When a scenario cannot be recorded or a run fails (one line); the failed run leaves
        nothing, and a results folder this call made is removed with the runs it finished.
    """
    out_dir = Path(out_dir)
    cache_dir = None if cache_dir is None else Path(cache_dir)
    if workers is not None and (isinstance(workers, bool) or int(workers) < 1):
        raise ValueError(f"workers must be >= 1, got {workers!r}")
    unique: dict[str, RunSpec] = {}
    for spec in specs:
        if not isinstance(spec, RunSpec):
            raise ValueError(f"run_many takes RunSpec objects, got {type(spec).__name__}")
        prev = unique.get(spec.run_id)
        if prev is not None and prev != spec:
            raise ValueError(f"two different runs share the id {spec.run_id!r}; give them distinct labels")
        unique[spec.run_id] = spec
    if not unique:
        raise ValueError("no runs requested")
    order = list(unique)

    # Episodes are recorded (or loaded) beside the runs on those already recorded, the costliest
    # runs first (analysis.run.schedule); a finished run with the same configuration and code
    # keys is kept. The results folder is checked first, so a run never starts on one that
    # cannot be written.
    # Every scenario's first seed before any second one: a second seed is then made from the
    # first's kept trace (scenarios.trace) rather than simulated beside it.
    pairs = sorted({(s.scenario, s.seed) for s in unique.values()}, key=lambda p: (p[1], p[0]))
    by_pair: dict[tuple, list[str]] = {}
    for run_id in order:
        by_pair.setdefault((unique[run_id].scenario, unique[run_id].seed), []).append(run_id)
    rows: dict[str, dict] = {}
    codes = {path: code_key(path) for path in {s.estimator.class_path for s in unique.values()}}
    counts = {"other_code": 0, "todo": 0, "prepared": 0, "reused": 0}
    made: set[str] = set()
    created = not out_dir.exists()
    _check_writable(out_dir)
    table_rows = RunsCsvWriter(out_dir)  # runs.csv gains rows in batches, not after every run

    def runs_of(pair: tuple, spec_hash: str) -> list[tuple[str, tuple]]:
        todo, reused = [], []
        for run_id in by_pair[pair]:
            spec = unique[run_id]
            record = None if rerun else finished_record(
                out_dir, run_id, config_key(spec, spec_hash), (BELIEF_FILE,) if record_belief else ())
            if record is not None and record.get("code_key") != codes[spec.estimator.class_path]:
                record = None
                counts["other_code"] += 1
            if record is None:
                todo.append(spec)
            else:
                rows[run_id] = row_from_record(record)
                reused.append(rows[run_id])
        remove_stale_temporaries(out_dir, [s.run_id for s in todo])
        if reused:  # runs.csv may be missing or stale even though these run folders are finished
            table_rows.add(reused)
        counts["todo"] += len(todo)
        counts["reused"] += len(reused)  # rows also gains the runs this call finishes
        counts["prepared"] += 1
        if counts["prepared"] == len(pairs) and report is not None:
            report(_reuse_line(len(order), counts["reused"], counts["other_code"], rerun))
        return [(s.estimator.label, (s, out_dir, cache_dir, record_belief)) for s in todo]

    queue = RunQueue([(sc, sd, cache_dir) for sc, sd in pairs], _prepare, run_one, runs_of,
                     _worker_count(executor, workers), _measured_costs(out_dir))
    bar = progress_bar(len(pairs) + len(order), progress,
                       "episodes recorded or loaded, and runs made or reused", unit="task")
    try:
        for fn, args, result in drain(queue, executor, workers, failure=_failure):
            if fn is run_one:
                rows[args[0].run_id] = result
                made.add(args[0].run_id)
                table_rows.add([result])
                bar.update(1)
            else:  # an episode, and its runs finished before (none of its runs has run yet)
                bar.update(1 + sum(r in rows for r in by_pair[(args[0], args[1])]))
    except BaseException as exc:
        # A folder this call made is removed when a run fails (bad input leaves nothing), or
        # when it is interrupted before any run finished; an interrupted one keeps what finished.
        if created and (not rows or not isinstance(exc, KeyboardInterrupt)):
            shutil.rmtree(out_dir, ignore_errors=True)
        else:  # what finished is listed, as if each run had been added as it finished
            with contextlib.suppress(Exception):  # the run's own error is the one to raise
                table_rows.flush()
        raise
    finally:
        bar.close()
        episode_memo.clear()  # what this process kept (one worker: the runs ran here) is freed
    table_rows.flush()
    _list_in_request_order(out_dir, [r for r in order if r in made], rows)
    table = load_runs(out_dir)
    table = table.set_index("run_id", drop=False).loc[order].reset_index(drop=True)
    return table


def _list_in_request_order(out_dir: Path, made: list[str], rows: dict[str, dict]) -> None:
    """Rewrite ``runs.csv`` with the runs ``made`` by this call after the others, in request
    order (they were added as they finished), as if they had run one after another."""
    if not made:
        return
    ids = set(made)
    with folder_lock(out_dir):
        kept = [r for r in load_runs(out_dir).to_dict("records") if str(r["run_id"]) not in ids]
        write_runs_csv(out_dir, kept + [rows[r] for r in made])


def _worker_count(executor, workers: int | None) -> int:
    """The workers :func:`analysis.run.pool.drain` will use (one per core by default)."""
    return int(workers) if workers is not None else (os.cpu_count() or 1)


def _measured_costs(out_dir: Path) -> dict[str, float]:
    """Mean ms per step of each estimator label over the runs in ``out_dir``'s ``runs.csv``
    (none when there is none or it cannot be read): the batch's first guess of each cost."""
    try:
        table = load_runs(out_dir)
    except Exception:  # no runs yet, or a file this call will rewrite
        return {}
    if not len(table) or "ms_per_step" not in table.columns:
        return {}
    costs = table.groupby("estimator")["ms_per_step"].mean()
    return {str(k): float(v) for k, v in costs.items()}


def _reuse_line(total: int, reused: int, other_code: int, rerun: bool) -> str:
    """The one line :func:`run_many` reports about resuming."""
    if rerun:
        return f"running all {total} runs again (--rerun)"
    text = (f"reusing {reused} of {total} runs (finished before with the same configuration "
            "and code)")
    if other_code:
        text += (f"; {other_code} finished with this configuration but other code (or before runs "
                 "carried a code key) run again")
    return text + ("; --rerun runs them all again" if reused else "")


def _check_writable(out_dir: Path) -> None:
    """Fail in one line, before any run, when ``out_dir`` cannot hold runs and ``runs.csv``."""
    try:
        with folder_lock(out_dir):  # first: a lock that is no plain file stops all writing
            (out_dir / "runs").mkdir(parents=True, exist_ok=True)
            probe = out_dir / f".write-probe-{os.getpid()}"
            probe.write_bytes(b"")
            probe.unlink()
    except OSError as exc:
        raise ValueError(f"results folder {out_dir} cannot be written ({exc.strerror or exc})") from None


def _failure(fn, args, exc: BaseException) -> ValueError:
    """The one-line error of a failed :func:`_prepare` or :func:`run_one` call (``failure``
    of :func:`analysis.run.pool.imap_calls`)."""
    if isinstance(exc, ValueError) and str(exc).startswith("run "):
        return ValueError(" ".join(str(exc).split()))
    if fn is _prepare:
        return ValueError(f"scenario {args[0]!r} (seed {args[1]}): {one_line(exc)}")
    if fn is run_one:
        return ValueError(f"run {args[0].run_id}: {one_line(exc)}")
    return ValueError(one_line(exc))
