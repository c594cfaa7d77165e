"""``ratslam2 experiment NAME``: run one of the experiments that reproduce the report's figures."""

from __future__ import annotations

import argparse
from pathlib import Path

from analysis.experiments import ExperimentArgs, all_experiments


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("experiment", help="run an experiment that reproduces the report's figures")
    p.add_argument("name", help="experiment name, or 'list'")
    p.add_argument("--out", type=Path, default=None, help="output folder (default results/experiments/NAME)")
    p.add_argument("--runs", type=int, default=None, help="repetitions (default: the experiment's own)")
    p.add_argument("--seed", type=int, default=0, help="base seed")
    p.add_argument("--quick", action="store_true", help="small sizes, for a smoke test")
    p.add_argument("--mnist", type=Path, default=None, help="folder with MNIST IDX files (memory experiments)")
    p.add_argument("--set", dest="options", action="append", default=[], metavar="KEY=VALUE",
                   help="an experiment's own option (repeatable), e.g. --set source=camera:tiny")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    experiments = all_experiments()
    if args.name == "list":
        for name, exp in experiments.items():
            print(f"{name:24s} {exp.summary}")
        return 0
    if args.name not in experiments:
        raise ValueError(f"unknown experiment {args.name!r}; known: {', '.join(experiments)}")
    if args.runs is not None and args.runs < 1:
        raise ValueError(f"--runs must be >= 1, got {args.runs}")
    out = args.out or Path("results") / "experiments" / args.name
    options = {}
    for item in getattr(args, "options", None) or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
        options[key.strip()] = value.strip()
    unknown = sorted(set(options) - experiments[args.name].options)
    if unknown:
        allowed = ", ".join(sorted(experiments[args.name].options)) or "none"
        raise ValueError(f"experiment {args.name!r} has no option {unknown[0]!r} (--set); its options: {allowed}")
    paths = experiments[args.name].run(
        ExperimentArgs(out=out, runs=args.runs, seed=args.seed, quick=args.quick, mnist=args.mnist,
                       options=options)
    )
    for path in paths:
        print(path)
    return 0
