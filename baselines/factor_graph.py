"""Landmark SLAM as a factor graph, solved incrementally with GTSAM's iSAM2.

One ``Pose2`` variable ``X(k)`` per step, ``BetweenFactorPose2`` odometry factors, a prior on
``X(0)``, and one ``Point2`` variable ``L(j)`` per landmark with a ``BearingRangeFactor2D`` for
each reading (SLAM: the map is unknown; known data association). Each step hands iSAM2 only the
factors and values that are new — not the whole graph as GTSAM's ``Pose2ISAM2Example.py`` does.

The estimate is ``X(k)`` and its marginal covariance; ``final_trajectory()`` is iSAM2's
current (smoothed) estimate of every ``X(1..k)`` (:func:`smoothed_poses`). GTSAM (4.3) expresses a ``Pose2`` marginal
in the tangent space at the pose, i.e. the body frame; it is rotated to the world frame,
:math:`\\Sigma_w = R \\Sigma_b R^T` with :math:`R = \\mathrm{diag}(R(\\theta), 1)`.

The ``robust`` preset puts a Cauchy kernel on the odometry factors, so a kidnap (a step whose
odometry hides a jump) becomes one outlier factor that re-observed landmarks can overrule.
New poses are initialised by composing the odometry with the current estimate; where the robot
reads landmarks already in the graph and that guess explains them badly, the initial guess is
replaced by the pose that fits those readings best (a small front-end step, needed because the
bearing-range factors are far from linear around a guess that is metres off), when that pose
fits them better than the guess and lies within the arena (``SensorSetup.bounds``, with
:data:`ARENA_MARGIN`).

Without identities (``association.method = "nn"``) each step's readings are paired by nearest
neighbour (:mod:`baselines.association`) with the landmarks in the graph, from the new pose's
initial guess: the innovation covariance is ``H C H^T + R``, with ``C`` iSAM2's joint marginal
covariance of the previous pose and the nearby landmarks propagated by the odometry (landmarks
predicted beyond the sensor's range plus a margin are not candidates). An unpaired reading with no landmark inside the rejection gate becomes a new
landmark; one near a landmark but not paired is dropped. The kidnap re-guess of the ``robust``
preset needs known landmarks and is not done without identities.

References
----------
M. Kaess et al., "iSAM2: Incremental smoothing and mapping using the Bayes tree", IJRR 31(2), 2012.
F. Dellaert, M. Kaess, "Factor graphs for robot perception", FnT Robotics 6(1-2), 2017.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import gtsam
import numpy as np
from gtsam.symbol_shorthand import L, X

from baselines.association import (
    NEW,
    AssociationConfig,
    check_identities,
    landmark_uses,
    mahalanobis_table,
    nearest_neighbour,
    unassigned_kind,
)
from baselines.landmark_pose import pose_from_landmarks
from baselines.noise import NoiseConfig
from baselines.range_bearing import inverse_observation, observation_jacobians, observation_model
from ratslam2.core import se2
from ratslam2.core.angles import angle_diff, wrap_angle
from ratslam2.core.config import check_choice, check_integer, estimator_config, require_positive
from ratslam2.core.interface import Estimate, NotResetError, Pose2, Sensor, Step
from ratslam2.core.setup import SensorSetup

__all__ = ["FactorGraphConfig", "FactorGraph", "KERNELS", "body_to_world_covariance", "robust_noise",
           "smoothed_poses"]

#: How far (m) outside the arena's bounds a pose re-guessed from landmarks may lie (ours).
ARENA_MARGIN = 0.5

#: The robust kernels :func:`robust_noise` knows ("none": the Gaussian itself).
KERNELS = ("none", "cauchy", "huber")
_KERNELS = KERNELS


@dataclass(frozen=True)
class FactorGraphConfig:
    """Configuration of :class:`FactorGraph`; noise levels derive from the sensors' nominal noise.

    Parameters
    ----------
    noise : NoiseConfig
        How the sensors' nominal noise becomes the odometry and bearing-range factors' noise.
    odometry_kernel : str
        Robust kernel on the odometry factors: ``"none"``, ``"cauchy"`` or ``"huber"``.
    kernel_width : float
        k of the kernel, in units of the whitened error (sigmas, > 0).
    prior_position_sigma, prior_heading_sigma : float
        The prior on the start pose (m, rad, > 0); small because the start is known.
    relinearize_threshold : float
        iSAM2: relinearise variables whose delta exceeds this (> 0).
    relinearize_skip : int
        iSAM2: check for relinearisation every this many updates (>= 1).
    reinit_threshold : float
        Mean chi-square per reading of known landmarks above which a new pose's initial guess is
        taken from the landmarks instead of the odometry (> 0; ours).
    association : AssociationConfig
        ``known`` ids or ``nn``; ``jcbb`` is not offered.
    candidate_margin : float
        Landmarks predicted farther than the sensor's range plus this are not association
        candidates (m, > 0; ours).
    """

    noise: NoiseConfig = field(default_factory=NoiseConfig)
    odometry_kernel: str = "none"  # robust kernel on odometry factors: none, cauchy, huber
    kernel_width: float = 3.0  # k of the kernel, in units of the whitened error (sigmas)
    prior_position_sigma: float = 1e-3  # m: the start pose is known
    prior_heading_sigma: float = 1e-3  # rad
    relinearize_threshold: float = 0.01  # iSAM2: relinearise variables whose delta exceeds this
    relinearize_skip: int = 1  # iSAM2: check for relinearisation every this many updates
    reinit_threshold: float = 9.0  # mean chi-square per reading above which a new pose is re-guessed
    association: AssociationConfig = field(default_factory=AssociationConfig)
    candidate_margin: float = 2.0  # m beyond the sensor's range

    def __post_init__(self) -> None:
        if not isinstance(self.association, AssociationConfig):
            raise ValueError(
                f"FactorGraphConfig.association must be an AssociationConfig, got {type(self.association).__name__}"
            )
        if self.association.method == "jcbb":
            raise ValueError("FactorGraphConfig.association.method must be 'known' or 'nn', got 'jcbb'")
        require_positive("FactorGraphConfig", self, ("candidate_margin",))
        if not isinstance(self.noise, NoiseConfig):
            raise ValueError(f"FactorGraphConfig.noise must be a NoiseConfig, got {type(self.noise).__name__}")
        require_positive("FactorGraphConfig", self, (
            "kernel_width", "prior_position_sigma", "prior_heading_sigma",
            "relinearize_threshold", "reinit_threshold"))
        check_choice("FactorGraphConfig", "odometry_kernel", self.odometry_kernel, _KERNELS)
        check_integer("FactorGraphConfig", "relinearize_skip", self.relinearize_skip, minimum=1)


def body_to_world_covariance(covariance, theta: float) -> np.ndarray:
    """Rotate a ``Pose2`` tangent-space (body-frame) covariance (3, 3) into the world frame."""
    R = se2.jacobian_compose_increment(np.array([0.0, 0.0, theta]))  # diag(R(theta), 1)
    out = R @ np.asarray(covariance, dtype=float) @ R.T
    return 0.5 * (out + out.T)


def robust_noise(base, kernel: str, width: float):
    """``base`` (a GTSAM Gaussian noise model) wrapped in a robust kernel of :data:`KERNELS`.

    ``width`` is the kernel's k in units of the whitened error (sigmas).
    """
    if kernel == "cauchy":
        return gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Cauchy.Create(width), base)
    if kernel == "huber":
        return gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Huber.Create(width), base)
    if kernel == "none":
        return base
    raise ValueError(f"kernel must be one of {', '.join(KERNELS)}, got {kernel!r}")


def smoothed_poses(isam: gtsam.ISAM2, n_steps: int) -> np.ndarray:
    """iSAM2's current estimate of the poses ``X(1..n_steps)`` (the pose after each step; ``X(0)``
    is the start): ``(n_steps, 3)``, headings wrapped to (-pi, pi]."""
    poses = gtsam.utilities.extractPose2(isam.calculateEstimate())  # every Pose2, in key order
    if len(poses) != n_steps + 1:
        raise ValueError(f"the graph holds {len(poses)} poses, expected {n_steps + 1}")
    out = np.array(poses[1:], dtype=float).reshape(n_steps, 3)
    out[:, 2] = wrap_angle(out[:, 2])
    return out


class FactorGraph:
    """Landmark SLAM with GTSAM iSAM2; ``robust`` puts a Cauchy kernel on the odometry factors.

    ``Estimate.info``: ``n_poses``, ``n_landmarks``, ``n_factors`` (in the graph), ``reinitialised``
    (1 where the new pose's initial guess came from the landmarks rather than the odometry).
    """

    config_class: ClassVar[type] = FactorGraphConfig
    presets: ClassVar[dict] = {
        "default": FactorGraphConfig(),
        "robust": FactorGraphConfig(odometry_kernel="cauchy"),
        # anonymous readings, nearest-neighbour association
        "nn": FactorGraphConfig(association=AssociationConfig(method="nn")),
    }
    name: ClassVar[str] = "factor-graph"
    #: The default configuration's sensors; an instance's ``uses`` follows its association.
    uses: ClassVar[frozenset] = frozenset({Sensor.ODOMETRY, Sensor.LANDMARKS})
    #: ``Estimate.associations`` holds the graph's own landmark indices.
    association_ids: ClassVar[str] = "own"

    def __init__(self, config: FactorGraphConfig | None = None) -> None:
        self.config = config = estimator_config("FactorGraph", FactorGraphConfig, config)
        self.uses = landmark_uses(config.association)
        self._isam: gtsam.ISAM2 | None = None

    def reset(self, initial_pose: Pose2, seed, setup: SensorSetup) -> None:
        """Start at ``initial_pose``; iSAM2 is deterministic, so ``seed`` is unused."""
        cfg = self.config
        if setup.landmark_sensor is None:
            raise ValueError("FactorGraph needs SensorSetup.landmark_sensor (range and bearing noise)")
        check_identities("FactorGraph", "FactorGraphConfig", "factor-graph:nn", cfg.association, setup)
        self._max_range = setup.landmark_sensor.max_range
        self._bounds = setup.bounds
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(cfg.relinearize_threshold)
        params.relinearizeSkip = cfg.relinearize_skip
        self._isam = gtsam.ISAM2(params)
        # GTSAM's BearingRangeFactor orders the error as (bearing, range)
        self._meas_sigmas = cfg.noise.measurement_sigmas(setup.landmark_sensor)[::-1].copy()
        self._meas_noise = gtsam.noiseModel.Diagonal.Sigmas(self._meas_sigmas)
        self._noise = setup.odometry_noise
        self._k = 0
        self._landmarks: set[int] = set()
        self._n_factors = 1
        self._initial = gtsam.Values()  # every initial guess, for batch comparison
        pose = initial_pose.as_array()
        prior = gtsam.noiseModel.Diagonal.Sigmas(
            np.array([cfg.prior_position_sigma] * 2 + [cfg.prior_heading_sigma])
        )
        graph = gtsam.NonlinearFactorGraph()
        graph.add(gtsam.PriorFactorPose2(X(0), gtsam.Pose2(*pose), prior))
        values = gtsam.Values()
        values.insert(X(0), gtsam.Pose2(*pose))
        self._initial.insert(X(0), gtsam.Pose2(*pose))
        self._isam.update(graph, values)
        self._pose = pose

    def _odometry_noise(self, u: np.ndarray):
        cfg = self.config
        sig = cfg.noise.motion_sigmas(self._noise, u)
        return robust_noise(gtsam.noiseModel.Diagonal.Sigmas(sig), cfg.odometry_kernel, cfg.kernel_width)

    def step(self, step: Step) -> Estimate:
        if self._isam is None:
            raise NotResetError("FactorGraph")
        cfg = self.config
        k = self._k + 1
        u = step.odometry.as_array()
        graph = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        graph.add(gtsam.BetweenFactorPose2(X(k - 1), X(k), gtsam.Pose2(*u), self._odometry_noise(u)))
        guess = se2.compose(self._pose, u)
        known = [o for o in step.landmarks if o.id in self._landmarks]
        reinitialised = 0.0
        if known and cfg.odometry_kernel != "none":
            # A kidnap hides in the odometry: if the guess explains the known landmarks badly,
            # start the new pose where they put it (the robust kernel then lets the graph agree).
            lm = np.array([self._isam.calculateEstimatePoint2(L(o.id)) for o in known])
            z = np.array([[o.range, o.bearing] for o in known])
            sb, sr = self._meas_sigmas
            chi = self._chi(guess, lm, z)
            if chi > cfg.reinit_threshold:
                # Taken only where it explains the readings better and lies in the arena: with
                # landmarks the graph misplaced after a first kidnap, the fit can land far outside,
                # and iSAM2, its odometry factor down-weighted, then follows it there.
                candidate = pose_from_landmarks(lm, z, guess)
                if self._chi(candidate, lm, z) < chi and self._in_arena(candidate):
                    guess = candidate
                    reinitialised = 1.0
        values.insert(X(k), gtsam.Pose2(*guess))
        self._initial.insert(X(k), gtsam.Pose2(*guess))
        associations = None
        if cfg.association.known:
            keys = [obs.id for obs in step.landmarks]
        else:
            keys = associations = self._associate(step, guess, u, self._pose)
        for obs, key in zip(step.landmarks, keys):
            if key is None:
                continue
            if key not in self._landmarks:
                position = inverse_observation(guess, (obs.range, obs.bearing))
                values.insert(L(key), position)
                self._initial.insert(L(key), position)
                self._landmarks.add(key)
            graph.add(gtsam.BearingRangeFactor2D(X(k), L(key), gtsam.Rot2(obs.bearing), obs.range,
                                                 self._meas_noise))
        self._isam.update(graph, values)
        self._n_factors += graph.size()
        self._k = k
        pose = self._isam.calculateEstimatePose2(X(k))
        self._pose = np.array([pose.x(), pose.y(), pose.theta()])
        cov = body_to_world_covariance(self._isam.marginalCovariance(X(k)), pose.theta())
        info = {"n_poses": float(k + 1), "n_landmarks": float(len(self._landmarks)),
                "n_factors": float(self._n_factors), "reinitialised": reinitialised}
        if associations is not None:
            info["n_dropped"] = float(sum(a is None for a in associations))
        return Estimate(Pose2.from_array(self._pose), cov, info, associations)

    def _chi(self, pose: np.ndarray, landmarks: np.ndarray, z: np.ndarray) -> float:
        """Mean whitened squared error of range-bearing readings ``z`` of ``landmarks`` from ``pose``."""
        zhat = observation_model(pose, landmarks)
        sb, sr = self._meas_sigmas
        return float(np.mean(((z[:, 0] - zhat[:, 0]) / sr) ** 2 + (angle_diff(z[:, 1], zhat[:, 1]) / sb) ** 2))

    def _in_arena(self, pose: np.ndarray) -> bool:
        """Whether ``pose`` lies within the arena (``SensorSetup.bounds``) or :data:`ARENA_MARGIN` of it."""
        x0, y0, x1, y1 = self._bounds
        return bool(x0 - ARENA_MARGIN <= pose[0] <= x1 + ARENA_MARGIN
                    and y0 - ARENA_MARGIN <= pose[1] <= y1 + ARENA_MARGIN)

    def _innovation_covariances(self, keys, positions, guess, u, prev) -> np.ndarray:
        """``S_j = H_j C H_j^T + R`` (L, 2, 2), C the joint covariance of the new pose and landmarks.

        C comes from iSAM2's joint marginal of the previous pose and the candidate landmarks
        (the pose block rotated from the body to the world frame), propagated through the
        odometry: ``x_k = x_{k-1} (+) u``, so the pose-landmark correlations are kept.
        """
        n_lm = len(keys)
        sb, sr = self._meas_sigmas
        R = np.diag([sr * sr, sb * sb])
        if n_lm == 0:
            return np.zeros((0, 2, 2))
        joint = self._isam.jointMarginalCovariance([X(self._k)] + [L(j) for j in keys]).fullMatrix()
        T = np.eye(3 + 2 * n_lm)
        T[:3, :3] = se2.jacobian_compose_increment(np.array([0.0, 0.0, prev[2]]))  # body -> world
        A = np.eye(3 + 2 * n_lm)
        A[:3, :3] = se2.jacobian_compose_pose(prev, u)
        C = (A @ T) @ joint @ (A @ T).T
        V = se2.jacobian_compose_increment(prev)
        sig = self.config.noise.motion_sigmas(self._noise, u)
        C[:3, :3] += V @ np.diag(sig * sig) @ V.T
        Hp, Hm = observation_jacobians(guess, positions)
        H = np.zeros((n_lm, 2, 3 + 2 * n_lm))
        H[:, :, :3] = Hp
        for i in range(n_lm):
            H[i, :, 3 + 2 * i:5 + 2 * i] = Hm[i]
        return np.einsum("lia,ab,ljb->lij", H, C, H) + R

    def _associate(self, step: Step, guess: np.ndarray, u: np.ndarray, prev: np.ndarray) -> tuple[int | None, ...]:
        """Nearest-neighbour pairing of anonymous readings with the graph's landmarks (see module doc).

        Returns the landmark index of each reading (a new index for a new landmark), None where
        dropped.
        """
        assoc = self.config.association
        if not step.landmarks:
            return ()
        z = np.array([[o.range, o.bearing] for o in step.landmarks])
        known = sorted(self._landmarks)
        positions = np.array([self._isam.calculateEstimatePoint2(L(j)) for j in known]).reshape(-1, 2)
        zhat = observation_model(guess, positions).reshape(-1, 2)
        near = np.flatnonzero(zhat[:, 0] <= self._max_range + self.config.candidate_margin)
        keys = [known[i] for i in near]
        positions, zhat = positions[near], zhat[near]
        S = self._innovation_covariances(keys, positions, guess, u, prev)
        d2 = mahalanobis_table(z, zhat, S)
        pairing = unassigned_kind(d2, nearest_neighbour(d2, assoc.gate), assoc.new_landmark_gate)
        out: list[int | None] = []
        next_key = len(self._landmarks)
        for a in pairing:
            if a >= 0:
                out.append(int(keys[a]))
            elif a == NEW:
                out.append(next_key)
                next_key += 1
            else:
                out.append(None)
        return tuple(out)

    @property
    def graph(self) -> tuple[gtsam.NonlinearFactorGraph, gtsam.Values]:
        """All factors so far and every variable's initial guess (for batch optimisation)."""
        if self._isam is None:
            raise NotResetError("FactorGraph", "graph")
        return self._isam.getFactorsUnsafe(), gtsam.Values(self._initial)

    def refine(self, iterations: int = 1) -> None:
        """Run ``iterations`` more iSAM2 updates without new factors (one Gauss-Newton step each).

        Each step's update takes one step towards the optimum; refining converges the whole
        smoothed trajectory, e.g. before reading it out at the end of a run.
        """
        if self._isam is None:
            raise NotResetError("FactorGraph", "refine")
        for _ in range(int(iterations)):
            self._isam.update()

    def final_trajectory(self) -> np.ndarray:
        """The smoothed pose after every step so far (:func:`smoothed_poses`)."""
        if self._isam is None:
            raise NotResetError("FactorGraph", "final_trajectory")
        return smoothed_poses(self._isam, self._k)

    def current_estimate(self) -> gtsam.Values:
        """iSAM2's estimate of every variable."""
        if self._isam is None:
            raise NotResetError("FactorGraph", "current_estimate")
        return self._isam.calculateEstimate()
