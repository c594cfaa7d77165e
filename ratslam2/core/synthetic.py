"""A simulator-free world for tests, benchmarks and the contract: :func:`synthetic_episode`.

A robot drives laps of a rounded square in a square arena with point landmarks: the true
trajectory, odometry corrupted by the nominal :class:`~ratslam2.core.setup.OdometryNoise`, and
range-bearing readings of the landmark map with the
:class:`~ratslam2.core.setup.LandmarkSensorSetup` noise, limits and field of view, all drawn from
one seeded generator. :func:`ratslam2.core.contract.check_estimator` runs estimators in it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ratslam2.core.angles import wrap_angle
from ratslam2.core.interface import LandmarkObservation, Odometry, Pose2, Step
from ratslam2.core.setup import CameraSetup, LandmarkSensorSetup, OdometryNoise, SensorSetup

__all__ = ["SyntheticEpisode", "synthetic_episode"]


@dataclass(frozen=True, eq=False)
class SyntheticEpisode:
    """A synthetic run: what the estimator sees (setup, start, steps) and the truth.

    ``truth`` has shape ``(n_steps, 3)``: the true pose after each step.
    """

    setup: SensorSetup
    initial_pose: Pose2
    steps: tuple[Step, ...]
    truth: np.ndarray


def synthetic_episode(
    n_steps: int = 60,
    seed: int = 0,
    *,
    arena: float = 10.0,
    n_landmarks: int = 12,
    speed: float = 0.2,
    odometry_noise: OdometryNoise | None = None,
    landmark_sensor: LandmarkSensorSetup | None = None,
    camera: CameraSetup | None = None,
    kidnap_at: int | None = None,
    kidnap_pose: Pose2 | None = None,
) -> SyntheticEpisode:
    """A robot driving laps of a rounded square in a square arena with point landmarks.

    Parameters
    ----------
    n_steps : int
        Number of steps (>= 1), one per second.
    seed : int
        Seeds the landmark layout and all noise (one ``numpy.random.Generator``).
    arena : float
        Side of the square arena ``[0, arena]^2`` in metres.
    n_landmarks : int
        Landmarks scattered uniformly in the arena (ids ``0 .. n_landmarks - 1``).
    speed : float
        Forward speed in m per step.
    odometry_noise, landmark_sensor, camera
        The nominal sensors (defaults: a few per cent odometry noise, a 4 m, 270 degree range-
        bearing sensor, a 16×12 camera). The noise actually applied equals the nominal noise.
    kidnap_at : int, optional
        Index of the step before which the robot is teleported to ``kidnap_pose``; that step
        carries no odometry for the jump.
    kidnap_pose : Pose2, optional
        Where the robot is put (default: the opposite corner of the loop, turned by pi).
    """
    if n_steps < 1:
        raise ValueError(f"n_steps must be >= 1, got {n_steps}")
    rng = np.random.default_rng(seed)
    noise = odometry_noise or OdometryNoise(0.005, 0.03, 0.003, 0.02, 0.01)
    sensor = landmark_sensor or LandmarkSensorSetup(4.0, 1.5 * math.pi, 0.05, 0.02)
    camera = camera or CameraSetup(16, 12, math.radians(90.0))
    lm = rng.uniform(0.05 * arena, 0.95 * arena, size=(n_landmarks, 2))
    setup = SensorSetup(
        dt=1.0,
        bounds=(0.0, 0.0, arena, arena),
        odometry_noise=noise,
        landmark_sensor=sensor,
        camera=camera,
        landmark_map={i: (float(p[0]), float(p[1])) for i, p in enumerate(lm)},
    )
    # A square loop with margin m, turning at the corners: straight runs, then a 90 degree arc.
    margin = 0.25 * arena
    side = arena - 2 * margin
    start = Pose2(margin, margin, 0.0)
    steps_per_side = max(1, int(round(side / speed)))
    turn_steps = 4
    pattern = [(speed, 0.0)] * steps_per_side + [(0.5 * speed, (math.pi / 2) / turn_steps)] * turn_steps
    pose = start
    steps: list[Step] = []
    truth = np.empty((n_steps, 3))
    for k in range(n_steps):
        dx, dth = pattern[k % len(pattern)]
        true_u = Odometry(dx, 0.0, dth)
        if kidnap_at is not None and k == kidnap_at:
            pose = kidnap_pose or Pose2(arena - margin, arena - margin, math.pi)
            measured = Odometry(0.0, 0.0, 0.0)
        else:
            pose = pose.compose(true_u)
            sig = noise.sigmas(dx, 0.0, dth)
            e = rng.normal(size=3) * sig
            measured = Odometry(dx + e[0], e[1], dth + e[2])
        truth[k] = pose.as_array()
        d = lm - truth[k, :2]
        rng_true = np.hypot(d[:, 0], d[:, 1])
        bearing_true = wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - truth[k, 2])
        visible = (rng_true < sensor.max_range) & (np.abs(bearing_true) <= sensor.field_of_view / 2)
        obs = []
        for i in np.flatnonzero(visible):
            r = rng_true[i] + sensor.range_sigma * rng.normal()
            b = bearing_true[i] + sensor.bearing_sigma * rng.normal()
            obs.append(LandmarkObservation(int(i), max(r, 1e-3), float(b)))
        steps.append(Step(float(k + 1), measured, None, tuple(obs)))
    return SyntheticEpisode(setup, start, tuple(steps), truth)
