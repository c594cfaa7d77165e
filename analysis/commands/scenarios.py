"""``ratslam2 scenarios list | record NAME... [--seed N...] [--workers W] |
show NAME [--seed N] [--out PNG] |
draw FAMILY --split S --world N [--appearance A] [--camera C] [--out TOML] |
check [FAMILY...] [--worlds N] [--record K]``.

``check`` draws worlds ``0..N-1`` of both splits of each family (every shipped one by default);
each draw passes the drawing-time drivability check (:mod:`scenarios.drivable`) or is drawn
again, so a world that cannot be drawn fails the command. With ``--record K`` it then records
``K`` worlds per family and split, evenly spaced (worlds ``i * (N // K)`` for ``i < K``), with
run seed 0, into the episode cache.

NAME is a shipped scenario, a spec ``.toml`` or a drawn world ``FAMILY:SPLIT:WORLD``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from analysis.run.io import atomic_write_text, save_figure
from ratslam2.core.paths import safe_name
from ratslam2.core.seeds import split_run_seed


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("scenarios", help="list, record or show scenarios")
    verbs = p.add_subparsers(dest="verb", required=True, metavar="VERB")
    verbs.add_parser("list", help="list the shipped scenarios").set_defaults(func=run_list)
    rec = verbs.add_parser("record", help="record scenarios into the episode cache")
    rec.add_argument("name", nargs="+",
                     help="shipped scenario name, spec .toml or world FAMILY:SPLIT:WORLD")
    rec.add_argument("--seed", type=int, nargs="+", default=[0], help="run seed(s) (default 0)")
    rec.add_argument("--workers", type=int, default=None,
                     help="worker processes when recording several (default: the CPU count)")
    rec.add_argument("--cache", type=Path, default=None,
                     help="cache folder (default $RATSLAM2_CACHE or ~/.cache/ratslam2/episodes)")
    rec.set_defaults(func=run_record)
    show = verbs.add_parser("show", help="draw the arena, landmarks, true path and kidnaps as a PNG")
    show.add_argument("name", help="shipped scenario name, spec .toml, or episode .npz")
    show.add_argument("--seed", type=int, default=0, help="run seed (default 0)")
    show.add_argument("--out", type=Path, default=None,
                      help="PNG path or folder (default results/scenarios/NAME-sSEED.png, "
                           "under the current directory)")
    show.add_argument("--cache", type=Path, default=None, help="cache folder")
    show.set_defaults(func=run_show)
    check = verbs.add_parser("check", help="draw (and record a sample of) the worlds of families")
    check.add_argument("family", nargs="*", help="families (default: every shipped one)")
    check.add_argument("--worlds", type=int, default=2000, help="worlds 0..N-1 of each split (default 2000)")
    check.add_argument("--record", type=int, default=0, metavar="K",
                       help="record K evenly spaced worlds per family and split (default 0)")
    check.add_argument("--workers", type=int, default=None, help="worker processes (default: the CPU count)")
    check.add_argument("--cache", type=Path, default=None, help="cache folder for --record")
    check.set_defaults(func=run_check)
    draw = verbs.add_parser("draw", help="draw one world of a scenario family as a spec file")
    draw.add_argument("family", help="shipped family name or path to a family .toml")
    draw.add_argument("--split", choices=("tune", "test"), required=True,
                      help="tune (for choosing constants) or test (for tables and claims)")
    draw.add_argument("--world", type=int, required=True, help="world index (>= 0)")
    draw.add_argument("--appearance", default="plain",
                      help="plain (default) or textured: the same world, textured")
    draw.add_argument("--camera", default="forward",
                      help="forward (default) or panoramic: the same world, seen all round")
    draw.add_argument("--out", type=Path, default=None,
                      help="spec .toml to write, or a folder (default "
                           "results/scenarios/FAMILY-SPLIT-WORLD.toml, under the current directory)")
    draw.set_defaults(func=run_draw)


def run_list(args: argparse.Namespace) -> int:
    from scenarios.route import route_step_bounds
    from scenarios.spec import DEFAULT_SCENARIOS
    from scenarios.spec_io import load_spec, shipped_scenarios

    print(f"{'scenario':18s} {'mode':10s} {'steps':>6s}  description")
    routed = False
    for name in shipped_scenarios():
        spec = load_spec(name)
        steps = spec.fixed_steps
        if steps is None:  # a waypoint route: the steps follow how the robot drives it
            start = (spec.robot.start.x, spec.robot.start.y)
            steps = f"≥{route_step_bounds(spec.trajectory, start, spec.robot.dt)[0]}"
            routed = True
        mark = "*" if name in DEFAULT_SCENARIOS else " "
        print(f"{name:17s}{mark} {spec.robot.mode:10s} {steps:>6}  {spec.description}")
    print("* run by `ratslam2 compare` by default")
    if routed:
        print("≥N: a waypoint route; the robot steers to each waypoint under closed-loop control, "
              "so its steps depend on the run (N: the least the route can take; "
              "`ratslam2 scenarios record NAME` prints a run's count)")
    from scenarios.family import list_families, load_family

    print(f"\n{'family':18s} {'modes':10s} {'steps':>10s}  description")
    for name in list_families():
        fam = load_family(name)
        lo, hi = fam.route.steps
        print(f"{name:18s} {','.join(fam.robot.modes):10s} {f'~{lo}-{hi}':>10s}  {fam.description}")
    print("~A-B: the steps of a world's route lie between A and B, drawn with the world")
    print("worlds: FAMILY:tune:N (choose constants) or FAMILY:test:N (score), e.g. rooms:test:7;")
    print("  the same world textured and/or seen all round: rooms+textured:test:7, "
          "rooms+textured+panoramic:test:7")
    from scenarios.plaza import LOGS, load_log

    print(f"\n{'log':18s} {'mode':10s} {'steps':>6s}  description")
    for name, log in LOGS.items():
        print(f"{name:18s} {'robot log':10s} {len(load_log(name)):>6}  {log.description}")
    return 0


def run_record(args: argparse.Namespace) -> int:
    from scenarios.plaza import is_log
    from scenarios.record import cache_path, episode_for, record_many
    from scenarios.spec_io import load_spec

    bad = [seed for seed in args.seed if seed < 0]
    if bad:
        raise ValueError(f"--seed must be >= 0, got {bad[0]}")
    jobs = [(name, seed) for name in args.name for seed in args.seed]
    if len(jobs) > 1:
        t0 = time.perf_counter()
        paths = record_many(jobs, cache_dir=args.cache, workers=args.workers)
        print(f"{len(set(paths))} episode(s) cached in {time.perf_counter() - t0:.1f} s "
              f"-> {paths[0].parent}")
        return 0
    name, seed = jobs[0]
    if is_log(name):
        ep = episode_for(name, seed, args.cache)
        print(f"{name}: {len(ep)} steps, {len(ep.ranges)} range readings; a real log, read "
              "from GTSAM's data (not cached)")
        return 0
    spec = load_spec(name)
    path = cache_path(spec, seed, args.cache)
    cached = path.is_file()
    t0 = time.perf_counter()
    ep = episode_for(name, seed, args.cache)
    took = time.perf_counter() - t0
    what = "loaded from cache" if cached else "recorded"
    print(f"{spec.name} seed {seed}: {len(ep)} steps, {len(ep.kidnaps)} kidnap(s), "
          f"{len(ep.landmarks)} landmark readings; {what} in {took:.2f} s -> {path}")
    return 0


def run_show(args: argparse.Namespace) -> int:
    from matplotlib.figure import Figure

    from analysis.report.plots.arena import plot_episode
    from scenarios.record import episode_for
    from scenarios.spec_io import parse_spec
    from scenarios.world import place_clutter

    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    ep = episode_for(args.name, args.seed, args.cache)
    if ep.from_log:  # a robot's log: no world to draw
        x0, y0, x1, y1 = ep.setup.bounds
        clutter, aspect = None, (y1 - y0) / (x1 - x0)
    else:
        spec = parse_spec(ep.spec)
        world_ss = split_run_seed(int(ep.seed)).world
        clutter = place_clutter(spec.world, spec.robot.start, np.random.default_rng(world_ss))
        aspect = spec.world.height / spec.world.width
    fig = Figure(figsize=(6.5, 6.5 * aspect + 0.5))
    ax = fig.subplots()
    plot_episode(ax, ep, clutter=clutter)
    name = f"{safe_name(ep.scenario)}-s{ep.seed}.png"
    out = Path("results") / "scenarios" / name if args.out is None else args.out
    if out.is_dir():
        out = out / name
    save_figure(fig, out)
    print(f"wrote {out}")
    return 0


def run_draw(args: argparse.Namespace) -> int:
    from scenarios.family import load_family, world_ref
    from scenarios.spec_io import spec_to_toml

    fam = load_family(args.family)
    spec = fam.draw(args.split, args.world, args.appearance, args.camera)
    out = args.out or Path("results") / "scenarios" / f"{spec.name}.toml"
    if out.is_dir():
        out = out / f"{spec.name}.toml"
    ref = world_ref(fam.name, args.split, args.world, args.appearance, args.camera)
    atomic_write_text(out, spec_to_toml(spec, header=f"World {ref}, drawn by `ratslam2 scenarios draw`."))
    print(f"wrote {out} ({ref}, spec hash {spec.hash})")
    return 0


def _draw_range(job: tuple[str, str, int, int]) -> int:
    """Draw worlds ``lo..hi-1`` of one family and split (each passes the drivability check, or
    ``Family.draw`` raises); the number drawn."""
    from scenarios.family import load_family

    name, split, lo, hi = job
    fam = load_family(name)
    for world in range(lo, hi):
        fam.draw(split, world)
    return hi - lo


def run_check(args: argparse.Namespace) -> int:
    from analysis.run.pool import map_calls
    from scenarios.family import list_families, load_family, world_ref
    from scenarios.record import record_many

    families = list(dict.fromkeys(args.family or list_families()))
    if not 1 <= args.worlds <= 100_000:
        raise ValueError(f"--worlds must be in 1..100000, got {args.worlds}")
    if not 0 <= args.record <= args.worlds:
        raise ValueError(f"--record must be in 0..--worlds ({args.worlds}), got {args.record}")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    names = [load_family(f).name for f in families]  # an unknown family fails before any draw
    chunk = 100
    jobs = [(f, split, lo, min(lo + chunk, args.worlds)) for f in families for split in ("tune", "test")
            for lo in range(0, args.worlds, chunk)]
    t0 = time.perf_counter()
    map_calls(_draw_range, [(j,) for j in jobs], None, args.workers,
              failure=lambda fn, a, exc: ValueError(" ".join(str(exc).split())))
    print(f"drew {len(families) * 2 * args.worlds} worlds ({', '.join(names)}; tune and test; "
          f"0..{args.worlds - 1}) in {time.perf_counter() - t0:.0f} s: every one passes the "
          "drivability check")
    if args.record:
        step = args.worlds // args.record
        refs = [world_ref(n, split, i * step) for n in names for split in ("tune", "test")
                for i in range(args.record)]
        t0 = time.perf_counter()
        record_many([(ref, 0) for ref in refs], cache_dir=args.cache, workers=args.workers)
        print(f"recorded {len(refs)} worlds (worlds i * {step} for i < {args.record}, seed 0) in "
              f"{time.perf_counter() - t0:.0f} s")
    return 0
