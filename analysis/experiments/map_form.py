"""Does the map form of kidnap recovery credit dead reckoning? A check over drawn worlds.

``map-form-check`` replays ``odometry`` (dead reckoning) on the worlds of a family's split and
scores every kidnap with :func:`analysis.evaluate.scoring.score_kidnaps`, the runner's own settings. For
each kidnap it keeps whether it was credited (plainly or by the map form), the kidnap's jump (the
true pose's move the odometry does not see) and how near dead reckoning came to the map form's
thresholds after it: the smallest over the steps of :func:`analysis.evaluate.kidnaps.map_disagreement` in
units of the thresholds (``max(distance / 0.5 m, heading / 15 degrees)``; below 1 meets the map
form at that step), with the distance and heading of that step. Dead reckoning
cannot know it was moved, so every credit is a fault of the metric; the experiment writes the
count and exits with an error when it is not zero.

Options (``--set``): ``families`` (comma-separated, default ``kidnap``), ``split`` (default
``test``), ``worlds`` (default 20); ``--runs`` seeds per world (default 2).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from analysis.experiments import Experiment, ExperimentArgs


def dead_reckoning_credits(episode, poses) -> list[dict]:
    """One row per kidnap of ``episode`` for the dead-reckoning ``poses`` (``(n, 3)``): whether
    it was credited, by which form, the kidnap's jump and dead reckoning's closest approach to
    the map form."""
    from analysis.evaluate import kidnaps
    from analysis.evaluate.scoring import METRIC_SETTINGS, score_kidnaps
    from ratslam2.core.se2 import between

    truth = np.asarray(episode.truth, dtype=float)
    steps = sorted(k.step for k in episode.kidnaps if 0 < k.step < len(truth))
    rows = []
    for idx, (k, ev) in enumerate(zip(steps, score_kidnaps(episode, poses))):
        end = steps[idx + 1] if idx + 1 < len(steps) else len(truth)
        s = METRIC_SETTINGS
        off, turn = kidnaps.map_disagreement(poses, truth, k, end, s["recovery_visit_m"])
        units = np.maximum(off / s["recovery_position_m"], turn / math.radians(s["recovery_heading_deg"]))
        at = int(np.nanargmin(units)) if np.isfinite(units).any() else None
        # the jump: the true move of step k less the odometry's
        jump = between(between(truth[k - 1], truth[k]), episode.step(k).odometry.as_array())
        rows.append({
            "step": k, "landing": ev.landing, "recovered": ev.recovered, "map_form": ev.map_form,
            "jump_m": float(np.hypot(jump[0], jump[1])),
            "jump_deg": math.degrees(abs(math.remainder(jump[2], 2 * math.pi))),
            "steps_at_visited_places": int(np.isfinite(off).sum()),
            "closest_map": np.nan if at is None else float(units[at]),
            "closest_map_m": np.nan if at is None else float(off[at]),
            "closest_map_deg": np.nan if at is None else math.degrees(float(turn[at])),
        })
    return rows


def run_map_form_check(args: ExperimentArgs) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    from analysis.evaluate.scoring import METRIC_SETTINGS
    from analysis.run.estimators import EstimatorSpec
    from analysis.run.io import atomic_write_text, save_figure
    from analysis.run.runner import load_episode, replay
    from scenarios.family import load_family, world_ref

    families = [f for f in str(args.options.get("families", "kidnap")).split(",") if f]
    split = str(args.options.get("split", "test"))
    try:
        worlds = int(args.options.get("worlds", 2 if args.quick else 20))
    except ValueError:
        raise ValueError(f"map-form-check: --set worlds must be an integer, got "
                         f"{args.options['worlds']!r}") from None
    if worlds < 1:
        raise ValueError(f"map-form-check: --set worlds must be >= 1, got {worlds}")
    for fam in families:
        load_family(fam).draw(split, 0)  # an unknown family or split fails here, before any run
    seeds = args.runs or (1 if args.quick else 2)
    rows = []
    for fam in families:
        for w in range(worlds):
            ref = world_ref(fam, split, w)
            for seed in range(args.seed, args.seed + seeds):
                episode = load_episode(ref, seed)
                poses, _, _ = replay(EstimatorSpec("odometry"), episode, seed)
                rows += [{"world": ref, "seed": seed, **r} for r in dead_reckoning_credits(episode, poses)]
    table = pd.DataFrame(rows, columns=["world", "seed", "step", "landing", "recovered", "map_form",
                                        "jump_m", "jump_deg", "steps_at_visited_places",
                                        "closest_map", "closest_map_m", "closest_map_deg"])
    out = Path(args.out)
    paths = [atomic_write_text(out / "map_form_check.csv", table.to_csv(index=False))]
    credited = int(table["recovered"].sum())
    summary = (f"{len(table)} kidnaps on {worlds} world(s) x {seeds} seed(s) of "
               f"{', '.join(families)} ({split}); dead reckoning credited: {credited} "
               f"({int(table['map_form'].sum())} by the map form)\n")
    paths.append(atomic_write_text(out / "summary.txt", summary))
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    s = METRIC_SETTINGS
    for landing, colour in (("visited", "C0"), ("unvisited", "C1")):
        d = table[table["landing"] == landing]
        ax.plot(d["jump_m"], d["closest_map"], "o", color=colour, alpha=0.7,
                label=f"{landing} landing ({len(d)})")
    ax.axhline(1.0, color="black", lw=1, label=f"the map form's thresholds "
               f"({s['recovery_position_m']} m, {s['recovery_heading_deg']:g} deg)")
    ax.set_yscale("log")
    ax.set_xlabel("kidnap's jump, unseen by the odometry (m)")
    ax.set_ylabel("closest approach to the map form\n(max of distance, heading in thresholds)")
    ax.set_title(f"Dead reckoning vs the map form: credited {credited} of {len(table)}")
    ax.legend(fontsize="small")
    ax.grid(True, alpha=0.3)
    paths.append(save_figure(fig, out / "map_form_check.png"))
    plt.close(fig)
    print(summary.strip())
    if credited:
        raise ValueError(f"map-form-check: dead reckoning credited with {credited} recoveries "
                         f"(see {out / 'map_form_check.csv'})")
    return paths


EXPERIMENTS = (
    Experiment("map-form-check", "dead reckoning on a family's worlds: is any kidnap credited as "
                                 "recovered (it must not be)", run_map_form_check,
               frozenset({"families", "split", "worlds"})),
)
