"""``ratslam2 regress RESULTS --baseline FILE``: the regression gate on localisation accuracy."""

from __future__ import annotations

import argparse
from pathlib import Path

from analysis.gate.regress import (
    FAILING,
    GATED_METRICS,
    Tolerance,
    compare,
    format_comparison,
    read_baseline,
    write_baseline,
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "regress",
        help="compare a results folder with a stored baseline; exit 1 if a metric got worse",
    )
    p.add_argument("results", type=Path, help="results folder (with runs.csv)")
    p.add_argument("--baseline", type=Path, required=True, help="baseline CSV file")
    p.add_argument(
        "--tolerance",
        action="append",
        default=[],
        metavar="[METRIC=]FRACTION",
        help="relative tolerance for all metrics (FRACTION, default 0.05) "
        "or one (METRIC=FRACTION); "
        f"repeatable. Metrics: {', '.join(GATED_METRICS)}",
    )
    p.add_argument(
        "--abs-tolerance",
        action="append",
        default=[],
        metavar="METRIC=VALUE",
        help="absolute tolerance of one metric in its unit (m, deg, fraction, steps); repeatable",
    )
    p.add_argument("--update", action="store_true", help="write the results as the new baseline")
    p.add_argument(
        "--allow-new",
        action="store_true",
        help="let (estimator, scenario) pairs that the baseline lacks pass (they fail by default)",
    )
    p.add_argument("--all", action="store_true", help="list every check, not only the failing ones")
    p.set_defaults(func=run)


def _float(text: str, what: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{what} must be a number, got {text!r}") from None


def parse_tolerance(relative: list[str], absolute: list[str]) -> Tolerance:
    """Build a :class:`Tolerance` from the command-line spellings."""
    rel_all = 0.05
    rel: dict[str, float] = {}
    abs_: dict[str, float] = {}
    for item in relative:
        name, sep, value = item.partition("=")
        if sep:
            rel[name.strip()] = _float(value, f"--tolerance {name}")
        else:
            rel_all = _float(item, "--tolerance")
    for item in absolute:
        name, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--abs-tolerance must look like METRIC=VALUE, got {item!r}")
        abs_[name.strip()] = _float(value, f"--abs-tolerance {name}")
    return Tolerance(relative=rel_all, relative_by_metric=rel, absolute_by_metric=abs_)


def run(args: argparse.Namespace) -> int:
    from analysis.run.results import load_runs

    tolerance = parse_tolerance(args.tolerance, args.abs_tolerance)
    runs = load_runs(args.results)
    if len(runs) == 0:
        raise ValueError(f"{args.results} holds no finished runs")
    if args.update:
        if args.baseline.is_file():
            print(
                format_comparison(
                    compare(runs, read_baseline(args.baseline), tolerance, allow_new=True,
                            require_overlap=False),
                    only_failures=not args.all,
                ),
                end="",
            )
        path = write_baseline(runs, args.baseline)
        print(
            f"baseline written: {path} ({runs['estimator'].nunique()} estimators, "
            f"{runs['scenario'].nunique()} scenarios)"
        )
        return 0
    comparison = compare(runs, read_baseline(args.baseline), tolerance, allow_new=args.allow_new)
    print(format_comparison(comparison, only_failures=not args.all), end="")
    return 1 if comparison.status.isin(FAILING).any() else 0
