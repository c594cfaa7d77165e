"""Recording a scenario into an :class:`~scenarios.episode.Episode`, and the episode cache.

:func:`record` simulates a spec in a fresh PyBullet DIRECT client: same spec and seed give an
identical episode, bit for bit. The run seed ``s`` is split by ``SeedSequence(s).spawn(3)``:
child 0 is the world stream (clutter, random tours), child 1 the sensor stream (odometry and
landmark noise); child 2 is left to the estimators (the runner hands it to ``reset``).

Per step ``i``: (1) a kidnap scheduled for ``i`` moves the robot (no data for the jump); (2) the
controller commands ``(v, w)`` from the true pose and the robot moves for ``dt``; (3) the
odometry of the motion since the pose after (1) is measured (wheel encoders in physics mode, the
true increment in kinematic mode) and noised; (4) camera and landmark sensor read at the new pose.

:func:`episode_for` caches episodes as ``<name>-<spec hash>-s<seed>-v<format>.npz`` in
``cache_dir``, else ``$RATSLAM2_CACHE``, else ``~/.cache/ratslam2/episodes``. The recording is
made in two parts: the simulation (steps 1 and 2, and what 3 and 4 measure before noise: a
:class:`~scenarios.trace.Trace`, from the world stream alone) and the sensor stream's noise drawn
over it (:func:`episode_from_trace`). Where the simulation drew nothing from the world stream
(a family world's geometry and route come from its world index, not the run seed), the trace
is the same for every seed: it is kept in the cache's ``traces/`` folder
(``<name>-<spec hash>-v<format>.npz``) and another seed's episode is made from it by
drawing that seed's noise, the same episode :func:`record` makes.
"""

from __future__ import annotations

import math
import os
import shutil
import warnings
from pathlib import Path

import numpy as np

from ratslam2.core.interface import Pose2
from ratslam2.core.paths import inside, safe_name
from ratslam2.core.seeds import split_run_seed
from ratslam2.core.setup import CameraSetup, LandmarkSensorSetup, OdometryNoise, SensorSetup
from scenarios.bullet import connect
from scenarios.controller import Controller
from scenarios.episode import FORMAT_VERSION, Episode, Kidnap
from scenarios.odometry_model import load_calibration
from scenarios.plaza import data_file, is_log, load_log
from scenarios.robot import HUSKY_EFFECTIVE_TRACK, HuskyRobot, KinematicRobot
from scenarios.sensors import noisy_landmarks, noisy_odometry, render_camera, visible_landmarks
from scenarios.spec import ScenarioSpec, spec_to_dict
from scenarios.spec_io import load_spec
from scenarios.trace import Trace, load_trace, save_trace, trace_path
from scenarios.world import build_world

__all__ = ["record", "record_traced", "episode_from_trace", "record_many", "episode_for", "CacheWarning", "setup_for", "odometry_model",
           "cache_path", "default_cache_dir"]


def odometry_model(spec: ScenarioSpec) -> OdometryNoise:
    """The odometry noise an estimator is told: the named calibration's fitted model, else the
    spec's added noise (a plain :class:`OdometryNoise` either way)."""
    odo = spec.odometry
    name = getattr(odo, "calibration", None)
    if name:
        return load_calibration(name).noise
    if type(odo) is OdometryNoise:
        return odo
    return odo.added_noise()


def setup_for(spec: ScenarioSpec) -> SensorSetup:
    """What an estimator may know of a scenario: nominal noise, sensor limits, arena, landmark map."""
    cam = spec.sensors.camera
    lms = spec.sensors.landmarks
    return SensorSetup(
        dt=spec.robot.dt,
        bounds=spec.world.bounds,
        odometry_noise=odometry_model(spec),
        landmark_sensor=LandmarkSensorSetup(
            max_range=lms.max_range,
            field_of_view=math.radians(lms.fov_deg),
            range_sigma=lms.range_sigma,
            bearing_sigma=math.radians(lms.bearing_sigma_deg),
            identities=lms.identities,
        ) if lms.enabled else None,
        camera=CameraSetup(cam.width, cam.height, math.radians(cam.fov_deg)) if cam.enabled else None,
        landmark_map={lm.id: (lm.x, lm.y) for lm in spec.world.landmarks},
    )


def _start_pose(spec: ScenarioSpec) -> Pose2:
    s = spec.robot.start
    return Pose2(s.x, s.y, math.radians(s.theta_deg))


def record(spec: ScenarioSpec, seed: int, *, track: float | None = None) -> Episode:
    """Simulate ``spec`` with run seed ``seed`` and return the episode (see module docstring).

    ``track`` overrides the Husky's effective track width (calibration runs only).
    """
    return record_traced(spec, seed, track=track)[0]


def record_traced(spec: ScenarioSpec, seed: int, *,
                  track: float | None = None) -> tuple[Episode, Trace, bool]:
    """:func:`record`, returning also the noise-free :class:`~scenarios.trace.Trace` and whether
    it holds for every seed (the simulation drew nothing from the world stream, and ``track``
    is the calibrated one)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    seed = int(seed)
    world_rng = np.random.default_rng(split_run_seed(seed).world)
    untouched = world_rng.bit_generator.state
    trace = _simulate(spec, world_rng, track)
    shared = track is None and world_rng.bit_generator.state == untouched
    return episode_from_trace(spec, trace, seed), trace, shared


def _simulate(spec: ScenarioSpec, world_rng: np.random.Generator, track: float | None) -> Trace:
    """Steps (1), (2) and the noise-free parts of (3) and (4) of the module docstring."""
    physics = spec.robot.mode == "physics"
    start = _start_pose(spec)
    cam, lms = spec.sensors.camera, spec.sensors.landmarks

    client = connect()
    try:
        world = build_world(client, spec.world, spec.robot.start, world_rng)
        robot = (HuskyRobot(client, start, spec.robot.dt, spec.robot.physics_hz,
                            track=HUSKY_EFFECTIVE_TRACK if track is None else track) if physics
                 else KinematicRobot(start, spec.robot.dt))
        controller = Controller(spec.trajectory, spec.robot, world, world_rng, exact=not physics)
        ids = np.array([lm.id for lm in spec.world.landmarks], dtype=np.int64)
        positions = np.array([(lm.x, lm.y) for lm in spec.world.landmarks], dtype=float).reshape(-1, 2)
        bodies = np.array([world.landmark_bodies[i] for i in ids], dtype=np.int64)
        at_step = {e.step: e for e in spec.events if e.step is not None}
        at_segment = {e.after_segment + 1: e for e in spec.events if e.after_segment is not None}

        times, increments, truth, images, seen = [], [], [], [], []
        kidnaps: list[Kidnap] = []
        pose = initial = robot.pose()  # the Husky has settled onto the floor by now
        state = {"i": 0, "pose": pose}

        def kidnap(e) -> Pose2:
            if state["i"] == 0:
                raise ValueError("events: a kidnap before the first step is just another start pose")
            if e.to == "start":
                target = start
            elif e.to == "pose":
                target = Pose2(e.x, e.y, math.radians(e.theta_deg))
            else:
                if e.visited_step >= len(truth):
                    raise ValueError(f"events: visited_step {e.visited_step} is not before the "
                                     f"kidnap at step {state['i']}")
                target = Pose2.from_array(truth[e.visited_step])
            robot.teleport(target)
            new = robot.pose()
            controller.rebase(state["pose"], new)
            kidnaps.append(Kidnap(state["i"], new))
            state["pose"] = new
            return new

        def before_segment(index: int) -> Pose2 | None:
            if index in at_segment and state["i"] not in at_step:
                return kidnap(at_segment[index])
            return None

        controller.before_segment = before_segment
        i = 0
        while True:
            state["i"] = i
            if i in at_step:
                kidnap(at_step[i])
            pose = state["pose"]
            command = controller.next_command(pose)
            if command is None:
                break
            increments.append(np.asarray(robot.drive(*command), dtype=float).reshape(3))
            after = robot.pose()
            truth.append(after.as_array())
            times.append((i + 1) * spec.robot.dt)
            if cam.enabled:
                images.append(render_camera(client, after, cam))
            if lms.enabled and len(ids):
                idx, r, b = visible_landmarks(client, after, positions, bodies, lms)
                seen.append((np.full(idx.size, i, dtype=np.int64), idx.astype(np.int64), r, b))
            state["pose"] = after
            i += 1
    finally:
        client.disconnect()

    n = len(times)
    late = [e.step for e in spec.events if e.step is not None and e.step >= n]
    if late:
        raise ValueError(f"events: a kidnap at step {late[0]} is beyond the episode's {n} steps")
    if seen:
        columns = [np.concatenate(c) for c in zip(*seen)]
    else:
        columns = [np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0)]
    return Trace(
        times=np.asarray(times, dtype=float),
        increments=np.asarray(increments, dtype=float).reshape(n, 3),
        truth=np.asarray(truth, dtype=float).reshape(n, 3),
        images=np.stack(images) if images else None,
        lm_step=columns[0], lm_index=columns[1], lm_range=columns[2], lm_bearing=columns[3],
        initial_pose=initial,
        kidnaps=tuple(kidnaps),
    )


def episode_from_trace(spec: ScenarioSpec, trace: Trace, seed: int) -> Episode:
    """The episode of ``spec`` and run seed ``seed`` over a noise-free ``trace``: the sensor
    stream's noise drawn step by step in the order :func:`record` draws it (odometry, then the
    landmark readings), so the episode is the one :func:`record` makes."""
    sensor_rng = np.random.default_rng(split_run_seed(int(seed)).sensors)
    lms = spec.sensors.landmarks
    ids = np.array([lm.id for lm in spec.world.landmarks], dtype=np.int64)
    sense = lms.enabled and len(ids)
    sightings = trace.sightings() if sense else []
    dt = spec.robot.dt
    odometry, readings = [], []
    for i in range(len(trace)):
        odometry.append([*noisy_odometry(trace.increments[i], spec.odometry, sensor_rng), dt])
        if sense:
            obs = noisy_landmarks(ids, *sightings[i], lms, sensor_rng)
            readings.append(np.column_stack([np.full(len(obs), float(i)), obs]))
    n = len(trace)
    return Episode(
        scenario=spec.name,
        spec_hash=spec.hash,
        seed=int(seed),
        spec=spec_to_dict(spec),
        setup=setup_for(spec),
        initial_pose=trace.initial_pose,
        times=trace.times,
        odometry=np.asarray(odometry, dtype=float).reshape(n, 4),
        truth=trace.truth,
        landmarks=np.concatenate(readings) if readings else np.zeros((0, 4)),
        images=trace.images,
        kidnaps=trace.kidnaps,
    )


def default_cache_dir() -> Path:
    """``$RATSLAM2_CACHE`` if set, else ``~/.cache/ratslam2/episodes``."""
    env = os.environ.get("RATSLAM2_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "ratslam2" / "episodes"


def cache_path(spec: ScenarioSpec, seed: int, cache_dir: Path | None = None) -> Path:
    """Where the episode of (spec, seed) is cached; keyed by spec hash, seed and format version."""
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    name = f"{safe_name(spec.name)}-{spec.hash}-s{int(seed)}-v{FORMAT_VERSION}.npz"
    return inside(folder, name, what=f"scenario {spec.name!r}")


def episode_for(name_or_path: str, seed: int, cache_dir: Path | None = None) -> Episode:
    """The episode of a scenario (shipped name or ``.toml`` path) and seed, recorded once and cached.

    A path to a saved ``.npz`` episode is simply loaded (``seed`` is then ignored); a real robot
    log's name (:mod:`scenarios.plaza`) is read from its data file (in well under a second, so
    it is not cached; the log is the same for every seed).
    """
    text = str(name_or_path)
    if is_log(text):
        return load_log(text, seed)
    if text.endswith(".npz"):
        if not Path(text).is_file():
            raise ValueError(f"episode file {text!r} does not exist")
        return Episode.load(text)
    spec = load_spec(text)
    path = cache_path(spec, seed, cache_dir)
    if path.exists():
        try:
            episode = Episode.load(path)
            if episode.spec_hash != spec.hash or int(episode.seed) != int(seed):
                raise ValueError(f"it holds {episode.scenario!r} (spec {episode.spec_hash}, seed "
                                 f"{episode.seed}), not spec {spec.hash}, seed {seed}")
            return episode
        except Exception as exc:  # truncated, flipped, tampered, another format: record it again
            reason = " ".join(str(exc).split()) or type(exc).__name__
            warnings.warn(f"cached episode {path} is unusable ({reason}); recording it again",
                          CacheWarning, stacklevel=2)
    episode = _record_sharing(spec, seed, path.parent)
    if path.is_dir() and not path.is_symlink():  # a folder where the entry belongs: damage too
        shutil.rmtree(path)
    episode.save(path)
    return episode


def _record_sharing(spec: ScenarioSpec, seed: int, folder: Path) -> Episode:
    """The episode :func:`record` makes, over the spec's kept seed-free trace where there is one
    (:mod:`scenarios.trace`); else recorded, its trace kept when it holds for every seed."""
    where = trace_path(spec, folder)
    if where.is_file():
        try:
            return episode_from_trace(spec, load_trace(where, spec.hash), seed)
        except Exception as exc:  # truncated, altered, another format: simulate again
            reason = " ".join(str(exc).split()) or type(exc).__name__
            warnings.warn(f"kept trace {where} is unusable ({reason}); recording again",
                          CacheWarning, stacklevel=3)
    episode, trace, shared = record_traced(spec, seed)
    if shared:
        if where.is_dir() and not where.is_symlink():
            shutil.rmtree(where)
        save_trace(where, spec.hash, trace)
    return episode


class CacheWarning(UserWarning):
    """A cached episode could not be used and is being recorded again."""


def _record_job(job: tuple[str, int, str | None]) -> str:
    name, seed, cache_dir = job
    episode_for(name, seed, None if cache_dir is None else Path(cache_dir))
    return str(cache_path(load_spec(name), seed, None if cache_dir is None else Path(cache_dir)))


def record_many(jobs, cache_dir: Path | None = None, workers: int | None = None) -> list[Path]:
    """Record every ``(scenario, seed)`` in ``jobs`` that is not cached yet, in parallel.

    ``scenario`` is anything :func:`episode_for` takes (a shipped name, a spec ``.toml``, a world
    reference ``FAMILY:SPLIT:WORLD``). Up to ``workers`` processes (default: the CPU count) record
    one episode each at a time, lowest seeds first and longest scenarios first among them, into
    ``cache_dir``; every episode is the one a serial :func:`episode_for` would record (same spec,
    same seed). Returns the cache paths, in the order of ``jobs``. Workers are spawned (fresh interpreters), so a script that calls
    this needs the usual ``if __name__ == "__main__":`` guard.
    """
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    jobs = [(str(name), int(seed)) for name, seed in jobs]
    logs = {(name, seed): load_log(name, seed) for name, seed in jobs if is_log(name)}
    if logs:  # real robot logs are read, not recorded: nothing to cache
        rest = [job for job in jobs if job not in logs]
        paths = iter(record_many(rest, cache_dir, workers) if rest else [])
        return [data_file(job[0]) if job in logs else next(paths) for job in jobs]
    folder = None if cache_dir is None else str(cache_dir)
    specs = {name: load_spec(name) for name, _ in jobs}  # bad names fail here, before any work
    paths = [cache_path(specs[name], seed, cache_dir) for name, seed in jobs]
    # Every scenario's first seed first, longest first: a later seed is then made from its kept
    # trace (scenarios.trace) rather than simulated beside it.
    todo = sorted({job for job, path in zip(jobs, paths) if not path.is_file()},
                  key=lambda j: (j[1], -_length(specs[j[0]])))
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo)))
    if workers == 1:
        for name, seed in todo:
            _record_job((name, seed, folder))
    elif todo:
        with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
            list(pool.map(_record_job, [(n, s, folder) for n, s in todo]))
    return paths


def _length(spec: ScenarioSpec) -> int:
    """A guess at a spec's steps, to start the longest recordings first."""
    from scenarios.route import route_step_bounds

    lo, _ = route_step_bounds(spec.trajectory, (spec.robot.start.x, spec.robot.start.y),
                              spec.robot.dt)
    return lo
