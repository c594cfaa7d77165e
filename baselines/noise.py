"""The noise the EKF, the particle filter and the factor graph assume: :class:`NoiseConfig`.

:class:`NoiseConfig` is the one noise section of the three baselines' configurations: how each
turns the sensors' nominal noise (:class:`~ratslam2.core.setup.OdometryNoise`,
:class:`~ratslam2.core.setup.LandmarkSensorSetup`) into the noise its model assumes; the motion
part is :func:`odometry_sigmas`. The models those noises enter are
:func:`ratslam2.core.se2.compose` (motion) and :mod:`baselines.range_bearing` (landmark readings).

References
----------
S. Thrun, W. Burgard, D. Fox, *Probabilistic Robotics*, MIT Press 2005: Sec. 5.4 (odometry
motion model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ratslam2.core.config import require_positive
from ratslam2.core.setup import LandmarkSensorSetup, OdometryNoise

__all__ = ["NoiseConfig", "odometry_sigmas"]

#: Smallest nominal range (m) and bearing (rad) sigma used, so a noise-free sensor setup never
#: makes a singular measurement covariance.
_MIN_SENSOR_SIGMA = 1e-6


@dataclass(frozen=True)
class NoiseConfig:
    """The noise a baseline assumes, derived from the sensors' nominal noise (the ``noise`` section).

    The motion noise is the nominal odometry model scaled, plus slip proportional to the angle
    turned, bounded below (:func:`odometry_sigmas`); the measurement noise is the nominal range and
    bearing sigma scaled. The defaults (ours) are a scale of 3 on the nominal odometry sigmas plus
    0.4 m and 0.6 rad of sigma per radian turned: on the physics scenarios the odometry error while
    turning is far above the nominal model (wheel slip it has no term for), and these values were
    picked by a grid search of EKF ATE and NEES on ``square-loop`` and ``long-tour`` and checked for
    MCL and the factor graph. ``motion_noise_scale=1`` with no turn terms is the nominal model.

    Parameters
    ----------
    motion_noise_scale : float
        Factor on the nominal odometry sigmas (dimensionless, > 0; ours, tuned).
    measurement_noise_scale : float
        Factor on the nominal range and bearing sigmas (dimensionless, > 0; ours).
    min_translation_sigma : float
        Floor of the translation sigma (m per step, > 0; ours): keeps the covariance regular.
    min_rotation_sigma : float
        Floor of the heading sigma (rad per step, > 0; ours).
    turn_translation_sigma : float
        Slip added to the translation sigma (m per rad turned, >= 0; ours, tuned).
    turn_rotation_sigma : float
        Slip added to the heading sigma (rad per rad turned, >= 0; ours, tuned).
    """

    motion_noise_scale: float = 3.0
    measurement_noise_scale: float = 1.0
    min_translation_sigma: float = 1e-3
    min_rotation_sigma: float = 1e-3
    turn_translation_sigma: float = 0.4
    turn_rotation_sigma: float = 0.6

    def __post_init__(self) -> None:
        require_positive("NoiseConfig", self, (
            "motion_noise_scale", "measurement_noise_scale", "min_translation_sigma",
            "min_rotation_sigma"))
        require_positive(
            "NoiseConfig", self, ("turn_translation_sigma", "turn_rotation_sigma"), allow_zero=True
        )

    def motion_sigmas(self, nominal: OdometryNoise, odometry) -> np.ndarray:
        """``(sigma_x, sigma_y, sigma_theta)`` assumed for one increment; see :func:`odometry_sigmas`."""
        return odometry_sigmas(
            nominal, odometry, self.motion_noise_scale, self.min_translation_sigma,
            self.min_rotation_sigma, self.turn_translation_sigma, self.turn_rotation_sigma,
        )

    def measurement_sigmas(self, sensor: LandmarkSensorSetup) -> np.ndarray:
        """``(sigma_range (m), sigma_bearing (rad))`` assumed for one reading, shape (2,)."""
        nominal = np.array([max(sensor.range_sigma, _MIN_SENSOR_SIGMA),
                            max(sensor.bearing_sigma, _MIN_SENSOR_SIGMA)])
        return nominal * self.measurement_noise_scale


def odometry_sigmas(
    noise,
    odometry,
    scale: float,
    floor_translation: float,
    floor_rotation: float,
    turn_translation: float = 0.0,
    turn_rotation: float = 0.0,
):
    r"""Motion noise standard deviations ``(sigma_x, sigma_y, sigma_theta)`` for one increment.

    .. math::

        \sigma_{xy} = \max(s\,\sigma^{nom}_{xy} + c_{xy}|\Delta\theta|,\ f_{xy}),\qquad
        \sigma_{\theta} = \max(s\,\sigma^{nom}_{\theta} + c_{\theta}|\Delta\theta|,\ f_{\theta})

    The nominal model of :class:`ratslam2.core.setup.OdometryNoise` times ``scale`` (s), plus
    slip terms proportional to the angle turned (wheels slip most when the robot turns on the
    spot, which the nominal model does not describe), bounded below by the floors so that a
    noise-free nominal model never yields a singular covariance.

    Parameters
    ----------
    noise : OdometryNoise
    odometry : array_like, shape (3,)
    scale : float
        s, dimensionless.
    floor_translation, floor_rotation : float
        f_xy (m), f_theta (rad).
    turn_translation, turn_rotation : float
        c_xy (m per rad turned), c_theta (rad per rad turned).
    """
    u = np.asarray(odometry, dtype=float)
    turn = abs(float(u[2]))
    s = noise.sigmas(u[0], u[1], u[2]) * scale
    s = s + turn * np.array([turn_translation, turn_translation, turn_rotation])
    return np.maximum(s, np.array([floor_translation, floor_translation, floor_rotation]))
