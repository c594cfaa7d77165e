"""Checks of what a results folder holds, before anything reads it as numbers.

:func:`check_table` refuses a ``runs.csv`` cut mid-row or with text for a number,
:func:`check_record` a ``run.json`` that is not a run record, and :func:`check_runs` a runs table
the regression gate cannot average honestly (a run counted twice, a fractional seed).
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["check_table", "check_record", "check_runs", "RECORD_KEYS"]

#: What every run record holds (``run.json``), read by the report and ``animate``.
RECORD_KEYS = ("run_id", "estimator", "scenario", "seed", "spec_hash")


def check_record(path: Path, record: Any) -> None:
    """Refuse (``ValueError``) a parsed ``run.json`` that is not a JSON object with
    :data:`RECORD_KEYS`, an object ``estimator`` and a list ``kidnap_events`` (where given)."""
    if not isinstance(record, dict):
        raise ValueError(f"{path}: a run record is a JSON object, got a {type(record).__name__}")
    missing = [k for k in RECORD_KEYS if k not in record]
    if missing:
        raise ValueError(f"{path}: the run record lacks {missing[0]!r} (has {', '.join(record) or 'nothing'})")
    if not isinstance(record["estimator"], dict) or not isinstance(record.get("kidnap_events", []), list):
        raise ValueError(f"{path}: the run record's estimator must be an object and kidnap_events a list")


def check_table(path: Path, frame: pd.DataFrame, strings) -> None:
    """Refuse (``ValueError``) the runs table ``frame`` read from ``path`` when a row has another
    number of fields than the header (a file cut mid-row) or a column outside ``strings`` holds
    text where a number belongs (``ate_m = lots``)."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = csv.reader(fh)
        width = len(next(rows, []))
        for i, row in enumerate(rows, start=2):
            if row and len(row) != width:
                raise ValueError(f"{path}: line {i} has {len(row)} fields, the header {width} "
                                 "(a row cut short or run on)")
    for column in frame.columns:
        if column in strings or pd.api.types.is_numeric_dtype(frame[column]):
            continue
        text = frame[column].astype(str).str.strip()
        numbers = pd.to_numeric(frame[column], errors="coerce")
        bad = numbers.isna() & frame[column].notna() & ~text.str.lower().isin(["", "nan"])
        if bad.any():
            i = int(np.flatnonzero(bad.to_numpy())[0])
            raise ValueError(f"{path}: row {i + 1}: {column} must be a number, got {frame[column].iloc[i]!r}")


def check_runs(runs: pd.DataFrame) -> None:
    """Refuse (``ValueError``, one line) a runs table the gate cannot average honestly.

    Every row needs an ``estimator``, a ``scenario`` and a whole-number ``seed`` >= 0, and no two
    rows may share an (estimator, scenario, seed): a copied row would weigh a seed twice.
    """
    for column in ("estimator", "scenario", "seed"):
        if column not in runs.columns:
            raise ValueError(f"runs table lacks column {column!r}")
    seeds = pd.to_numeric(runs["seed"], errors="coerce").to_numpy(dtype=float)
    bad = ~np.isfinite(seeds) | (seeds < 0) | (seeds != np.round(seeds))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"runs table row {i + 1}: seed must be a whole number >= 0, "
                         f"got {runs['seed'].iloc[i]!r}")
    key = pd.DataFrame({"estimator": runs["estimator"].astype(str),
                        "scenario": runs["scenario"].astype(str), "seed": seeds})
    dup = key.duplicated(keep=False).to_numpy()
    if dup.any():
        r = key[dup].iloc[0]
        raise ValueError(
            f"runs table: {int(dup.sum())} rows share estimator {r.estimator!r}, scenario "
            f"{r.scenario!r}, seed {int(r.seed)} (a run counted twice); one row per run")
