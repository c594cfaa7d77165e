"""Same poses before and after: the per-step estimates of two results folders, run by run.

A refactor or a speed-up that must not change any estimator's output is checked by running the
same comparison before and after it and comparing every run's ``trajectory.csv``: runs are
matched by their run id (estimator, scenario and seed), and each matched pair by its estimated
``x``, ``y`` (m) and ``theta`` (rad) at every step. :func:`pose_differences` gives one row per
run; :func:`by_estimator` the largest differences per estimator.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ratslam2.core.angles import angle_diff

__all__ = ["PoseDifference", "by_estimator", "pose_differences"]


@dataclass(frozen=True)
class PoseDifference:
    """How one run's estimated poses differ between two folders.

    Attributes
    ----------
    run_id, estimator : str
        The run and the estimator that made it.
    steps : int
        Steps compared (both runs' lengths; -1 when they differ, which counts as a difference).
    position_m : float
        Largest distance between the two estimates of one step (m).
    heading_rad : float
        Largest wrapped difference between the two headings of one step (rad).
    identical : bool
        Every pose equal bit for bit.
    """

    run_id: str
    estimator: str
    steps: int
    position_m: float
    heading_rad: float
    identical: bool


def _runs(folder: Path) -> dict[str, tuple[str, Path]]:
    table = folder / "runs.csv"
    if not table.is_file():
        raise ValueError(f"{folder}: no runs.csv (not a results folder)")
    runs = pd.read_csv(table, usecols=["run_id", "estimator"], dtype=str)
    return {r.run_id: (r.estimator, folder / "runs" / r.run_id / "trajectory.csv")
            for r in runs.itertuples()}


def _poses(path: Path) -> np.ndarray:
    if not path.is_file():
        raise ValueError(f"{path}: missing (a run listed in runs.csv without its trajectory)")
    return pd.read_csv(path, usecols=["x", "y", "theta"])[["x", "y", "theta"]].to_numpy(float)


def pose_differences(before: Path, after: Path) -> tuple[list[PoseDifference], list[str], list[str]]:
    """Compare every run both folders hold.

    Returns
    -------
    differences : list of PoseDifference
        One per run in both folders, in ``before``'s order.
    only_before, only_after : list of str
        Run ids one folder holds and the other does not.
    """
    a, b = _runs(Path(before)), _runs(Path(after))
    out = []
    for run_id, (estimator, path) in a.items():
        if run_id not in b:
            continue
        p, q = _poses(path), _poses(b[run_id][1])
        if p.shape != q.shape:
            out.append(PoseDifference(run_id, estimator, -1, np.inf, np.inf, False))
            continue
        position = float(np.max(np.hypot(*(p[:, :2] - q[:, :2]).T), initial=0.0))
        heading = float(np.max(np.abs(angle_diff(p[:, 2], q[:, 2])), initial=0.0))
        same = bool(np.array_equal(p, q, equal_nan=True))
        out.append(PoseDifference(run_id, estimator, len(p), position, heading, same))
    return out, sorted(set(a) - set(b)), sorted(set(b) - set(a))


def by_estimator(differences: list[PoseDifference]) -> pd.DataFrame:
    """Per estimator: runs compared, runs identical bit for bit, the largest differences."""
    frame = pd.DataFrame([d.__dict__ for d in differences],
                         columns=list(PoseDifference.__dataclass_fields__))
    return (frame.groupby("estimator", sort=True)
            .agg(runs=("run_id", "size"), identical=("identical", "sum"),
                 position_m=("position_m", "max"), heading_rad=("heading_rad", "max"))
            .reset_index())
