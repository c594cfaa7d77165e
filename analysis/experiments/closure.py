"""How much can loop closures correct? An oracle bound for the experience map.

``closure-ceiling`` replays each scenario's odometry into the experience map of
:mod:`ratslam2.core.experience_map` with *perfect* place recognition: every ``spacing`` steps the robot
closes a loop to the oldest node made more than ``wake`` steps ago whose *true* pose is within
``radius`` m and ``heading`` rad of its own, and otherwise makes a node. The map, the drift model,
the solve and the bookkeeping of the robot's place on the map (:class:`ratslam2.model.map_tracker.MapTracker`)
are those of the ``ratslam2`` estimator; only recognition is replaced by the truth. Its
ATE bounds from below what any estimator that learns places from its own odometry can reach, and
it is set beside dead reckoning and the ``ratslam2`` preset itself.

A kidnap is handled as a perfect recogniser would: where the node it recognises lies farther from
the map pose than a closure bridges (the preset's rule: :meth:`ratslam2.model.sections.ContradictionConfig.contradiction`
of the node's pose less the map pose, in units of ``relocalisation.distance`` and
``relocalisation.heading``, above ``experience_map.closure_contradiction``), it *relocalises*:
it arrives at the node with the node's covariance and adds no link. Each row's kidnaps are scored
by :func:`analysis.evaluate.scoring.score_kidnaps` and counted by where they landed
(:mod:`analysis.evaluate.kidnaps`).

What it has shown is in ``docs/findings.md``.
"""

from __future__ import annotations

import textwrap
import time
from pathlib import Path

import numpy as np

from analysis.experiments import Experiment, ExperimentArgs

SCENARIOS = ("square-loop", "long-tour")

#: How the oracle treats a recognised node: relocalise by the preset's rule, at the first
#: recognition after a kidnap, or never (closures only).
RELOCALISE = ("rule", "kidnaps", "off")


def oracle_closures(episode, config, *, relocalisation=None, relocalise: str = "rule",
                    spacing: int = 3, wake: int = 40, radius: float = 0.2,
                    heading: float = 0.2) -> tuple[np.ndarray, int, np.ndarray]:
    """The experience map's estimate of every step with closures chosen from the truth.

    ``config`` is the :class:`ratslam2.model.map_config.ExperienceMapConfig`. When a node is
    recognised, ``relocalise`` (one of :data:`RELOCALISE`) says whether the robot relocalises
    to it (arrives, no link) instead of closing a loop: ``"rule"``, where the node is farther
    from the map pose than a closure bridges by ``relocalisation`` (a
    :class:`ratslam2.model.sections.ContradictionConfig`; see the module docstring); ``"kidnaps"``,
    at the first recognition after each of the episode's kidnaps (a perfect kidnap detector:
    nothing changes on a world without kidnaps); ``"off"``, never. Without ``relocalisation``
    the rule never fires.

    With a panoramic camera (``episode.setup.camera``) a place is recognised at any heading,
    as the ``ratslam2`` preset's map does with one: ``heading`` is not looked at, and the robot's
    true heading relative to the node's is the closure's (and a relocalisation's) turn.

    Returns the ``(n, 3)`` poses, the number of closures and the steps it relocalised
    (boolean, ``(n,)``).
    """
    if relocalise not in RELOCALISE:
        raise ValueError(f"closure-ceiling: relocalise must be one of {', '.join(RELOCALISE)}, "
                         f"got {relocalise!r}")
    from ratslam2.core.angles import wrap_angle
    from ratslam2.core.experience_map import ExperienceMap
    from ratslam2.core.panorama import is_panoramic
    from ratslam2.model.map_tracker import MapTracker

    camera = episode.setup.camera
    any_heading = camera is not None and is_panoramic(camera)

    truth = np.asarray(episode.truth, dtype=float)
    n = len(episode)
    start = episode.initial_pose.as_array()
    noise = episode.setup.odometry_noise if config.drift_from_setup else None  # as the preset
    track = MapTracker(ExperienceMap(config.graph(), n_s=1, keep_views=False), start, noise=noise)
    track.arrive(track.map.add(start, np.zeros(3), -1, None))
    where = [start]  # the true pose of each node
    poses = np.empty((n, 3))
    relocalised = np.zeros(n, dtype=bool)
    closures = 0
    kidnapped = np.zeros(n, dtype=bool)
    if relocalise == "kidnaps":
        kidnapped[[k.step for k in episode.kidnaps if 0 <= k.step < n]] = True
    waiting = False  # a kidnap happened and nothing has been recognised since
    for t in range(n):
        waiting |= bool(kidnapped[t])
        track.advance(episode.step(t).odometry.as_array())
        if t % spacing == 0:
            old = track.map.made_before(t - wake)
            there = np.array(where)[old]
            near = np.hypot(*(there[:, :2] - truth[t, :2]).T) < radius
            if not any_heading:
                near &= np.abs(wrap_angle(there[:, 2] - truth[t, 2])) < heading
            near = old[near]
            hit = int(near[0]) if near.size else None  # the oldest, as a first visit's memory answers
            far = waiting and hit is not None
            facing = wrap_angle(truth[t, 2] - where[hit][2]) if hit is not None and any_heading else 0.0
            if hit is not None and relocalise == "rule" and relocalisation is not None:
                offset = track.map.poses[hit] - track.pose()
                offset[2] = wrap_angle(offset[2] + facing)
                far = (relocalisation.contradiction(offset)
                       > config.closure_contradiction)  # farther than a closure bridges
            if far:  # a kidnap detected: arrive at the node, no link
                track.arrive(hit)
                track.cov = track.map.covs[hit].copy()  # as uncertain as the robot was there
                if facing:
                    track.delta = np.array([0.0, 0.0, facing])
                relocalised[t] = True
                waiting = False
            elif hit is not None:
                chain = track.close(hit, track.delta, track.path, track.turn, facing=facing)
                track.arrive(hit)
                track.delta = track.heading_offset(hit, chain)
                closures += 1
            else:
                track.new_node(np.zeros(3), t, None)
                where.append(truth[t])
        poses[t] = track.pose()
    return poses, closures, relocalised


#: The kidnap columns of a row of ``closure_ceiling.csv`` (:func:`kidnap_columns`).
KIDNAP_COLUMNS = ("kidnaps", "visited", "visited_recovered", "unvisited", "unvisited_recovered",
                  "unvisited_relocalisations")


def kidnap_columns(events) -> dict[str, int]:
    """Counts of :func:`analysis.evaluate.metrics.kidnap_recovery` events scored with the truth: kidnaps,
    visited and unvisited landings, each recovered from its first familiar step
    (``steps_after_familiar`` set), and relocalisation flags in unvisited ground."""
    kinds = [e.landing for e in events]
    done = [e.steps_after_familiar is not None for e in events]
    return {
        "kidnaps": len(events),
        "visited": kinds.count("visited"),
        "visited_recovered": sum(d for k, d in zip(kinds, done) if k == "visited"),
        "unvisited": kinds.count("unvisited"),
        "unvisited_recovered": sum(d for k, d in zip(kinds, done) if k == "unvisited"),
        "unvisited_relocalisations": sum(e.unvisited_relocalisations or 0 for e in events),
    }


def _group(scenario: str) -> str:
    """A family world's family (with its non-default axes) and split (``rooms:test``,
    ``rooms+textured:test``), or the scenario itself."""
    from scenarios.family import parse_world_ref

    ref = parse_world_ref(str(scenario))
    return str(scenario) if ref is None else f"{ref.label}:{ref.split}"


def run_closure_ceiling(args: ExperimentArgs) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    from analysis.evaluate import metrics
    from analysis.evaluate.scoring import score_kidnaps
    from analysis.run.estimators import EstimatorSpec
    from analysis.run.io import atomic_write_text, save_figure
    from analysis.run.runner import load_episode, replay

    scenarios = tuple(str(args.options.get("scenarios", ",".join(SCENARIOS))).split(","))
    if args.quick:
        scenarios = ("tiny",)
    runs = args.runs or (1 if args.quick else 10)
    preset = EstimatorSpec("ratslam2").config()  # the ratslam2 preset, as the runs below build it
    mode = str(args.options.get("relocalise", "rule"))
    if mode not in RELOCALISE:
        raise ValueError(f"closure-ceiling: --set relocalise must be one of {', '.join(RELOCALISE)}, "
                         f"got {mode!r}")
    rows = []
    t0 = time.perf_counter()
    for scenario in scenarios:
        for seed in range(args.seed, args.seed + runs):
            episode = load_episode(scenario, seed)
            truth = np.asarray(episode.truth)
            oracle, closures, jumped = oracle_closures(episode, preset.experience_map,
                                                       relocalisation=preset.relocalisation,
                                                       relocalise=mode)
            dead, _, _ = replay(EstimatorSpec("odometry"), episode, seed)
            ours, _, infos = replay(EstimatorSpec("ratslam2"), episode, seed)
            flags = [i.get("relocalised", np.nan) for i in infos]
            half = len(episode) // 2
            for label, poses, reloc in (("dead reckoning", dead, None),
                                        ("oracle closures", oracle, jumped), ("ratslam2", ours, flags)):
                err = np.hypot(*(poses[:, :2] - truth[:, :2]).T)
                rows.append({
                    "scenario": scenario, "seed": seed, "estimate": label,
                    "ate_m": metrics.ate(poses, truth),
                    "ate_first_half_m": float(np.sqrt(np.mean(err[:half] ** 2))),
                    "ate_second_half_m": float(np.sqrt(np.mean(err[half:] ** 2))),
                    "final_error_m": float(err[-1]),
                    "closures": closures if label == "oracle closures" else
                    int(sum(i.get("loop_closure", 0) for i in infos)) if label == "ratslam2" else 0,
                    "relocalisations": np.nan if reloc is None else int(np.nansum(reloc)),
                    **kidnap_columns(score_kidnaps(episode, poses, reloc)),
                })
    table = pd.DataFrame(rows)
    out = Path(args.out)
    paths = [atomic_write_text(out / "closure_ceiling.csv", table.to_csv(index=False))]
    by = table.groupby(["scenario", "estimate"], sort=False)
    means = by[["ate_m", "ate_second_half_m"]].agg(["mean", "std"])
    means.columns = [f"{a}_{b}" for a, b in means.columns]
    summary = means.join(by[list(KIDNAP_COLUMNS)].sum())
    paths.append(atomic_write_text(out / "summary.csv", summary.to_csv()))
    # one panel per family (its worlds together) or shipped scenario; every run a dot
    table["group"] = [_group(s) for s in table["scenario"]]
    groups = list(dict.fromkeys(table["group"]))
    by_group = table.groupby(["group", "estimate"], sort=False)
    group_summary = by_group[["ate_m", "ate_second_half_m"]].mean().join(by_group[list(KIDNAP_COLUMNS)].sum())
    paths.append(atomic_write_text(out / "summary_by_group.csv", group_summary.to_csv()))
    fig, axes = plt.subplots(1, len(groups), figsize=(4.4 * len(groups), 4.2), squeeze=False,
                             layout="constrained")
    jitter = np.random.default_rng(0)  # only spreads the dots sideways
    for ax, group in zip(axes[0], groups):
        d = table[table["group"] == group]
        labels = list(dict.fromkeys(d["estimate"]))
        for k, label in enumerate(labels):
            ate = d.loc[d["estimate"] == label, "ate_m"].to_numpy()
            ax.plot(k + jitter.uniform(-0.15, 0.15, len(ate)), ate, "o", ms=3, alpha=0.45, color=f"C{k}")
            ax.plot([k - 0.3, k + 0.3], [ate.mean()] * 2, "-", color="black", lw=2)
            ax.annotate(f"{ate.mean():.2f}", (k + 0.32, ate.mean()), va="center", fontsize="small")
        ax.set_xticks(np.arange(len(labels)))
        ax.set_xticklabels([textwrap.fill(str(label), 14) for label in labels])  # no clipping
        ax.set_xlim(-0.5, len(labels) - 0.05)  # room for the last mean's label
        top = float(np.nanmax(d["ate_m"].to_numpy(float))) if len(d) else 1.0
        ax.set_ylim(0.0, 1.15 * top if top > 0 else 1.0)  # the means stay off the top edge
        ax.set_ylabel("ATE (m): every run, mean as a bar")
        ax.set_title(f"{group}: {d['scenario'].nunique()} scenario(s), {d['seed'].nunique()} seed(s)")
        ax.grid(True, axis="y", alpha=0.3)
    fig.suptitle(textwrap.fill("What loop closures can correct: perfect recognition vs RatSLAM 2.0's",
                               int(9 * 4.4 * len(groups))))  # wrapped to the figure's width
    paths.append(save_figure(fig, out / "closure_ceiling.png"))
    plt.close(fig)
    atomic_write_text(out / "timing.txt", f"{len(scenarios)} scenarios x {runs} seeds in "
                                          f"{time.perf_counter() - t0:.1f} s\n")
    return paths


EXPERIMENTS = (
    Experiment("closure-ceiling", "ATE with perfect place recognition in the experience map, vs dead "
                                  "reckoning and the ratslam2 preset (what loop closures can correct)",
               run_closure_ceiling, frozenset({"scenarios", "relocalise"})),
)
