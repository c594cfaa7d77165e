"""A synthetic camera world for the relocalisation tests: a square circuit whose views are a
texture per 0.5 m cell and heading quadrant, with optional look-alike cells (no PyBullet)."""

from __future__ import annotations

import math

import numpy as np

from ratslam2.core.interface import Odometry, Pose2, Step
from ratslam2.core.setup import CameraSetup, OdometryNoise, SensorSetup

SIDE = 6.0  # m, the circuit's side
SPEED = 0.1  # m per step
CELL = 0.5  # m
H, W = 24, 32


def circuit(n: int, start: float = 0.0) -> np.ndarray:
    """True poses (n, 3) along the square circuit [1, 1 + SIDE]^2, anticlockwise, from arc
    length ``start``; corners turn in one step."""
    out = np.empty((n, 3))
    for i in range(n):
        s = (start + SPEED * (i + 1)) % (4 * SIDE)
        side, d = int(s // SIDE), s % SIDE
        x, y = [(1 + d, 1), (1 + SIDE, 1 + d), (1 + SIDE - d, 1 + SIDE), (1, 1 + SIDE - d)][side]
        out[i] = (x, y, side * math.pi / 2)
    return out


def texture(key: tuple, aliases: dict) -> np.ndarray:
    """The image of a (cell x, cell y, quadrant) key; an aliased key looks like another."""
    key = aliases.get(key, key)
    rng = np.random.default_rng(abs(hash(key)) % (2 ** 32))
    return rng.integers(0, 256, (H, W, 3), dtype=np.uint8)


def view(pose: np.ndarray, aliases: dict) -> np.ndarray:
    q = int(round(pose[2] / (math.pi / 2))) % 4
    return texture((int(pose[0] // CELL), int(pose[1] // CELL), q), aliases)


def steps(truth: np.ndarray, start: Pose2, aliases: dict, rng: np.random.Generator,
          noise: float = 0.002, jumps: dict | None = None) -> list[Step]:
    """The steps a robot driving ``truth`` perceives: odometry between consecutive true poses,
    with ``noise``; across a kidnap (``jumps``: step -> the pose the robot was put at before
    that step) the odometry is the motion from there, the jump itself unsensed."""
    jumps = jumps or {}
    prev = start
    out = []
    for i, p in enumerate(truth):
        here = Pose2(*p)
        base = jumps.get(i, prev)
        o = base.between(here)
        out.append(Step(t=float(i + 1), odometry=Odometry(o.dx + rng.normal(0, noise), o.dy + rng.normal(0, noise),
                                                           o.dtheta + rng.normal(0, noise)),
                        image=view(p, aliases)))
        prev = here
    return out


def setup() -> SensorSetup:
    return SensorSetup(dt=1.0, bounds=(0.0, 0.0, 2 + SIDE, 2 + SIDE),
                       odometry_noise=OdometryNoise(translation_floor=0.003, rotation_floor=0.003),
                       camera=CameraSetup(width=W, height=H, field_of_view=math.radians(90)))
