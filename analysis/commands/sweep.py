"""``ratslam2 sweep GRID.toml``: expand a parameter grid into runs and run what is not finished."""

from __future__ import annotations

import argparse
from pathlib import Path

from analysis.run.sweep import EXECUTORS, load_grid, run_sweep
from ratslam2.core.paths import safe_name


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a grid of estimator parameters x scenarios x seeds (local pool or Dask)",
    )
    p.add_argument("grid", type=Path, help="grid TOML file (see analysis/sweeps/report-grid.toml)")
    p.add_argument(
        "--executor", choices=EXECUTORS, default="local", help="where runs execute (default local)"
    )
    p.add_argument(
        "--address",
        default=None,
        help="Dask scheduler address, e.g. tcp://host:8786 (with --executor dask)",
    )
    p.add_argument(
        "--dashboard",
        default="127.0.0.1:0",
        metavar="HOST:PORT",
        help="where a local Dask cluster's dashboard listens (default 127.0.0.1, a free port)",
    )
    p.add_argument(
        "--workers", type=int, default=None, help="processes (local pool, or a Dask LocalCluster)"
    )
    p.add_argument(
        "--out", type=Path, default=None, help="results folder (default results/sweeps/GRID-NAME)"
    )
    p.add_argument(
        "--cache", type=Path, default=None, help="episode cache folder (default: the runner's)"
    )
    p.add_argument(
        "--dry-run", action="store_true", help="list the configurations and the number of runs only"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def check_dashboard(address: str) -> None:
    """Refuse (``ValueError``) a ``--dashboard`` that is not ``HOST:PORT`` with a port in 0..65535."""
    host, sep, port = str(address).rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"--dashboard must be HOST:PORT with a port in 0..65535 (0: a free one), "
                         f"got {address!r}")


def run(args: argparse.Namespace) -> int:
    from analysis.commands.compare import check_scenario

    check_dashboard(args.dashboard)
    grid = load_grid(args.grid)
    for scenario in grid.scenarios:  # a dry run too: an unknown scenario is refused at once
        check_scenario(scenario)
    out = args.out or Path("results") / "sweeps" / safe_name(grid.name)
    print(
        f"sweep {grid.name}: {len(grid.estimators)} configurations "
        f"x {len(grid.scenarios)} scenarios "
        f"x {len(grid.seeds)} seeds = {len(grid)} runs -> {out}"
    )
    if args.dry_run:
        for spec in grid.estimators:
            print(f"  {spec.label}: {spec.estimator} preset={spec.preset} params={spec.params}")
        return 0
    runs = run_sweep(
        grid,
        out,
        executor=args.executor,
        address=args.address,
        workers=args.workers,
        progress=not args.no_progress,
        cache_dir=args.cache,
        dashboard_address=args.dashboard,
    )
    print(f"{len(runs)} runs in {out / 'runs.csv'}")
    return 0
