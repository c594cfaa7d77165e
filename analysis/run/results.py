"""The results folder: writing run folders and ``runs.csv``, and reading them back.

A run's ``runs.csv`` row is :func:`analysis.run.rows.row_from_record`, its TUM files
:mod:`analysis.run.tum`, its provenance :func:`analysis.run.provenance.provenance`; their names
are importable from here too.

Layout (scripts, reports and the CI gate read it; keep it stable)::

    OUT/runs.csv                      one row per run (RUNS_COLUMNS first, in that order)
    OUT/runs/<run_id>/run.json        full configuration, metrics, kidnap events, provenance
    OUT/runs/<run_id>/trajectory.csv  per step: estimate, truth, errors, info_<key> columns
    OUT/runs/<run_id>/estimate.tum    the estimate in TUM format (evo_ape tum reads it)
    OUT/runs/<run_id>/truth.tum       the truth in TUM format
    OUT/runs/<run_id>/final.tum       the final trajectory in TUM format: a mapping estimator's
                                      final_trajectory() read after the last step, else the
                                      estimate again (an estimator that does not smooth)
    OUT/runs/<run_id>/belief.npz      only with ``compare --record-belief``: the belief per step
                                      (:mod:`analysis.run.belief_recording`)

A run folder is written under a temporary name and renamed into place, so it either holds a
finished run (``run.json`` present) or does not exist; ``runs.csv`` is rewritten atomically.

Several processes may write one results folder at once (two ``compare`` runs, a sweep beside a
compare) and lose nothing: the read-merge-write of ``runs.csv`` and the renaming of a run folder
into place happen under an exclusive lock on ``OUT/.lock`` (:func:`folder_lock`), and
:func:`update_runs_csv` merges a writer's rows into the table as it is on disk at that moment,
not as it was when the writer started. A temporary folder carries its writer's host and process
id; only temporaries whose writer is gone are removed as stale.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import shutil
import socket
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.run.checks import check_record, check_table
from analysis.run.io import atomic_write_text
from analysis.run.provenance import provenance
from analysis.run.rows import (
    RUNS_COLUMNS,
    TRAJECTORY_COLUMNS,
    WORLD_COLUMNS,
    row_from_record,
    runs_columns,
    world_fields,
)
from analysis.run.tum import read_tum, tum_text
from ratslam2.core.paths import inside, safe_name

__all__ = [
    "RUNS_COLUMNS",
    "WORLD_COLUMNS",
    "world_fields",
    "TRAJECTORY_COLUMNS",
    "provenance",
    "tum_text",
    "read_tum",
    "row_from_record",
    "write_run",
    "finished_record",
    "remove_stale_temporaries",
    "write_runs_csv",
    "update_runs_csv",
    "folder_lock",
    "load_runs",
    "load_run",
    "load_trajectory",
]

_STRING_COLUMNS = {
    "run_id": str, "estimator": str, "scenario": str, "spec_hash": str, "git_commit": str,
    "family": str, "split": str, "sensors": str,
}


# ------------------------------------------------------------------------------------ run folders


def _plain(value: Any) -> Any:
    """JSON-safe: NaN becomes null, an infinity the string ``"inf"`` or ``"-inf"`` (read back by
    ``float``, so a resumed run keeps it), numpy scalars become Python numbers."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        f = float(value)
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return f if math.isfinite(f) else None
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def _tmp_prefix(run_id: str) -> str:
    return f".{run_id}.tmp-"


def _owner_tag() -> str:
    return f"{safe_name(socket.gethostname())}~{os.getpid()}~"


def _writer_alive(tmp_name: str, prefix: str) -> bool:
    """Whether the process that made the temporary folder ``tmp_name`` may still be writing it."""
    host, sep, rest = tmp_name[len(prefix):].partition("~")
    pid_text = rest.partition("~")[0]
    if not sep or not pid_text.isdigit():
        return False  # an older layout's temporary: no owner recorded
    if host != safe_name(socket.gethostname()):
        return True  # another machine's writer (a Dask worker): never ours to judge
    try:
        os.kill(int(pid_text), 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextlib.contextmanager
def folder_lock(out_dir: str | os.PathLike) -> Iterator[None]:
    """Hold the exclusive lock of a results folder (``OUT/.lock``, ``flock``) for the block."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / ".lock"
    try:  # never through a link: a .lock that points elsewhere would be written outside OUT
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666)
    except OSError:
        if path.is_symlink():
            raise ValueError(f"{path} is a symbolic link; a results folder's lock must be a plain "
                             "file (remove it)") from None
        raise
    with os.fdopen(fd, "a+b") as fh:
        if not os.path.samestat(os.fstat(fh.fileno()), os.lstat(path)) or not path.is_file():
            raise ValueError(f"{path} is not a plain file; a results folder's lock must be one")
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def write_run(
    out_dir: str | os.PathLike,
    record: Mapping[str, Any],
    trajectory: pd.DataFrame,
    estimate_tum: str,
    truth_tum: str,
    extra_files: Mapping[str, bytes] | None = None,
    final_tum: str | None = None,
) -> Path:
    """Write ``OUT/runs/<run_id>/`` atomically: fill a temporary folder, then rename it into place.

    ``extra_files`` maps plain file names to their content, written beside the others (the
    recorded belief); ``final_tum`` is the final trajectory's TUM text (``final.tum``; not
    written when None).

    A stale folder of the same id (a partial run of an older layout, or a run with another
    configuration) is replaced; the rename happens under :func:`folder_lock`, so two writers of
    one run id never interleave.
    """
    run_id = record["run_id"]
    runs = Path(out_dir) / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    final = _run_file(out_dir, run_id, "run.json").parent
    tmp = Path(tempfile.mkdtemp(dir=runs, prefix=_tmp_prefix(run_id) + _owner_tag()))
    try:
        trajectory.to_csv(tmp / "trajectory.csv", index=False)
        (tmp / "estimate.tum").write_text(estimate_tum)
        (tmp / "truth.tum").write_text(truth_tum)
        if final_tum is not None:
            (tmp / "final.tum").write_text(final_tum)
        for name, content in (extra_files or {}).items():
            if Path(name).name != name or name in ("", ".", "..", "run.json", "final.tum"):
                raise ValueError(f"extra file {name!r} is not a plain file name of a run folder")
            (tmp / name).write_bytes(content)
        # run.json last: its presence marks a finished run.
        (tmp / "run.json").write_text(json.dumps(_plain(record), indent=2, allow_nan=False) + "\n")
        os.chmod(tmp, 0o755)
        with folder_lock(out_dir):
            if final.exists():
                # Move the old folder aside first (a rename cannot replace a non-empty folder).
                old = Path(tempfile.mkdtemp(dir=runs, prefix=_tmp_prefix(run_id) + _owner_tag()))
                os.replace(final, old / "old")
                shutil.rmtree(old, ignore_errors=True)
            os.replace(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return final


def remove_stale_temporaries(out_dir: str | os.PathLike, run_ids: Iterable[str]) -> None:
    """Delete temporary folders of ``run_ids`` whose writer is gone (killed runs).

    A temporary folder whose writing process is still alive (another ``compare`` on the same
    folder) is left alone.
    """
    runs = Path(out_dir) / "runs"
    if not runs.is_dir():
        return
    for run_id in run_ids:
        prefix = _tmp_prefix(run_id)
        for p in runs.glob(prefix + "*"):
            if not _writer_alive(p.name, prefix):
                shutil.rmtree(p, ignore_errors=True)


def finished_record(out_dir: str | os.PathLike, run_id: str, config_key: str,
                    also: Iterable[str] = ()) -> dict | None:
    """The record of a finished run with this ``config_key``, else None (missing, partial, other).

    ``also`` names further files the run folder must hold to count (a recorded belief).
    """
    folder = Path(out_dir) / "runs" / run_id
    try:
        record = json.loads((folder / "run.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("config_key") != config_key:
        return None
    if not all((folder / name).is_file() for name in ("trajectory.csv", "estimate.tum", "truth.tum", *also)):
        return None
    return record


def write_runs_csv(out_dir: str | os.PathLike, rows: Iterable[Mapping[str, Any]]) -> Path:
    """Rewrite ``OUT/runs.csv`` atomically with ``rows`` (the named columns of
    :func:`analysis.run.rows.runs_columns` first, in order; other columns after)."""
    named = list(runs_columns())
    df = pd.DataFrame(list(rows))
    if df.empty:
        df = pd.DataFrame(columns=named)
    extra = [c for c in df.columns if c not in named]
    df = df.reindex(columns=named + extra)
    return atomic_write_text(Path(out_dir) / "runs.csv", df.to_csv(index=False))


def update_runs_csv(out_dir: str | os.PathLike, rows: Iterable[Mapping[str, Any]]) -> Path:
    """Merge ``rows`` into ``OUT/runs.csv`` as it is on disk now, under :func:`folder_lock`.

    A row replaces the row of the same ``run_id``; rows of other runs are kept while their run
    folder holds a finished run, in their order, and new rows follow. Concurrent writers each
    add their rows and lose none of the others'.
    """
    out = Path(out_dir)
    new = {str(r["run_id"]): dict(r) for r in rows}
    with folder_lock(out):
        try:
            old = load_runs(out).to_dict("records")
        except (FileNotFoundError, ValueError):
            old = []
        merged: dict[str, dict] = {}
        for row in old:
            run_id = str(row["run_id"])
            if run_id in new:
                merged[run_id] = new.pop(run_id)
            elif _finished(out, run_id):
                merged[run_id] = row
        merged.update(new)
        return write_runs_csv(out, merged.values())


def load_runs(out_dir: str | os.PathLike) -> pd.DataFrame:
    """``OUT/runs.csv`` as a DataFrame (``steps_to_recover`` is NaN where none recovered).

    Raises ``ValueError`` naming the file when it cannot be parsed or lacks one of the columns
    that identify a run and its accuracy (``run_id``, ``estimator``, ``scenario``, ``seed``,
    ``ate_m``).
    """
    path = Path(out_dir) / "runs.csv"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no runs table (run `ratslam2 compare --out {out_dir}` first)")
    try:
        frame = pd.read_csv(path, dtype=_STRING_COLUMNS, keep_default_na=True)
    except (ValueError, UnicodeDecodeError) as exc:  # pandas' ParserError is a ValueError
        raise ValueError(f"{path}: not a readable runs table ({' '.join(str(exc).split())})") from None
    missing = [c for c in _REQUIRED_COLUMNS if c not in frame.columns]
    if missing and len(frame.columns):
        raise ValueError(f"{path}: missing column {missing[0]!r} (expected {', '.join(runs_columns())})")
    check_table(path, frame, _STRING_COLUMNS)
    for column in ("family", "split", "sensors"):
        if column in frame:
            frame[column] = frame[column].fillna("")
    return frame


_REQUIRED_COLUMNS = ("run_id", "estimator", "scenario", "seed", "ate_m")


def _run_file(out_dir: str | os.PathLike, run_id: str, name: str) -> Path:
    """``OUT/runs/<run_id>/<name>``; a ``run_id`` that is not one plain folder name is refused."""
    runs = Path(out_dir) / "runs"
    run_id = str(run_id)
    if run_id in ("", ".", "..") or Path(run_id).name != run_id:
        raise ValueError(f"run_id {run_id!r} is not a plain folder name: it would lead outside {runs}")
    return inside(runs, Path(run_id) / name, what=f"run_id {run_id!r}")


def _finished(out: Path, run_id: str) -> bool:
    try:
        return _run_file(out, run_id, "run.json").is_file()
    except ValueError:
        return False


def load_run(out_dir: str | os.PathLike, run_id: str) -> dict:
    """The record (``run.json``) of one run; ``run_id`` may not lead outside ``OUT/runs``."""
    path = _run_file(out_dir, run_id, "run.json")
    try:
        record = json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such run") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not a readable run record ({' '.join(str(exc).split())})") from None
    check_record(path, record)
    return record


def load_trajectory(out_dir: str | os.PathLike, run_id: str) -> pd.DataFrame:
    """The per-step table (``trajectory.csv``) of one run; ``run_id`` may not leave ``OUT/runs``."""
    path = _run_file(out_dir, run_id, "trajectory.csv")
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such run")
    try:
        return pd.read_csv(path)
    except (ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not a readable trajectory ({' '.join(str(exc).split())})") from None
