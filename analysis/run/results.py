"""The results folder: reading and writing runs, their trajectories, and their provenance.

Layout (scripts, reports and the CI gate read it; keep it stable)::

    OUT/runs.csv                      one row per run (RUNS_COLUMNS first, in that order)
    OUT/runs/<run_id>/run.json        full configuration, metrics, kidnap events, provenance
    OUT/runs/<run_id>/trajectory.csv  per step: estimate, truth, errors, info_<key> columns
    OUT/runs/<run_id>/estimate.tum    the estimate in TUM format (evo_ape tum reads it)
    OUT/runs/<run_id>/truth.tum       the truth in TUM format
    OUT/runs/<run_id>/belief.npz      only with ``compare --record-belief``: the belief per step
                                      (:mod:`analysis.run.beliefs`)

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
import functools
import json
import math
import os
import platform
import shutil
import socket
import subprocess
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.run.checks import check_record, check_table
from analysis.run.io import atomic_write_text
from ratslam2.core.angles import wrap_angle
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

#: The columns of ``runs.csv``, in order. Scripts and the regression gate read these names.
RUNS_COLUMNS = (
    "run_id",
    "estimator",
    "scenario",
    "seed",
    "ate_m",
    "heading_rmse_deg",
    "final_error_m",
    "rpe_m",
    "kidnaps",
    "kidnaps_recovered",
    "steps_to_recover",
    "kidnaps_map_form",
    "kidnaps_visited",
    "kidnaps_visited_recovered",
    "kidnaps_unvisited",
    "kidnaps_unvisited_recovered",
    "steps_after_familiar",
    "steps_after_familiar_visited",
    "unvisited_relocalisations",
    "unvisited_false_jumps",
    "ms_per_step",
    "n_steps",
    "spec_hash",
    "git_commit",
    "false_jumps",
    "false_relocalisations",
    "relocalisations",
    "divergences",
    "family",
    "split",
    "world",
    "sensors",
)

#: The ``runs.csv`` columns naming a drawn world of a scenario family (empty for other scenarios).
WORLD_COLUMNS = ("family", "split", "world")

#: The leading columns of ``trajectory.csv`` (``info_<key>`` columns follow).
TRAJECTORY_COLUMNS = (
    "step", "t", "x", "y", "theta", "true_x", "true_y", "true_theta", "err_x", "err_y", "err_theta",
)

_STRING_COLUMNS = {
    "run_id": str, "estimator": str, "scenario": str, "spec_hash": str, "git_commit": str,
    "family": str, "split": str, "sensors": str,
}
_VERSIONED = ("numpy", "scipy", "pandas", "pybullet", "filterpy", "gtsam", "tqdm", "ratslam2")


@functools.lru_cache(maxsize=1)
def _git_state() -> tuple[str, bool | None]:
    """``(commit, dirty)`` of the checkout holding this package; ``("unknown", None)`` outside git."""
    root = Path(__file__).resolve().parent.parent
    try:
        commit = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True, text=True, check=True, timeout=10,
        ).stdout.strip()
        status = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, check=True, timeout=10,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return "unknown", None
    return commit or "unknown", bool(status.strip())


@functools.lru_cache(maxsize=1)
def _versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for name in _VERSIONED:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def provenance() -> dict[str, Any]:
    """Where a result came from: git commit and dirtiness, package versions, platform, time (UTC)."""
    commit, dirty = _git_state()
    return {
        "git_commit": commit,
        "git_dirty": dirty,
        "versions": dict(_versions()),
        "platform": platform.platform(),
        "created_utc": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }


# ------------------------------------------------------------------------------------------ TUM


def tum_text(times, poses) -> str:
    """Planar poses in TUM format: ``t x y z qx qy qz qw`` with z = 0 and a yaw quaternion.

    Parameters
    ----------
    times : array_like, shape (n,)
        Time stamps (s).
    poses : array_like, shape (n, 3)
        ``x, y, theta`` (m, m, rad).
    """
    t = np.asarray(times, dtype=float).reshape(-1)
    p = np.asarray(poses, dtype=float)
    if p.shape != (len(t), 3):
        raise ValueError(f"poses must have shape ({len(t)}, 3), got {p.shape}")
    half = 0.5 * p[:, 2]
    qz, qw = np.sin(half), np.cos(half)
    lines = ["# timestamp tx ty tz qx qy qz qw"]
    for ti, (x, y), z, w in zip(t.tolist(), p[:, :2].tolist(), qz.tolist(), qw.tolist()):
        lines.append(f"{ti!r} {x!r} {y!r} 0.0 0.0 0.0 {z!r} {w!r}")  # repr: exact round trip
    return "\n".join(lines) + "\n"


def read_tum(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read a planar TUM file written by :func:`tum_text`: ``(times (n,), poses (n, 3))``."""
    data = np.loadtxt(path, comments="#", ndmin=2)
    if data.shape[1] != 8:
        raise ValueError(f"{path}: a TUM file has 8 columns, got {data.shape[1]}")
    theta = 2.0 * np.arctan2(data[:, 6], data[:, 7])
    return data[:, 0], np.column_stack([data[:, 1], data[:, 2], wrap_angle(theta)])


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


def world_fields(scenario: str) -> dict[str, Any]:
    """``family``, ``split`` and ``world`` of a world ref such as ``"rooms:test:7"``; the family
    carries the world's non-default axes (``"rooms+textured+panoramic"``), so tables keep each
    appearance and camera apart.

    Parsed by ``scenarios.family.parse_world_ref`` (imported here, so this module works where the
    families are not installed); for any other scenario, or without that module, the family and
    split are empty strings and the world NaN.
    """
    try:
        from scenarios.family import parse_world_ref
    except ImportError:
        ref = None
    else:
        ref = parse_world_ref(str(scenario))
    if ref is None:
        return {"family": "", "split": "", "world": float("nan")}
    return {"family": str(getattr(ref, "label", ref.family)), "split": str(ref.split),
            "world": int(ref.world)}


def row_from_record(record: Mapping[str, Any]) -> dict[str, Any]:
    """The ``runs.csv`` row of a run record (the content of ``run.json``)."""
    m = record["metrics"]
    events = record.get("kidnap_events", [])
    recovered = [e["steps_to_recover"] for e in events if e["recovered"]]
    nan = float("nan")

    def num(v):
        return nan if v is None else float(v)  # "inf" / "-inf" as written by _plain

    return {
        "run_id": record["run_id"],
        "estimator": record["estimator"]["label"],
        "scenario": record["scenario"],
        "seed": int(record["seed"]),
        "ate_m": num(m["ate_m"]),
        "heading_rmse_deg": num(m["heading_rmse_deg"]),
        "final_error_m": num(m["final_error_m"]),
        "rpe_m": num(m["rpe_m"]),
        "kidnaps": len(events),
        "kidnaps_recovered": len(recovered),
        "steps_to_recover": float(np.mean(recovered)) if recovered else nan,
        "kidnaps_map_form": sum(bool(e.get("map_form", False)) for e in events if e["recovered"]),
        **_landing_columns(events),
        "ms_per_step": num(m["ms_per_step"]),
        "n_steps": int(m["n_steps"]),
        "spec_hash": record["spec_hash"],
        "git_commit": record["provenance"]["git_commit"],
        "false_jumps": num(m.get("false_jumps")),
        "false_relocalisations": num(m.get("false_relocalisations")),
        "relocalisations": num(m.get("relocalisations")),
        "divergences": num(m.get("divergences")),
        "association_correct": num(m.get("association_correct")),
        **world_fields(record["scenario"]),
        # the estimator's uses joined by "+" (analysis.evaluate.groups); "" for runs recorded without them
        "sensors": "+".join(sorted(map(str, record["estimator"].get("uses") or []))),
    }


def _landing_columns(events: list) -> dict[str, float]:
    """The kidnap columns by landing kind (:mod:`analysis.evaluate.kidnaps`) of a run's events: counts,
    recoveries from the first familiar step, the mean of ``steps_after_familiar`` over the
    kidnaps recovered so (of both kinds, and of the visited landings alone), and the
    relocalisation flags and false jumps in unvisited ground (NaN where an event was scored
    without them, as in a record made before they were)."""
    nan = float("nan")
    kinds = [e.get("landing") for e in events]
    if any(kind is None for kind in kinds):
        return {"kidnaps_visited": nan, "kidnaps_visited_recovered": nan, "kidnaps_unvisited": nan,
                "kidnaps_unvisited_recovered": nan, "steps_after_familiar": nan,
                "steps_after_familiar_visited": nan,
                "unvisited_relocalisations": nan, "unvisited_false_jumps": nan}
    after = [e.get("steps_after_familiar") for e in events]
    out: dict[str, float] = {}
    for kind in ("visited", "unvisited"):
        out[f"kidnaps_{kind}"] = sum(k == kind for k in kinds)
        out[f"kidnaps_{kind}_recovered"] = sum(k == kind and a is not None for k, a in zip(kinds, after))
    done = [a for a in after if a is not None]
    out["steps_after_familiar"] = float(np.mean(done)) if done else nan
    visited = [a for k, a in zip(kinds, after) if a is not None and k == "visited"]
    out["steps_after_familiar_visited"] = float(np.mean(visited)) if visited else nan
    for key in ("unvisited_relocalisations", "unvisited_false_jumps"):
        values = [e.get(key) for e in events]
        out[key] = nan if any(v is None for v in values) else float(sum(values))
    return out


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
) -> Path:
    """Write ``OUT/runs/<run_id>/`` atomically: fill a temporary folder, then rename it into place.

    ``extra_files`` maps plain file names to their content, written beside the others (the
    recorded belief).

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
        for name, content in (extra_files or {}).items():
            if Path(name).name != name or name in ("", ".", "..", "run.json"):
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
    """Rewrite ``OUT/runs.csv`` atomically with ``rows`` (RUNS_COLUMNS first, extras after)."""
    df = pd.DataFrame(list(rows))
    if df.empty:
        df = pd.DataFrame(columns=list(RUNS_COLUMNS))
    extra = [c for c in df.columns if c not in RUNS_COLUMNS]
    df = df.reindex(columns=list(RUNS_COLUMNS) + extra)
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
        raise ValueError(f"{path}: missing column {missing[0]!r} (expected {', '.join(RUNS_COLUMNS)})")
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
