"""A tiny hand-made Episode (no PyBullet) for the runner and compare tests."""

from __future__ import annotations

import numpy as np

from ratslam2.core.interface import Pose2
from ratslam2.core.setup import OdometryNoise, SensorSetup
from scenarios.episode import Episode, Kidnap


def make_episode(n: int = 40, kidnap_step: int | None = 25, seed: int = 0, noise: float = 0.01,
                 name: str = "synthetic") -> Episode:
    """A loop driven at 0.1 m/step with noisy odometry and (optionally) a kidnap to the start."""
    rng = np.random.default_rng(seed)
    true_inc = np.column_stack([np.full(n, 0.1), np.zeros(n), np.full(n, 0.08)])
    odo = np.column_stack([true_inc + rng.normal(0, noise, (n, 3)), np.full(n, 0.1)])
    start = Pose2(1.0, 1.0, 0.0)
    truth = np.empty((n, 3))
    pose = start
    kidnaps = ()
    for i in range(n):
        if kidnap_step is not None and i == kidnap_step:
            pose = start  # moved back to the start, no odometry for the jump
            kidnaps = (Kidnap(i, start),)
        pose = Pose2(*(pose.as_array())).compose(_odo(true_inc[i]))
        truth[i] = pose.as_array()
    return Episode(
        scenario=name,
        spec_hash=f"{name}-{seed}-{n}",
        seed=seed,
        spec={"name": name},
        setup=SensorSetup(dt=0.1, bounds=(0.0, 0.0, 5.0, 5.0),
                          odometry_noise=OdometryNoise(translation_floor=noise, rotation_floor=noise)),
        initial_pose=start,
        times=0.1 * np.arange(1, n + 1),
        odometry=odo,
        truth=truth,
        kidnaps=kidnaps,
    )


def _odo(row):
    from ratslam2.core.interface import Odometry

    return Odometry(float(row[0]), float(row[1]), float(row[2]))


class ExplodingEstimator:
    """A user's estimator whose step fails at step 3 (for the runner's error handling)."""

    name = "exploding"
    uses = frozenset()
    config_class = None
    presets = {}

    def reset(self, initial_pose, seed, setup):
        self._n = 0
        self._pose = initial_pose

    def step(self, step):
        from ratslam2.core.interface import Estimate

        self._n += 1
        if self._n > 3:
            raise ZeroDivisionError("boom")
        return Estimate(self._pose)


class SlowOdometry:
    """Dead reckoning that takes ``delay`` seconds a step (for concurrency tests)."""

    name = "slow-odometry"
    uses = frozenset()
    config_class = None
    presets: dict = {}
    delay = 0.002

    def reset(self, initial_pose, seed, setup):
        self._pose = initial_pose

    def step(self, step):
        import time

        from ratslam2.core.interface import Estimate

        time.sleep(self.delay)
        self._pose = self._pose.compose(step.odometry)
        return Estimate(self._pose)


class ExitingEstimator:
    """A user's estimator that calls ``sys.exit(3)`` in its second step."""

    name = "exiting"
    uses = frozenset()
    config_class = None
    presets: dict = {}

    def reset(self, initial_pose, seed, setup):
        self._n = 0
        self._pose = initial_pose

    def step(self, step):
        import sys

        from ratslam2.core.interface import Estimate

        self._n += 1
        if self._n == 2:
            sys.exit(3)
        return Estimate(self._pose)
