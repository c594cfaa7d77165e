"""Scoring a finished run: its poses against the truth, as the run record and ``runs.csv`` row.

:func:`score_run` turns one run's poses, the episode's truth, the time of each ``step`` and the
estimator's ``Estimate.info`` into the run record (metrics, kidnap events, provenance) and the
per-step trajectory table that :mod:`analysis.run.results` writes, with the pure functions of
:mod:`analysis.evaluate.metrics` and the settings in :data:`METRIC_SETTINGS`. :func:`score_kidnaps` scores
the recovery from each kidnapping of an episode with the same settings.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from analysis.evaluate import metrics, robustness
from analysis.evaluate.kidnaps import visit_heading_for
from analysis.run.provenance import provenance

__all__ = ["CLOSURE_KEYS", "METRIC_SETTINGS", "closure_count", "score_kidnaps", "score_run"]

#: Settings of the scoring; part of every run's configuration key, so changing them redoes runs.
METRIC_SETTINGS: dict[str, Any] = {
    "align": "none",
    "rpe_delta": 1,
    "recovery_position_m": 0.5,
    "recovery_heading_deg": 15.0,
    "recovery_hold": 5,
    "recovery_visit_m": 0.5,
    # a place passed within this heading is familiar: the cameras' 90 degree field of view
    # (scenarios.spec.CameraSpec.fov_deg) overlaps itself by two thirds or more (analysis.evaluate.kidnaps)
    "recovery_visit_heading_deg": 30.0,
    "jump_m": robustness.JUMP_M,
    "kidnap_window_steps": robustness.KIDNAP_WINDOW_STEPS,
    "divergence_m": robustness.DIVERGENCE_M,
    "divergence_steps": robustness.DIVERGENCE_STEPS,
    "version": 9,
}

#: The ``Estimate.info`` keys that flag a step that closed a loop (1) or not (0): RatSLAM 2.0's
#: ``loop_closure`` (:mod:`ratslam2.model.slam`), the visual pose graph's ``closure``
#: (:mod:`baselines.visual_graph`). ``loop_closures`` counts the flagged steps of a run; a run
#: of an estimator that flags neither has none (NaN in ``runs.csv``).
CLOSURE_KEYS = ("loop_closure", "closure")


def score_kidnaps(episode, poses, relocalised=None) -> list:
    """:func:`analysis.evaluate.metrics.kidnap_recovery` of ``poses`` (``(n, 3)``, one per step of
    ``episode``) with :data:`METRIC_SETTINGS`; ``relocalised`` is the estimator's flag per step
    (None when it has none)."""
    s = METRIC_SETTINGS
    truth = np.asarray(episode.truth, dtype=float)
    err = metrics.error_series(poses, truth)
    return metrics.kidnap_recovery(
        np.hypot(err[:, 0], err[:, 1]),
        err[:, 2],
        [k.step for k in episode.kidnaps if 0 <= k.step < len(truth)],
        position_threshold=s["recovery_position_m"],
        heading_threshold=math.radians(s["recovery_heading_deg"]),
        hold=s["recovery_hold"],
        truth=truth,
        estimate=poses,
        visit_radius=s["recovery_visit_m"],
        visit_heading=visit_heading_for(episode.setup.camera, math.radians(s["recovery_visit_heading_deg"])),
        relocalised=relocalised,
        jumps=robustness.worsening_jumps(poses, truth, episode.odometry, episode.initial_pose.as_array(),
                                      s["jump_m"]),
    )


def closure_count(infos) -> float | None:
    """Steps whose ``info`` flags a loop closure (:data:`CLOSURE_KEYS`); None where no step
    carries a flag (an estimator that does not report closures)."""
    flags = [max(float(info[k]) for k in CLOSURE_KEYS if k in info)
             for info in infos if any(k in info for k in CLOSURE_KEYS)]
    return float(np.count_nonzero(np.nan_to_num(flags, nan=0.0))) if flags else None


def score_run(spec, episode, poses, truth, durations, infos, uses=(), associations=None, *,
              config_key: str, final=None):
    """The run record (``run.json``, :mod:`analysis.run.results`) and trajectory table of one run.

    ``spec`` is the run's :class:`analysis.run.runner.RunSpec`, ``config_key`` its configuration key
    (:func:`analysis.run.runner.config_key`); ``poses``, ``durations``, ``infos``, ``uses``,
    ``associations`` and ``final`` are what :func:`analysis.run.replay.replay_gathered` gathered,
    ``truth`` the episode's true poses. Scored with :data:`METRIC_SETTINGS`.

    ``final_ate_m`` is the ATE of the estimator's final trajectory (``final``, its
    ``final_trajectory()`` read after the last step: a mapping estimator's smoothed or relaxed
    estimate of every step), aligned as ``ate_m`` is; an estimator without that read-out does
    not smooth, so its final trajectory is its online one and ``final_ate_m`` equals ``ate_m``.
    The record's ``final_trajectory`` says which (``"read-out"`` or ``"online"``)."""
    s = METRIC_SETTINGS
    err = metrics.error_series(poses, truth)
    pos_err = np.hypot(err[:, 0], err[:, 1])
    kidnap_steps = [k.step for k in episode.kidnaps if 0 <= k.step < len(truth)]
    flags = [info.get("relocalised", np.nan) for info in infos]
    flags = flags if any("relocalised" in info for info in infos) else None
    start = episode.initial_pose.as_array()
    events = score_kidnaps(episode, poses, flags)
    ate = metrics.ate(poses, truth, align=s["align"])
    m = {
        "ate_m": ate,
        "final_ate_m": ate if final is None else metrics.ate(final, truth, align=s["align"]),
        "ate_se2_m": metrics.ate(poses, truth, align="se2"),
        "heading_rmse_deg": math.degrees(metrics.heading_rmse(poses, truth, align=s["align"])),
        "final_error_m": metrics.final_error(poses, truth),
        "final_heading_error_deg": math.degrees(abs(err[-1, 2])),
        "max_error_m": float(pos_err.max()),
        "rpe_m": metrics.rpe(poses, truth, delta=s["rpe_delta"]),
        "ms_per_step": 1e3 * float(durations.mean()),
        "ms_per_step_p95": 1e3 * float(np.percentile(durations, 95)),
        "n_steps": len(truth),
    }
    if associations is not None:  # only estimators that associate readings themselves
        assigned, labels = associations
        m["association_correct"], m["association_dropped"] = metrics.association_scores(
            assigned, episode.landmarks[:, 1], labels)
    m.update(robustness.robustness(
        poses, truth, episode.odometry, start, kidnap_steps, flags,
        jump_m=s["jump_m"], window=s["kidnap_window_steps"],
        divergence_m=s["divergence_m"], divergence_steps=s["divergence_steps"],
    ).to_dict())
    closures = closure_count(infos)
    if closures is not None:  # as the robustness counts: a metric not reported is left out
        m["loop_closures"] = closures
    record = {
        "run_id": spec.run_id,
        # uses: what the built estimator consumed (sorted values); not part of the config key
        "estimator": {**spec.estimator.to_dict(), "uses": sorted(
            str(getattr(u, "value", u)) for u in uses)},
        "config_key": config_key,
        "scenario": spec.scenario,
        "scenario_name": episode.scenario,
        "spec_hash": str(episode.spec_hash),
        "seed": spec.seed,
        "metrics": m,
        "metric_settings": dict(s),
        "final_trajectory": "online" if final is None else "read-out",
        "kidnap_events": [e.to_dict() for e in events],
        "provenance": provenance(),
    }
    cols: dict[str, Any] = {
        "step": np.arange(len(truth)),  # results.TRAJECTORY_COLUMNS, in order
        "t": np.asarray(episode.times, dtype=float),
        "x": poses[:, 0], "y": poses[:, 1], "theta": poses[:, 2],
        "true_x": truth[:, 0], "true_y": truth[:, 1], "true_theta": truth[:, 2],
        "err_x": err[:, 0], "err_y": err[:, 1], "err_theta": err[:, 2],
    }
    keys = sorted({k for info in infos for k in info})
    for key in keys:
        cols[f"info_{key}"] = np.array([float(info.get(key, np.nan)) for info in infos])
    return record, pd.DataFrame(cols)
