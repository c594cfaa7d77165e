"""Running estimators on recorded scenarios: one run, or many in a pool, resumable.

A run is (estimator configuration, scenario, seed), a :class:`RunSpec`. :func:`run_one` replays the
scenario's recorded episode to a fresh estimator (each step validated once and restricted to the
sensors in the estimator's ``uses``), times each ``step``, scores the trajectory with
:mod:`analysis.metrics` and writes the run folder (:mod:`analysis.results`). :func:`run_many`
records every needed episode once, skips runs already finished with the same configuration, and
runs the rest in a process pool (or any ``concurrent.futures.Executor``, a Dask
``Client.get_executor()`` included) with a progress bar, rewriting ``runs.csv`` after each run.

Seeding: the run seed is split by :func:`ratslam2.seeds.split_run_seed`; the estimator gets its
``estimator`` stream (the ``world`` and ``sensors`` streams drove the recording of the episode).
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import json
import math
import os
import shutil
import signal
import sys
import threading
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis import metrics
from analysis.beliefs import BELIEF_FILE, BeliefRecorder
from analysis.estimators import EstimatorSpec
from analysis.threads import single_blas_thread
from analysis.results import (
    finished_record,
    folder_lock,
    load_runs,
    provenance,
    remove_stale_temporaries,
    row_from_record,
    tum_text,
    update_runs_csv,
    write_run,
)
from ratslam2.interface import Estimate, restrict_step, validate_step
from ratslam2.paths import slug
from ratslam2.seeds import split_run_seed

__all__ = ["METRIC_SETTINGS", "RunSpec", "score_kidnaps", "config_key", "run_one", "run_many", "replay",
           "load_episode"]

#: Settings of the scoring; part of every run's configuration key, so changing them redoes runs.
METRIC_SETTINGS: dict[str, Any] = {
    "align": "none",
    "rpe_delta": 1,
    "recovery_position_m": 0.5,
    "recovery_heading_deg": 15.0,
    "recovery_hold": 5,
    "recovery_visit_m": 0.5,
    "recovery_map_margin_m": 0.25,
    # a place passed within this heading is familiar: the cameras' 90 degree field of view
    # (scenarios.spec.CameraSpec.fov_deg) overlaps itself by two thirds or more (analysis.kidnaps)
    "recovery_visit_heading_deg": 30.0,
    "jump_m": metrics.JUMP_M,
    "kidnap_window_steps": metrics.KIDNAP_WINDOW_STEPS,
    "divergence_m": metrics.DIVERGENCE_M,
    "divergence_steps": metrics.DIVERGENCE_STEPS,
    "version": 4,
}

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
    (``belief.npz``, :mod:`analysis.beliefs`), read after each timed ``step``; the run's record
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
    record, trajectory = _score(spec, episode, poses, truth, durations, infos, uses, associations)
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

    Each step is checked once (:func:`ratslam2.interface.validate_step`) and handed over with only
    the sensors in the estimator's ``uses`` (:func:`ratslam2.interface.restrict_step`); the time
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
    BLAS runs on one thread here (:func:`analysis.threads.single_blas_thread`): runs are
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
    except (Exception, SystemExit) as exc:  # an estimator's sys.exit() is its failure too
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
            step = restrict_step(validate_step(episode.step(i)), uses)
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
    except (Exception, SystemExit) as exc:
        where = f"estimator {estimator.label!r}, scenario {episode.scenario!r}, seed {seed}"
        raise ValueError(f"run {run_id} ({where}): step {i}: {_one_line(exc)}") from exc
    labels = "map" if getattr(est, "association_ids", "own") == "map" else "own"
    return poses, durations, infos, uses, ((assigned, labels) if associates else None)


def score_kidnaps(episode, poses, relocalised=None) -> list:
    """:func:`analysis.metrics.kidnap_recovery` of ``poses`` (``(n, 3)``, one per step of
    ``episode``) with :data:`METRIC_SETTINGS`; ``relocalised`` is the estimator's flag per step
    (None when it has none)."""
    s = METRIC_SETTINGS
    truth = np.asarray(episode.truth, dtype=float)
    err = metrics.error_series(poses, truth)
    return metrics.kidnap_recovery(
        np.hypot(err[:, 0], err[:, 1]),
        err[:, 2],
        [k.step for k in episode.kidnaps if 0 <= k.step < len(truth)],
        position_threshold=s["recovery_position_m"],
        heading_threshold=math.radians(s["recovery_heading_deg"]),
        hold=s["recovery_hold"],
        truth=truth,
        visit_radius=s["recovery_visit_m"],
        map_margin=s["recovery_map_margin_m"],
        visit_heading=math.radians(s["recovery_visit_heading_deg"]),
        relocalised=relocalised,
        jumps=metrics.worsening_jumps(poses, truth, episode.odometry, episode.initial_pose.as_array(),
                                      s["jump_m"]),
    )


def _score(spec, episode, poses, truth, durations, infos, uses=(), associations=None):
    s = METRIC_SETTINGS
    err = metrics.error_series(poses, truth)
    pos_err = np.hypot(err[:, 0], err[:, 1])
    kidnap_steps = [k.step for k in episode.kidnaps if 0 <= k.step < len(truth)]
    flags = [info.get("relocalised", np.nan) for info in infos]
    flags = flags if any("relocalised" in info for info in infos) else None
    start = episode.initial_pose.as_array()
    events = score_kidnaps(episode, poses, flags)
    m = {
        "ate_m": metrics.ate(poses, truth, align=s["align"]),
        "ate_se2_m": metrics.ate(poses, truth, align="se2"),
        "heading_rmse_deg": math.degrees(metrics.heading_rmse(poses, truth, align=s["align"])),
        "final_error_m": metrics.final_error(poses, truth),
        "final_heading_error_deg": math.degrees(abs(err[-1, 2])),
        "max_error_m": float(pos_err.max()),
        "rpe_m": metrics.rpe(poses, truth, delta=s["rpe_delta"]),
        "ms_per_step": 1e3 * float(durations.mean()),
        "ms_per_step_p95": 1e3 * float(np.percentile(durations, 95)),
        "n_steps": len(truth),
    }
    if associations is not None:  # only estimators that associate readings themselves
        assigned, labels = associations
        m["association_correct"], m["association_dropped"] = metrics.association_scores(
            assigned, episode.landmarks[:, 1], labels)
    m.update(metrics.robustness(
        poses, truth, episode.odometry, start, kidnap_steps, flags,
        jump_m=s["jump_m"], window=s["kidnap_window_steps"],
        divergence_m=s["divergence_m"], divergence_steps=s["divergence_steps"],
    ).to_dict())
    record = {
        "run_id": spec.run_id,
        # uses: what the built estimator consumed (sorted values); not part of the config key
        "estimator": {**spec.estimator.to_dict(), "uses": sorted(
            str(getattr(u, "value", u)) for u in uses)},
        "config_key": config_key(spec, str(episode.spec_hash)),
        "scenario": spec.scenario,
        "scenario_name": episode.scenario,
        "spec_hash": str(episode.spec_hash),
        "seed": spec.seed,
        "metrics": m,
        "metric_settings": dict(s),
        "kidnap_events": [e.to_dict() for e in events],
        "provenance": provenance(),
    }
    cols: dict[str, Any] = {
        "step": np.arange(len(truth)),  # results.TRAJECTORY_COLUMNS, in order
        "t": np.asarray(episode.times, dtype=float),
        "x": poses[:, 0], "y": poses[:, 1], "theta": poses[:, 2],
        "true_x": truth[:, 0], "true_y": truth[:, 1], "true_theta": truth[:, 2],
        "err_x": err[:, 0], "err_y": err[:, 1], "err_theta": err[:, 2],
    }
    keys = sorted({k for info in infos for k in info})
    for key in keys:
        cols[f"info_{key}"] = np.array([float(info.get(key, np.nan)) for info in infos])
    return record, pd.DataFrame(cols)


def _progress(total: int, enabled: bool, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, file=sys.stderr, disable=not enabled or total == 0, desc=desc, unit="run")


def run_many(
    specs: Iterable[RunSpec],
    out_dir: Path,
    *,
    executor: cf.Executor | None = None,
    workers: int | None = None,
    progress: bool = True,
    cache_dir: Path | None = None,
    record_belief: bool = False,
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

    Returns
    -------
    pandas.DataFrame
        One row per requested run, in request order, as read back from ``runs.csv``.

    Raises
    ------
    ValueError
        When a scenario cannot be recorded or a run fails (one line); the failed run leaves nothing.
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
    bar = _progress(len(pairs), progress, "episodes")
    try:
        hashes = _map(_prepare, [(sc, sd, cache_dir) for sc, sd in pairs], executor, workers, bar.update)
    finally:
        bar.close()
    spec_hash = dict(zip(pairs, hashes))

    # 2. Resume: a finished run with the same configuration key is kept.
    rows: dict[str, dict] = {}
    todo: list[RunSpec] = []
    for run_id in order:
        spec = unique[run_id]
        record = finished_record(out_dir, run_id, config_key(spec, spec_hash[(spec.scenario, spec.seed)]),
                                 (BELIEF_FILE,) if record_belief else ())
        if record is None:
            todo.append(spec)
        else:
            rows[run_id] = row_from_record(record)
    remove_stale_temporaries(out_dir, [s.run_id for s in todo])
    if rows:
        # runs.csv may be missing or stale even though these run folders are finished
        update_runs_csv(out_dir, [rows[r] for r in order if r in rows])

    # 3. Run the rest, once we know the results folder can be written (else no run is made).
    created = not out_dir.exists()
    if todo:
        _check_writable(out_dir)
    bar = _progress(len(todo), progress, f"runs ({len(rows)} done before)")
    try:
        jobs = [(s, out_dir, cache_dir, record_belief) for s in todo]
        for args, row in _imap(run_one, jobs, executor, workers):
            rows[args[0].run_id] = row
            update_runs_csv(out_dir, [row])
            bar.update(1)
    except BaseException:
        if created and not rows:  # a folder this call made and no run finished: leave nothing
            shutil.rmtree(out_dir, ignore_errors=True)
        raise
    finally:
        bar.close()
    table = load_runs(out_dir)
    table = table.set_index("run_id", drop=False).loc[order].reset_index(drop=True)
    return table


def _map(fn, arg_tuples: Sequence[tuple], executor, workers, done=lambda n: None) -> list:
    """``[fn(*args) for args in arg_tuples]``, computed on the executor (or pool)."""
    results: dict[int, Any] = {}
    for i, value in _imap(fn, list(enumerate(arg_tuples)), executor, workers, indexed=True):
        results[i] = value
        done(1)
    return [results[i] for i in range(len(arg_tuples))]


def _imap(fn, arg_tuples, executor, workers, indexed: bool = False):
    """Yield ``(args, result)`` as each call finishes; the first failure cancels the rest and raises.

    With ``indexed`` the items are ``(i, args)`` and ``(i, result)`` is yielded.
    """
    items = list(arg_tuples)
    if not items:
        return
    unpack = (lambda it: it[1]) if indexed else (lambda it: it)
    label = (lambda it: it[0]) if indexed else (lambda it: it)
    n_workers = workers if workers is not None else min(os.cpu_count() or 1, len(items))
    if executor is None and n_workers == 1:
        for it in items:
            yield label(it), _call(fn, unpack(it))
        return
    own = executor is None
    pool = (
        cf.ProcessPoolExecutor(
            max_workers=n_workers, initializer=exit_with_parent, initargs=(os.getpid(),)
        )
        if own
        else executor
    )
    futures = {}
    try:
        for it in items:
            futures[pool.submit(fn, *unpack(it))] = it
        for fut in cf.as_completed(futures):
            it = futures[fut]
            try:
                value = fut.result()
            except Exception as exc:
                for other in futures:
                    other.cancel()
                raise _failure(fn, unpack(it), exc) from exc
            yield label(it), value
    finally:
        if own:
            pool.shutdown(wait=True, cancel_futures=True)


def _check_writable(out_dir: Path) -> None:
    """Fail in one line, before any run, when ``out_dir`` cannot hold runs and ``runs.csv``."""
    try:
        (out_dir / "runs").mkdir(parents=True, exist_ok=True)
        with folder_lock(out_dir):
            probe = out_dir / f".write-probe-{os.getpid()}"
            probe.write_bytes(b"")
            probe.unlink()
    except OSError as exc:
        raise ValueError(f"results folder {out_dir} cannot be written ({exc.strerror or exc})") from None


def exit_with_parent(parent_pid: int) -> None:
    """Make this worker process end when ``parent_pid`` does (a pool initializer).

    On Linux the kernel sends SIGTERM at the parent's death (``prctl(PR_SET_PDEATHSIG)``); a
    daemon thread that polls the parent's id covers the rest, so a killed ``compare`` leaves no
    worker finishing its queue or blocked on a pipe.
    """
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:  # the parent died before the signal was armed
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="exit-with-parent").start()


def _call(fn, args):
    try:
        return fn(*args)
    except Exception as exc:
        raise _failure(fn, args, exc) from exc


def _failure(fn, args, exc: BaseException) -> ValueError:
    if isinstance(exc, ValueError) and str(exc).startswith("run "):
        return ValueError(" ".join(str(exc).split()))
    if fn is _prepare:
        return ValueError(f"scenario {args[0]!r} (seed {args[1]}): {_one_line(exc)}")
    if fn is run_one:
        return ValueError(f"run {args[0].run_id}: {_one_line(exc)}")
    return ValueError(_one_line(exc))
