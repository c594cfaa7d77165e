"""The measurements and poses an estimator exchanges: poses, odometry, landmark and range readings.

Each is a small frozen dataclass that validates itself when built (finite numbers, positive
ranges and time steps) and stores plain floats, so a value that exists is well formed. The step
that carries them and the estimator protocol are in :mod:`ratslam2.core.interface`, which
re-exports these names.

Units are metres, radians and seconds everywhere. Headings are wrapped to (-pi, pi].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ratslam2.core import se2
from ratslam2.core.angles import wrap_angle
from ratslam2.core.config import check_finite

__all__ = ["Pose2", "Odometry", "LandmarkObservation", "RangeObservation"]


def _finite(owner: str, **values: float) -> None:
    for name, value in values.items():
        check_finite(owner, name, value)


@dataclass(frozen=True)
class Pose2:
    """A planar pose: position (m) and heading (rad, wrapped to (-pi, pi]) in the world frame."""

    x: float
    y: float
    theta: float

    def __post_init__(self) -> None:
        _finite("Pose2", x=self.x, y=self.y, theta=self.theta)
        object.__setattr__(self, "x", float(self.x))
        object.__setattr__(self, "y", float(self.y))
        object.__setattr__(self, "theta", wrap_angle(self.theta))

    def compose(self, odometry: Odometry) -> Pose2:
        """Apply a robot-frame increment: ``self ⊕ (dx, dy, dtheta)`` (:func:`ratslam2.core.se2.compose`)."""
        return Pose2.from_array(se2.compose(self.as_array(), odometry.as_array()))

    def between(self, other: Pose2) -> Odometry:
        """The robot-frame increment that takes ``self`` to ``other`` (:func:`ratslam2.core.se2.between`).

        ``dt`` is the nominal 1 s.
        """
        dx, dy, dtheta = se2.between(self.as_array(), other.as_array())
        return Odometry(dx, dy, dtheta, 1.0)

    def as_array(self) -> np.ndarray:
        """``[x, y, theta]`` as a float64 array."""
        return np.array([self.x, self.y, self.theta], dtype=float)

    @classmethod
    def from_array(cls, values) -> Pose2:
        x, y, theta = (float(v) for v in np.asarray(values, dtype=float).reshape(3))
        return cls(x, y, theta)


@dataclass(frozen=True)
class Odometry:
    """Motion since the previous step, in the robot frame of the previous pose.

    ``dx`` forward (m), ``dy`` to the left (m), ``dtheta`` counter-clockwise (rad), over ``dt`` (s).
    """

    dx: float
    dy: float
    dtheta: float
    dt: float = 1.0

    def __post_init__(self) -> None:
        _finite("Odometry", dx=self.dx, dy=self.dy, dtheta=self.dtheta, dt=self.dt)
        if self.dt <= 0:
            raise ValueError(f"Odometry.dt must be > 0 s, got {self.dt!r}")
        for name in ("dx", "dy", "dtheta", "dt"):
            object.__setattr__(self, name, float(getattr(self, name)))

    def as_array(self) -> np.ndarray:
        """``[dx, dy, dtheta]`` as a float64 array."""
        return np.array([self.dx, self.dy, self.dtheta], dtype=float)


@dataclass(frozen=True)
class LandmarkObservation:
    """A range-bearing reading of a landmark, with its identity or without one.

    ``id`` is the landmark's identity (known data association), or None for an anonymous
    reading (the sensor withholds identities, or
    :func:`ratslam2.core.interface.restrict_step` removed it for an estimator that uses
    :attr:`ratslam2.core.interface.Sensor.ANONYMOUS_LANDMARKS`). ``range`` in metres (> 0);
    ``bearing`` in radians, counter-clockwise from the robot's heading.
    """

    id: int | None
    range: float
    bearing: float

    def __post_init__(self) -> None:
        _finite("LandmarkObservation", range=self.range, bearing=self.bearing)
        if self.range <= 0:
            raise ValueError(f"LandmarkObservation.range must be > 0 m, got {self.range!r}")
        if self.id is not None:
            object.__setattr__(self, "id", int(self.id))
        object.__setattr__(self, "range", float(self.range))
        object.__setattr__(self, "bearing", wrap_angle(self.bearing))


@dataclass(frozen=True)
class RangeObservation:
    """A range-only reading of a beacon (a radio ranging node): distance, no bearing.

    ``id`` is the beacon's identity, or None where the sensor does not give it; ``range`` is
    the measured distance in metres (finite, > 0).
    """

    id: int | None
    range: float

    def __post_init__(self) -> None:
        _finite("RangeObservation", range=self.range)
        if self.range <= 0:
            raise ValueError(f"RangeObservation.range must be > 0 m, got {self.range!r}")
        if self.id is not None:
            object.__setattr__(self, "id", int(self.id))
        object.__setattr__(self, "range", float(self.range))
