"""Range-only SLAM with a factor graph solved incrementally by GTSAM's iSAM2.

Poses ``X(k)`` are linked by ``BetweenFactorPose2`` odometry factors and beacons ``L(j)`` by
``gtsam.RangeFactor2D`` range factors (robust noise models, since real range logs carry outlier
readings); a prior holds the known start. Beacon positions are unknown. Two initialisations:

- ``trilaterate`` (ours, the default): a beacon's readings are gathered, with the estimated
  position at each, until :class:`~baselines.range_models.BeaconInitialiser` can trilaterate
  it; the beacon then enters the graph at that position together with all its gathered
  readings' factors (on the past poses they were read from). The graph is updated every step;
  readings are bias-corrected and weighted by the nominal sensor noise.
- ``reference``: the setting of GTSAM's ``RangeISAMExample_plaza2`` (written from its
  description): every beacon starts at a draw from N(0, 1) m around the origin; factors
  accumulate until more than ``min_ranges`` readings, then one Levenberg-Marquardt batch
  solves them and iSAM2 takes over, updated whenever more than ``update_every`` new readings
  arrived; after the first ``min_ranges`` readings one whose error against the current
  estimates exceeds ``outlier_gate`` is dropped. The pose between updates is the last
  estimate composed with the odometry. The ``reference`` preset holds the example's noise
  models: prior sigmas (1 m, 1 m, pi), odometry (0.05 m, 0.01 m, 0.2 rad) per step, ranges
  sigma 100 m under a Tukey kernel of width 15, raw ranges (no bias correction).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import gtsam
import numpy as np
from gtsam.symbol_shorthand import L, X

from baselines.range_ekf import range_sensor_of
from baselines.range_models import BeaconInitialiser, InitialiserConfig, range_model
from ratslam2.core import se2
from ratslam2.core.config import check_choice, check_integer, estimator_config, require_positive
from ratslam2.core.interface import Estimate, NotResetError, Pose2, Sensor, Step
from ratslam2.core.setup import SensorSetup

__all__ = ["RangeGraphConfig", "RangeGraph", "range_noise_model"]

_INITS = ("trilaterate", "reference")
_KERNELS = ("none", "huber", "tukey", "cauchy")


def range_noise_model(sigma: float, kernel: str, width: float):
    """Isotropic 1-D noise of ``sigma`` (m) under a robust kernel of ``width`` (whitened units)."""
    base = gtsam.noiseModel.Isotropic.Sigma(1, sigma)
    if kernel == "none":
        return base
    est = {"huber": gtsam.noiseModel.mEstimator.Huber, "tukey": gtsam.noiseModel.mEstimator.Tukey,
           "cauchy": gtsam.noiseModel.mEstimator.Cauchy}[kernel]
    return gtsam.noiseModel.Robust.Create(est.Create(width), base)


@dataclass(frozen=True)
class RangeGraphConfig:
    """Configuration of :class:`RangeGraph`.

    Parameters
    ----------
    init : str
        ``"trilaterate"`` (ours) or ``"reference"`` (GTSAM's example; module docstring).
    odometry_sigmas : tuple of float or None
        Fixed per-step odometry sigmas ``(x m, y m, theta rad)``, or None for the nominal
        model scaled by ``motion_noise_scale``.
    motion_noise_scale : float
        Factor on the nominal odometry sigmas (> 0; ours: 1).
    range_sigma : float or None
        Range sigma (m, > 0), or None for the sensor's nominal sigma.
    correct_bias : bool
        Subtract the sensor's nominal range bias from each reading.
    kernel : str
        Robust kernel on the range factors: none, huber, tukey or cauchy.
    kernel_width : float
        The kernel's width in whitened units (> 0; ours: Huber at 1.345, its 95 % efficiency).
    prior_position_sigma, prior_heading_sigma : float
        Prior on the start pose (m, rad; > 0).
    min_ranges, update_every : int
        ``reference`` only: readings before the batch initialisation, and new readings between
        iSAM2 updates (the example's 150 and 25 for Plaza2).
    outlier_gate : float
        ``reference`` only: largest unwhitened range error (m) of a reading kept after the
        first ``min_ranges`` (the example's 5 m).
    initial_beacon_sigma : float
        ``reference`` only: spread (m) of the beacons' random starting positions (the example's 1).
    initialiser : InitialiserConfig
        ``trilaterate`` only: when a beacon is trilaterated.
    factorization : str
        iSAM2's linear solver, ``cholesky`` (GTSAM's default) or ``qr`` (slower, tolerates the
        nearly indeterminate systems the ``reference`` setting meets on Plaza1).
    """

    init: str = "trilaterate"
    odometry_sigmas: tuple[float, float, float] | None = None
    motion_noise_scale: float = 1.0
    range_sigma: float | None = None
    correct_bias: bool = True
    kernel: str = "huber"
    kernel_width: float = 1.345
    prior_position_sigma: float = 0.1
    prior_heading_sigma: float = 0.05
    min_ranges: int = 150
    update_every: int = 25
    outlier_gate: float = 5.0
    initial_beacon_sigma: float = 1.0
    initialiser: InitialiserConfig = field(default_factory=InitialiserConfig)
    factorization: str = "cholesky"

    def __post_init__(self) -> None:
        check_choice("RangeGraphConfig", "init", self.init, _INITS)
        check_choice("RangeGraphConfig", "factorization", self.factorization, ("cholesky", "qr"))
        check_choice("RangeGraphConfig", "kernel", self.kernel, _KERNELS)
        require_positive("RangeGraphConfig", self, (
            "motion_noise_scale", "kernel_width", "prior_position_sigma", "prior_heading_sigma",
            "outlier_gate", "initial_beacon_sigma"))
        if self.odometry_sigmas is not None:
            sig = tuple(float(s) for s in self.odometry_sigmas)
            if len(sig) != 3 or not all(np.isfinite(sig)) or min(sig) <= 0:
                raise ValueError("RangeGraphConfig.odometry_sigmas must be three numbers > 0 or None, "
                                 f"got {self.odometry_sigmas!r}")
            object.__setattr__(self, "odometry_sigmas", sig)
        if self.range_sigma is not None:
            require_positive("RangeGraphConfig", self, ("range_sigma",))
        check_integer("RangeGraphConfig", "min_ranges", self.min_ranges, minimum=0)
        check_integer("RangeGraphConfig", "update_every", self.update_every, minimum=0)
        if not isinstance(self.initialiser, InitialiserConfig):
            raise ValueError("RangeGraphConfig.initialiser must be an InitialiserConfig, "
                             f"got {type(self.initialiser).__name__}")


#: GTSAM's RangeISAMExample_plaza2 settings.
REFERENCE = RangeGraphConfig(
    init="reference", odometry_sigmas=(0.05, 0.01, 0.2), range_sigma=100.0, correct_bias=False,
    kernel="tukey", kernel_width=15.0, prior_position_sigma=1.0, prior_heading_sigma=float(np.pi),
    min_ranges=150, update_every=25, outlier_gate=5.0, initial_beacon_sigma=1.0,
    factorization="qr")


class RangeGraph:
    """Range-only SLAM: odometry and range factors, beacons unknown, solved by iSAM2.

    ``Estimate.info``: ``n_beacons`` (in the graph), ``n_factors``, ``updated`` (0/1: the graph
    was solved this step).
    """

    config_class: ClassVar[type] = RangeGraphConfig
    presets: ClassVar[dict] = {"default": RangeGraphConfig(), "reference": REFERENCE}
    name: ClassVar[str] = "range-graph"
    uses: ClassVar[frozenset] = frozenset({Sensor.ODOMETRY, Sensor.RANGES})

    def __init__(self, config: RangeGraphConfig | None = None) -> None:
        self.config = config = estimator_config("RangeGraph", RangeGraphConfig, config)
        self._isam: gtsam.ISAM2 | None = None

    def reset(self, initial_pose: Pose2, seed, setup: SensorSetup) -> None:
        """Start at ``initial_pose``; ``seed`` draws the ``reference`` beacons' starting points."""
        cfg = self.config
        sensor = range_sensor_of(setup)
        self._rng = np.random.default_rng(seed)
        self._bias = sensor.range_bias if cfg.correct_bias else 0.0
        sigma = cfg.range_sigma if cfg.range_sigma is not None else sensor.range_sigma
        self._range_noise = range_noise_model(sigma, cfg.kernel, cfg.kernel_width)
        self._nominal = setup.odometry_noise
        self._initialiser = BeaconInitialiser(cfg.initialiser, sigma)
        params = gtsam.ISAM2Params()
        if cfg.factorization == "qr":
            params.setFactorization("QR")
        self._isam = gtsam.ISAM2(params)
        self._graph = gtsam.NonlinearFactorGraph()
        self._values = gtsam.Values()
        pose = initial_pose.as_array()
        prior = gtsam.noiseModel.Diagonal.Sigmas(
            np.array([cfg.prior_position_sigma] * 2 + [cfg.prior_heading_sigma]))
        self._graph.add(gtsam.PriorFactorPose2(X(0), gtsam.Pose2(*pose), prior))
        self._values.insert(X(0), gtsam.Pose2(*pose))
        self._beacons: dict[int, np.ndarray] = {}  # latest estimate of every beacon in the graph
        self._k = 0
        self._n_ranges = 0
        self._since_update = 0
        self._solved = False
        self._n_factors = 1
        self._pose = pose

    def _odometry_noise(self, u: np.ndarray):
        cfg = self.config
        if cfg.odometry_sigmas is not None:
            sig = np.array(cfg.odometry_sigmas)
        else:
            sig = np.maximum(self._nominal.sigmas(*u) * cfg.motion_noise_scale, 1e-6)
        return gtsam.noiseModel.Diagonal.Sigmas(sig)

    def _add_range(self, k: int, beacon: int, z: float) -> None:
        self._graph.add(gtsam.RangeFactor2D(X(k), L(beacon), float(z), self._range_noise))

    def step(self, step: Step) -> Estimate:
        if self._isam is None:
            raise NotResetError("RangeGraph")
        cfg = self.config
        k = self._k + 1
        u = step.odometry.as_array()
        self._graph.add(gtsam.BetweenFactorPose2(X(k - 1), X(k), gtsam.Pose2(*u), self._odometry_noise(u)))
        guess = se2.compose(self._pose, u)
        self._values.insert(X(k), gtsam.Pose2(*guess))
        self._k = k
        if cfg.init == "reference":
            updated = self._step_reference(step, k, guess)
        else:
            updated = self._step_trilaterate(step, k, guess)
        info = {"n_beacons": float(len(self._beacons)), "n_factors": float(self._n_factors),
                "updated": float(updated)}
        return Estimate(Pose2.from_array(self._pose), None, info)

    def _solve(self, k: int) -> None:
        self._isam.update(self._graph, self._values)
        self._n_factors += self._graph.size()
        self._graph = gtsam.NonlinearFactorGraph()
        self._values = gtsam.Values()
        p = self._isam.calculateEstimatePose2(X(k))
        self._pose = np.array([p.x(), p.y(), p.theta()])
        for j in self._beacons:
            self._beacons[j] = np.asarray(self._isam.calculateEstimatePoint2(L(j)), dtype=float)

    def _step_trilaterate(self, step: Step, k: int, guess: np.ndarray) -> bool:
        for obs in step.ranges:
            if obs.id is None:
                continue
            z = obs.range - self._bias
            if obs.id in self._beacons:
                self._add_range(k, obs.id, z)
                continue
            self._initialiser.add(obs.id, guess, z, tag=k)
            found = self._initialiser.try_initialise(obs.id)
            if found is not None:
                position, _, readings = found
                self._values.insert(L(obs.id), gtsam.Point2(*position))
                self._beacons[obs.id] = np.asarray(position, dtype=float)
                for _, reading, tag in readings:
                    self._add_range(int(tag), obs.id, reading)
        self._solve(k)
        return True

    def _step_reference(self, step: Step, k: int, guess: np.ndarray) -> bool:
        cfg = self.config
        self._pose = guess  # the prediction, until the graph is solved
        for obs in step.ranges:
            if obs.id is None:
                continue
            z = obs.range - self._bias
            if obs.id not in self._beacons:
                start = self._rng.normal(scale=cfg.initial_beacon_sigma, size=2)
                self._values.insert(L(obs.id), gtsam.Point2(*start))
                self._beacons[obs.id] = start
            self._n_ranges += 1
            self._since_update += 1
            error = z - range_model(guess, self._beacons[obs.id])
            if self._n_ranges <= cfg.min_ranges or abs(error) < cfg.outlier_gate:
                self._add_range(k, obs.id, z)
        if not (self._n_ranges > cfg.min_ranges and self._since_update > cfg.update_every):
            return False
        if not self._solved:  # one batch solve of everything gathered so far
            lm = gtsam.LevenbergMarquardtOptimizer(self._graph, self._values)
            self._values = lm.optimize()
            self._solved = True
        self._solve(k)
        self._since_update = 0
        return True

    def beacon_estimates(self) -> dict[int, np.ndarray]:
        """The beacons' estimated positions after the last solve (copies)."""
        if self._isam is None:
            raise NotResetError("RangeGraph", "beacon_estimates")
        return {j: v.copy() for j, v in self._beacons.items()}
