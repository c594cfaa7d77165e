"""EKF SLAM and map-given EKF localisation on filterpy's :class:`ExtendedKalmanFilter`.

The state is the robot pose followed, in SLAM mode, by one ``(m_x, m_y)`` block per landmark in
the order the landmarks were first seen (Probabilistic Robotics Table 10.2, with landmarks
initialised from their first reading instead of at infinity). In map mode the state is the pose
alone and the landmark positions come from :attr:`ratslam2.core.setup.SensorSetup.landmark_map`
(Table 7.2).

Data association (the ``association`` section, :mod:`baselines.association`): ``known`` uses the
readings' ids; ``nn`` (nearest neighbour) and ``jcbb`` (joint compatibility branch and bound)
pair anonymous readings with the landmarks in the state (SLAM) or on the map, from the predicted
readings and the innovation covariances ``H P H^T + R`` of the predicted state. In SLAM an
unpaired reading with no landmark inside the rejection gate starts a new landmark; one that is
near a landmark but not paired with it is dropped. The paired readings then update the filter one
after another, in the order they were read.

filterpy's EKF is used for the measurement update (gain, Joseph-form covariance), and its four
gaps are filled deliberately, each covered by a test:

- it has no nonlinear motion model (its ``predict`` is ``x = F x + B u``): :class:`_SlamEKF`
  overrides ``predict`` with the odometry model and its Jacobians;
- its state is a column vector ``(n, 1)``: kernels work on flat arrays and the adapter reshapes;
- it never wraps the heading, and subtracts measurements with ``np.subtract``: the bearing
  residual is wrapped through ``residual=`` and the heading is wrapped after every step;
- its dimension is fixed at construction (``dim_x``, and the identity ``_I`` used by the Joseph
  update): :meth:`_SlamEKF.add_landmark` grows ``x``, ``P``, ``F``, ``Q``, ``_I`` together.

References
----------
S. Thrun, W. Burgard, D. Fox, *Probabilistic Robotics*, MIT Press 2005, Tables 7.2 and 10.2.
R. Labbe, filterpy 2.0.0, ``filterpy/kalman/EKF.py``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter
from scipy.stats import chi2

from baselines.association import (
    NEW,
    AssociationConfig,
    check_identities,
    jcbb,
    landmark_uses,
    mahalanobis_table,
    nearest_neighbour,
    unassigned_kind,
)
from baselines.noise import NoiseConfig
from baselines.range_bearing import (
    inverse_observation,
    jacobian_inverse_measurement,
    jacobian_inverse_pose,
    jacobian_observation_landmark,
    jacobian_observation_pose,
    observation_jacobians,
    observation_model,
)
from ratslam2.core import se2
from ratslam2.core.angles import wrap_angle
from ratslam2.core.config import check_choice, check_range, estimator_config, require_positive
from ratslam2.core.interface import Estimate, NotResetError, Pose2, Sensor, Step
from ratslam2.core.readouts import GaussianBelief
from ratslam2.core.setup import SensorSetup

__all__ = ["EKFConfig", "EKF", "range_bearing_residual", "mahalanobis_squared"]

_MODES = ("slam", "map")


@dataclass(frozen=True)
class EKFConfig:
    """Configuration of :class:`EKF`.

    Parameters
    ----------
    mode : str
        ``"slam"`` (landmarks in the state) or ``"map"`` (the landmark map is given).
    noise : NoiseConfig
        How the sensors' nominal noise becomes the filter's motion and measurement noise.
    gate_probability : float
        chi-square(2) quantile of the per-reading Mahalanobis gate, in (0, 1]; 1 = no gate (ours).
        Off by default: the shipped scenarios have no outlier readings (known association,
        Gaussian noise), and a gate can lock the filter out for good after a wheel slip. Set
        0.999 where readings can be outliers.
    initial_position_sigma : float
        Standard deviation of the start position (m, > 0); small because the start is known.
    initial_heading_sigma : float
        Standard deviation of the start heading (rad, > 0).
    association : AssociationConfig
        How readings are paired with landmarks: ``known`` ids, ``nn`` or ``jcbb``.
    """

    mode: str = "slam"
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    gate_probability: float = 1.0
    initial_position_sigma: float = 1e-3  # m: the start pose is known
    initial_heading_sigma: float = 1e-3  # rad
    association: AssociationConfig = field(default_factory=AssociationConfig)

    def __post_init__(self) -> None:
        check_choice("EKFConfig", "mode", self.mode, _MODES)
        if not isinstance(self.noise, NoiseConfig):
            raise ValueError(f"EKFConfig.noise must be a NoiseConfig, got {type(self.noise).__name__}")
        if not isinstance(self.association, AssociationConfig):
            raise ValueError(
                f"EKFConfig.association must be an AssociationConfig, got {type(self.association).__name__}"
            )
        require_positive("EKFConfig", self, ("initial_position_sigma", "initial_heading_sigma"))
        check_range("EKFConfig", "gate_probability", self.gate_probability, 0.0, 1.0, low_open=True)


def range_bearing_residual(z, z_predicted) -> np.ndarray:
    """``z - z_predicted`` for stacked ``(range, bearing)`` column vectors, bearing wrapped."""
    y = np.asarray(z, dtype=float) - np.asarray(z_predicted, dtype=float)
    y = y.reshape(-1, 2)
    y[:, 1] = wrap_angle(y[:, 1])
    return y.reshape(np.shape(z))


def mahalanobis_squared(residual, covariance) -> float:
    """:math:`y^T S^{-1} y` for a residual ``y`` (n,) and innovation covariance ``S`` (n, n)."""
    y = np.asarray(residual, dtype=float).reshape(-1)
    return float(y @ np.linalg.solve(np.asarray(covariance, dtype=float), y))


class _SlamEKF(ExtendedKalmanFilter):
    """filterpy's EKF with a nonlinear odometry prediction and a state that grows.

    ``x`` is the column vector ``[x, y, theta, m1x, m1y, ...]^T``.
    """

    def __init__(self, pose: np.ndarray, pose_covariance: np.ndarray) -> None:
        super().__init__(dim_x=3, dim_z=2)
        self.x = np.asarray(pose, dtype=float).reshape(3, 1).copy()
        self.P = np.asarray(pose_covariance, dtype=float).copy()
        self.x_prior, self.P_prior = self.x.copy(), self.P.copy()
        self.x_post, self.P_post = self.x.copy(), self.P.copy()

    def predict(self, u=None, motion_covariance=None) -> None:  # noqa: D401 - filterpy override
        """Propagate with the odometry model (filterpy's linear ``F x + B u`` does not apply).

        Only the pose rows and columns change: ``P_pp <- G P_pp G^T + V M V^T``,
        ``P_pm <- G P_pm`` (Probabilistic Robotics Table 10.1, lines 3-5).
        """
        if u is None or motion_covariance is None:
            raise ValueError("EKF predict needs the odometry u (3,) and its covariance (3, 3)")
        pose = self.x[:3, 0]
        G = se2.jacobian_compose_pose(pose, u)
        V = se2.jacobian_compose_increment(pose)
        self.x[:3, 0] = se2.compose(pose, u)
        P = self.P
        P[:3, :3] = G @ P[:3, :3] @ G.T + V @ motion_covariance @ V.T
        if self.dim_x > 3:
            P[:3, 3:] = G @ P[:3, 3:]
            P[3:, :3] = P[:3, 3:].T
        self.F = np.eye(self.dim_x)
        self.F[:3, :3] = G
        self.Q = np.zeros((self.dim_x, self.dim_x))
        self.Q[:3, :3] = V @ motion_covariance @ V.T
        self.x_prior, self.P_prior = self.x.copy(), self.P.copy()

    def add_landmark(self, position: np.ndarray, measurement, measurement_covariance) -> int:
        """Append a landmark initialised from one reading; returns its state offset.

        .. math::

            P_{mm} = J_x P_{pp} J_x^T + J_z R J_z^T,\\qquad P_{m\\cdot} = J_x P_{p\\cdot}

        with :math:`J_x, J_z` the Jacobians of the inverse observation.
        """
        pose = self.x[:3, 0]
        Jx = jacobian_inverse_pose(pose, measurement)
        Jz = jacobian_inverse_measurement(pose, measurement)
        cross = Jx @ self.P[:3, :]  # (2, n)
        return self._append(position, Jx @ self.P[:3, :3] @ Jx.T + Jz @ measurement_covariance @ Jz.T, cross)

    def _append(self, position, covariance: np.ndarray, cross: np.ndarray | None = None) -> int:
        """Grow the state by a 2-D block at ``position`` with ``covariance`` (2 x 2) and its
        ``cross`` covariance with the state so far (2 x n; zero when None); its state offset."""
        n = self.dim_x
        P = np.zeros((n + 2, n + 2))
        P[:n, :n] = self.P
        if cross is not None:
            P[n:, :n] = cross
            P[:n, n:] = cross.T
        P[n:, n:] = covariance
        self.P = P
        self.x = np.vstack([self.x, np.asarray(position, dtype=float).reshape(2, 1)])
        # filterpy sizes these once in __init__; the Joseph update uses _I, so they must grow.
        self.dim_x = n + 2
        self._I = np.eye(self.dim_x)
        self.F = np.eye(self.dim_x)
        self.Q = np.zeros((self.dim_x, self.dim_x))
        self.K = np.zeros((self.dim_x, self.dim_z))
        self.x_post, self.P_post = self.x.copy(), self.P.copy()
        return n


def _h_slam(x, offset):
    return observation_model(x[:3, 0], x[offset : offset + 2, 0]).reshape(2, 1)


def _H_slam(x, offset):
    pose, m = x[:3, 0], x[offset : offset + 2, 0]
    H = np.zeros((2, x.shape[0]))
    H[:, :3] = jacobian_observation_pose(pose, m)
    H[:, offset : offset + 2] = jacobian_observation_landmark(pose, m)
    return H


def _h_map(x, landmark):
    return observation_model(x[:3, 0], landmark).reshape(2, 1)


def _H_map(x, landmark):
    return jacobian_observation_pose(x[:3, 0], landmark)


class EKF:
    """Extended Kalman filter: EKF SLAM (``mode="slam"``) or localisation on a given map.

    Consumes odometry and landmark readings (with ids for ``association.method = "known"``,
    anonymous otherwise: ``uses`` follows the configuration). ``Estimate.info`` carries
    ``n_landmarks`` (in the state or the map), ``n_updates`` and ``n_gated`` (readings used /
    rejected this step), ``nis`` (the sum of this step's normalised innovations squared) and, when
    it associates, ``n_dropped`` (readings left unpaired); ``Estimate.associations`` gives the
    map id (map mode) or the state's landmark index (SLAM) of each reading, None where dropped.
    """

    config_class: ClassVar[type] = EKFConfig
    presets: ClassVar[dict] = {
        "default": EKFConfig(),
        "map": EKFConfig(mode="map"),
        # the sensors' nominal noise, uninflated (exact for kinematic scenarios, not for physics)
        "nominal": EKFConfig(noise=NoiseConfig(motion_noise_scale=1.0, turn_translation_sigma=0.0,
                                               turn_rotation_sigma=0.0)),
        # anonymous readings: the filter associates them itself
        "nn": EKFConfig(association=AssociationConfig(method="nn")),
        "jcbb": EKFConfig(association=AssociationConfig(method="jcbb")),
        "map-nn": EKFConfig(mode="map", association=AssociationConfig(method="nn")),
        "map-jcbb": EKFConfig(mode="map", association=AssociationConfig(method="jcbb")),
    }
    name: ClassVar[str] = "ekf"
    #: The default configuration's sensors; an instance's ``uses`` follows its association.
    uses: ClassVar[frozenset] = frozenset({Sensor.ODOMETRY, Sensor.LANDMARKS})
    #: What ``Estimate.associations`` holds: "map" ids or the estimator's "own" landmark indices.
    association_ids: str = "own"

    def __init__(self, config: EKFConfig | None = None) -> None:
        self.config = config = estimator_config("EKF", EKFConfig, config)
        self.uses = landmark_uses(config.association)
        self.association_ids = "map" if config.mode == "map" else "own"
        self._filter: _SlamEKF | None = None

    def reset(self, initial_pose: Pose2, seed, setup: SensorSetup) -> None:
        """Start at ``initial_pose``; the EKF is deterministic, so ``seed`` is unused."""
        cfg = self.config
        if setup.landmark_sensor is None:
            raise ValueError("EKF needs SensorSetup.landmark_sensor (range and bearing noise)")
        if cfg.mode == "map" and not setup.landmark_map:
            raise ValueError("EKF mode 'map' needs a non-empty SensorSetup.landmark_map")
        check_identities("EKF", "EKFConfig", "ekf:nn", cfg.association, setup)
        sr, sb = cfg.noise.measurement_sigmas(setup.landmark_sensor)
        self._R = np.diag([sr * sr, sb * sb])
        self._noise = setup.odometry_noise
        self._map = {k: np.asarray(v, dtype=float) for k, v in setup.landmark_map.items()}
        self._slots: dict[int, int] = {}
        self._gate = np.inf if cfg.gate_probability >= 1.0 else float(chi2.ppf(cfg.gate_probability, 2))
        p0 = np.diag([cfg.initial_position_sigma**2] * 2 + [cfg.initial_heading_sigma**2])
        self._filter = _SlamEKF(initial_pose.as_array(), p0)

    def step(self, step: Step) -> Estimate:
        if self._filter is None:
            raise NotResetError("EKF")
        cfg, kf = self.config, self._filter
        u = step.odometry.as_array()
        s = cfg.noise.motion_sigmas(self._noise, u)
        kf.predict(u, np.diag(s * s))
        self._n_updates = self._n_gated = 0
        self._nis = 0.0
        associations = None
        if cfg.association.known:
            for obs in step.landmarks:
                z = np.array([obs.range, obs.bearing])
                if cfg.mode == "map":
                    if obs.id in self._map:  # a landmark not on the map gives nothing to localise against
                        self._update(z, self._map[obs.id])
                elif obs.id in self._slots:
                    self._update(z, self._slots[obs.id])
                else:  # the first reading only places the landmark
                    self._slots[obs.id] = kf.add_landmark(inverse_observation(kf.x[:3, 0], z), z, self._R)
        else:
            associations = self._associate_and_update(step) if step.landmarks else ()
        P = kf.P
        kf.P = 0.5 * (P + P.T)  # keep the covariance exactly symmetric
        cov = kf.P[:3, :3].copy()
        n_landmarks = len(self._map) if cfg.mode == "map" else len(self._slots)
        info = {"n_landmarks": float(n_landmarks), "n_updates": float(self._n_updates),
                "n_gated": float(self._n_gated), "nis": self._nis}
        if not cfg.association.known:
            info["n_dropped"] = float(sum(a is None for a in associations))
        return Estimate(Pose2.from_array(kf.x[:3, 0]), cov, info, associations)

    def _update(self, z: np.ndarray, landmark) -> None:
        """One reading's update against a map position (2,) or a state offset (int), gated."""
        kf = self._filter
        if self.config.mode == "map":
            h, H, args = _h_map, _H_map, (landmark,)
        else:
            h, H, args = _h_slam, _H_slam, (landmark,)
        zc = z.reshape(2, 1)
        Hm = H(kf.x, *args)
        y = range_bearing_residual(zc, h(kf.x, *args))
        d2 = mahalanobis_squared(y, Hm @ kf.P @ Hm.T + self._R)
        if d2 > self._gate:
            self._n_gated += 1
            return
        kf.update(zc, H, h, R=self._R, args=args, hx_args=args, residual=range_bearing_residual)
        kf.x[2, 0] = wrap_angle(kf.x[2, 0])  # filterpy never wraps the heading
        self._n_updates += 1
        self._nis += d2

    def _associate_and_update(self, step: Step) -> tuple[int | None, ...]:
        """Pair the anonymous readings with landmarks (NN or JCBB), then update; the pairing."""
        cfg, kf = self.config, self._filter
        assoc = cfg.association
        z = np.array([[o.range, o.bearing] for o in step.landmarks])
        pose = kf.x[:3, 0]
        n = kf.dim_x
        if cfg.mode == "map":
            keys = list(self._map)
            positions = np.array([self._map[k] for k in keys]).reshape(-1, 2)
            H, _ = observation_jacobians(pose, positions)
            P = kf.P[:3, :3]
        else:
            keys = list(self._slots)
            offsets = [self._slots[k] for k in keys]
            positions = np.array([kf.x[o:o + 2, 0] for o in offsets]).reshape(-1, 2)
            Hp, Hm = observation_jacobians(pose, positions)
            H = np.zeros((len(keys), 2, n))
            H[:, :, :3] = Hp
            for i, o in enumerate(offsets):
                H[i, :, o:o + 2] = Hm[i]
            P = kf.P
        zhat = observation_model(pose, positions).reshape(-1, 2)
        S = np.einsum("lin,nm,ljm->lij", H, P, H) + self._R
        d2 = mahalanobis_table(z, zhat, S)
        if assoc.method == "jcbb":
            pairing = jcbb(z, zhat, H, P, self._R, assoc.gate, assoc.joint_probability, assoc.max_nodes)
        else:
            pairing = nearest_neighbour(d2, assoc.gate)
        if cfg.mode != "map":
            pairing = unassigned_kind(d2, pairing, assoc.new_landmark_gate)
        out: list[int | None] = []
        for k, a in enumerate(pairing):
            if a >= 0:
                key = keys[a]
                self._update(z[k], self._map[key] if cfg.mode == "map" else self._slots[key])
                out.append(int(key))
            elif a == NEW:
                key = len(self._slots)
                self._slots[key] = kf.add_landmark(inverse_observation(kf.x[:3, 0], z[k]), z[k], self._R)
                out.append(key)
            else:
                out.append(None)
        return tuple(out)

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """A copy of the full state ``(x (n,), P (n, n))`` after the last step (for inspection)."""
        if self._filter is None:
            raise NotResetError("EKF", "state")
        return self._filter.x[:, 0].copy(), self._filter.P.copy()

    def belief(self) -> GaussianBelief:
        """The position's mean and covariance after the last step (the state's first two rows)."""
        if self._filter is None:
            raise NotResetError("EKF", "belief")
        kf = self._filter
        return GaussianBelief(kf.x[:2, 0], kf.P[:2, :2])

    @property
    def landmark_estimates(self) -> dict[int, np.ndarray]:
        """Estimated positions ``{id: (2,)}`` of the landmarks in the SLAM state."""
        if self._filter is None:
            raise NotResetError("EKF", "landmark_estimates")
        x = self._filter.x[:, 0]
        return {i: x[o : o + 2].copy() for i, o in self._slots.items()}
