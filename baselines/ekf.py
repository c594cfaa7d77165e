"""EKF SLAM and map-given EKF localisation on filterpy's :class:`ExtendedKalmanFilter`.

The state is the robot pose followed, in SLAM mode, by one ``(m_x, m_y)`` block per landmark in
the order the landmarks were first seen (known data association; Probabilistic Robotics
Table 10.2, with landmarks initialised from their first reading instead of at infinity). In map
mode the state is the pose alone and the landmark positions come from
:attr:`ratslam2.interface.SensorSetup.landmark_map` (Table 7.2).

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

from baselines.models import (
    NoiseConfig,
    inverse_observation,
    jacobian_inverse_measurement,
    jacobian_inverse_pose,
    jacobian_observation_landmark,
    jacobian_observation_pose,
    observation_model,
)
from ratslam2 import se2
from ratslam2.angles import wrap_angle
from ratslam2.config import check_choice, check_range, require_positive
from ratslam2.interface import Estimate, NotResetError, Pose2, Sensor, SensorSetup, Step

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
    """

    mode: str = "slam"
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    gate_probability: float = 1.0
    initial_position_sigma: float = 1e-3  # m: the start pose is known
    initial_heading_sigma: float = 1e-3  # rad

    def __post_init__(self) -> None:
        check_choice("EKFConfig", "mode", self.mode, _MODES)
        if not isinstance(self.noise, NoiseConfig):
            raise ValueError(f"EKFConfig.noise must be a NoiseConfig, got {type(self.noise).__name__}")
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
        n = self.dim_x
        cross = Jx @ self.P[:3, :]  # (2, n)
        P = np.zeros((n + 2, n + 2))
        P[:n, :n] = self.P
        P[n:, :n] = cross
        P[:n, n:] = cross.T
        P[n:, n:] = Jx @ self.P[:3, :3] @ Jx.T + Jz @ measurement_covariance @ Jz.T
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

    Consumes odometry and landmark observations. ``Estimate.info`` carries ``n_landmarks``
    (in the state or the map), ``n_updates`` and ``n_gated`` (readings used / rejected this step)
    and ``nis`` (the sum of this step's normalised innovations squared).
    """

    config_class: ClassVar[type] = EKFConfig
    presets: ClassVar[dict] = {
        "default": EKFConfig(),
        "map": EKFConfig(mode="map"),
        # the sensors' nominal noise, uninflated (exact for kinematic scenarios, not for physics)
        "nominal": EKFConfig(noise=NoiseConfig(motion_noise_scale=1.0, turn_translation_sigma=0.0,
                                               turn_rotation_sigma=0.0)),
    }
    name: ClassVar[str] = "ekf"
    uses: ClassVar[frozenset] = frozenset({Sensor.ODOMETRY, Sensor.LANDMARKS})

    def __init__(self, config: EKFConfig | None = None) -> None:
        config = EKFConfig() if config is None else config
        if not isinstance(config, EKFConfig):
            raise ValueError(f"EKF config must be an EKFConfig, got {type(config).__name__}")
        self.config = config
        self._filter: _SlamEKF | None = None

    def reset(self, initial_pose: Pose2, seed, setup: SensorSetup) -> None:
        """Start at ``initial_pose``; the EKF is deterministic, so ``seed`` is unused."""
        cfg = self.config
        if setup.landmark_sensor is None:
            raise ValueError("EKF needs SensorSetup.landmark_sensor (range and bearing noise)")
        if cfg.mode == "map" and not setup.landmark_map:
            raise ValueError("EKF mode 'map' needs a non-empty SensorSetup.landmark_map")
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
        n_updates = n_gated = 0
        nis = 0.0
        for obs in step.landmarks:
            z = np.array([[obs.range], [obs.bearing]])
            if cfg.mode == "map":
                landmark = self._map.get(obs.id)
                if landmark is None:
                    continue  # not on the map: nothing to localise against
                h, H, args = _h_map, _H_map, (landmark,)
            else:
                offset = self._slots.get(obs.id)
                if offset is None:
                    position = inverse_observation(kf.x[:3, 0], z[:, 0])
                    self._slots[obs.id] = kf.add_landmark(position, z[:, 0], self._R)
                    continue  # the first reading only places the landmark
                h, H, args = _h_slam, _H_slam, (offset,)
            Hm = H(kf.x, *args)
            y = range_bearing_residual(z, h(kf.x, *args))
            d2 = mahalanobis_squared(y, Hm @ kf.P @ Hm.T + self._R)
            if d2 > self._gate:
                n_gated += 1
                continue
            kf.update(z, H, h, R=self._R, args=args, hx_args=args, residual=range_bearing_residual)
            kf.x[2, 0] = wrap_angle(kf.x[2, 0])  # filterpy never wraps the heading
            n_updates += 1
            nis += d2
        P = kf.P
        kf.P = 0.5 * (P + P.T)  # keep the covariance exactly symmetric
        cov = kf.P[:3, :3].copy()
        n_landmarks = len(self._map) if cfg.mode == "map" else len(self._slots)
        return Estimate(
            Pose2.from_array(kf.x[:3, 0]),
            cov,
            {"n_landmarks": float(n_landmarks), "n_updates": float(n_updates),
             "n_gated": float(n_gated), "nis": nis},
        )

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """A copy of the full state ``(x (n,), P (n, n))`` after the last step (for inspection)."""
        if self._filter is None:
            raise NotResetError("EKF", "state")
        return self._filter.x[:, 0].copy(), self._filter.P.copy()

    @property
    def landmark_estimates(self) -> dict[int, np.ndarray]:
        """Estimated positions ``{id: (2,)}`` of the landmarks in the SLAM state."""
        if self._filter is None:
            raise NotResetError("EKF", "landmark_estimates")
        x = self._filter.x[:, 0]
        return {i: x[o : o + 2].copy() for i, o in self._slots.items()}
