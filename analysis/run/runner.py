"""Running estimators on recorded scenarios: one run, or many in a pool, resumable.

A run is (estimator configuration, scenario, seed), a :class:`RunSpec`. :func:`run_one` replays the
scenario's recorded episode to a fresh estimator (each step validated once and restricted to the
sensors in the estimator's ``uses``), times each ``step``, scores the trajectory
(:mod:`analysis.evaluate.scoring`) and writes the run folder (:mod:`analysis.run.results`). :func:`run_many`
records every needed episode once, skips runs already finished with the same configuration and
made by the same code (:mod:`analysis.run.code_key`), and runs the rest in a process pool (or any ``concurrent.futures.Executor``, a Dask
``Client.get_executor()`` included; :mod:`analysis.run.pool`) with a progress bar, rewriting
``runs.csv`` after each run.

Seeding: the run seed is split by :func:`ratslam2.core.seeds.split_run_seed`; the estimator gets its
``estimator`` stream (the ``world`` and ``sensors`` streams drove the recording of the episode).
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import json
import os
import shutil
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.evaluate.scoring import METRIC_SETTINGS, score_run
from analysis.run.belief_recording import BELIEF_FILE, BeliefRecorder
from analysis.run.code_key import code_key
from analysis.run.estimators import EstimatorSpec
from analysis.run.pool import imap_calls, map_calls, progress_bar
from analysis.run.results import (
    finished_record,
    folder_lock,
    load_runs,
    remove_stale_temporaries,
    row_from_record,
    tum_text,
    update_runs_csv,
    write_run,
)
from analysis.run.threads import single_blas_thread
from ratslam2.core.interface import Estimate, restrict_step
from ratslam2.core.paths import slug
from ratslam2.core.seeds import split_run_seed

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


def load_episode(scenario: str, seed: int, cache_dir: Path | None = None):
    """The recorded episode of ``scenario`` (name, spec path, or saved ``.npz``) for ``seed``.

    :func:`scenarios.record.episode_for` does the work (it loads a saved ``.npz`` as it is).
    """
    from scenarios.record import episode_for

    if scenario.endswith(".npz"):
        scenario = str(Path(scenario).expanduser())
    return episode_for(scenario, seed, cache_dir=cache_dir)


def _prepare(scenario: str, seed: int, cache_dir: Path | None) -> str:
    """Record (or load) one episode so it is cached; return its spec hash."""
    return str(load_episode(scenario, seed, cache_dir).spec_hash)


def _one_line(exc: BaseException) -> str:
    return " ".join(f"{type(exc).__name__}: {exc}".split())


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
        episode = load_episode(spec.scenario, spec.seed, cache_dir)
    except Exception as exc:
        raise ValueError(f"run {run_id}: scenario {spec.scenario!r}: {_one_line(exc)}") from exc
    n = len(episode)
    if n == 0:
        raise ValueError(f"run {run_id}: the episode has no steps")
    recorder = BeliefRecorder(n, episode.setup.bounds) if record_belief else None
    poses, durations, infos, uses, associations = _replay_blas(
        spec.estimator, episode, spec.seed, run_id, recorder)
    truth = np.asarray(episode.truth, dtype=float)
    key = config_key(spec, str(episode.spec_hash))
    record, trajectory = score_run(
        spec, episode, poses, truth, durations, infos, uses, associations, config_key=key)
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
    )
    return row_from_record(record)


def replay(estimator: EstimatorSpec, episode, seed: int, run_id: str = "replay", *,
           associations: bool = False):
    """Build the estimator, reset it at the episode's start and feed it every step, timing each.

    Each step (valid: a Step validates itself when built) is handed over with only
    the sensors in the estimator's ``uses`` (:func:`ratslam2.core.interface.restrict_step`); the time
    of ``step`` alone is measured.

    Returns
    -------
    poses : numpy.ndarray, shape (n, 3)
        The estimate after each step.
    durations : numpy.ndarray, shape (n,)
        Wall time of each ``step`` call (s, ``time.perf_counter``).
    infos : list of dict
        ``Estimate.info`` of each step.
    associations : tuple (assigned, labels) or None
        Only with ``associations=True``: for an estimator that reported
        ``Estimate.associations``, its association of every landmark reading of the episode
        (float array aligned with ``episode.landmarks``' rows, NaN where dropped or not given)
        and what its labels are (the estimator's ``association_ids``, ``"own"`` unless it says
        ``"map"``); None for one that never did.

    Raises
    ------
    ValueError
        One line naming ``run_id`` and the failing step, whatever the estimator raised.

    Notes
    -----
    BLAS runs on one thread here (:func:`analysis.run.threads.single_blas_thread`): runs are
    parallelised across processes, and the estimators' small matrix products only slow down
    with more threads.
    """
    poses, durations, infos, _, assigned = _replay_blas(estimator, episode, seed, run_id)
    return (poses, durations, infos, assigned) if associations else (poses, durations, infos)


def _replay_blas(estimator: EstimatorSpec, episode, seed: int, run_id: str, recorder=None):
    """:func:`_replay` on one BLAS thread."""
    with single_blas_thread():
        return _replay(estimator, episode, seed, run_id, recorder)


def _replay(estimator: EstimatorSpec, episode, seed: int, run_id: str, recorder=None):
    n = len(episode)
    try:
        est = estimator.build()
        est.reset(episode.initial_pose, split_run_seed(seed).estimator, episode.setup)
        uses = est.uses
    except (Exception, SystemExit, GeneratorExit) as exc:  # an estimator's sys.exit() is its failure too
        raise ValueError(f"run {run_id}: building the estimator: {_one_line(exc)}") from exc
    poses = np.empty((n, 3))
    durations = np.empty(n)
    infos: list[dict[str, float]] = []
    bounds = np.searchsorted(np.asarray(episode.landmarks[:, 0], dtype=np.int64), np.arange(n + 1))
    assigned = np.full(len(episode.landmarks), np.nan)
    associates = False
    clock = time.perf_counter
    i = -1
    try:
        for i in range(n):
            step = restrict_step(episode.step(i), uses)
            t0 = clock()
            estimate = est.step(step)
            durations[i] = clock() - t0
            if not isinstance(estimate, Estimate):
                raise ValueError(f"step returned {type(estimate).__name__}, not an Estimate")
            if estimate.associations is not None:
                given = len(step.landmarks)
                if len(estimate.associations) != given:
                    raise ValueError(f"Estimate.associations has {len(estimate.associations)} entries "
                                     f"for the step's {given} landmark readings")
                if given:  # readings are handed over in the episode's order
                    assigned[bounds[i]:bounds[i] + given] = [
                        np.nan if a is None else a for a in estimate.associations]
                associates = True
            for key, value in estimate.info.items():
                if not isinstance(value, (int, float, np.number)):
                    raise ValueError(f"Estimate.info[{key!r}] must be a number, got {type(value).__name__}")
            poses[i] = (estimate.pose.x, estimate.pose.y, estimate.pose.theta)
            infos.append(estimate.info)
            if recorder is not None:
                recorder.add(i, est, estimate)
    except (Exception, SystemExit, GeneratorExit) as exc:
        where = f"estimator {estimator.label!r}, scenario {episode.scenario!r}, seed {seed}"
        raise ValueError(f"run {run_id} ({where}): step {i}: {_one_line(exc)}") from exc
    labels = "map" if getattr(est, "association_ids", "own") == "map" else "own"
    return poses, durations, infos, uses, ((assigned, labels) if associates else None)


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
        Called once with a line saying how many runs are reused and why the others run
        (``compare`` prints it).

    Notes
    -----
    A finished run is reused when its configuration key (:func:`config_key`) and its code key
    (:func:`analysis.run.code_key.code_key`: the package version and the estimator's source) are
    those of the spec. A run recorded before runs carried a code key is run again: which code
    made it cannot be told.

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

    # 1. Record every needed episode once (in parallel over distinct episodes), so runs never race.
    pairs = sorted({(s.scenario, s.seed) for s in unique.values()})
    bar = progress_bar(len(pairs), progress, "episodes (recorded once, then read from the cache)")
    try:
        hashes = map_calls(_prepare, [(sc, sd, cache_dir) for sc, sd in pairs], executor, workers,
                           bar.update, failure=_failure)
    finally:
        bar.close()
    spec_hash = dict(zip(pairs, hashes))

    # 2. Resume: a finished run with the same configuration and code keys is kept.
    rows: dict[str, dict] = {}
    todo: list[RunSpec] = []
    codes = {path: code_key(path) for path in {s.estimator.class_path for s in unique.values()}}
    other_code = 0
    for run_id in order:
        spec = unique[run_id]
        record = None if rerun else finished_record(
            out_dir, run_id, config_key(spec, spec_hash[(spec.scenario, spec.seed)]),
            (BELIEF_FILE,) if record_belief else ())
        if record is not None and record.get("code_key") != codes[spec.estimator.class_path]:
            record, other_code = None, other_code + 1
        if record is None:
            todo.append(spec)
        else:
            rows[run_id] = row_from_record(record)
    if report is not None:
        report(_reuse_line(len(order), len(rows), other_code, rerun))
    remove_stale_temporaries(out_dir, [s.run_id for s in todo])
    if rows:
        # runs.csv may be missing or stale even though these run folders are finished
        update_runs_csv(out_dir, [rows[r] for r in order if r in rows])

    # 3. Run the rest, once we know the results folder can be written (else no run is made).
    created = not out_dir.exists()
    if todo:
        _check_writable(out_dir)
    bar = progress_bar(len(todo), progress, f"runs ({len(rows)} already done)" if rows else "runs")
    try:
        jobs = [(s, out_dir, cache_dir, record_belief) for s in todo]
        for args, row in imap_calls(run_one, jobs, executor, workers, failure=_failure):
            rows[args[0].run_id] = row
            update_runs_csv(out_dir, [row])
            bar.update(1)
    except BaseException as exc:
        # A folder this call made is removed when a run fails (bad input leaves nothing), or
        # when it is interrupted before any run finished; an interrupted one keeps what finished.
        if created and (not rows or not isinstance(exc, KeyboardInterrupt)):
            shutil.rmtree(out_dir, ignore_errors=True)
        raise
    finally:
        bar.close()
    table = load_runs(out_dir)
    table = table.set_index("run_id", drop=False).loc[order].reset_index(drop=True)
    return table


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
        return ValueError(f"scenario {args[0]!r} (seed {args[1]}): {_one_line(exc)}")
    if fn is run_one:
        return ValueError(f"run {args[0].run_id}: {_one_line(exc)}")
    return ValueError(_one_line(exc))
