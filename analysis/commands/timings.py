"""``ratslam2 timings RESULTS [--before RESULTS]``: each estimator's time per step over its runs.

Per estimator label: the runs, their steps, the median and 95th percentile over the runs of each
run's mean ``ms_per_step`` (``runs.csv``; the timed ``step`` calls alone, not the runner's
work around them), and the total time of the ``step`` calls (s). With ``--before`` the same
figures of a second folder (before a change) stand beside them, and the ratio of the totals.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.run.results import load_runs

__all__ = ["register", "run", "timings"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "timings",
        help="each estimator's ms per step (median and 95th percentile over runs) and total step "
             "time in a results folder, beside another folder's with --before",
    )
    p.add_argument("results", type=Path, help="results folder (with runs.csv)")
    p.add_argument("--before", type=Path, metavar="RESULTS",
                   help="a results folder of the same estimators before a change, shown beside")
    p.set_defaults(func=run)


def timings(out_dir: Path) -> pd.DataFrame:
    """The per-estimator time table of a results folder (see the module docstring).

    Raises ``ValueError`` naming the folder when it has no runs or ``runs.csv`` lacks
    ``ms_per_step`` or ``n_steps``; ``FileNotFoundError`` when there is no ``runs.csv``.
    """
    table = load_runs(out_dir)
    if not len(table):
        raise ValueError(f"{out_dir}: runs.csv lists no runs")
    for column in ("ms_per_step", "n_steps"):
        if column not in table.columns:
            raise ValueError(f"{out_dir}: runs.csv has no {column!r} column")
    ms = pd.to_numeric(table["ms_per_step"], errors="coerce")
    steps = pd.to_numeric(table["n_steps"], errors="coerce")
    if ms.isna().any() or steps.isna().any():
        bad = table["run_id"][ms.isna() | steps.isna()].iloc[0]
        raise ValueError(f"{out_dir}: run {bad!r} has no ms_per_step or n_steps")
    frame = pd.DataFrame({"estimator": table["estimator"], "ms": ms, "steps": steps,
                          "step_s": ms * steps / 1e3})
    grouped = frame.groupby("estimator", sort=False)
    out = pd.DataFrame({
        "runs": grouped.size(),
        "steps": grouped["steps"].sum().astype(int),
        "median_ms": grouped["ms"].median(),
        "p95_ms": grouped["ms"].quantile(0.95),
        "total_s": grouped["step_s"].sum(),
    })
    return out.sort_values("total_s", ascending=False)


def _number(v: float) -> str:
    """A count as an integer, other figures to 3 significant digits."""
    if not np.isfinite(v):
        return "-"
    return str(int(v)) if float(v).is_integer() and abs(v) >= 100 else f"{v:.3g}"


def run(args: argparse.Namespace) -> int:
    after = timings(args.results)
    if args.before is None:
        table = after
        total = f"{after.total_s.sum():.1f} s of step calls in {int(after.runs.sum())} runs"
    else:
        before = timings(args.before)
        table = before.add_suffix("_before").join(after.add_suffix("_after"), how="outer")
        table["total_ratio"] = table.total_s_after / table.total_s_before
        table = table.sort_values("total_s_before", ascending=False, na_position="last")
        b, a = before.total_s.sum(), after.total_s.sum()
        total = (f"{b:.1f} s of step calls before ({int(before.runs.sum())} runs), {a:.1f} s "
                 f"after ({int(after.runs.sum())} runs): x{a / b:.3g}" if b > 0 else "")
    table = table.rename_axis("estimator").reset_index()
    with pd.option_context("display.width", 200, "display.max_columns", None):
        print(table.to_string(index=False, na_rep="-", float_format=_number))
    print(total)
    return 0
