"""``ratslam2 report RESULTS [--out DIR]``: a self-contained HTML page and a Markdown page."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "report", help="write an HTML and a Markdown report (tables, figures, provenance)"
    )
    p.add_argument("results", type=Path, help="results folder (with runs.csv)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default RESULTS/report)")
    p.add_argument("--title", default=None, help="page title")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar (there is none when stderr is not a terminal)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from analysis.report.document import build_report
    from analysis.run.pool import progress_bar

    bars = []  # made at the first part done: bad input fails before any bar is drawn

    def step(what: str) -> None:
        if not bars:
            shown = not args.no_progress and sys.stderr.isatty()  # a bar in a log is noise
            bars.append(progress_bar(None, shown, "report", unit="part"))
        bars[0].set_postfix_str(what[:40], refresh=False)
        bars[0].update(1)

    try:
        paths = build_report(args.results, args.out, title=args.title, progress=step)
    finally:
        for bar in bars:
            bar.close()
    print(paths["html"])
    print(paths["markdown"])
    return 0
