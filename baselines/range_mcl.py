"""Monte Carlo localisation on the surveyed beacon map with a range-only likelihood.

The particle filter of :mod:`baselines.mcl` (its resampler, log-weight normalisation, effective
sample size and weighted mean) with the motion sampled from the nominal odometry model and each
range reading weighed by a Gaussian around the predicted distance mixed with a uniform outlier
density over the sensor's reach (the beam model's random-measurement term, Probabilistic
Robotics Sec. 6.3):

.. math::

    p(z \\mid x) = (1 - \\epsilon)\\,\\mathcal N(z - b;\\ h(x, m), \\sigma_r^2)
    + \\epsilon / r_{max}

with ``b`` the sensor's range bias and ``h`` :func:`baselines.range_models.range_model`.
Readings of beacons not on the map are ignored.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy.special import logsumexp

from baselines.mcl import effective_sample_size, systematic_resample, weighted_pose
from baselines.range_ekf import range_sensor_of
from baselines.range_models import range_model
from ratslam2.core import se2
from ratslam2.core.angles import wrap_angle
from ratslam2.core.config import (
    check_integer,
    check_probability,
    estimator_config,
    require_positive,
)
from ratslam2.core.interface import Estimate, NotResetError, Pose2, Sensor, Step
from ratslam2.core.setup import SensorSetup

__all__ = ["RangeMCLConfig", "RangeMCL", "range_log_likelihood"]


@dataclass(frozen=True)
class RangeMCLConfig:
    """Configuration of :class:`RangeMCL`.

    Parameters
    ----------
    n_particles : int
        M (>= 1).
    motion_noise_scale : float
        Factor on the nominal odometry sigmas (> 0; ours: 1.5, particles need a wider motion).
    range_noise_scale : float
        Factor on the nominal range sigma (> 0; ours: 1.5, as MCL widens its likelihood).
    outlier_probability : float
        epsilon, the weight of the uniform outlier density, in [0, 1) (ours: 0.05).
    resample_threshold : float
        Resample when the effective sample size falls below this fraction of M, in [0, 1].
    initial_position_sigma, initial_heading_sigma : float
        Spread of the particles around the known start (m, rad; > 0).
    """

    n_particles: int = 1000
    motion_noise_scale: float = 1.5
    range_noise_scale: float = 1.5
    outlier_probability: float = 0.05
    resample_threshold: float = 0.5
    initial_position_sigma: float = 0.1
    initial_heading_sigma: float = 0.05

    def __post_init__(self) -> None:
        check_integer("RangeMCLConfig", "n_particles", self.n_particles, minimum=1)
        require_positive("RangeMCLConfig", self, (
            "motion_noise_scale", "range_noise_scale", "initial_position_sigma",
            "initial_heading_sigma"))
        check_probability("RangeMCLConfig", "resample_threshold", self.resample_threshold)
        check_probability("RangeMCLConfig", "outlier_probability", self.outlier_probability)
        if self.outlier_probability >= 1:
            raise ValueError("RangeMCLConfig.outlier_probability must be < 1, got 1")


def range_log_likelihood(particles, beacons, ranges, sigma: float, outlier: float,
                         max_range: float) -> np.ndarray:
    """Log of the mixture likelihood (module docstring) of every particle, summed over readings.

    Parameters
    ----------
    particles : array_like, shape (M, 3)
    beacons : array_like, shape (K, 2)
        Map positions of the beacons read.
    ranges : array_like, shape (K,)
        The readings, bias removed (m).
    sigma, outlier, max_range : float
        Reading sigma (m), epsilon, and the reach of the uniform term (m).

    Returns
    -------
    numpy.ndarray, shape (M,)
    """
    p = np.asarray(particles, dtype=float)
    m = np.asarray(beacons, dtype=float)
    z = np.asarray(ranges, dtype=float)
    d = (z[None, :] - range_model(p[:, None, :], m[None, :, :])) / sigma  # (M, K)
    log_gauss = np.log1p(-outlier) - 0.5 * d * d - np.log(np.sqrt(2 * np.pi) * sigma)
    if outlier > 0:
        log_gauss = np.logaddexp(log_gauss, np.log(outlier / max_range))
    return log_gauss.sum(axis=1)


class RangeMCL:
    """Particle-filter localisation on the beacon map from range-only readings.

    ``Estimate.info``: ``ess`` (after the update), ``resampled`` (0/1), ``n_readings`` (used).
    """

    config_class: ClassVar[type] = RangeMCLConfig
    presets: ClassVar[dict] = {"default": RangeMCLConfig()}
    name: ClassVar[str] = "mcl-ranges"
    uses: ClassVar[frozenset] = frozenset({Sensor.ODOMETRY, Sensor.RANGES})

    def __init__(self, config: RangeMCLConfig | None = None) -> None:
        self.config = config = estimator_config("RangeMCL", RangeMCLConfig, config)
        self._particles: np.ndarray | None = None

    def reset(self, initial_pose: Pose2, seed, setup: SensorSetup) -> None:
        cfg = self.config
        sensor = range_sensor_of(setup)
        self._rng = np.random.default_rng(seed)
        self._sensor = sensor
        self._sigma = sensor.range_sigma * cfg.range_noise_scale
        self._noise = setup.odometry_noise
        self._map = {k: np.asarray(v, dtype=float) for k, v in setup.beacon_map.items()}
        spread = np.array([cfg.initial_position_sigma] * 2 + [cfg.initial_heading_sigma])
        p = initial_pose.as_array() + self._rng.normal(size=(cfg.n_particles, 3)) * spread
        p[:, 2] = wrap_angle(p[:, 2])
        self._particles = p
        self._log_w = np.full(cfg.n_particles, -np.log(cfg.n_particles))

    def step(self, step: Step) -> Estimate:
        if self._particles is None:
            raise NotResetError("RangeMCL")
        cfg, rng = self.config, self._rng
        m = cfg.n_particles
        u = step.odometry.as_array()
        sig = np.maximum(self._noise.sigmas(*u) * cfg.motion_noise_scale, 1e-6)
        self._particles = se2.compose(self._particles, u + rng.normal(size=(m, 3)) * sig)
        seen = [o for o in step.ranges if o.id in self._map]
        if seen:
            beacons = np.array([self._map[o.id] for o in seen])
            z = np.array([o.range for o in seen]) - self._sensor.range_bias
            ll = range_log_likelihood(self._particles, beacons, z, self._sigma,
                                      cfg.outlier_probability, self._sensor.max_range)
            log_w = self._log_w + ll
            self._log_w = log_w - logsumexp(log_w)
        w = np.exp(self._log_w)
        w /= w.sum()
        mean, cov = weighted_pose(self._particles, w)
        ess = effective_sample_size(w)
        resampled = ess < cfg.resample_threshold * m
        if resampled:
            self._particles = self._particles[systematic_resample(w, rng)]
            self._log_w = np.full(m, -np.log(m))
        return Estimate(Pose2.from_array(mean), cov,
                        {"ess": ess, "resampled": float(resampled), "n_readings": float(len(seen))})

    @property
    def particles(self) -> tuple[np.ndarray, np.ndarray]:
        """A copy of ``(particles (M, 3), weights (M,))`` after the last step."""
        if self._particles is None:
            raise NotResetError("RangeMCL", "particles")
        return self._particles.copy(), np.exp(self._log_w)
