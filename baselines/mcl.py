"""Monte Carlo localisation with a given landmark map, plain and augmented (kidnap recovery).

A particle filter over ``(x, y, theta)``, vectorised over particles: each step samples the
odometry motion model once per particle, weighs the particles by the range-bearing likelihood of
the readings of mapped landmarks (in log space), and resamples systematically when the effective
sample size falls below a fraction of the particle count.

The ``augmented`` preset is augmented MCL (Probabilistic Robotics, Table 8.3): short- and
long-term averages of the measurement likelihood, ``w_fast`` and ``w_slow``, and at each step a
fraction ``max(0, 1 - w_fast / w_slow)`` of the particles replaced by poses drawn uniformly over
the arena — the textbook answer to a kidnapping. With ``alpha_slow = alpha_fast = 0`` (the
default, as ROS AMCL ships) no particle is ever injected.

One deliberate change to Table 8.3: the likelihood averaged is the per-reading geometric mean of
the predictive likelihood ``sum_i w_i p(z | x_i)``, i.e. its ``1/n``-th power for ``n`` readings,
because the number of visible landmarks varies from step to step and a raw product would make the
averages jump with the count rather than with the fit. Steps without mapped readings leave the
averages alone.

Without identities (``association.method = "nn"``) each particle pairs each reading with the map
landmark that explains it best from that particle's pose (maximum-likelihood association, per
particle, as in FastSLAM's per-particle association); a reading that no landmark explains within
the individual gate contributes the gate's likelihood instead (an outlier floor), so one stray
reading cannot wipe out the right particles. ``Estimate.associations`` reports, per reading, the
landmark most of the posterior weight pairs it with (None where most of the weight finds it
outside every landmark's gate).

filterpy's resamplers draw from numpy's global generator and can index past the end when the
weights sum to slightly under one; :func:`systematic_resample` takes the run's generator and is
tested against ``filterpy.monte_carlo.systematic_resample`` on the same uniform draw.

References
----------
S. Thrun, W. Burgard, D. Fox, *Probabilistic Robotics*, MIT Press 2005, Tables 4.4, 5.6, 8.2, 8.3.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from baselines.association import AssociationConfig, check_identities, landmark_uses
from baselines.noise import NoiseConfig
from baselines.range_bearing import observation_model
from ratslam2.core import se2
from ratslam2.core.angles import angle_diff, circular_mean, wrap_angle
from ratslam2.core.config import (
    check_integer,
    check_probability,
    estimator_config,
    require_positive,
)
from ratslam2.core.interface import Estimate, NotResetError, Pose2, Sensor, Step
from ratslam2.core.readouts import ParticleBelief
from ratslam2.core.setup import SensorSetup

__all__ = [
    "MCLConfig",
    "MCL",
    "systematic_resample",
    "normalise_log_weights",
    "effective_sample_size",
    "log_likelihood",
    "weighted_pose",
    "associated_log_likelihood",
]


def _mcl_noise() -> NoiseConfig:
    # particles need a wider likelihood and motion floor than one Gaussian does (ours)
    return NoiseConfig(measurement_noise_scale=1.5, min_translation_sigma=2e-3, min_rotation_sigma=2e-3)


@dataclass(frozen=True)
class MCLConfig:
    """Configuration of :class:`MCL`; noise levels derive from the sensors' nominal noise.

    Parameters
    ----------
    n_particles : int
        M, the number of particles (>= 1).
    noise : NoiseConfig
        Motion and measurement noise; MCL's defaults widen the measurement sigmas by 1.5 and
        floor the motion sigmas at 2 mm and 2 mrad per step (ours).
    resample_threshold : float
        Resample when the effective sample size falls below this fraction of M, in [0, 1].
    alpha_slow, alpha_fast : float
        Rates of the long- and short-term likelihood averages (Table 8.3), in [0, 1];
        ``0 <= alpha_slow < alpha_fast`` injects random particles, 0 and 0 is plain MCL.
    initial_position_sigma : float
        Spread of the particles around the known start position (m, > 0).
    initial_heading_sigma : float
        Spread of their headings (rad, > 0).
    association : AssociationConfig
        ``known`` ids, or ``nn`` (per-particle maximum likelihood with the individual gate as
        an outlier floor); ``jcbb`` is not offered.
    """

    n_particles: int = 1000  # M
    noise: NoiseConfig = field(default_factory=_mcl_noise)
    resample_threshold: float = 0.5  # resample when ESS < threshold * M
    alpha_slow: float = 0.0  # long-term likelihood average rate (Table 8.3); 0 = plain MCL
    alpha_fast: float = 0.0  # short-term rate; 0 <= alpha_slow < alpha_fast to inject
    initial_position_sigma: float = 0.02  # m: spread of the particles around the known start
    initial_heading_sigma: float = 0.01  # rad
    association: AssociationConfig = field(default_factory=AssociationConfig)

    def __post_init__(self) -> None:
        check_integer("MCLConfig", "n_particles", self.n_particles, minimum=1)
        if not isinstance(self.association, AssociationConfig):
            raise ValueError(
                f"MCLConfig.association must be an AssociationConfig, got {type(self.association).__name__}"
            )
        if self.association.method == "jcbb":
            raise ValueError("MCLConfig.association.method must be 'known' or 'nn', got 'jcbb'")
        if not isinstance(self.noise, NoiseConfig):
            raise ValueError(f"MCLConfig.noise must be a NoiseConfig, got {type(self.noise).__name__}")
        require_positive("MCLConfig", self, ("initial_position_sigma", "initial_heading_sigma"))
        for name in ("resample_threshold", "alpha_slow", "alpha_fast"):
            check_probability("MCLConfig", name, getattr(self, name))
        if self.alpha_fast > 0 and not self.alpha_slow < self.alpha_fast:
            raise ValueError(
                f"MCLConfig.alpha_slow must be < alpha_fast (Table 8.3), got {self.alpha_slow} >= {self.alpha_fast}"
            )

    @property
    def augmented(self) -> bool:
        return self.alpha_fast > 0.0


def normalise_log_weights(log_weights) -> np.ndarray:
    """Normalised weights from log weights, shape (M,), computed without overflow."""
    lw = np.asarray(log_weights, dtype=float)
    if lw.ndim != 1 or lw.size == 0 or not np.all(np.isfinite(lw) | (lw == -np.inf)) or np.all(lw == -np.inf):
        raise ValueError("log_weights must be a non-empty 1-D array, finite or -inf, not all -inf")
    w = np.exp(lw - lw.max())
    return w / w.sum()


def effective_sample_size(weights) -> float:
    """:math:`1 / \\sum_i w_i^2` of normalised weights (Kong, Liu & Wong)."""
    w = np.asarray(weights, dtype=float)
    return float(1.0 / np.sum(w * w))


def systematic_resample(weights, rng) -> np.ndarray:
    """Systematic (low-variance) resampling, Probabilistic Robotics Table 4.4.

    One uniform draw ``u ~ U[0, 1)`` from ``rng`` places ``M`` pointers ``(u + i) / M``; pointer
    ``i`` selects the first particle whose cumulative weight exceeds it. The weights are
    normalised first, the last cumulative weight is set to exactly 1 and the last pointer is
    clipped, so no pointer runs past the end (filterpy's version can when the weights sum to
    slightly under one).

    Parameters
    ----------
    weights : array_like, shape (M,)
        Non-negative weights, not all zero (need not sum to one).
    rng : numpy.random.Generator
        The run's generator; exactly one ``rng.random()`` is drawn.

    Returns
    -------
    numpy.ndarray of int, shape (M,)
        Indices of the selected particles, non-decreasing.
    """
    w = np.asarray(weights, dtype=float)
    if w.ndim != 1 or w.size == 0 or not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
        raise ValueError("weights must be a non-empty 1-D array of finite values >= 0, not all 0")
    m = w.size
    cumulative = np.cumsum(w / w.sum())
    cumulative[-1] = 1.0
    positions = (rng.random() + np.arange(m)) / m
    # (u + m - 1) / m can round up to exactly 1.0 for u just under 1: clip the last pointer.
    return np.minimum(np.searchsorted(cumulative, positions, side="right"), m - 1)


def log_likelihood(particles, landmarks, measurements, sigmas) -> np.ndarray:
    """Log density of range-bearing readings for every particle (Table 6.4), shape (M,).

    .. math::

        \\log p(z \\mid x) = \\sum_k -\\tfrac12\\left(\\frac{\\Delta r_k}{\\sigma_r}\\right)^2
        - \\tfrac12\\left(\\frac{\\Delta\\phi_k}{\\sigma_\\phi}\\right)^2 - \\log(2\\pi\\sigma_r\\sigma_\\phi)

    Parameters
    ----------
    particles : array_like, shape (M, 3)
    landmarks : array_like, shape (K, 2)
        Map positions of the landmarks read.
    measurements : array_like, shape (K, 2)
        ``(range, bearing)`` readings.
    sigmas : array_like, shape (2,)
        ``(sigma_r, sigma_phi)``.
    """
    p = np.asarray(particles, dtype=float)
    m = np.asarray(landmarks, dtype=float)
    z = np.asarray(measurements, dtype=float)
    sr, sb = (float(v) for v in sigmas)
    zhat = observation_model(p[:, None, :], m[None, :, :])  # (M, K, 2)
    dr = (z[None, :, 0] - zhat[..., 0]) / sr
    db = angle_diff(z[None, :, 1], zhat[..., 1]) / sb
    return -0.5 * np.sum(dr * dr + db * db, axis=1) - z.shape[0] * np.log(2 * np.pi * sr * sb)


def associated_log_likelihood(particles, landmarks, measurements, sigmas, gate: float):
    """Per-particle maximum-likelihood association of anonymous readings and its log density.

    For particle i and reading k, the landmark j minimising the whitened squared residual
    ``d2_ikj`` is chosen; ``min(d2_ikj, gate)`` enters the Gaussian log density of
    :func:`log_likelihood` (the gate is the outlier floor).

    Parameters
    ----------
    particles : array_like, shape (M, 3)
    landmarks : array_like, shape (L, 2)
        Map positions of every landmark (L >= 1).
    measurements : array_like, shape (K, 2)
    sigmas : array_like, shape (2,)
    gate : float
        Floor of the per-reading log density, as a whitened squared residual.

    Returns
    -------
    log_like : numpy.ndarray, shape (M,)
    choice : numpy.ndarray of int, shape (M, K)
        The landmark index each particle pairs each reading with, -1 beyond the gate.
    """
    p = np.asarray(particles, dtype=float)
    m = np.asarray(landmarks, dtype=float)
    z = np.asarray(measurements, dtype=float)
    sr, sb = (float(v) for v in sigmas)
    zhat = observation_model(p[:, None, :], m[None, :, :])  # (M, L, 2)
    dr = (z[None, :, None, 0] - zhat[:, None, :, 0]) / sr  # (M, K, L)
    db = angle_diff(z[None, :, None, 1], zhat[:, None, :, 1]) / sb
    d2 = dr * dr + db * db
    choice = np.argmin(d2, axis=2)
    best = np.take_along_axis(d2, choice[..., None], axis=2)[..., 0]
    choice = np.where(best <= gate, choice, -1)
    ll = -0.5 * np.sum(np.minimum(best, gate), axis=1) - z.shape[0] * np.log(2 * np.pi * sr * sb)
    return ll, choice


def weighted_pose(particles, weights) -> tuple[np.ndarray, np.ndarray]:
    """Weighted mean pose (circular mean heading) and covariance (3, 3) of a particle set."""
    p = np.asarray(particles, dtype=float)
    w = np.asarray(weights, dtype=float)
    mean = np.array([w @ p[:, 0], w @ p[:, 1], circular_mean(p[:, 2], w)])
    d = p - mean
    d[:, 2] = wrap_angle(d[:, 2])
    cov = (d * w[:, None]).T @ d
    return mean, 0.5 * (cov + cov.T)


class MCL:
    """Monte Carlo localisation on the given landmark map; ``augmented`` recovers from kidnaps.

    The estimate is the weighted mean of the particles after the measurement update, before
    resampling and injection; injected particles join it once a reading has weighed them.

    ``Estimate.info``: ``ess`` (effective sample size after the update), ``resampled`` (0/1),
    ``injected`` (random particles added this step), ``w_fast``/``w_slow`` ratio as
    ``likelihood_ratio``.
    """

    config_class: ClassVar[type] = MCLConfig
    presets: ClassVar[dict] = {
        "default": MCLConfig(),
        "augmented": MCLConfig(alpha_slow=0.001, alpha_fast=0.05),
        # anonymous readings, associated per particle
        "nn": MCLConfig(association=AssociationConfig(method="nn")),
        "augmented-nn": MCLConfig(alpha_slow=0.001, alpha_fast=0.05, association=AssociationConfig(method="nn")),
    }
    name: ClassVar[str] = "mcl"
    #: The default configuration's sensors; an instance's ``uses`` follows its association.
    uses: ClassVar[frozenset] = frozenset({Sensor.ODOMETRY, Sensor.LANDMARKS})
    #: ``Estimate.associations`` holds landmark-map ids.
    association_ids: ClassVar[str] = "map"

    def __init__(self, config: MCLConfig | None = None) -> None:
        self.config = config = estimator_config("MCL", MCLConfig, config)
        self.uses = landmark_uses(config.association)
        self._particles: np.ndarray | None = None

    def reset(self, initial_pose: Pose2, seed, setup: SensorSetup) -> None:
        cfg = self.config
        if setup.landmark_sensor is None:
            raise ValueError("MCL needs SensorSetup.landmark_sensor (range and bearing noise)")
        if not setup.landmark_map:
            raise ValueError("MCL needs a non-empty SensorSetup.landmark_map (localisation on a given map)")
        check_identities("MCL", "MCLConfig", "mcl:nn", cfg.association, setup)
        self._rng = np.random.default_rng(seed)
        self._sigmas = cfg.noise.measurement_sigmas(setup.landmark_sensor)
        self._noise = setup.odometry_noise
        self._map = {k: np.asarray(v, dtype=float) for k, v in setup.landmark_map.items()}
        self._map_ids = np.array(list(self._map), dtype=int)
        self._map_xy = np.array([self._map[k] for k in self._map_ids]).reshape(-1, 2)
        self._gate = cfg.association.gate
        self._bounds = setup.bounds
        m = cfg.n_particles
        spread = np.array([cfg.initial_position_sigma] * 2 + [cfg.initial_heading_sigma])
        p = initial_pose.as_array() + self._rng.normal(size=(m, 3)) * spread
        p[:, 2] = wrap_angle(p[:, 2])
        self._particles = p
        self._log_w = np.full(m, -np.log(m))
        self._fresh = np.zeros(m, dtype=bool)  # injected, not yet weighed by a reading
        self._w_slow = 0.0
        self._w_fast = 0.0

    def _random_poses(self, n: int) -> np.ndarray:
        x0, y0, x1, y1 = self._bounds
        u = self._rng.random((n, 3))
        return np.column_stack([x0 + (x1 - x0) * u[:, 0], y0 + (y1 - y0) * u[:, 1],
                                wrap_angle(np.pi - 2 * np.pi * u[:, 2])])

    def step(self, step: Step) -> Estimate:
        if self._particles is None:
            raise NotResetError("MCL")
        cfg, rng = self.config, self._rng
        m = cfg.n_particles
        u = step.odometry.as_array()
        sig = cfg.noise.motion_sigmas(self._noise, u)
        self._particles = se2.compose(self._particles, u + rng.normal(size=(m, 3)) * sig)

        known = cfg.association.known
        seen = [o for o in step.landmarks if o.id in self._map] if known else list(step.landmarks)
        injected = 0
        resampled = 0
        ratio = 1.0
        choice = None
        if seen:
            z = np.array([[o.range, o.bearing] for o in seen])
            if known:
                lm = np.array([self._map[o.id] for o in seen])
                ll = log_likelihood(self._particles, lm, z, self._sigmas)
            else:
                ll, choice = associated_log_likelihood(self._particles, self._map_xy, z, self._sigmas, self._gate)
            log_w = self._log_w + ll
            # log of the predictive likelihood sum_i w_i p(z|x_i), per reading (see module doc)
            top = log_w.max()
            log_pred = top + np.log(np.sum(np.exp(log_w - top)))
            w_avg = float(np.exp(log_pred / len(seen)))
            if cfg.augmented:
                if self._w_slow == 0.0:  # first reading: start both averages at it
                    self._w_slow = self._w_fast = w_avg
                self._w_slow += cfg.alpha_slow * (w_avg - self._w_slow)
                self._w_fast += cfg.alpha_fast * (w_avg - self._w_fast)
                ratio = self._w_fast / self._w_slow if self._w_slow > 0 else 1.0
            self._log_w = log_w - log_pred  # normalised in log space
            self._fresh[:] = False
        w = np.exp(self._log_w)
        # The belief after the update is the estimate. Injected particles that no reading has
        # weighed yet are guesses, not belief: they are left out of it until one does.
        w_belief = np.where(self._fresh, 0.0, w)
        total = w_belief.sum()
        w_belief = w if total <= 0 else w_belief / total
        mean, cov = weighted_pose(self._particles, w_belief)
        associations = None if known else self._vote(choice, w_belief, len(step.landmarks))
        ess = effective_sample_size(w)
        p_inject = max(0.0, 1.0 - ratio) if cfg.augmented else 0.0
        if p_inject > 0.0 or ess < cfg.resample_threshold * m:
            idx = systematic_resample(w, rng)
            self._particles = self._particles[idx]
            self._fresh = self._fresh[idx]
            resampled = 1
            if p_inject > 0.0:
                replace = rng.random(m) < p_inject
                injected = int(replace.sum())
                self._particles[replace] = self._random_poses(injected)
                self._fresh |= replace
            self._log_w = np.full(m, -np.log(m))
        return Estimate(
            Pose2.from_array(mean),
            cov,
            {"ess": ess, "resampled": float(resampled),
             "injected": float(injected), "likelihood_ratio": float(ratio)},
            associations,
        )

    def _vote(self, choice, weights, n_readings: int) -> tuple[int | None, ...]:
        """Per reading, the map id with the most posterior weight behind it (None: outside the gates)."""
        if choice is None:
            return (None,) * n_readings
        n_map = len(self._map_ids)
        out: list[int | None] = []
        for k in range(choice.shape[1]):
            votes = np.bincount(choice[:, k] + 1, weights=weights, minlength=n_map + 1)
            top = int(np.argmax(votes))
            out.append(None if top == 0 else int(self._map_ids[top - 1]))
        return tuple(out)

    @property
    def particles(self) -> tuple[np.ndarray, np.ndarray]:
        """A copy of ``(particles (M, 3), weights (M,))`` after the last step."""
        if self._particles is None:
            raise NotResetError("MCL", "particles")
        return self._particles.copy(), np.exp(self._log_w)

    def belief(self) -> ParticleBelief:
        """The particles' positions and weights after the last step, without the injected
        particles no reading has weighed yet (as in the estimate; all of them if every one is)."""
        if self._particles is None:
            raise NotResetError("MCL", "belief")
        w = np.exp(self._log_w)
        weighed = np.where(self._fresh, 0.0, w)
        w = weighed if weighed.sum() > 0 else w
        return ParticleBelief(self._particles[:, :2], w / w.sum())
