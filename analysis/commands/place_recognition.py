"""``ratslam2 place-recognition``: score every camera front end on recorded worlds (:mod:`analysis.placerec`).

``--family rooms aliased --split test --worlds 20 --appearance plain textured --camera forward
panoramic --descriptors ratslam visual-graph ratslam2 hog mypkg.mymodule:MyDescriptor`` scores
each descriptor on every world; the episodes come from the episode cache (recorded when missing).
Everything named is checked before anything is recorded or written: an unknown family,
appearance, camera or descriptor, or a class that is not a descriptor, is one line and exit 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    from analysis.placerec.benchmark import APPEARANCES, CAMERAS, STITCHED, BenchmarkPlan

    d = BenchmarkPlan(families=("rooms",))
    p = sub.add_parser("place-recognition",
                       help="precision-recall of every camera front end on drawn worlds (pairs with known answers)")
    p.add_argument("--family", nargs="+", default=["rooms", "aliased", "kidnap", "long"], metavar="FAMILY",
                   help="scenario families (default rooms aliased kidnap long)")
    p.add_argument("--split", default=d.split, help="tune or test (default test)")
    p.add_argument("--worlds", type=int, default=d.worlds, help="worlds 0..N-1 of each family (default 20)")
    p.add_argument("--appearance", nargs="+", default=list(d.appearances), metavar="APPEARANCE",
                   help=f"of {', '.join(APPEARANCES)} (default plain)")
    p.add_argument("--camera", nargs="+", default=list(d.cameras), metavar="CAMERA",
                   help=f"of {', '.join(CAMERAS)}, or {STITCHED} (panoramas stitched from four forward "
                        "views at each view's true pose; default forward)")
    p.add_argument("--descriptors", nargs="+", default=list(d.descriptors), metavar="DESCRIPTOR",
                   help="built-in names or package.module:Class (default: every built-in)")
    p.add_argument("--stride", type=int, default=d.stride, help="score every N-th view (default 2)")
    p.add_argument("--seed", type=int, default=d.seed, help="the episodes' seed (default 0)")
    p.add_argument("--out", type=Path, default=Path("results") / "place-recognition",
                   help="output folder (default results/place-recognition)")
    p.add_argument("--cache", type=Path, default=None, help="episode cache (default $RATSLAM2_CACHE or ~/.cache)")
    p.add_argument("--no-progress", action="store_true", help="print no line per world")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from analysis.placerec.benchmark import BenchmarkPlan, plan_refs, run_benchmark, summarise
    from analysis.placerec.descriptors import load_descriptor
    from analysis.placerec.report import markdown_table, write_outputs

    plan = BenchmarkPlan(families=tuple(args.family), split=args.split, worlds=args.worlds,
                         appearances=tuple(args.appearance), cameras=tuple(args.camera),
                         descriptors=tuple(args.descriptors), stride=args.stride, seed=args.seed)
    for name in plan.descriptors:  # at load time, before any episode is recorded
        load_descriptor(name)
    plan_refs(plan)

    def progress(ref, name, result):
        if not args.no_progress:
            print(f"{ref:32s} {name:14s} views {result['n_views']:5d}  same {result['n_same']:6d}  "
                  f"recall@0.1%FM {100 * result['recall_fm']:5.1f} %", file=sys.stderr, flush=True)

    worlds = run_benchmark(plan, args.out, args.cache, progress)
    summary, curves = summarise(worlds, seed=args.seed)
    for path in write_outputs(args.out, worlds, summary, curves):
        print(path)
    print(markdown_table(summary), end="")
    return 0
