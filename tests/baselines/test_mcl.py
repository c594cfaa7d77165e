"""MCL: the seeded resampler against filterpy's, the likelihood against a direct loop, localisation
and kidnap recovery on synthetic runs."""

from dataclasses import replace

import numpy as np
import pytest
from filterpy.monte_carlo import systematic_resample as filterpy_systematic_resample
from scipy.stats import norm

from baselines.mcl import (
    MCL,
    MCLConfig,
    effective_sample_size,
    log_likelihood,
    normalise_log_weights,
    systematic_resample,
    weighted_pose,
)
from ratslam2.core.angles import angle_diff
from ratslam2.core.contract import synthetic_episode
from ratslam2.core.interface import NotResetError, Odometry, Pose2, Step


@pytest.mark.parametrize("seed", range(6))
def test_systematic_resample_matches_filterpy_on_the_same_uniform_draw(seed):
    weights = np.random.default_rng(100 + seed).gamma(0.3, size=200)
    weights /= weights.sum()
    np.random.seed(seed)  # filterpy draws its offset from numpy's global generator
    expected = filterpy_systematic_resample(weights)
    ours = systematic_resample(weights, np.random.RandomState(seed))  # the same single draw
    np.testing.assert_array_equal(ours, expected)


@pytest.mark.parametrize("seed", range(4))
def test_systematic_resample_keeps_the_count_and_the_weights(seed):
    rng = np.random.default_rng(seed)
    n = 500
    weights = rng.gamma(0.5, size=n)
    idx = systematic_resample(weights, rng)
    assert idx.shape == (n,) and idx.min() >= 0 and idx.max() < n
    counts = np.bincount(idx, minlength=n)
    expected = n * weights / weights.sum()
    # low-variance property: every particle is copied floor or ceil of n * w times
    assert np.all(counts >= np.floor(expected) - 1e-9) and np.all(counts <= np.ceil(expected) + 1e-9)
    assert counts.sum() == n


class _Fixed:
    def __init__(self, u):
        self.u = u

    def random(self):
        return self.u


def test_systematic_resample_never_runs_past_the_end_when_weights_sum_under_one():
    n = 64
    weights = np.full(n, (1.0 - 1e-9) / n)
    idx = systematic_resample(weights, _Fixed(np.nextafter(1.0, 0.0)))
    assert idx.max() == n - 1 and idx.shape == (n,)


def test_systematic_resample_uses_only_the_given_generator():
    w = np.random.default_rng(0).random(50)
    np.random.seed(1)
    a = systematic_resample(w, np.random.default_rng(7))
    np.random.seed(2)
    b = systematic_resample(w, np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)


def test_systematic_resample_rejects_bad_weights():
    for bad in ([], [0.0, 0.0], [0.5, np.nan], [-0.1, 1.0]):
        with pytest.raises(ValueError, match="weights"):
            systematic_resample(np.array(bad), np.random.default_rng(0))


def test_log_likelihood_matches_a_direct_loop_over_particles_and_readings():
    rng = np.random.default_rng(3)
    particles = np.column_stack([rng.uniform(0, 5, 30), rng.uniform(0, 5, 30), rng.uniform(-np.pi, np.pi, 30)])
    lm = rng.uniform(0, 5, (4, 2))
    z = np.column_stack([rng.uniform(0.5, 4, 4), rng.uniform(-np.pi, np.pi, 4)])
    sig = (0.1, 0.05)
    got = log_likelihood(particles, lm, z, sig)
    for i, p in enumerate(particles):
        total = 0.0
        for (mx, my), (r, b) in zip(lm, z):
            rhat = np.hypot(mx - p[0], my - p[1])
            bhat = np.arctan2(my - p[1], mx - p[0]) - p[2]
            total += norm.logpdf(r, rhat, sig[0]) + norm.logpdf(angle_diff(b, bhat), 0.0, sig[1])
        assert got[i] == pytest.approx(total, rel=1e-10)


def test_normalised_log_weights_survive_huge_magnitudes():
    w = normalise_log_weights(np.array([-1e5, -1e5 - np.log(3.0), -np.inf]))
    np.testing.assert_allclose(w, [0.75, 0.25, 0.0])
    assert effective_sample_size(np.full(10, 0.1)) == pytest.approx(10.0)


def test_weighted_pose_averages_headings_across_pi():
    particles = np.array([[0.0, 0.0, np.pi - 0.1], [2.0, 0.0, -np.pi + 0.1]])
    mean, cov = weighted_pose(particles, np.array([0.5, 0.5]))
    assert mean[0] == pytest.approx(1.0)
    assert abs(angle_diff(mean[2], np.pi)) < 1e-12
    assert cov[2, 2] == pytest.approx(0.01)


def _nominal(config):
    """The synthetic streams' noise is exactly the nominal one: no slip inflation."""
    noise = replace(config.noise, motion_noise_scale=1.0, turn_translation_sigma=0.0, turn_rotation_sigma=0.0)
    return replace(config, noise=noise)


def _errors(est, ep, seed=0):
    est.reset(ep.initial_pose, np.random.SeedSequence(seed), ep.setup)
    out = []
    infos = []
    for k, s in enumerate(ep.steps):
        e = est.step(s)
        out.append(np.hypot(e.pose.x - ep.truth[k, 0], e.pose.y - ep.truth[k, 1]))
        infos.append(e.info)
    return np.array(out), infos


def test_mcl_localises_far_better_than_dead_reckoning_and_keeps_its_particle_count():
    ep = synthetic_episode(200, 5)
    mcl = MCL(_nominal(MCLConfig(n_particles=300)))
    err, _ = _errors(mcl, ep)
    pose, dr = ep.initial_pose, []
    for k, s in enumerate(ep.steps):
        pose = pose.compose(s.odometry)
        dr.append(np.hypot(pose.x - ep.truth[k, 0], pose.y - ep.truth[k, 1]))
    assert np.sqrt(np.mean(err**2)) < 0.25 * np.sqrt(np.mean(np.square(dr)))
    particles, weights = mcl.particles
    assert particles.shape == (300, 3) and weights.shape == (300,)
    assert weights.sum() == pytest.approx(1.0)


def test_augmented_mcl_injects_after_a_kidnap_and_recovers_while_plain_mcl_does_not():
    ep = synthetic_episode(260, 6, kidnap_at=120, kidnap_pose=Pose2(8.0, 7.5, -2.0))
    err_aug, info_aug = _errors(MCL(_nominal(MCL.presets["augmented"])), ep)
    err_plain, info_plain = _errors(MCL(_nominal(MCLConfig())), ep)
    assert all(i["injected"] == 0 for i in info_plain)
    assert sum(i["injected"] for i in info_aug[120:135]) > 0
    assert err_plain[119] < 0.3 and err_plain[121] > 2.0  # tracked, then kidnapped
    assert np.mean(err_plain[-40:]) > 1.0  # plain MCL stays lost
    assert np.all(err_aug[150:] < 0.3)  # augmented MCL recovered within 30 steps and holds


@pytest.mark.parametrize("field, value", [("n_particles", 0), ("alpha_fast", 2.0), ("resample_threshold", -1.0)])
def test_bad_config_is_rejected_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        MCLConfig(**{field: value})


def test_injection_rates_must_be_ordered_as_in_table_8_3():
    with pytest.raises(ValueError, match="alpha_slow"):
        MCLConfig(alpha_slow=0.2, alpha_fast=0.1)


def test_step_and_particles_before_reset_raise_not_reset():
    mcl = MCL()
    with pytest.raises(NotResetError, match=r"^MCL\.step called before reset$"):
        mcl.step(Step(1.0, Odometry(0.1, 0.0, 0.0)))
    with pytest.raises(NotResetError, match="MCL.particles"):
        mcl.particles


def test_mcl_noise_section_widens_the_measurement_and_the_motion_floor():
    noise = MCLConfig().noise
    assert (noise.measurement_noise_scale, noise.min_translation_sigma, noise.min_rotation_sigma) == (1.5, 2e-3, 2e-3)
    assert (noise.motion_noise_scale, noise.turn_translation_sigma, noise.turn_rotation_sigma) == (3.0, 0.4, 0.6)
