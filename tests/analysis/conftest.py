"""Shared test helpers for tests/analysis.

``write_results`` builds a small results folder in the spine's on-disk format (runs.csv, one
run folder per run with run.json and trajectory.csv) from numbers the test chooses, so tables,
figures, the report and the gate are tested against known inputs without running estimators.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.run.results import RUNS_COLUMNS

RUN_COLUMNS = list(RUNS_COLUMNS)  # the layout scripts and the gate read


def write_results(
    root: Path, rows: list[dict], n_steps: int = 40, kidnap_step: int | None = 20
) -> Path:
    """Write a results folder; each row needs estimator, scenario, seed and the metrics.

    A row's ``sensors`` (e.g. ``"camera+odometry"``) is written to runs.csv and as
    ``estimator.uses`` to run.json; without it the run looks like one recorded before the
    sensors were (empty ``sensors``, no ``uses``).

    The trajectory of a run is a straight line with a constant error ``err`` (row key, default
    the row's ``ate_m``) on x, ``-err`` on y and ``err/10`` rad on theta.
    """
    root = Path(root)
    full = []
    for row in rows:
        r = {
            "rpe_m": 0.01,
            "kidnaps": 0,
            "kidnaps_recovered": 0,
            "steps_to_recover": np.nan,
            "ms_per_step": 0.05,
            "n_steps": n_steps,
            "spec_hash": f"hash-{row['scenario']}",
            "git_commit": "abc1234",
            "false_jumps": 0,
            "false_relocalisations": np.nan,
            "relocalisations": np.nan,
            "divergences": 0,
            "family": "",
            "split": "",
            "world": np.nan,
        }
        r.update(row)
        r["run_id"] = f"{r['estimator'].replace(':', '-')}__{r['scenario']}__s{r['seed']}"
        full.append(r)
        folder = root / "runs" / r["run_id"]
        folder.mkdir(parents=True, exist_ok=True)
        name, _, preset = r["estimator"].partition(":")
        events = []
        if r["kidnaps"]:
            events = [
                {
                    "step": kidnap_step,
                    "recovered": bool(r["kidnaps_recovered"]),
                    "steps_to_recover": None
                    if pd.isna(r["steps_to_recover"])
                    else int(r["steps_to_recover"]),
                    "error_before_m": 0.1,
                    "error_after_m": 2.0,
                }
            ]
        run_json = {
            "run_id": r["run_id"],
            "estimator": {
                "estimator": name,
                "class": f"pkg.mod:{name.title()}",
                "preset": preset or None,
                "params": {"gain": 1.0},
                "label": r["estimator"],
                "config": {"gain": 1.0, "name": name},
                **({"uses": str(r["sensors"]).split("+")} if r.get("sensors") else {}),
            },
            "config_key": f"key-{r['estimator']}",
            "scenario": r["scenario"],
            "spec_hash": r["spec_hash"],
            "seed": int(r["seed"]),
            "metrics": {k: r[k] for k in ("ate_m", "heading_rmse_deg", "final_error_m", "rpe_m")},
            "kidnap_events": events,
            "provenance": {
                "git_commit": r["git_commit"],
                "git_dirty": False,
                "versions": {"numpy": np.__version__, "pandas": pd.__version__},
                "platform": "test-platform",
                "created_utc": "2026-01-01T00:00:00Z",
            },
        }
        (folder / "run.json").write_text(json.dumps(run_json))
        err = float(r.get("err", r["ate_m"]))
        step = np.arange(n_steps)
        tx, ty, tth = 0.1 * step, 0.05 * step, np.zeros(n_steps)
        traj = pd.DataFrame(
            {
                "step": step,
                "t": 0.1 * step,
                "x": tx + err,
                "y": ty - err,
                "theta": tth + err / 10,
                "true_x": tx,
                "true_y": ty,
                "true_theta": tth,
                "err_x": np.full(n_steps, err),
                "err_y": np.full(n_steps, -err),
                "err_theta": np.full(n_steps, err / 10),
            }
        )
        traj.to_csv(folder / "trajectory.csv", index=False)
    frame = pd.DataFrame(full).reindex(columns=RUN_COLUMNS)  # no "sensors" key: an older run
    frame.to_csv(root / "runs.csv", index=False)
    return root


@pytest.fixture
def results_factory(tmp_path):
    """``make(rows, **kw) -> Path``: a fresh synthetic results folder under tmp_path."""
    counter = iter(range(1000))

    def make(rows, **kw):
        return write_results(tmp_path / f"results{next(counter)}", rows, **kw)

    return make


def write_episode(path: Path, seed: int, n_steps: int = 30, kidnap_at: int | None = 15) -> Path:
    """A tiny synthetic episode (no simulator): a robot driving an arc with noisy odometry.

    The true increments are fixed; the measured odometry adds seeded Gaussian noise; a kidnap
    (if any) moves the robot 1 m sideways before step ``kidnap_at``.
    """
    from ratslam2.core.interface import Pose2
    from ratslam2.core.setup import OdometryNoise, SensorSetup
    from scenarios.episode import Episode, Kidnap

    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[1])
    true_inc = np.tile([0.1, 0.0, 0.05], (n_steps, 1))
    pose = Pose2(1.0, 1.0, 0.0)
    initial = pose
    truth = np.empty((n_steps, 3))
    kidnaps = []
    from ratslam2.core.interface import Odometry

    for i in range(n_steps):
        if kidnap_at is not None and i == kidnap_at:
            pose = Pose2(pose.x, pose.y + 1.0, pose.theta)
            kidnaps.append(Kidnap(i, pose))
        pose = pose.compose(Odometry(*true_inc[i], 0.1))
        truth[i] = pose.as_array()
    measured = true_inc + rng.normal(0.0, [0.005, 0.005, 0.01], size=true_inc.shape)
    odometry = np.column_stack([measured, np.full(n_steps, 0.1)])
    episode = Episode(
        scenario=path.stem,
        spec_hash=f"synthetic-{seed}",
        seed=seed,
        spec={"synthetic": True},
        setup=SensorSetup(
            dt=0.1,
            bounds=(0.0, 0.0, 5.0, 5.0),
            odometry_noise=OdometryNoise(translation_floor=0.005, rotation_floor=0.01),
            landmark_map={0: (4.0, 4.0), 1: (0.5, 4.5)},
        ),
        initial_pose=initial,
        times=0.1 * np.arange(1, n_steps + 1),
        odometry=odometry,
        truth=truth,
        kidnaps=tuple(kidnaps),
    )
    return episode.save(path)


@pytest.fixture(scope="module")
def tiny_episodes(tmp_path_factory):
    """Two saved synthetic episodes (.npz) for sweeps and the gate."""
    folder = tmp_path_factory.mktemp("episodes")
    return [write_episode(folder / f"arc{i}.npz", seed=i) for i in range(2)]
