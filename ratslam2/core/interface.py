"""The estimator contract: steps, estimates, the sensors, the protocols an estimator implements.

Every estimator in the project (RatSLAM 2.0, the baselines, and any a user brings) consumes
:class:`Step` objects and returns :class:`Estimate` objects. A step validates itself once, when it
is built (:meth:`Step.__post_init__`; its poses and readings are the self-validating values of
:mod:`ratslam2.core.measurements`, re-exported here), and the runner hands an estimator only the
sensors it declares in ``uses`` (:func:`restrict_step`), so an estimator neither validates its
input nor sees data it did not ask for. A registered estimator class satisfies
:class:`EstimatorFamily` (``name``, ``uses``, ``config_class``, ``presets``); its instances satisfy
:class:`Estimator`. A run is fully described by (estimator configuration, scenario spec, seed);
what the robot's designer knows about the robot (nominal sensor noise, sensor limits, the arena
and, for map-based localisation, the landmark map) reaches the estimator once, in
:meth:`Estimator.reset`, as a :class:`~ratslam2.core.setup.SensorSetup`. Ground truth and
scenario events never reach an estimator.

What the framework reads of an estimator beyond ``name``, ``uses``, ``reset`` and ``step`` is
declared here too: the optional ``association_ids`` attribute (:data:`ASSOCIATION_IDS`), the
optional read-outs (:class:`BeaconReadout` here, ``belief()`` in :mod:`ratslam2.core.readouts`)
and the ``Estimate.info`` keys it interprets (:data:`INFO_KEYS`);
:func:`ratslam2.core.contract.check_estimator` checks each.

Units are metres, radians and seconds everywhere. Headings are wrapped to (-pi, pi].
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from ratslam2.core.config import check_finite
from ratslam2.core.measurements import LandmarkObservation, Odometry, Pose2, RangeObservation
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
    "restrict_step",
    "ASSOCIATION_IDS",
    "InfoKey",
    "INFO_KEYS",
    "info_flag",
]


class NotResetError(RuntimeError):
    """Raised by every estimator when ``step`` (or a state accessor) is called before ``reset``.

    The message is ``"<Class>.<method> called before reset"``; the contract suite checks it.
    """

    def __init__(self, owner: str, method: str = "step") -> None:
        super().__init__(f"{owner}.{method} called before reset")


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
        check_finite("Step", "t", self.t)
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


def restrict_step(step: Step, uses: frozenset[Sensor]) -> Step:
    """The step as an estimator that consumes ``uses`` is given it: other sensors' data removed.

    Without :attr:`Sensor.CAMERA` in ``uses`` the image is None. With :attr:`Sensor.LANDMARKS`
    the landmark readings are kept as they are; with :attr:`Sensor.ANONYMOUS_LANDMARKS` alone
    they are kept with their ids set to None; with neither they are empty. Without
    :attr:`Sensor.RANGES` the range readings are empty. Odometry is always
    kept (every step has it). The step itself is returned when nothing has to be removed, else a
    copy with the data removed (not validated again: the step was, when it was built).

    Parameters
    ----------
    step : Step
        A step (valid: it validated itself when built).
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
    # The step validated itself when built and removing data keeps it valid: a copy, not a rebuild.
    out = copy.copy(step)
    object.__setattr__(out, "image", None if drop_image else step.image)
    object.__setattr__(out, "landmarks", landmarks)
    object.__setattr__(out, "ranges", ranges)
    return out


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


#: The values of an estimator's optional ``association_ids`` attribute: what the indices in its
#: ``Estimate.associations`` name. ``"map"``: ids of ``SensorSetup.landmark_map`` (map-based
#: localisation; scored against the true ids); ``"own"`` (the default when the attribute is
#: absent): the estimator's own landmark indices (SLAM; scored by whether readings of one true
#: landmark share one index).
ASSOCIATION_IDS: frozenset[str] = frozenset({"map", "own"})

@dataclass(frozen=True)
class InfoKey:
    """An ``Estimate.info`` key the framework reads, and the values it accepts.

    Parameters
    ----------
    name : str
        The key.
    meaning : str
        What the value says (one sentence).
    flag : bool
        Whether the value is a 0/1 flag (otherwise any finite number).
    readers : tuple of str
        The modules that read it (documentation).
    """

    name: str
    meaning: str
    flag: bool
    readers: tuple[str, ...]

    def problem(self, value: object) -> str | None:
        """Why ``value`` is not an accepted value of this key, or None when it is."""
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            return f"info[{self.name!r}] must be a number, got {value!r}"
        if self.flag and float(value) not in (0.0, 1.0):
            return f"info[{self.name!r}] must be 0 or 1 ({self.meaning}), got {value!r}"
        if not np.isfinite(float(value)):
            return f"info[{self.name!r}] must be finite, got {value!r}"
        return None


#: Every ``Estimate.info`` key that the framework (scoring, the experiments) interprets. An
#: estimator writes any other numeric keys it likes (they become ``info_<key>`` columns of a
#: run's trajectory table); these it writes only with the meaning given here.
INFO_KEYS: Mapping[str, InfoKey] = {
    k.name: k for k in (
        InfoKey("relocalised", "1 at a step where the estimator gave up its track for a place it "
                "recognised (a kidnap recovery), else 0; an estimator that never relocalises omits it",
                flag=True, readers=("analysis.evaluate.scoring", "analysis.experiments.closure",
                                    "analysis.experiments.slam")),
        InfoKey("familiarity", "how familiar the view is to the estimator's memory, in [-1, 1] "
                "(RatSLAM 2.0's grid loop: the centred cosine similarity of the view and the view "
                "recalled back from it)",
                flag=False, readers=("analysis.experiments.slam",)),
    )
}


def info_flag(info: Mapping[str, float], key: str) -> float:
    """The value of a declared 0/1 ``info`` key, NaN where the estimator did not write it.

    Raises ``KeyError`` naming the key when ``key`` is not one of :data:`INFO_KEYS` (the framework
    reads only declared keys).
    """
    if key not in INFO_KEYS:
        raise KeyError(f"info key {key!r} is not declared in ratslam2.core.interface.INFO_KEYS "
                       f"({', '.join(sorted(INFO_KEYS))})")
    return float(info.get(key, np.nan))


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

    Optional attributes and methods, read by the framework where present (not part of the
    runtime protocol check; :func:`ratslam2.core.contract.check_estimator` checks each one an
    estimator has):

    ``association_ids`` : str
        One of :data:`ASSOCIATION_IDS`: what its ``Estimate.associations`` indices name (the
        runner reads it; absent means ``"own"``).
    ``belief()``
        A belief read-out (:class:`ratslam2.core.readouts.BeliefReadout`; the runner records it
        with ``--record-belief``).
    ``beacon_estimates()``
        Estimated beacon positions (:class:`ratslam2.core.readouts.BeaconReadout`; the plaza
        experiment reads it).
    ``final_trajectory()``
        The estimator's estimate, at the end of a run, of the pose at every step
        (:class:`ratslam2.core.readouts.TrajectoryReadout`: mapping beside tracking).

    ``Estimate.info`` keys the framework interprets are :data:`INFO_KEYS`.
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
