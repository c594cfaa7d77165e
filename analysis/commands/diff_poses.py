"""``ratslam2 diff-poses BEFORE AFTER``: are two results folders' per-step poses the same?"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from analysis.gate.poses import by_estimator, pose_differences


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "diff-poses",
        help="compare every run's per-step poses in two results folders; exit 1 if any differ",
    )
    p.add_argument("before", type=Path, help="results folder (with runs.csv)")
    p.add_argument("after", type=Path, help="results folder of the same runs, after a change")
    p.add_argument("--tolerance", type=float, default=0.0, metavar="METRES",
                   help="largest position difference (m) and heading difference (rad) allowed "
                        "(default 0: bit for bit up to the CSV's 17 digits)")
    p.add_argument("--allow-missing", action="store_true",
                   help="let runs that only one folder holds pass (they fail by default)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.tolerance) and args.tolerance >= 0):
        raise ValueError(f"--tolerance must be a finite number >= 0, got {args.tolerance}")
    differences, only_before, only_after = pose_differences(args.before, args.after)
    if not differences:
        raise ValueError(f"{args.before} and {args.after} share no run")
    table = by_estimator(differences)
    print(table.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    worse = [d.run_id for d in differences
             if d.position_m > args.tolerance or d.heading_rad > args.tolerance]
    missing = [] if args.allow_missing else only_before + only_after
    print(f"{len(differences)} runs compared, {int(table.identical.sum())} identical bit for bit; "
          f"largest difference {table.position_m.max():.3g} m, {table.heading_rad.max():.3g} rad")
    if only_before or only_after:
        print(f"only in {args.before}: {len(only_before)} runs; only in {args.after}: "
              f"{len(only_after)} runs" + ("" if args.allow_missing else " (fails; --allow-missing)"))
    for run_id in worse[:20]:
        print(f"differs: {run_id}")
    return 1 if worse or missing else 0
