"""The order of a batch of runs: episodes recorded beside replays, the costliest runs first.

:class:`RunQueue` is the queue :func:`analysis.run.pool.drain` serves for
:func:`analysis.run.runner.run_many`. It hands out two kinds of call: recording (or loading) an
episode, and a run on a recorded episode. A run is ready once its episode is; a worker that
comes free takes

- an episode to record while fewer than ``max(1, workers // 2)`` recordings are in flight, or
  whenever no run is ready (so the first workers record and the rest replay as soon as they can,
  rather than every episode being recorded before the first replay);
- else the ready run expected to take longest: the episode's steps times the estimator's
  measured cost per step (the mean ms per step of its runs finished so far, in this batch or
  in the results folder before). An estimator not measured yet goes first, on its longest
  episode, so every cost is known early; so the long runs start early and no worker sits idle
  at the end waiting for one.

What is handed out when changes only the order of the runs, never their results: each run is
independent of the others (its own estimator, the episode as recorded).
"""

from __future__ import annotations

import heapq
import math
from collections import defaultdict
from collections.abc import Callable, Iterable, Mapping

__all__ = ["RunQueue"]


class RunQueue:
    """Recordings and runs, handed out in the order described in the module docstring.

    Parameters
    ----------
    episodes : iterable of tuple
        The argument tuples of the recording calls, in the order to record them; each one's
        first two items are ``(scenario, seed)``.
    record : callable
        The recording call; its result is ``(spec_hash, n_steps)``.
    run : callable
        The run call.
    runs_of : callable
        ``runs_of((scenario, seed), spec_hash)``: the argument tuples of the runs to make on
        that episode (those not finished already), each with the run's cost key (its estimator's
        label), as ``(key, args)``.
    workers : int
        Workers the calls share.
    known_cost : mapping of str to float, optional
        The measured ms per step of estimators (by cost key) before this batch.
    """

    def __init__(self, episodes: Iterable[tuple], record: Callable, run: Callable,
                 runs_of: Callable, workers: int, known_cost: Mapping[str, float] | None = None) -> None:
        self._episodes = list(episodes)[::-1]  # popped from the end
        self._record, self._run, self._runs_of = record, run, runs_of
        self._recording_slots = max(1, int(workers) // 2)
        self._recording = 0
        self._ready: dict[str, list] = defaultdict(list)  # key -> heap of (-steps, order, args)
        self._order = 0
        self._cost_sum: dict[str, float] = defaultdict(float)
        self._cost_n: dict[str, int] = defaultdict(int)
        for key, cost in (known_cost or {}).items():
            if math.isfinite(cost) and cost >= 0:
                self._cost_sum[key], self._cost_n[key] = float(cost), 1
        self._key_of: dict[int, str] = {}
        self.spec_hashes: dict[tuple, str] = {}

    def take(self):
        """The next call ``(fn, args)``, or None when nothing can be handed out now."""
        if self._episodes and (self._recording < self._recording_slots or not self._any_ready()):
            self._recording += 1
            return self._record, self._episodes.pop()
        best, best_cost = None, -1.0
        for key, heap in self._ready.items():
            if heap:
                cost = -heap[0][0] * self.cost(key)
                if cost > best_cost:
                    best, best_cost = key, cost
        if best is None:
            return None
        _, _, args = heapq.heappop(self._ready[best])
        self._key_of[id(args)] = best
        return self._run, args

    def finished(self, fn, args, result) -> None:
        """Take note of a finished call: a recorded episode's runs become ready; a run's ms per
        step (``result["ms_per_step"]``) is its estimator's measured cost."""
        if fn is self._record:
            self._recording -= 1
            spec_hash, n_steps = result
            pair = (args[0], args[1])
            self.spec_hashes[pair] = spec_hash
            for key, run_args in self._runs_of(pair, spec_hash):
                heapq.heappush(self._ready[key], (-int(n_steps), self._order, run_args))
                self._order += 1
        else:
            key = self._key_of.pop(id(args), None)
            ms = result.get("ms_per_step") if isinstance(result, Mapping) else None
            if key is not None and ms is not None and math.isfinite(float(ms)):
                self._cost_sum[key] += float(ms)
                self._cost_n[key] += 1

    def cost(self, key: str) -> float:
        """The measured ms per step of ``key`` (infinite while none is measured: it goes first)."""
        n = self._cost_n.get(key, 0)
        return self._cost_sum[key] / n if n else math.inf

    def _any_ready(self) -> bool:
        return any(self._ready.values())
