"""Range-only EKF: localisation on the surveyed beacon map, and range-only EKF SLAM.

The prediction is the odometry model of :class:`baselines.ekf` (filterpy's
:class:`~filterpy.kalman.ExtendedKalmanFilter` with the nonlinear motion of ``_SlamEKF``); each
range reading, bias removed, updates the filter through filterpy's ``update`` with the range
model of :mod:`baselines.range_models`:

.. math::

    H = \\left[-\\tfrac{m_x - x}{h},\\ -\\tfrac{m_y - y}{h},\\ 0,\\ \\ldots,\\ \\tfrac{m_x - x}{h},\\
    \\tfrac{m_y - y}{h},\\ \\ldots\\right],\\qquad S = H P H^T + \\sigma_r^2

(beacon columns only in SLAM). A reading whose normalised innovation ``|y| / sqrt(S)`` exceeds
``gate_sigmas`` is dropped (the Plaza logs have outlier ranges).

In ``map`` mode the state is the pose and the beacons come from
:attr:`ratslam2.core.setup.SensorSetup.beacon_map` (readings of unmapped beacons are ignored). In
``slam`` mode a beacon's readings are gathered, with the filter's position at each, until
:class:`~baselines.range_models.BeaconInitialiser` can trilaterate it; the beacon is then
appended to the state with the trilateration's covariance plus the current position
covariance, uncorrelated with the pose (an approximation: the readings' poses were correlated
with the current one), and later readings update it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from baselines.ekf import _SlamEKF
from baselines.range_models import (
    BeaconInitialiser,
    InitialiserConfig,
    range_jacobians,
    range_model,
)
from ratslam2.core.angles import wrap_angle
from ratslam2.core.config import check_choice, estimator_config, require_positive
from ratslam2.core.interface import (
    Estimate,
    NotResetError,
    Pose2,
    Sensor,
    Step,
)
from ratslam2.core.setup import RangeSensorSetup, SensorSetup

__all__ = ["RangeEKFConfig", "RangeEKF", "range_sensor_of"]

_MODES = ("map", "slam")


def range_sensor_of(setup: SensorSetup) -> RangeSensorSetup:
    """The setup's range sensor, or a unit-sigma unbiased one where it declares none."""
    return setup.range_sensor or RangeSensorSetup(range_sigma=1.0, max_range=1e3)


@dataclass(frozen=True)
class RangeEKFConfig:
    """Configuration of :class:`RangeEKF`.

    Parameters
    ----------
    mode : str
        ``"map"`` (beacons from ``SensorSetup.beacon_map``) or ``"slam"`` (beacons estimated).
    motion_noise_scale : float
        Factor on the nominal odometry sigmas (> 0; ours: 1, the nominal model).
    range_noise_scale : float
        Factor on the nominal range sigma (> 0; ours: 1).
    gate_sigmas : float
        Normalised-innovation gate (> 0): readings beyond it are outliers (ours: 3).
    initial_position_sigma, initial_heading_sigma : float
        Standard deviations of the known start (m, rad; > 0).
    initialiser : InitialiserConfig
        When an unknown beacon is trilaterated (SLAM only).
    """

    mode: str = "map"
    motion_noise_scale: float = 1.0
    range_noise_scale: float = 1.0
    gate_sigmas: float = 3.0
    initial_position_sigma: float = 0.1  # m
    initial_heading_sigma: float = 0.05  # rad
    initialiser: InitialiserConfig = field(default_factory=InitialiserConfig)

    def __post_init__(self) -> None:
        check_choice("RangeEKFConfig", "mode", self.mode, _MODES)
        require_positive("RangeEKFConfig", self, (
            "motion_noise_scale", "range_noise_scale", "gate_sigmas", "initial_position_sigma",
            "initial_heading_sigma"))
        if not isinstance(self.initialiser, InitialiserConfig):
            raise ValueError("RangeEKFConfig.initialiser must be an InitialiserConfig, "
                             f"got {type(self.initialiser).__name__}")


class _RangeFilter(_SlamEKF):
    """The odometry EKF whose state grows by a beacon block initialised from trilateration."""

    def add_beacon(self, position: np.ndarray, covariance: np.ndarray) -> int:
        """Append a beacon at ``position`` with ``covariance``, uncorrelated; its state offset."""
        return self._append(position, covariance)


def _h(x, beacon):
    """Predicted range: ``beacon`` is a map position (2,) or a state offset (int)."""
    m = x[beacon : beacon + 2, 0] if isinstance(beacon, int) else beacon
    return np.array([[range_model(x[:3, 0], m)]])


def _H(x, beacon):
    if isinstance(beacon, int):
        Hp, Hm = range_jacobians(x[:3, 0], x[beacon : beacon + 2, 0])
        H = np.zeros((1, x.shape[0]))
        H[:, :3] = Hp
        H[:, beacon : beacon + 2] = Hm
        return H
    Hp, _ = range_jacobians(x[:3, 0], beacon)
    return Hp


class RangeEKF:
    """Range-only EKF on the beacon map (``default``) or with beacons estimated (``slam``).

    ``Estimate.info``: ``n_beacons`` (in the map or the state), ``n_updates`` and ``n_gated``
    (readings used / dropped this step).
    """

    config_class: ClassVar[type] = RangeEKFConfig
    presets: ClassVar[dict] = {
        "default": RangeEKFConfig(),
        "slam": RangeEKFConfig(mode="slam"),
    }
    name: ClassVar[str] = "ekf-ranges"
    uses: ClassVar[frozenset] = frozenset({Sensor.ODOMETRY, Sensor.RANGES})

    def __init__(self, config: RangeEKFConfig | None = None) -> None:
        self.config = config = estimator_config("RangeEKF", RangeEKFConfig, config)
        self._kf: _RangeFilter | None = None

    def reset(self, initial_pose: Pose2, seed, setup: SensorSetup) -> None:
        """Start at ``initial_pose``; the filter is deterministic, so ``seed`` is unused."""
        cfg = self.config
        sensor = range_sensor_of(setup)
        self._bias = sensor.range_bias
        sigma = sensor.range_sigma * cfg.range_noise_scale
        self._R = np.array([[sigma**2]])
        self._noise = setup.odometry_noise
        self._map = {k: np.asarray(v, dtype=float) for k, v in setup.beacon_map.items()}
        self._slots: dict[int, int] = {}
        self._initialiser = BeaconInitialiser(cfg.initialiser, sigma)
        s = [cfg.initial_position_sigma] * 2 + [cfg.initial_heading_sigma]
        self._kf = _RangeFilter(initial_pose.as_array(), np.diag(np.square(s)))

    def step(self, step: Step) -> Estimate:
        if self._kf is None:
            raise NotResetError("RangeEKF")
        cfg, kf = self.config, self._kf
        u = step.odometry.as_array()
        sig = self._noise.sigmas(*u) * cfg.motion_noise_scale
        kf.predict(u=u, motion_covariance=np.diag(np.maximum(sig, 1e-6) ** 2))
        kf.x[2, 0] = wrap_angle(kf.x[2, 0])
        updates = gated = 0
        for obs in step.ranges:
            if obs.id is None:
                continue
            z = obs.range - self._bias
            if cfg.mode == "map":
                beacon = self._map.get(obs.id)
            else:
                beacon = self._slots.get(obs.id)
                if beacon is None:
                    self._gather(obs.id, z)
                    continue
            if beacon is None:
                continue
            if self._update(z, beacon):
                updates += 1
            else:
                gated += 1
        n_beacons = len(self._map) if cfg.mode == "map" else len(self._slots)
        pose = kf.x[:3, 0].copy()
        cov = kf.P[:3, :3]
        info = {"n_beacons": float(n_beacons), "n_updates": float(updates), "n_gated": float(gated)}
        return Estimate(Pose2.from_array(pose), 0.5 * (cov + cov.T), info)

    def _gather(self, beacon: int, z: float) -> None:
        kf = self._kf
        self._initialiser.add(beacon, kf.x[:2, 0], z)
        found = self._initialiser.try_initialise(beacon)
        if found is not None:
            position, cov, _ = found
            self._slots[beacon] = kf.add_beacon(position, cov + kf.P[:2, :2])

    def _update(self, z: float, beacon) -> bool:
        """One reading's update, gated on the normalised innovation; whether it was used."""
        kf = self._kf
        H = _H(kf.x, beacon)
        y = z - _h(kf.x, beacon)[0, 0]
        S = float((H @ kf.P @ H.T + self._R)[0, 0])
        if abs(y) > self.config.gate_sigmas * np.sqrt(S):
            return False
        kf.update(np.array([[z]]), _H, _h, R=self._R, args=(beacon,), hx_args=(beacon,))
        kf.x[2, 0] = wrap_angle(kf.x[2, 0])
        return True

    def beacon_estimates(self) -> dict[int, np.ndarray]:
        """The estimated beacon positions (SLAM) or the map's (copies)."""
        if self._kf is None:
            raise NotResetError("RangeEKF", "beacon_estimates")
        if self.config.mode == "map":
            return {k: v.copy() for k, v in self._map.items()}
        return {k: self._kf.x[o : o + 2, 0].copy() for k, o in self._slots.items()}
