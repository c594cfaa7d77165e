"""``ratslam2 animate RUN_DIR``: an animation of one run (:mod:`analysis.report.plots.animation`).

``RUN_DIR`` is a run folder ``OUT/runs/<run_id>/`` recorded with ``compare --record-belief``.
The run's episode (the camera images, the kidnaps) is loaded from the episode cache the run
used (noted in its ``belief.npz``; only read, never recorded into), or ``--cache``; it must be the episode the run replayed (same
spec hash).
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "animate",
        help="animate one run: arena, camera, belief and error over time (GIF or MP4)",
        description="Writes an animation of one run recorded with `ratslam2 compare --record-belief`: "
        "the arena with truth, estimate and kidnaps; the camera's view; the estimator's belief "
        "(grid, particles or covariance ellipse); the position error with a moving cursor.",
    )
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a run folder, OUT/runs/<run_id>/")
    p.add_argument("--out", type=Path, default=None,
                   help="output file, .gif (Pillow) or .mp4 (needs the animate extra); "
                   "default RUN_DIR/animation.gif")
    p.add_argument("--fps", type=int, default=10, help="frames per second (default 10)")
    p.add_argument("--every", type=int, default=None,
                   help="draw every K-th step (default: at most 200 frames); kidnaps are always drawn")
    p.add_argument("--cache", type=Path, default=None,
                   help="episode cache folder (default: the one the run used)")
    p.set_defaults(func=run)


def _load(run_dir: Path, cache: Path | None):
    """The run's record, trajectory, recorded belief and episode; ``ValueError`` on bad input."""
    from analysis.run.belief_recording import BELIEF_FILE, load_belief
    from analysis.run.results import load_run, load_trajectory
    from analysis.run.runner import load_episode

    run_dir = Path(run_dir)
    if not (run_dir / "run.json").is_file():
        raise ValueError(f"{run_dir}: not a run folder (no run.json; expected OUT/runs/<run_id>/)")
    out, run_id = run_dir.parent.parent, run_dir.name
    record = load_run(out, run_id)
    trajectory = load_trajectory(out, run_id)
    belief_path = run_dir / BELIEF_FILE
    if not belief_path.is_file():
        raise ValueError(f"{run_dir}: no recorded belief ({BELIEF_FILE}); run it with "
                         "`ratslam2 compare ... --record-belief` first")
    belief = load_belief(belief_path)
    if cache is None and belief.meta.get("episode_cache"):
        named = Path(str(belief.meta["episode_cache"]))
        if not _holds_episode(named, str(record["scenario"]), int(record["seed"])):
            raise ValueError(f"{run_dir}: the episode cache its {BELIEF_FILE} names ({named}) does not "
                             "hold the run's episode; give --cache (animate records into no folder a "
                             "results file names)")
        cache = named
    episode = load_episode(str(record["scenario"]), int(record["seed"]), cache)
    if str(episode.spec_hash) != str(record["spec_hash"]):
        raise ValueError(f"{run_dir}: the episode of {record['scenario']!r} seed {record['seed']} has "
                         f"spec hash {episode.spec_hash}, the run {record['spec_hash']}: the scenario "
                         "changed since the run")
    return record, trajectory, belief, episode


def _holds_episode(cache: Path, scenario: str, seed: int) -> bool:
    """Whether ``cache`` already holds the episode of ``scenario`` and ``seed`` (an episode file
    or a robot log needs no cache)."""
    from scenarios.plaza import is_log
    from scenarios.record import cache_path
    from scenarios.spec_io import load_spec

    if scenario.endswith(".npz") or is_log(scenario):
        return True
    return cache_path(load_spec(scenario), seed, cache).is_file()


def run(args: argparse.Namespace) -> int:
    from analysis.report.plots.animation import FORMATS, animate_run, frame_steps, save_animation

    out = args.out if args.out is not None else Path(args.run_dir) / "animation.gif"
    if out.suffix.lower() not in FORMATS:
        raise ValueError(f"--out {out}: unknown format {out.suffix or '(none)'!r}; use .gif or .mp4")
    if not 1 <= args.fps <= 60:
        raise ValueError(f"--fps must be in 1..60, got {args.fps}")
    if args.every is not None and args.every < 1:
        raise ValueError(f"--every must be >= 1, got {args.every}")
    if out.suffix.lower() == ".mp4":
        try:
            import imageio  # noqa: F401
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise ValueError("MP4 needs imageio and imageio-ffmpeg: pip install 'ratslam2[animate]' "
                             "(or write a .gif)") from None
    record, trajectory, belief, episode = _load(args.run_dir, args.cache)
    steps = frame_steps(len(trajectory), args.every, [k.step for k in episode.kidnaps])
    animation = animate_run(episode, trajectory, belief, steps, title=str(record["run_id"]), fps=args.fps,
                             label=str(record.get("estimator", {}).get("label", "")) or None)
    path = save_animation(animation, out, fps=args.fps)
    print(f"{len(steps)} frames ({len(trajectory)} steps) in {path}")
    return 0
