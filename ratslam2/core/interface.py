"""The shared estimator interface: poses, odometry, observations, steps, estimates, the protocol.

Every estimator in the project (RatSLAM 2.0, the baselines, and any a user brings) consumes
:class:`Step` objects and returns :class:`Estimate` objects. The runner checks each step once
(:func:`validate_step`) and hands an estimator only the sensors it declares in ``uses``
(:func:`restrict_step`), so an estimator neither validates its input nor sees data it did not ask
for. A registered estimator class satisfies :class:`EstimatorFamily` (``name``, ``uses``,
``config_class``, ``presets``); its instances satisfy :class:`Estimator`. A run is fully described by
(estimator configuration, scenario spec, seed); what the robot's designer knows about the robot
(nominal sensor noise, sensor limits, the arena and, for map-based localisation, the landmark map)
reaches the estimator once, in :meth:`Estimator.reset`, as a :class:`~ratslam2.core.setup.SensorSetup`
(:mod:`ratslam2.core.setup`). Ground truth and scenario events never reach an estimator. The optional
belief read-outs are in :mod:`ratslam2.core.readouts`.

Units are metres, radians and seconds everywhere. Headings are wrapped to (-pi, pi].
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from ratslam2.core import se2
from ratslam2.core.angles import wrap_angle
from ratslam2.core.config import check_finite
from ratslam2.core.setup import SensorSetup

__all__ = [
    "Pose2",
    "Odometry",
    "LandmarkObservation",
    "RangeObservation",
    "Step",
    "Estimate",
    "Sensor",
    "Estimator",
    "EstimatorFamily",
    "NotResetError",
    "validate_step",
    "restrict_step",
]


class NotResetError(RuntimeError):
    """Raised by every estimator when ``step`` (or a state accessor) is called before ``reset``.

    The message is ``"<Class>.<method> called before reset"``; the contract suite checks it.
    """

    def __init__(self, owner: str, method: str = "step") -> None:
        super().__init__(f"{owner}.{method} called before reset")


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
    reading (the sensor withholds identities, or :func:`restrict_step` removed it for an
    estimator that uses :attr:`Sensor.ANONYMOUS_LANDMARKS`). ``range`` in metres (> 0);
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


class Sensor(str, Enum):
    """The kinds of data a :class:`Step` carries; an estimator's ``uses`` names a subset.

    ``LANDMARKS`` are the range-bearing readings as the sensor gives them (with identities where
    it has them); ``ANONYMOUS_LANDMARKS`` are the same readings with every ``id`` None, for an
    estimator that does its own data association. ``RANGES`` are range-only beacon readings
    (:class:`RangeObservation`).
    """

    ODOMETRY = "odometry"
    CAMERA = "camera"
    LANDMARKS = "landmarks"
    ANONYMOUS_LANDMARKS = "anonymous-landmarks"
    RANGES = "ranges"


@dataclass(frozen=True)
class Step:
    """What the robot perceives at one time step.

    Parameters
    ----------
    t : float
        Time in seconds.
    odometry : Odometry
        Motion since the previous step (never contains a kidnapping's jump).
    image : numpy.ndarray or None
        Camera image, shape ``(height, width, 3)``, dtype uint8; None where no camera was rendered.
    landmarks : tuple of LandmarkObservation
        Landmarks seen at this step (possibly none).
    ranges : tuple of RangeObservation
        Range-only beacon readings taken since the previous step (possibly none).
    """

    t: float
    odometry: Odometry
    image: np.ndarray | None = None
    landmarks: tuple[LandmarkObservation, ...] = ()
    ranges: tuple[RangeObservation, ...] = ()

    def __post_init__(self) -> None:
        _finite("Step", t=self.t)
        if not isinstance(self.odometry, Odometry):
            raise ValueError(f"Step.odometry must be an Odometry, got {type(self.odometry).__name__}")
        if self.image is not None:
            img = self.image
            if not isinstance(img, np.ndarray) or img.ndim != 3 or img.shape[2] != 3:
                shape = getattr(img, "shape", None)
                raise ValueError(f"Step.image must be an (height, width, 3) array, got shape {shape}")
            if img.dtype != np.uint8:
                raise ValueError(f"Step.image must have dtype uint8, got {img.dtype}")
        object.__setattr__(self, "landmarks", tuple(self.landmarks))
        for obs in self.landmarks:
            if not isinstance(obs, LandmarkObservation):
                raise ValueError(
                    f"Step.landmarks must hold LandmarkObservation, got {type(obs).__name__}"
                )
        object.__setattr__(self, "ranges", tuple(self.ranges))
        for obs in self.ranges:
            if not isinstance(obs, RangeObservation):
                raise ValueError(f"Step.ranges must hold RangeObservation, got {type(obs).__name__}")


def validate_step(step: object) -> Step:
    """Check that ``step`` is a well-formed :class:`Step`; raise ``ValueError`` naming the fault.

    The runner (and :func:`ratslam2.core.contract.check_estimator`) calls this once per step before an
    estimator sees it, so a malformed input (for instance a Step built with ``object.__new__`` to
    dodge validation, or NaN smuggled into the odometry) fails loudly; estimators need not call it.
    """
    if not isinstance(step, Step):
        raise ValueError(f"step must be a ratslam2.core.interface.Step, got {type(step).__name__}")
    odo = step.odometry
    if not isinstance(odo, Odometry):
        raise ValueError(f"Step.odometry must be an Odometry, got {type(odo).__name__}")
    _finite("Odometry", dx=odo.dx, dy=odo.dy, dtheta=odo.dtheta, dt=odo.dt)
    _finite("Step", t=step.t)
    return step


def restrict_step(step: Step, uses: frozenset[Sensor]) -> Step:
    """The step as an estimator that consumes ``uses`` is given it: other sensors' data removed.

    Without :attr:`Sensor.CAMERA` in ``uses`` the image is None. With :attr:`Sensor.LANDMARKS`
    the landmark readings are kept as they are; with :attr:`Sensor.ANONYMOUS_LANDMARKS` alone
    they are kept with their ids set to None; with neither they are empty. Without
    :attr:`Sensor.RANGES` the range readings are empty. Odometry is always
    kept (every step has it). The step itself is returned when nothing has to be removed.

    Parameters
    ----------
    step : Step
        A validated step.
    uses : frozenset of Sensor
        The estimator's ``uses``.
    """
    drop_image = step.image is not None and Sensor.CAMERA not in uses
    landmarks = step.landmarks
    if landmarks and Sensor.LANDMARKS not in uses:
        if Sensor.ANONYMOUS_LANDMARKS not in uses:
            landmarks = ()
        elif any(o.id is not None for o in landmarks):
            landmarks = tuple(replace(o, id=None) for o in landmarks)
    ranges = step.ranges if Sensor.RANGES in uses else ()
    if not drop_image and landmarks is step.landmarks and len(ranges) == len(step.ranges):
        return step
    return replace(step, image=None if drop_image else step.image, landmarks=landmarks, ranges=ranges)


@dataclass(frozen=True)
class Estimate:
    """An estimator's belief after a step.

    Parameters
    ----------
    pose : Pose2
        The point estimate (world frame).
    covariance : numpy.ndarray or None
        3×3 covariance of ``(x, y, theta)`` in the world frame, or None if the estimator has none.
    info : Mapping[str, float]
        What the estimator knows about itself, e.g. ``entropy``, ``relocalised`` (0/1),
        ``n_memories``. Values are numbers so they can be tabulated.
    associations : tuple of (int or None), or None
        For an estimator that does its own data association: one entry per landmark reading of
        the step it was given, in order: the landmark the reading was associated with (a
        ``SensorSetup.landmark_map`` id for map-based localisation, the estimator's own landmark
        index for SLAM), or None where the reading was dropped. None (the default) for an
        estimator that does not associate. The runner scores it against the true identities.
    """

    pose: Pose2
    covariance: np.ndarray | None = None
    info: Mapping[str, float] = field(default_factory=dict)
    associations: tuple[int | None, ...] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.pose, Pose2):
            raise ValueError(f"Estimate.pose must be a Pose2, got {type(self.pose).__name__}")
        if self.covariance is not None:
            cov = np.asarray(self.covariance, dtype=float)
            if cov.shape != (3, 3):
                raise ValueError(f"Estimate.covariance must be 3x3, got shape {cov.shape}")
            object.__setattr__(self, "covariance", cov)
        object.__setattr__(self, "info", dict(self.info))
        if self.associations is not None:
            assoc = tuple(self.associations)
            for a in assoc:
                if a is not None and (isinstance(a, bool) or not isinstance(a, (int, np.integer))):
                    raise ValueError(f"Estimate.associations must hold int or None, got {a!r}")
            object.__setattr__(self, "associations", tuple(None if a is None else int(a) for a in assoc))


@runtime_checkable
class Estimator(Protocol):
    """The protocol every estimator implements.

    The constructor only stores validated configuration; all state is made in :meth:`reset`, so
    one instance can be reset and replayed any number of times with identical results per seed.

    Attributes
    ----------
    name : str
        A short identifier used in tables (for example ``"ekf"``).
    uses : frozenset of Sensor
        The kinds of data the estimator consumes.
    """

    name: str
    uses: frozenset[Sensor]

    def reset(self, initial_pose: Pose2, seed: int | np.random.SeedSequence, setup: SensorSetup) -> None:
        """Start a new run at a known initial pose, seeding every random choice from ``seed``."""
        ...

    def step(self, step: Step) -> Estimate:
        """Consume one step and return the current estimate."""
        ...


@runtime_checkable
class EstimatorFamily(Protocol):
    """What the registry needs of an estimator class (built-in or a user's), checked on loading.

    Calling the class with one of its configurations (or with none, where ``config_class`` is
    None) makes a fresh, unreset :class:`Estimator`.

    Attributes
    ----------
    name : str
        The estimator's name; it labels the class's rows in tables unless a label is given.
    uses : frozenset of Sensor
        The sensors its default configuration's instances consume. An instance's own ``uses``
        may depend on its configuration (a preset that does its own data association uses
        :attr:`Sensor.ANONYMOUS_LANDMARKS`); the runner and the contract read the instance's.
    config_class : type or None
        The frozen configuration dataclass the constructor takes, or None for a class that takes
        no configuration (it is then built with no arguments and accepts no params).
    presets : Mapping[str, object]
        Named configurations (instances of ``config_class``); ``"default"`` among them unless
        empty. A preset is selected as ``NAME:PRESET``.

    :func:`ratslam2.core.contract.family_problems` says what a class lacks.
    """

    name: ClassVar[str]
    uses: ClassVar[frozenset[Sensor]]
    config_class: ClassVar[type | None]
    presets: ClassVar[Mapping[str, Any]]

    def __call__(self, *args: Any) -> Estimator: ...
