"""Scenario benchmarks: recording and replaying ``long-tour``, and encoder-odometry drift.

``scenario-record`` records ``long-tour`` (seed 0) into a temporary cache, then loads it back
(what every later run does) and replays all its steps; it prints both times and the per-step
costs, and the cost of one physics step and one camera frame on their own. ``husky-calibration`` reruns :func:`scenarios.calibration.calibrate_track_width`.
``scenario-drift`` dead-reckons the noise-free wheel-encoder odometry of the physics run
(the spec's odometry noise set to zero), so the drift shown is slip alone; it reports the mean
and the spread over three seeds.
"""

from __future__ import annotations

import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np

from analysis.benchmarks import Benchmark, BenchResult
from ratslam2.core.angles import angle_diff
from ratslam2.core.interface import Pose2
from ratslam2.core.setup import OdometryNoise
from scenarios.record import episode_for, record
from scenarios.spec_io import load_spec

__all__ = ["BENCHMARKS", "dead_reckon"]


def dead_reckon(initial: Pose2, odometry: np.ndarray) -> np.ndarray:
    """Compose robot-frame increments ``(n, >=3)`` from ``initial``; the poses, shape ``(n, 3)``."""
    out = np.empty((len(odometry), 3))
    x, y, th = initial.x, initial.y, initial.theta
    for i, (dx, dy, dth) in enumerate(odometry[:, :3]):
        c, s = np.cos(th), np.sin(th)
        x, y, th = x + c * dx - s * dy, y + s * dx + c * dy, th + dth
        out[i] = x, y, th
    return out


def _step_costs(spec, n: int = 40) -> tuple[float, float]:
    """Mean cost (ms) of one physics step of the Husky and one camera frame in ``spec``'s world."""
    import math

    from scenarios.bullet import connect
    from scenarios.robot import HuskyRobot
    from scenarios.sensors import render_camera
    from scenarios.world import build_world

    client = connect()
    try:
        build_world(client, spec.world, spec.robot.start, np.random.default_rng(0))
        s = spec.robot.start
        robot = HuskyRobot(client, Pose2(s.x, s.y, math.radians(s.theta_deg)), spec.robot.dt,
                           spec.robot.physics_hz)
        t0 = time.perf_counter()
        for k in range(n):
            robot.drive(0.5, 0.3 * math.sin(k / 10))
        physics = (time.perf_counter() - t0) / n
        t0 = time.perf_counter()
        for _ in range(n):
            render_camera(client, robot.pose(), spec.sensors.camera)
        render = (time.perf_counter() - t0) / n
    finally:
        client.disconnect()
    return physics * 1e3, render * 1e3


def _record(quick: bool) -> list[BenchResult]:
    name = "tiny" if quick else "long-tour"
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        ep = episode_for(name, 0, Path(tmp))
        t_rec = time.perf_counter() - t0
        t0 = time.perf_counter()
        ep2 = episode_for(name, 0, Path(tmp))
        t_load = time.perf_counter() - t0
        t0 = time.perf_counter()
        n = sum(1 for _ in ep2.steps())
        t_replay = time.perf_counter() - t0
        size = sum(p.stat().st_size for p in Path(tmp).glob("*.npz"))
    b = "scenario-record"
    physics_ms, render_ms = _step_costs(load_spec(name))
    rows += [
        BenchResult(b, "one physics step (drive for dt)", physics_ms, "ms",
                    f"{load_spec(name).robot.substeps} substeps"),
        BenchResult(b, "one camera render", render_ms, "ms"),
        BenchResult(b, f"record {name} (simulate+render+save)", t_rec, "s", f"{len(ep)} steps"),
        BenchResult(b, "record per step", t_rec / len(ep) * 1e3, "ms"),
        BenchResult(b, f"load {name} from cache", t_load, "s"),
        BenchResult(b, f"replay {name}: build every Step", t_replay, "s", f"{n} steps"),
        BenchResult(b, "replay per step", t_replay / n * 1e6, "us"),
        BenchResult(b, "cached episode size", size / 2**20, "MiB"),
    ]
    return rows


DRIFT_SEEDS = (0, 1, 2)


def _drift_one(spec, seed: int) -> dict[str, float]:
    ep = record(spec, seed)
    est = dead_reckon(ep.initial_pose, ep.odometry)
    err = np.linalg.norm(est[:, :2] - ep.truth[:, :2], axis=1)
    herr = np.abs(angle_diff(est[:, 2], ep.truth[:, 2]))
    dist = float(np.sum(np.linalg.norm(np.diff(np.vstack([ep.initial_pose.as_array()[:2],
                                                          ep.truth[:, :2]]), axis=0), axis=1)))
    turned = float(np.sum(np.abs(angle_diff(ep.truth[:, 2], np.r_[ep.initial_pose.theta, ep.truth[:-1, 2]]))))
    return {"distance driven (m)": dist, "total turned (deg)": np.degrees(turned),
            "final position error (m)": err[-1], "max position error (m)": err.max(),
            "final position error / distance (%)": 100 * err[-1] / dist,
            "final heading error (deg)": np.degrees(herr[-1]),
            "max heading error (deg)": np.degrees(herr.max())}


def _drift(quick: bool) -> list[BenchResult]:
    """Mean and standard deviation over :data:`DRIFT_SEEDS` (the seed spread) of each figure."""
    name = "tiny" if quick else "long-tour"
    spec = load_spec(name)
    spec = dataclasses.replace(spec, odometry=OdometryNoise(),
                               sensors=dataclasses.replace(
                                   spec.sensors,
                                   camera=dataclasses.replace(spec.sensors.camera, enabled=False)))
    seeds = DRIFT_SEEDS[:1] if quick else DRIFT_SEEDS
    runs = [_drift_one(spec, seed) for seed in seeds]
    b = "scenario-drift"
    rows = []
    for key in runs[0]:
        values = np.array([r[key] for r in runs])
        label, unit = key.rsplit(" (", 1)
        spread = f"sd {values.std(ddof=1):.3g} over seeds {list(seeds)}" if len(values) > 1 else ""
        rows.append(BenchResult(b, f"{name} noise-free encoder odometry: {label}", float(values.mean()),
                                unit.rstrip(")"), spread))
    return rows


def _calibration(quick: bool) -> list[BenchResult]:
    from scenarios.calibration import calibrate_track_width
    from scenarios.robot import HUSKY_EFFECTIVE_TRACK, HUSKY_TRACK

    t0 = time.perf_counter()
    track = calibrate_track_width(iterations=1 if quick else 4)
    took = time.perf_counter() - t0
    b = "husky-calibration"
    return [
        BenchResult(b, "calibrated effective track width", track, "m",
                    f"in code: {HUSKY_EFFECTIVE_TRACK}; geometric {HUSKY_TRACK}"),
        BenchResult(b, "calibration run time", took, "s"),
    ]


BENCHMARKS = (
    Benchmark("scenario-record", "record long-tour once, then load and replay it", _record),
    Benchmark("scenario-drift", "drift of noise-free Husky encoder odometry on long-tour", _drift),
    Benchmark("husky-calibration", "rerun the Husky track-width calibration", _calibration),
)
