"""A visual pose graph: camera place recognition proposing loop closures into a GTSAM iSAM2 graph.

The conventional camera-only peer of RatSLAM (``uses = {odometry, camera}``). One ``Pose2``
variable ``X(k)`` per step, a prior on ``X(0)``, and a ``BetweenFactorPose2`` odometry factor per
step with the noise of :class:`baselines.noise.NoiseConfig` (the nominal
``SensorSetup.odometry_noise``, scaled as for the other baselines). Each camera view goes to a
:class:`baselines.place_recognition.PlaceRecognizer`; a recognised place (a run of
``sequence_length`` views matching earlier views with one offset) proposes a loop closure
between the pose of the matched view ``X(j)`` and ``X(k)``: the relative pose ``(0, 0, dtheta)``
(same place; ``dtheta`` from the views' sideways shift) with an isotropic Gaussian noise
(``closure.position_sigma``, ``closure.heading_sigma``) inside a robust kernel (Cauchy by
default, :func:`baselines.factor_graph.robust_noise`), so a closure that the rest of the graph
contradicts is down-weighted instead of pulling the map apart.

Each step, in order:

1. predict ``X(k)`` as the previous estimate composed with the odometry;
2. if the step has an image, match it (and store it);
3. a proposed closure is *absorbable* when the pose it implies, ``X(j) (+) (0, 0, dtheta)``,
   lies within the gate ``closure.gate_chi2`` (chi-square, 3 degrees of freedom) of the
   prediction, measured with the world-frame marginal covariance of ``X(k-1)`` plus the
   closure noise, and within ``closure.gate_distance`` of it; then the odometry factor and the closure factor are added;
4. otherwise the closure is held as *pending* evidence (its implied pose carried forward by the
   odometry); when ``closure.relocalise_after`` rejected closures in a row (each within
   ``closure.confirm_steps`` steps of the last) agree with each other within
   ``closure.confirm_distance`` and ``closure.confirm_heading``, the robot is taken to have been
   moved (a kidnap): ``X(k)`` starts a new trajectory segment anchored at the recognised place
   by the closure factor alone, with no odometry factor to ``X(k-1)``, as a multi-session graph
   joins a new session to the old map, and ``info["relocalised"]`` is 1;
5. iSAM2 updates (``closure.iterations`` extra updates after a closure or relocalisation);
   the estimate is ``X(k)`` and its marginal covariance rotated to the world frame
   (:func:`baselines.factor_graph.body_to_world_covariance`).

``final_trajectory()`` is iSAM2's current estimate of every step's pose ``X(1..k)``, closures and
new segments included (:func:`baselines.factor_graph.smoothed_poses`).

Constants: the recognition threshold (0.9), sequence length (3 views), wake (20 views), crop
(the upper 60 % of the image) and the closure gate (2 m) and confirmation count (6) were chosen
on the ``rooms`` and ``kidnap`` families' ``tune`` split (seed 0; rooms worlds 0-5, kidnap
worlds 0-2): the threshold and run length so that no pair of runs more than 1.5 m apart matched
while most revisits of the same place and heading did, the rest by ATE, kidnap recovery and
false relocalisations. The closure noise is ours (a matched
view is taken within about half a metre of the stored one).

A view is recognised only when the robot faces the way it faced before (a forward camera sees
other things the other way round), and a relocalisation needs a revisit of that kind after the
kidnap.

``Estimate.info``: ``n_poses``, ``n_views`` (stored descriptors), ``n_closures`` (closure
factors in the graph), ``closure`` (1 where this step added one), ``match_score`` (the mean
similarity of this step's recognised place, 0 where none), ``relocalised`` (1 where this step
started a new segment).

References
----------
M. Kaess et al., "iSAM2: Incremental smoothing and mapping using the Bayes tree", IJRR 31(2), 2012.
J. McDonald et al., "Real-time 6-DOF multi-session visual SLAM over large-scale
environments", RAS 61(10), 2013 (anchoring a new session to the old map).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import gtsam
import numpy as np
from gtsam.symbol_shorthand import X

from baselines.factor_graph import KERNELS, body_to_world_covariance, robust_noise, smoothed_poses
from baselines.noise import NoiseConfig
from baselines.place_recognition import PlaceRecognitionConfig, PlaceRecognizer
from ratslam2.core import se2
from ratslam2.core.config import (
    RelocalisationKnob,
    check_choice,
    check_integer,
    estimator_config,
    require_positive,
)
from ratslam2.core.interface import Estimate, NotResetError, Pose2, Sensor, Step
from ratslam2.core.setup import SensorSetup

__all__ = ["ClosureConfig", "VisualGraphConfig", "VisualGraph"]


@dataclass(frozen=True)
class ClosureConfig:
    """How a recognised place becomes a loop closure or a relocalisation.

    Parameters
    ----------
    position_sigma : float
        Position noise of a closure (m, > 0; ours: matched views lie within about 0.5 m).
    heading_sigma : float
        Heading noise of a closure (rad, > 0; ours: about one descriptor column).
    kernel : str
        Robust kernel on closure factors: ``"cauchy"``, ``"huber"`` or ``"none"``.
    kernel_width : float
        k of the kernel, in whitened units (sigmas, > 0; GTSAM's usual 1).
    gate_chi2 : float
        Chi-square (3 degrees of freedom) under which a closure is absorbed by the graph
        (> 0; 16.3 is the 99.9 % quantile).
    gate_distance : float
        ... and distance from the prediction under which it is absorbed (m, > 0; ours, chosen on
        the ``tune`` split: above the drift between revisits, below the kidnaps' jumps; the
        baselines' odometry noise is wide enough that the chi-square gate alone admits a
        kidnap).
    relocalise_after : int
        Rejected closures in a row that must agree before a new segment starts (>= 1; ours,
        chosen on the ``tune`` split).
    confirm_steps : int
        Most steps between two rejected closures that count as in a row (>= 1 step; ours).
    confirm_distance : float
        Rejected closures agree when their implied poses, carried forward by the odometry, lie
        within this (m, > 0; ours).
    confirm_heading : float
        ... and within this heading (rad, > 0; ours).
    iterations : int
        Extra iSAM2 updates after a closure or relocalisation (>= 0; ours).
    """

    position_sigma: float = 0.5  # m
    heading_sigma: float = 0.1  # rad
    kernel: str = "cauchy"
    kernel_width: float = 1.0  # sigmas
    gate_chi2: float = 16.3  # chi-square, 3 dof, 99.9 %
    gate_distance: float = 2.0  # m
    relocalise_after: int = 6  # rejected closures in a row
    confirm_steps: int = 3  # steps
    confirm_distance: float = 1.0  # m
    confirm_heading: float = 0.35  # rad
    iterations: int = 2  # extra iSAM2 updates

    def __post_init__(self) -> None:
        owner = "ClosureConfig"
        require_positive(owner, self, (
            "position_sigma", "heading_sigma", "kernel_width", "gate_chi2", "gate_distance", "confirm_distance",
            "confirm_heading"))
        check_choice(owner, "kernel", self.kernel, KERNELS)
        check_integer(owner, "relocalise_after", self.relocalise_after, minimum=1)
        check_integer(owner, "confirm_steps", self.confirm_steps, minimum=1)
        check_integer(owner, "iterations", self.iterations, minimum=0)

    def sigmas(self) -> np.ndarray:
        """``(sigma_x, sigma_y, sigma_theta)`` of a closure factor."""
        return np.array([self.position_sigma, self.position_sigma, self.heading_sigma])


@dataclass(frozen=True)
class VisualGraphConfig:
    """Configuration of :class:`VisualGraph`.

    Parameters
    ----------
    recognition : PlaceRecognitionConfig
        The descriptor and the sequence matching.
    closure : ClosureConfig
        Loop closures and relocalisation.
    noise : NoiseConfig
        How the nominal odometry noise becomes the odometry factors' noise (the baselines' one
        noise section; only its motion fields are used).
    prior_position_sigma, prior_heading_sigma : float
        The prior on the start pose (m, rad, > 0); small because the start is known.
    relinearize_threshold : float
        iSAM2: relinearise variables whose delta exceeds this (> 0; GTSAM's examples).
    relinearize_skip : int
        iSAM2: check for relinearisation every this many updates (>= 1).
    """

    recognition: PlaceRecognitionConfig = field(default_factory=PlaceRecognitionConfig)
    closure: ClosureConfig = field(default_factory=ClosureConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    prior_position_sigma: float = 1e-3  # m
    prior_heading_sigma: float = 1e-3  # rad
    relinearize_threshold: float = 0.01
    relinearize_skip: int = 1

    def __post_init__(self) -> None:
        owner = "VisualGraphConfig"
        for name, cls in (("recognition", PlaceRecognitionConfig), ("closure", ClosureConfig),
                          ("noise", NoiseConfig)):
            value = getattr(self, name)
            if not isinstance(value, cls):
                raise ValueError(f"{owner}.{name} must be a {cls.__name__}, got {type(value).__name__}")
        require_positive(owner, self, ("prior_position_sigma", "prior_heading_sigma", "relinearize_threshold"))
        check_integer(owner, "relinearize_skip", self.relinearize_skip, minimum=1)

    def relocalisation_knob(self) -> RelocalisationKnob:
        """The setting that sets how readily it relocalises: ``closure.relocalise_after``, the
        rejected closures in a row that must agree before a new segment starts (lower: sooner)."""
        return RelocalisationKnob("closure.relocalise_after", (16, 12, 8, 6, 4, 3, 2),
                                  readier="lower", unit="closures")


class VisualGraph:
    """Camera place recognition + iSAM2 pose graph with robust loop closures and relocalisation."""

    config_class: ClassVar[type] = VisualGraphConfig
    presets: ClassVar[dict] = {
        "default": VisualGraphConfig(),
        # longer runs of matching views and more agreeing evidence before a relocalisation
        "strict": VisualGraphConfig(
            recognition=PlaceRecognitionConfig(sequence_length=6),
            closure=ClosureConfig(relocalise_after=6),
        ),
    }
    name: ClassVar[str] = "visual-graph"
    uses: ClassVar[frozenset] = frozenset({Sensor.ODOMETRY, Sensor.CAMERA})

    def __init__(self, config: VisualGraphConfig | None = None) -> None:
        self.config = config = estimator_config("VisualGraph", VisualGraphConfig, config)
        self._isam: gtsam.ISAM2 | None = None

    def reset(self, initial_pose: Pose2, seed, setup: SensorSetup) -> None:
        """Start at ``initial_pose``; everything is deterministic, so ``seed`` is unused."""
        cfg = self.config
        if setup.camera is None:
            raise ValueError("VisualGraph needs SensorSetup.camera (image size and field of view)")
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(cfg.relinearize_threshold)
        params.relinearizeSkip = cfg.relinearize_skip
        params.setFactorization("QR")  # robust to the ill-conditioning robust closures can leave
        self._isam = gtsam.ISAM2(params)
        cam = setup.camera
        self._places = PlaceRecognizer(cfg.recognition, (cam.height, cam.width), cam.field_of_view)
        self._odometry_noise = setup.odometry_noise
        self._closure_noise = robust_noise(
            gtsam.noiseModel.Diagonal.Sigmas(cfg.closure.sigmas()), cfg.closure.kernel, cfg.closure.kernel_width)
        self._closure_cov = np.diag(cfg.closure.sigmas() ** 2)
        self._view_keys: list[int] = []  # pose index of each stored view
        self._k = 0
        self._n_closures = 0
        self._pending: tuple[np.ndarray, int, int] | None = None  # implied pose, count, last step
        pose = initial_pose.as_array()
        prior = gtsam.noiseModel.Diagonal.Sigmas(
            np.array([cfg.prior_position_sigma] * 2 + [cfg.prior_heading_sigma]))
        graph = gtsam.NonlinearFactorGraph()
        graph.add(gtsam.PriorFactorPose2(X(0), gtsam.Pose2(*pose), prior))
        values = gtsam.Values()
        values.insert(X(0), gtsam.Pose2(*pose))
        self._isam.update(graph, values)
        self._pose = pose
        self._cov = np.diag([cfg.prior_position_sigma ** 2] * 2 + [cfg.prior_heading_sigma ** 2])

    def _pose_of(self, k: int) -> np.ndarray:
        p = self._isam.calculateEstimatePose2(X(k))
        return np.array([p.x(), p.y(), p.theta()])

    def _absorbable(self, implied: np.ndarray, guess: np.ndarray, u: np.ndarray) -> bool:
        """Whether ``implied`` lies within the closure gate of the odometry's prediction."""
        motion = np.diag(self.config.noise.motion_sigmas(self._odometry_noise, u) ** 2)
        G = se2.jacobian_compose_increment(self._pose)
        cov = self._cov + G @ motion @ G.T + self._closure_cov
        e = se2.difference(implied, guess)
        c = self.config.closure
        return float(e @ np.linalg.solve(cov, e)) <= c.gate_chi2 and float(np.hypot(e[0], e[1])) <= c.gate_distance

    def _confirms(self, implied: np.ndarray, k: int) -> bool:
        """Record a rejected closure; True when enough agreeing ones call for a relocalisation."""
        c = self.config.closure
        count = 1
        if self._pending is not None:
            carried, n, last = self._pending
            e = se2.difference(implied, carried)
            if k - last <= c.confirm_steps and np.hypot(e[0], e[1]) <= c.confirm_distance \
                    and abs(e[2]) <= c.confirm_heading:
                count = n + 1
        if count >= c.relocalise_after:
            self._pending = None
            return True
        self._pending = (implied, count, k)
        return False

    def _closure_factor(self, j: int, k: int, relative) -> gtsam.BetweenFactorPose2:
        return gtsam.BetweenFactorPose2(X(j), X(k), gtsam.Pose2(*np.asarray(relative, dtype=float)),
                                        self._closure_noise)

    def _refine(self) -> None:
        for _ in range(self.config.closure.iterations):
            self._isam.update()

    def add_closure(self, j: int, relative) -> None:
        """Add a loop closure from pose ``X(j)`` to the newest pose (robust kernel) and update.

        ``relative`` is the newest pose in the frame of ``X(j)``, ``(dx, dy, dtheta)``. The step's
        own recognised places come in this way; a test can add one by hand.
        """
        if self._isam is None:
            raise NotResetError("VisualGraph", "add_closure")
        if not 0 <= int(j) < self._k:
            raise ValueError(f"VisualGraph.add_closure: pose index must be in [0, {self._k}), got {j}")
        graph = gtsam.NonlinearFactorGraph()
        graph.add(self._closure_factor(int(j), self._k, relative))
        self._isam.update(graph, gtsam.Values())
        self._n_closures += 1
        self._refine()
        self._pose = self._pose_of(self._k)

    def final_trajectory(self) -> np.ndarray:
        """The smoothed pose after every step so far (module docstring)."""
        if self._isam is None:
            raise NotResetError("VisualGraph", "final_trajectory")
        return smoothed_poses(self._isam, self._k)

    @property
    def pose(self) -> np.ndarray:
        """The newest pose's estimate ``(x, y, theta)``."""
        if self._isam is None:
            raise NotResetError("VisualGraph", "pose")
        return self._pose_of(self._k)

    def step(self, step: Step) -> Estimate:
        if self._isam is None:
            raise NotResetError("VisualGraph")
        cfg = self.config
        k = self._k + 1
        u = step.odometry.as_array()
        guess = se2.compose(self._pose, u)
        if self._pending is not None:  # carry the pending evidence along with the robot
            carried, n, last = self._pending
            self._pending = (se2.compose(carried, u), n, last)
        match = None
        if step.image is not None:
            match = self._places.add(step.image)
            self._view_keys.append(k)
        closure, relocalised, score = 0.0, 0.0, 0.0
        absorb: tuple[int, np.ndarray] | None = None
        graph = gtsam.NonlinearFactorGraph()
        if match is not None:
            score = match.score
            j = self._view_keys[match.view]
            relative = np.array([0.0, 0.0, match.heading_offset])
            implied = se2.compose(self._pose_of(j), relative)
            if self._absorbable(implied, guess, u):
                absorb = (j, relative)
                self._pending = None
            elif self._confirms(implied, k):
                # a new segment: X(k) anchored at the recognised place, no odometry link to X(k-1)
                relocalised = closure = 1.0
                guess = implied
                graph.add(self._closure_factor(j, k, relative))
        if not relocalised:
            sig = cfg.noise.motion_sigmas(self._odometry_noise, u)
            graph.add(gtsam.BetweenFactorPose2(X(k - 1), X(k), gtsam.Pose2(*u),
                                               gtsam.noiseModel.Diagonal.Sigmas(sig)))
        values = gtsam.Values()
        values.insert(X(k), gtsam.Pose2(*guess))
        self._isam.update(graph, values)
        self._k = k
        if relocalised:
            self._n_closures += 1
            self._refine()
        if absorb is not None:
            closure = 1.0
            self.add_closure(*absorb)
        self._pose = self._pose_of(k)
        self._cov = body_to_world_covariance(self._isam.marginalCovariance(X(k)), self._pose[2])
        return Estimate(
            Pose2.from_array(self._pose),
            self._cov,
            {"n_poses": float(k + 1), "n_views": float(len(self._places)),
             "n_closures": float(self._n_closures), "closure": closure, "match_score": float(score),
             "relocalised": relocalised},
        )
