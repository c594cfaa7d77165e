"""Dead reckoning: integrate the odometry from the known start pose, nothing else.

The floor every other estimator must beat. The pose is the composition of the robot-frame
increments, :math:`x_{k} = x_{k-1} \\oplus u_k`; optionally the covariance is propagated to first
order with the robot's nominal odometry noise (from :class:`ratslam2.core.setup.SensorSetup`), so
a user can see how fast the belief should widen. Dead reckoning never uses observations, so it
cannot notice or recover from a kidnapping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ratslam2.core import se2
from ratslam2.core.config import check_bool, estimator_config, require_positive
from ratslam2.core.interface import (
    Estimate,
    NotResetError,
    Pose2,
    Sensor,
    Step,
)
from ratslam2.core.setup import OdometryNoise, SensorSetup

__all__ = ["DeadReckoningConfig", "DeadReckoning", "compose_covariance"]


@dataclass(frozen=True)
class DeadReckoningConfig:
    """Configuration of :class:`DeadReckoning`.

    Parameters
    ----------
    propagate_covariance : bool
        Propagate a first-order covariance with the nominal odometry noise (else report None).
    initial_sigma_xy : float
        Standard deviation of the start position (m, >= 0); 0 because the start pose is known.
    initial_sigma_theta : float
        Standard deviation of the start heading (rad, >= 0).
    """

    propagate_covariance: bool = True
    initial_sigma_xy: float = 0.0  # m
    initial_sigma_theta: float = 0.0  # rad

    def __post_init__(self) -> None:
        check_bool("DeadReckoningConfig", "propagate_covariance", self.propagate_covariance)
        require_positive(
            "DeadReckoningConfig", self, ("initial_sigma_xy", "initial_sigma_theta"), allow_zero=True
        )


def compose_covariance(
    theta: float, covariance: np.ndarray, odometry: np.ndarray, odometry_covariance: np.ndarray
) -> np.ndarray:
    """First-order covariance of ``pose ⊕ odometry`` (world frame).

    .. math::

        P' = F P F^T + G Q G^T

    with :math:`F` and :math:`G` the Jacobians of the composition with respect to the pose and the
    increment (:func:`ratslam2.core.se2.jacobian_compose_pose`,
    :func:`ratslam2.core.se2.jacobian_compose_increment`), at the pose before the increment.

    Parameters
    ----------
    theta : float
        Heading before the increment (rad).
    covariance : numpy.ndarray, shape (3, 3)
        Covariance ``P`` of the pose before the increment.
    odometry : numpy.ndarray, shape (3,)
        The increment ``dx, dy, dtheta`` (robot frame).
    odometry_covariance : numpy.ndarray, shape (3, 3)
        Covariance ``Q`` of the increment (robot frame).

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        The propagated covariance, symmetrised.
    """
    pose = np.array([0.0, 0.0, float(theta)])
    F = se2.jacobian_compose_pose(pose, np.asarray(odometry, dtype=float))
    G = se2.jacobian_compose_increment(pose)
    out = F @ covariance @ F.T + G @ odometry_covariance @ G.T
    return 0.5 * (out + out.T)


class DeadReckoning:
    """Dead reckoning: integrates odometry from the known start pose; cannot recover from a kidnap.

    Implements :class:`ratslam2.core.interface.Estimator`; ``info`` reports ``distance_m`` (path
    length integrated so far) and ``turned_rad`` (total absolute rotation).
    """

    config_class = DeadReckoningConfig
    presets = {
        "default": DeadReckoningConfig(),
        "no-covariance": DeadReckoningConfig(propagate_covariance=False),
    }
    name = "odometry"
    uses = frozenset({Sensor.ODOMETRY})

    def __init__(self, config: DeadReckoningConfig | None = None) -> None:
        self.config = config = estimator_config("DeadReckoning", DeadReckoningConfig, config)

    def reset(self, initial_pose: Pose2, seed, setup: SensorSetup) -> None:
        """Start at ``initial_pose``; ``seed`` is unused (dead reckoning makes no random choice)."""
        if not isinstance(initial_pose, Pose2):
            raise ValueError(f"initial_pose must be a Pose2, got {type(initial_pose).__name__}")
        cfg = self.config
        self._pose = initial_pose
        self._noise = setup.odometry_noise if setup is not None else OdometryNoise()
        self._cov = np.diag(
            [cfg.initial_sigma_xy**2, cfg.initial_sigma_xy**2, cfg.initial_sigma_theta**2]
        ).astype(float)
        self._distance = 0.0
        self._turned = 0.0

    def step(self, step: Step) -> Estimate:
        if not hasattr(self, "_pose"):
            raise NotResetError("DeadReckoning")
        odo = step.odometry
        if self.config.propagate_covariance:
            self._cov = compose_covariance(
                self._pose.theta, self._cov, odo.as_array(), self._noise.covariance(odo)
            )
        self._pose = self._pose.compose(odo)
        self._distance += math.hypot(odo.dx, odo.dy)
        self._turned += abs(odo.dtheta)
        return Estimate(
            pose=self._pose,
            covariance=self._cov.copy() if self.config.propagate_covariance else None,
            info={"distance_m": self._distance, "turned_rad": self._turned},
        )
