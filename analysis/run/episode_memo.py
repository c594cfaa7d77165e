"""A worker process's memo of recorded episodes and their steps, shared by the runs it makes.

Every run of one episode replays the same steps; building the :class:`~ratslam2.core.interface.Step`
objects, restricting them to an estimator's ``uses`` and reading (decompressing, checksumming)
the episode's file cost about as much per step as a cheap estimator's ``step``. :func:`episode`
and :func:`steps` do that work once per episode in a process: the episode is kept, keyed by its
cache file's path, modification time and size (a file recorded again is read again), with its
full steps and the restricted steps of each ``uses`` asked for. At most :data:`MEMO_SIZE`
episodes are kept (the pool hands a worker the runs of one or two episodes at a time); the
least recently used one is dropped.

A kept episode's arrays are made read-only, so an estimator that wrote into a step's image or
the episode would fail instead of changing what the next run of the episode sees. A real robot
log (:mod:`scenarios.plaza`) is read afresh every time (it is not a cache file).
"""

from __future__ import annotations

import os
import threading
from collections import OrderedDict
from pathlib import Path

import numpy as np

from ratslam2.core.interface import Sensor, Step, restrict_step

__all__ = ["MEMO_SIZE", "Steps", "episode", "steps", "clear"]

#: Episodes kept per process (each with its steps): the one being replayed and the next.
MEMO_SIZE = 2

_memo: OrderedDict[tuple, _Entry] = OrderedDict()
_lock = threading.Lock()  # an executor may run several runs in threads of one process


class _Entry:
    """One kept episode, its full steps and its restricted steps by ``uses``."""

    def __init__(self, episode) -> None:
        self.episode = episode
        self.full: list[Step | None] = [None] * len(episode)
        self.by_uses: dict[frozenset, Steps] = {}


class Steps:
    """The steps of an episode restricted to ``uses``, each built on first use and kept.

    ``steps[i]`` is ``restrict_step(episode.step(i), uses)``; what building step ``i`` raises,
    it raises when step ``i`` is asked for (so the replay names the step).
    """

    def __init__(self, episode, uses: frozenset[Sensor], full: list[Step | None] | None = None) -> None:
        self._episode, self._uses = episode, uses
        self._full = full
        self._made: list[Step | None] = [None] * len(episode)

    def __len__(self) -> int:
        return len(self._made)

    def __getitem__(self, i: int) -> Step:
        step = self._made[i]
        if step is None:
            full = None if self._full is None else self._full[i]
            if full is None:
                full = self._episode.step(i)
                if self._full is not None:
                    self._full[i] = full
            step = self._made[i] = restrict_step(full, self._uses)
        return step


def _cache_file(scenario: str, seed: int, cache_dir: Path | None) -> Path | None:
    """The file the episode of ``scenario`` and ``seed`` is read from, or None for a robot log."""
    from scenarios.plaza import is_log
    from scenarios.record import cache_path
    from scenarios.spec_io import load_spec

    if is_log(scenario):
        return None
    if scenario.endswith(".npz"):
        return Path(scenario).expanduser()
    return cache_path(load_spec(scenario), seed, cache_dir)


def _key(path: Path | None, seed: int) -> tuple | None:
    if path is None:
        return None
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (str(path.resolve()), int(seed), st.st_mtime_ns, st.st_size)


def episode(scenario: str, seed: int, cache_dir: Path | None = None, load=None):
    """The episode ``load(scenario, seed, cache_dir)`` gives (default
    :func:`scenarios.record.episode_for`, what :func:`analysis.run.replay.load_episode` calls),
    read once per process while its cache file is unchanged (see the module docstring). A
    scenario whose cache file cannot be named is loaded every time (its loader says why)."""
    if load is None:
        from scenarios.record import episode_for

        def load(name, seed_, folder):
            return episode_for(name, seed_, cache_dir=folder)

    if scenario.endswith(".npz"):
        scenario = str(Path(scenario).expanduser())
    try:
        path = _cache_file(scenario, seed, None if cache_dir is None else Path(cache_dir))
    except Exception:  # a bad name: the loader's own error is the one to report
        path = None
    key = _key(path, seed)
    with _lock:
        if key is not None and key in _memo:
            _memo.move_to_end(key)
            return _memo[key].episode
    loaded = load(scenario, seed, cache_dir)
    key = _key(path, seed)  # recorded just now, if it was missing
    if key is None:
        return loaded
    for name in ("times", "odometry", "truth", "landmarks", "images", "image_steps", "ranges"):
        array = getattr(loaded, name)
        if isinstance(array, np.ndarray):
            array.setflags(write=False)
    with _lock:
        _memo[key] = _Entry(loaded)
        while len(_memo) > MEMO_SIZE:
            _memo.popitem(last=False)
    return loaded


def steps(episode_, uses: frozenset[Sensor]) -> Steps:
    """Every step of ``episode_`` restricted to ``uses`` (:func:`restrict_step`), each built once
    per kept episode and ``uses``; for an episode not kept here, built for this call alone."""
    uses = frozenset(uses)
    with _lock:
        entry = next((e for e in reversed(_memo.values()) if e.episode is episode_), None)
        if entry is None:
            return Steps(episode_, uses)
        if uses not in entry.by_uses:
            entry.by_uses[uses] = Steps(episode_, uses, entry.full)
        return entry.by_uses[uses]


def clear() -> None:
    """Forget every kept episode."""
    with _lock:
        _memo.clear()
