"""What the robot's designer knows of its sensors before a run: nominal noise, limits, the maps.

:class:`SensorSetup` gathers it: the nominal time step, the arena, the odometry's nominal noise
(:class:`OdometryNoise`), the landmark sensor (:class:`LandmarkSensorSetup`), the range-only
beacon sensor (:class:`RangeSensorSetup`), the camera (:class:`CameraSetup`), and the known
landmark and beacon positions. It reaches an estimator once, in ``reset``
(:meth:`ratslam2.core.interface.Estimator.reset`); the truth never does.

Units are metres, radians and seconds everywhere.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ratslam2.core.config import check_finite, check_positive
from ratslam2.core.measurements import Odometry
from ratslam2.core.panorama import full_circle

__all__ = [
    "OdometryNoise",
    "LandmarkSensorSetup",
    "RangeSensorSetup",
    "CameraSetup",
    "SensorSetup",
]


@dataclass(frozen=True)
class OdometryNoise:
    """Nominal odometry noise: independent Gaussian errors on each robot-frame increment.

    Standard deviations per step (all >= 0):

    .. math::

        \\sigma_{x} = \\sigma_{y} = a_{xy} + b_{xy} d, \\qquad
        \\sigma_{\\theta} = a_{\\theta} + b_{\\theta} |\\Delta\\theta| + c_{\\theta} d

    where :math:`d = \\sqrt{dx^2 + dy^2}` is the distance travelled in the step.
    """

    translation_floor: float = 0.0  # a_xy, m per step
    translation_fraction: float = 0.0  # b_xy, m per metre travelled
    rotation_floor: float = 0.0  # a_theta, rad per step
    rotation_fraction: float = 0.0  # b_theta, rad per radian turned
    rotation_per_metre: float = 0.0  # c_theta, rad per metre travelled

    def __post_init__(self) -> None:
        for name in (
            "translation_floor",
            "translation_fraction",
            "rotation_floor",
            "rotation_fraction",
            "rotation_per_metre",
        ):
            check_positive("OdometryNoise", name, getattr(self, name), allow_zero=True)

    def sigmas(self, dx: float, dy: float, dtheta: float) -> np.ndarray:
        """Standard deviations ``[sigma_x, sigma_y, sigma_theta]`` for one increment."""
        d = math.hypot(dx, dy)
        s_xy = self.translation_floor + self.translation_fraction * d
        s_th = self.rotation_floor + self.rotation_fraction * abs(dtheta) + self.rotation_per_metre * d
        return np.array([s_xy, s_xy, s_th], dtype=float)

    def covariance(self, odometry: Odometry) -> np.ndarray:
        """Diagonal 3×3 covariance of an odometry reading (robot frame)."""
        return np.diag(self.sigmas(odometry.dx, odometry.dy, odometry.dtheta) ** 2)


@dataclass(frozen=True)
class LandmarkSensorSetup:
    """Nominal range-bearing landmark sensor: limits, Gaussian noise, whether it gives identities.

    ``identities`` is False when the sensor withholds landmark identities (every reading's
    ``id`` is None); an estimator that needs known association then refuses to reset.
    """

    max_range: float  # m
    field_of_view: float  # rad, full angle, centred on the heading
    range_sigma: float  # m
    bearing_sigma: float  # rad
    identities: bool = True  # the readings carry the landmark's id


@dataclass(frozen=True)
class RangeSensorSetup:
    """Nominal range-only beacon sensor: Gaussian noise, constant offset, reach.

    A reading is modelled as ``true distance + range_bias + N(0, range_sigma^2)``, with occasional
    outliers that the nominal model does not describe (estimators that expect them use robust
    kernels or gates).
    """

    range_sigma: float  # m, standard deviation of a reading
    max_range: float  # m, no reading beyond it
    range_bias: float = 0.0  # m, constant offset of every reading (calibrated)

    def __post_init__(self) -> None:
        check_positive("RangeSensorSetup", "range_sigma", self.range_sigma)
        check_positive("RangeSensorSetup", "max_range", self.max_range)
        check_finite("RangeSensorSetup", "range_bias", self.range_bias)


@dataclass(frozen=True)
class CameraSetup:
    """The camera: image size in pixels and horizontal field of view (rad); ``2 pi`` for a
    panorama (columns spread evenly over 360 degrees, the centre column straight ahead, columns
    left of centre to the robot's left, wrapping round at the edges)."""

    width: int
    height: int
    field_of_view: float

    @property
    def panoramic(self) -> bool:
        """Whether the image is a 360-degree panorama (:func:`ratslam2.core.panorama.full_circle`)."""
        return full_circle(self.field_of_view)


@dataclass(frozen=True)
class SensorSetup:
    """What the robot's designer knows before a run; handed to :meth:`Estimator.reset`.

    Parameters
    ----------
    dt : float
        Nominal time between steps (s).
    bounds : tuple of float
        The arena ``(x_min, y_min, x_max, y_max)`` in metres.
    odometry_noise : OdometryNoise
        The odometry's nominal noise (an estimator may read it, never the truth).
    landmark_sensor : LandmarkSensorSetup or None
        The landmark sensor, or None if the robot has none.
    camera : CameraSetup or None
        The camera, or None if the robot has none.
    landmark_map : Mapping[int, tuple[float, float]]
        Known landmark positions (m) for map-based localisation; SLAM estimators ignore it.
    range_sensor : RangeSensorSetup or None
        The range-only beacon sensor, or None if the robot has none.
    beacon_map : Mapping[int, tuple[float, float]]
        Surveyed beacon positions (m) for map-based range localisation; SLAM estimators ignore it.
    """

    dt: float
    bounds: tuple[float, float, float, float]
    odometry_noise: OdometryNoise = field(default_factory=OdometryNoise)
    landmark_sensor: LandmarkSensorSetup | None = None
    camera: CameraSetup | None = None
    landmark_map: Mapping[int, tuple[float, float]] = field(default_factory=dict)
    range_sensor: RangeSensorSetup | None = None
    beacon_map: Mapping[int, tuple[float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_positive("SensorSetup", "dt", self.dt)
        object.__setattr__(self, "dt", float(self.dt))
        x0, y0, x1, y1 = (float(v) for v in self.bounds)
        if not (x1 > x0 and y1 > y0):
            raise ValueError(f"SensorSetup.bounds must be (x_min, y_min, x_max, y_max), got {self.bounds}")
        object.__setattr__(self, "bounds", (x0, y0, x1, y1))
        object.__setattr__(
            self,
            "landmark_map",
            {int(k): (float(v[0]), float(v[1])) for k, v in self.landmark_map.items()},
        )
        object.__setattr__(
            self,
            "beacon_map",
            {int(k): (float(v[0]), float(v[1])) for k, v in self.beacon_map.items()},
        )
