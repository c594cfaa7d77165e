"""Process-pool plumbing: calls mapped over argument tuples on an executor, and their progress bar.

:func:`imap_calls` computes ``fn(*args)`` for each tuple on a ``concurrent.futures.Executor`` (a
Dask ``Client.get_executor()`` included), on a process pool of its own, or in this process for one
worker, and yields each result as it finishes; the first failure cancels the rest and raises the
caller's one-line error. :func:`map_calls` gathers the results in order. :func:`drain` runs the
calls a queue hands out one at a time, as workers come free, so what runs next can depend on
what has finished (the queue may add calls as others finish). The pool's workers end
with their parent (:func:`exit_with_parent`, the pool initializer); :func:`progress_bar` is the
tqdm bar on stderr.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import signal
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

__all__ = ["progress_bar", "map_calls", "imap_calls", "drain", "exit_with_parent"]


def progress_bar(total: int | None, enabled: bool, desc: str, unit: str = "run"):
    """A tqdm bar of ``total`` items (``unit``) on stderr, described by ``desc``; off unless
    ``enabled``, and for ``total == 0`` (``None``: a count with no known end)."""
    from tqdm import tqdm

    return tqdm(total=total, file=sys.stderr, disable=not enabled or total == 0, desc=desc, unit=unit)


def map_calls(fn, arg_tuples: Sequence[tuple], executor, workers, done=lambda n: None, *,
              failure) -> list:
    """``[fn(*args) for args in arg_tuples]``, computed on the executor (or pool)."""
    results: dict[int, Any] = {}
    for i, value in imap_calls(fn, list(enumerate(arg_tuples)), executor, workers, indexed=True,
                               failure=failure):
        results[i] = value
        done(1)
    return [results[i] for i in range(len(arg_tuples))]


def imap_calls(fn, arg_tuples, executor, workers, indexed: bool = False, *, failure):
    """Yield ``(args, result)`` as each call finishes; the first failure cancels the rest and raises.

    With ``indexed`` the items are ``(i, args)`` and ``(i, result)`` is yielded. What is raised
    is ``failure(fn, args, exc)`` (an exception) for the call's exception ``exc``.
    """
    items = list(arg_tuples)
    if not items:
        return
    unpack = (lambda it: it[1]) if indexed else (lambda it: it)
    label = (lambda it: it[0]) if indexed else (lambda it: it)
    n_workers = workers if workers is not None else min(os.cpu_count() or 1, len(items))
    if executor is None and n_workers == 1:
        for it in items:
            yield label(it), _call(fn, unpack(it), failure)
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
                raise failure(fn, unpack(it), exc) from exc
            yield label(it), value
    finally:
        if own:
            pool.shutdown(wait=True, cancel_futures=True)


def drain(queue, executor, workers, *, failure):
    """Run the calls ``queue`` hands out, at most ``workers`` at once; yield each as it finishes.

    ``queue.take()`` is asked for the next call, ``(fn, args)``, whenever a worker is free (None:
    nothing to hand out now); ``queue.finished(fn, args, result)`` is told of each finished call
    before it is yielded as ``(fn, args, result)``, so the queue can hand out calls that depend on
    it. The run ends when nothing is in flight and the queue hands out nothing. The first
    failure cancels the calls in flight and raises ``failure(fn, args, exc)``.

    ``workers`` defaults to one per core; with one worker and no executor the calls run in this
    process, in the order the queue hands them out. On an executor (a Dask one included),
    ``workers`` bounds the calls submitted at once.
    """
    n_workers = workers if workers is not None else (os.cpu_count() or 1)
    if executor is None and n_workers == 1:
        while (call := queue.take()) is not None:
            fn, args = call
            result = _call(fn, args, failure)
            queue.finished(fn, args, result)
            yield fn, args, result
        return
    own = executor is None
    pool = cf.ProcessPoolExecutor(max_workers=n_workers, initializer=exit_with_parent,
                                  initargs=(os.getpid(),)) if own else executor
    futures: dict = {}
    try:
        while True:
            while len(futures) < n_workers and (call := queue.take()) is not None:
                fn, args = call
                futures[pool.submit(fn, *args)] = call
            if not futures:
                return
            done, _ = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
            for fut in done:
                fn, args = futures.pop(fut)
                try:
                    result = fut.result()
                except Exception as exc:
                    for other in futures:
                        other.cancel()
                    raise failure(fn, args, exc) from exc
                queue.finished(fn, args, result)
                yield fn, args, result
    finally:
        if own:
            pool.shutdown(wait=True, cancel_futures=True)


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


def _call(fn, args, failure):
    try:
        return fn(*args)
    except Exception as exc:
        raise failure(fn, args, exc) from exc
