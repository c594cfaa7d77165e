"""Replaying a recorded episode to one estimator: each step timed, what it said gathered.

:func:`replay` builds the estimator, resets it at the episode's start with the ``estimator`` stream
of the run seed (:func:`ratslam2.core.seeds.split_run_seed`) and feeds it every step restricted to
the sensors in its ``uses``, then reads its final trajectory once (:func:`final_trajectory`,
untimed); :func:`load_episode` gives the recorded episode of a scenario.
:mod:`analysis.run.runner` scores and writes what a replay gathered.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from analysis.run import episode_memo
from analysis.run.estimators import EstimatorSpec
from analysis.run.threads import single_blas_thread
from ratslam2.core.angles import wrap_angle
from ratslam2.core.interface import Estimate
from ratslam2.core.readouts import trajectory_problem
from ratslam2.core.seeds import split_run_seed

__all__ = ["replay", "replay_gathered", "final_trajectory", "load_episode", "one_line"]


def load_episode(scenario: str, seed: int, cache_dir: Path | None = None):
    """The recorded episode of ``scenario`` (name, spec path, or saved ``.npz``) for ``seed``.

    :func:`scenarios.record.episode_for` does the work (it loads a saved ``.npz`` as it is).
    """
    from scenarios.record import episode_for

    if scenario.endswith(".npz"):
        scenario = str(Path(scenario).expanduser())
    return episode_for(scenario, seed, cache_dir=cache_dir)


def one_line(exc: BaseException) -> str:
    """``exc`` as one line: its type and message, whitespace collapsed."""
    return " ".join(f"{type(exc).__name__}: {exc}".split())


def replay(estimator: EstimatorSpec, episode, seed: int, run_id: str = "replay", *,
           associations: bool = False):
    """Build the estimator, reset it at the episode's start and feed it every step, timing each.

    Each step is handed over as the episode builds it (a ``Step`` is validated in its
    constructor) with only the sensors in the estimator's ``uses``
    (:func:`ratslam2.core.interface.restrict_step`); an episode kept by
    :mod:`analysis.run.episode_memo` hands every run the steps it built for the first. The
    time of ``step`` alone is measured.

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
    poses, durations, infos, _, assigned, _ = replay_gathered(estimator, episode, seed, run_id)
    return (poses, durations, infos, assigned) if associations else (poses, durations, infos)


def replay_gathered(estimator: EstimatorSpec, episode, seed: int, run_id: str, recorder=None):
    """:func:`replay`'s work, returning also the estimator's ``uses``, its associations
    (``(assigned, labels)`` or None) and its final trajectory after the last step
    (:func:`final_trajectory`: ``(n, 3)`` or None); a belief ``recorder`` is given each step's
    belief."""
    with single_blas_thread():
        return _replay(estimator, episode, seed, run_id, recorder)


def _replay(estimator: EstimatorSpec, episode, seed: int, run_id: str, recorder=None):
    n = len(episode)
    try:
        est = estimator.build()
        est.reset(episode.initial_pose, split_run_seed(seed).estimator, episode.setup)
        uses = est.uses
    except (Exception, SystemExit, GeneratorExit) as exc:  # an estimator's sys.exit() is its failure too
        raise ValueError(f"run {run_id}: building the estimator: {one_line(exc)}") from exc
    poses = np.empty((n, 3))
    durations = np.empty(n)
    infos: list[dict[str, float]] = []
    bounds = np.searchsorted(np.asarray(episode.landmarks[:, 0], dtype=np.int64), np.arange(n + 1))
    assigned = np.full(len(episode.landmarks), np.nan)
    associates = False
    clock = time.perf_counter
    steps = episode_memo.steps(episode, uses)
    i = -1
    try:
        for i in range(n):
            step = steps[i]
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
        raise ValueError(f"run {run_id} ({where}): step {i}: {one_line(exc)}") from exc
    labels = "map" if getattr(est, "association_ids", "own") == "map" else "own"
    final = final_trajectory(est, n, f"run {run_id} (estimator {estimator.label!r})")
    return poses, durations, infos, uses, ((assigned, labels) if associates else None), final


def final_trajectory(est, n: int, where: str) -> np.ndarray | None:
    """The estimator's ``final_trajectory()`` after its ``n``-th step (read once, untimed), or
    None for one without the read-out (its final trajectory is its online one).

    Raises ``ValueError`` naming ``where`` when the read-out fails or is not a finite ``(n, 3)``
    array; headings are wrapped to (-pi, pi].
    """
    if not hasattr(est, "final_trajectory"):
        return None
    try:
        final = np.array(est.final_trajectory(), dtype=float)
    except (Exception, SystemExit, GeneratorExit) as exc:
        raise ValueError(f"{where}: final_trajectory(): {one_line(exc)}") from exc
    problem = trajectory_problem(final, n)
    if problem is not None:
        raise ValueError(f"{where}: final_trajectory() {problem}")
    final[:, 2] = wrap_angle(final[:, 2])
    return final
