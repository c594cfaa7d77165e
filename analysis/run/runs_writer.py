"""A batch's rows added to ``runs.csv`` in batches, so the table is not rewritten after every run.

:func:`analysis.run.results.update_runs_csv` reads, merges and rewrites the whole table (and
checks every listed run's folder), so calling it after each of ``n`` runs costs ``O(n^2)``: with
thousands of runs, minutes of the main process's time beside the workers. :class:`RunsCsvWriter`
gathers the rows and merges them with one such call at most every :data:`FLUSH_EVERY_S`
seconds, and never sooner than :data:`FLUSH_SHARE` times the last merge's own duration after it
(so the merging takes at most about ``1 / FLUSH_SHARE`` of the main process's time, however
large the table); :meth:`RunsCsvWriter.flush` merges what is left (the runner calls it at the
end and when interrupted).

What is guaranteed is :func:`update_runs_csv`'s: a concurrent writer's rows are never lost (each
merge is into the table as it is on disk then, under the folder's lock), and the merged table is
the one the per-run calls would have left, since they add rows in the same order. A run's
folder is written before its row is gathered, so a run whose row was not merged yet (a killed
``compare``) is found finished by the next call and listed then.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from analysis.run.results import update_runs_csv

__all__ = ["FLUSH_EVERY_S", "FLUSH_SHARE", "RunsCsvWriter"]

#: The shortest time between two merges into ``runs.csv`` (s).
FLUSH_EVERY_S = 2.0
#: The time between two merges is at least this many times the last merge's own duration.
FLUSH_SHARE = 20.0


class RunsCsvWriter:
    """Rows gathered for ``OUT/runs.csv`` and merged in batches (see the module docstring).

    Parameters
    ----------
    out_dir : Path
        The results folder.
    clock : callable
        The clock (s), ``time.monotonic`` by default (a test gives its own).
    """

    def __init__(self, out_dir: Path, clock=time.monotonic) -> None:
        self._out = Path(out_dir)
        self._clock = clock
        self._pending: list[dict[str, Any]] = []
        self._last = clock()
        self._wait = FLUSH_EVERY_S
        self.merges = 0

    def add(self, rows: Iterable[Mapping[str, Any]]) -> None:
        """Gather ``rows``; merge everything gathered when the time since the last merge allows."""
        self._pending.extend(dict(r) for r in rows)
        if self._pending and self._clock() - self._last >= self._wait:
            self.flush()

    def flush(self) -> None:
        """Merge every gathered row into ``runs.csv`` now (nothing when none is gathered)."""
        if not self._pending:
            return
        start = self._clock()
        update_runs_csv(self._out, self._pending)
        self._pending = []
        self.merges += 1
        self._last = self._clock()
        self._wait = max(FLUSH_EVERY_S, FLUSH_SHARE * (self._last - start))
