"""Hippocampal-sensory learners (ratslam2.model.memory, ratslam2.model.pseudoinverse): exact recall where
promised, closed forms, the Greville/OPIUM recursion against direct references, validation."""

import math

import numpy as np
import pytest
from scipy.stats import norm

from ratslam2.model.memory import (
    KINDS,
    Learner,
    MemoryConfig,
    make_learner,
    rectified_normal_mean,
)
from ratslam2.model.pseudoinverse import (
    AnalyticPinvLearner,
    IterativePinvLearner,
    greville_update,
    pinv_weights,
)

N_S, N_H = 24, 40


def _scaffold_like_h(rng, n, n_h=N_H, modules=(27, 64), gamma=0.1, psi=0.9):
    """h = ReLU(W g - theta) for n distinct one-hot grid states g (sparse W, eq. 14-15)."""
    n_g = sum(modules)
    w = rng.normal(size=(n_h, n_g)) * (rng.random((n_h, n_g)) < gamma)
    theta = math.sqrt(len(modules) * gamma) * norm.ppf(psi)
    cells = [rng.choice(m, size=n) for m in modules]
    g = np.zeros((n, n_g))
    offset = 0
    for m, c in zip(modules, cells):
        g[np.arange(n), offset + c] = 1.0
        offset += m
    return np.maximum(g @ w.T - theta, 0.0), theta


def _pairs(seed, k, n_s=N_S, n_h=N_H):
    rng = np.random.default_rng(seed)
    h, _ = _scaffold_like_h(rng, k, n_h)
    h[h.sum(axis=1) == 0, 0] = 1.0  # a silent h carries no association; keep tests meaningful
    return rng.normal(size=(k, n_s)), h


def _config(kind, **kw):
    return MemoryConfig(kind=kind, h_mean=0.05 if "centred" in kind else None, **kw)


# ---- one stored pair ----------------------------------------------------------------------


@pytest.mark.parametrize("kind", [k for k in KINDS if k != "iterative-pinv"])
def test_one_stored_pair_is_recalled_exactly(kind):
    s, h = _pairs(1, 1)
    learner = make_learner(_config(kind), N_S, N_H)
    learner.learn(s[0], h[0])
    np.testing.assert_allclose(learner.recall_s(h[0]), s[0], atol=1e-12)
    np.testing.assert_allclose(learner.recall_h(s[0]), h[0], atol=1e-12)
    assert learner.n_stored == 1


def test_iterative_pinv_one_pair_is_shrunk_by_the_ridge_epsilon_squared():
    # Theta_0 = I/eps^2 makes W = y x^T / (|x|^2 + eps^2): recall is y |x|^2 / (|x|^2 + eps^2).
    s, h = _pairs(2, 1)
    eps = 0.3
    learner = make_learner(MemoryConfig(kind="iterative-pinv", epsilon_hs=eps, epsilon_sh=eps), N_S, N_H)
    learner.learn(s[0], h[0])
    shrink_s = (h[0] @ h[0]) / (h[0] @ h[0] + eps**2)
    shrink_h = (s[0] @ s[0]) / (s[0] @ s[0] + eps**2)
    np.testing.assert_allclose(learner.recall_s(h[0]), shrink_s * s[0], rtol=1e-12)
    np.testing.assert_allclose(learner.recall_h(s[0]), shrink_h * h[0], rtol=1e-12)


def test_report_plain_norm_hebbian_does_not_recall_one_pair_exactly():
    # ERRATA 8: dividing by |h| instead of |h|^2 scales the recall by |h|.
    s, h = _pairs(3, 1)
    learner = make_learner(MemoryConfig(kind="hebbian", normalisation="report"), N_S, N_H)
    learner.learn(s[0], h[0])
    np.testing.assert_allclose(learner.recall_s(h[0]), np.linalg.norm(h[0]) * s[0], rtol=1e-12)
    assert not np.allclose(learner.recall_s(h[0]), s[0], rtol=1e-3)


def test_delta_reinforcement_recalls_the_newest_pair_exactly_after_many():
    s, h = _pairs(4, 30)
    learner = make_learner(MemoryConfig(kind="hebbian-reinforced"), N_S, N_H)
    learner.learn_sequence(s, h)
    np.testing.assert_allclose(learner.recall_s(h[-1]), s[-1], atol=1e-10)
    np.testing.assert_allclose(learner.recall_h(s[-1]), h[-1], atol=1e-10)


def test_naive_hebbian_is_the_sum_of_normalised_outer_products():
    s, h = _pairs(5, 12)
    learner = make_learner(MemoryConfig(kind="hebbian"), N_S, N_H)
    learner.learn_sequence(s, h)
    w_sh = sum(np.outer(si, hi) / (hi @ hi) for si, hi in zip(s, h))
    w_hs = sum(np.outer(hi, si) / (si @ si) for si, hi in zip(s, h))
    np.testing.assert_allclose(learner.weights_sh, w_sh, rtol=1e-12)
    np.testing.assert_allclose(learner.weights_hs, w_hs, rtol=1e-12)


def test_centred_hebbian_recall_adds_and_subtracts_h_mean():
    s, h = _pairs(6, 5)
    hbar = 0.07
    learner = make_learner(MemoryConfig(kind="hebbian-centred", h_mean=hbar), N_S, N_H)
    learner.learn_sequence(s, h)
    hc = h - hbar
    w_sh = sum(np.outer(si, hi) / (hi @ hi) for si, hi in zip(s, hc))
    np.testing.assert_allclose(learner.recall_s(h[2]), w_sh @ hc[2], rtol=1e-12)
    w_hs = sum(np.outer(hi, si) / (si @ si) for si, hi in zip(s, hc))
    np.testing.assert_allclose(learner.recall_h(s[2]), w_hs @ s[2] + hbar, rtol=1e-12)


def test_literal_reinforcement_first_update_is_hebbian_then_uses_the_other_maps_residual():
    s, h = _pairs(7, 2)
    learner = make_learner(MemoryConfig(kind="hebbian-reinforced", reinforcement="literal"), N_S, N_H)
    learner.learn(s[0], h[0])
    w_sh0 = np.outer(s[0], h[0]) / (h[0] @ h[0])
    w_hs0 = np.outer(h[0], s[0]) / (s[0] @ s[0])
    np.testing.assert_allclose(learner.weights_sh, w_sh0, rtol=1e-12)
    learner.learn(s[1], h[1])
    expect_sh = w_sh0 + np.outer(s[1], h[1] - w_hs0 @ s[1]) / (h[1] @ h[1])
    np.testing.assert_allclose(learner.weights_sh, expect_sh, rtol=1e-12)


# ---- rectified-normal mean (ERRATA 4) -----------------------------------------------------


@pytest.mark.parametrize("mu,sigma", [(0.3, 1.2), (-0.57, 0.55), (1.5, 0.4), (0.0, 2.0)])
def test_rectified_normal_mean_matches_monte_carlo(mu, sigma):
    x = np.random.default_rng(0).normal(mu, sigma, size=400_000)
    mc = np.maximum(x, 0).mean()
    stderr = np.maximum(x, 0).std() / math.sqrt(x.size)
    assert abs(rectified_normal_mean(mu, sigma) - mc) < 5 * stderr


def test_report_inverse_cdf_form_of_rectified_mean_is_wrong():
    # eq. 22 as printed: mu * Phi^-1(mu/sigma) + sigma * phi(mu/sigma); its Erf form likewise.
    from scipy.special import erf

    mu, sigma = 0.3, 1.2
    right = rectified_normal_mean(mu, sigma)
    assert right == pytest.approx(0.644, abs=5e-4)
    printed = mu * norm.ppf(mu / sigma) + sigma * norm.pdf(mu / sigma)
    erf_form = mu / 2 * erf(1 + mu / sigma / math.sqrt(2)) + sigma * norm.pdf(mu / sigma)
    assert abs(printed - right) > 0.05
    assert abs(erf_form - right) > 0.03


def test_rectified_normal_mean_with_zero_sigma_is_relu():
    assert rectified_normal_mean(0.4, 0.0) == 0.4
    assert rectified_normal_mean(-0.4, 0.0) == 0.0


# ---- the Greville / OPIUM recursion -------------------------------------------------------


def test_inhibition_is_the_regularised_inverse_autocorrelation():
    # Theta_k = (eps^2 I + X X^T)^-1: the update subtracts psi b^T (adding it would grow Theta).
    s, h = _pairs(8, 10)
    eps = 0.5
    learner = IterativePinvLearner(MemoryConfig(epsilon_hs=eps, epsilon_sh=eps), N_S, N_H)
    learner.learn_sequence(s, h)
    expect = np.linalg.inv(eps**2 * np.eye(N_S) + s.T @ s)
    np.testing.assert_allclose(learner.inhibition_hs, expect, rtol=1e-9, atol=1e-12)
    assert np.linalg.eigvalsh(learner.inhibition_hs).max() <= 1 / eps**2 * (1 + 1e-12)
    ridge = h.T @ s @ expect
    np.testing.assert_allclose(learner.weights_hs, ridge, rtol=1e-8, atol=1e-10)


def test_adding_instead_of_subtracting_in_the_theta_update_misses_the_pinv():
    # The sign error of one public re-implementation, run directly: it does not converge.
    s, h = _pairs(9, 10)
    theta = np.eye(N_S) / 0.01**2
    w = np.zeros((N_H, N_S))
    for x, y in zip(s, h):
        psi = theta @ x
        b = psi / (1 + x @ psi)
        w += np.outer(y - w @ x, b)
        theta += np.outer(psi, b)  # wrong sign
    good = AnalyticPinvLearner(MemoryConfig(kind="analytic-pinv"), N_S, N_H)
    good.learn_sequence(s, h)
    assert np.abs(w - good.weights_hs).max() > 1e-2


@pytest.mark.parametrize("k", [10, 60])  # fewer and more pairs than input neurons
def test_iterative_stationary_converges_to_analytic_with_small_epsilon(k):
    s, h = _pairs(10, k)
    eps = 1e-4
    it = make_learner(MemoryConfig(kind="iterative-pinv", epsilon_hs=eps, epsilon_sh=eps), N_S, N_H)
    an = make_learner(MemoryConfig(kind="analytic-pinv"), N_S, N_H)
    it.learn_sequence(s, h)
    an.learn_sequence(s, h)
    for a, b in ((it.weights_hs, an.weights_hs), (it.weights_sh, an.weights_sh)):
        # the ridge bias is ~ eps^2 / sigma_min^2; H here has small singular values
        assert np.abs(a - b).max() < 1e-4 * max(1.0, np.abs(b).max())
    np.testing.assert_allclose(it.recall_s(h), an.recall_s(h), atol=1e-4)
    np.testing.assert_allclose(it.recall_h(s), an.recall_h(s), atol=1e-4)


def test_forgetting_update_matches_a_direct_dense_algorithm_4():
    s, h = _pairs(11, 15)
    eps, m = 0.1, 1.0
    learner = IterativePinvLearner(MemoryConfig(forgetting=True, epsilon_hs=eps, epsilon_sh=eps), N_S, N_H)
    theta = np.eye(N_H) / eps**2
    w = np.zeros((N_S, N_H))
    for x, y in zip(h, s):  # the h -> s map, written from Algorithm 4 line by line
        b = theta @ x / (1 + x @ theta @ x)
        e = y - w @ x
        big_e = np.linalg.norm(e) / (m * N_H)
        gamma = 1 / (1 + (1 - np.exp(-big_e)) / eps)
        theta = gamma * (theta - np.outer(theta @ x, b) + (1 - np.exp(-big_e)) / eps * np.eye(N_H))
        w = w + np.outer(e, b)
    learner.learn_sequence(s, h)
    np.testing.assert_allclose(learner.inhibition_sh, theta, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(learner.weights_sh, w, rtol=1e-9, atol=1e-12)


def test_greville_kernel_updates_in_place_and_returns_the_prior_error():
    rng = np.random.default_rng(12)
    w = np.asfortranarray(rng.normal(size=(3, 5)))
    theta = np.asfortranarray(np.eye(5) * 4.0)
    x, y = rng.normal(size=5), rng.normal(size=3)
    w_before = w.copy()
    err = greville_update(w, theta, x, y)
    np.testing.assert_allclose(err, y - w_before @ x)
    np.testing.assert_allclose(w @ x, w_before @ x + err * (4 * x @ x) / (1 + 4 * x @ x))


def test_analytic_beyond_capacity_is_the_least_squares_solution():
    s, h = _pairs(13, 70)  # more pairs than hippocampal cells
    an = make_learner(MemoryConfig(kind="analytic-pinv"), N_S, N_H)
    an.learn_sequence(s, h)
    ref = np.linalg.lstsq(h, s, rcond=None)[0].T
    np.testing.assert_allclose(an.weights_sh, ref, atol=1e-9)
    np.testing.assert_allclose(pinv_weights(h.T, s.T), ref, atol=1e-9)


def test_zero_padded_reading_keeps_w_hs_and_does_not_recall_a_single_pair_exactly():
    rng = np.random.default_rng(14)
    fixed, _ = _scaffold_like_h(rng, 120)  # N_patts = 120 > N_H
    s = rng.normal(size=(3, N_S))
    seen = AnalyticPinvLearner(MemoryConfig(kind="analytic-pinv"), N_S, N_H)
    padded = make_learner(MemoryConfig(kind="analytic-pinv", analytic_reading="zero-padded"),
                          N_S, N_H, fixed_points=fixed.T)
    for i in range(3):
        seen.learn(s[i], fixed[5 * i])
        padded.learn(s[i], fixed[5 * i])
    np.testing.assert_allclose(padded.weights_hs, seen.weights_hs, atol=1e-10)
    ref = s.T @ np.linalg.pinv(fixed.T)[[0, 5, 10]]
    np.testing.assert_allclose(padded.weights_sh, ref, atol=1e-9)
    assert np.abs(padded.recall_s(fixed[0]) - s[0]).max() > 1e-2


# ---- interface, validation, dtype ---------------------------------------------------------


@pytest.mark.parametrize("kind", KINDS)
def test_every_kind_follows_the_learner_protocol_and_recalls_in_batches(kind):
    s, h = _pairs(15, 6)
    learner = make_learner(_config(kind), N_S, N_H)
    assert isinstance(learner, Learner)
    learner.learn_sequence(s, h)
    batch = h.reshape(2, 3, N_H)
    out = learner.recall_s(batch)
    assert out.shape == (2, 3, N_S)
    np.testing.assert_allclose(out[1, 2], learner.recall_s(h[5]), atol=1e-12)
    assert learner.recall_h(s.reshape(3, 2, N_S)).shape == (3, 2, N_H)


@pytest.mark.parametrize("kind", KINDS)
def test_bad_shape_or_nan_is_rejected_naming_the_argument(kind):
    learner = make_learner(_config(kind), N_S, N_H)
    s, h = np.zeros(N_S), np.ones(N_H)
    with pytest.raises(ValueError, match=r"^s must have shape \(24,\)"):
        learner.learn(np.zeros(N_S + 1), h)
    with pytest.raises(ValueError, match=r"^h must have shape"):
        learner.learn(s, np.ones((N_H, 1)))
    bad = s.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match=r"^s contains NaN"):
        learner.learn(bad, h)
    with pytest.raises(ValueError, match=r"^s contains NaN"):
        learner.recall_h(bad)
    with pytest.raises(ValueError, match=r"^h must have shape \(\.\.\., 40\)"):
        learner.recall_s(np.ones((2, N_H - 1)))
    assert learner.n_stored == 0


@pytest.mark.parametrize(
    "kw,field",
    [
        ({"kind": "oja"}, "kind"),
        ({"kind": "hebbian-centred"}, "h_mean"),
        ({"epsilon_hs": 0.0}, "epsilon_hs"),
        ({"m_sh": -1.0}, "m_sh"),
        ({"dtype": "float16"}, "dtype"),
        ({"rcond": 2.0}, "rcond"),
        ({"normalisation": "l1"}, "normalisation"),
    ],
)
def test_config_rejects_bad_values_naming_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        MemoryConfig(**kw)


def test_make_learner_rejects_bad_sizes():
    with pytest.raises(ValueError, match="n_h"):
        make_learner(MemoryConfig(), 4, 0)


@pytest.mark.parametrize("kind", ["iterative-pinv", "hebbian-reinforced", "analytic-pinv"])
def test_float32_option_keeps_its_dtype_and_agrees_with_float64(kind):
    s, h = _pairs(16, 20)
    l32 = make_learner(MemoryConfig(kind=kind, dtype="float32"), N_S, N_H)
    l64 = make_learner(MemoryConfig(kind=kind), N_S, N_H)
    l32.learn_sequence(s, h)
    l64.learn_sequence(s, h)
    out32 = l32.recall_s(h)
    assert out32.dtype == np.float32 and l32.weights_hs.dtype == np.float32
    np.testing.assert_allclose(out32, l64.recall_s(h), atol=2e-3 * np.abs(s).max())


def test_config_loads_from_a_toml_table():
    from ratslam2.core.config import from_mapping

    cfg = from_mapping(MemoryConfig, {"kind": "iterative-pinv", "forgetting": True, "epsilon_sh": 0.2})
    assert cfg == MemoryConfig(kind="iterative-pinv", forgetting=True, epsilon_sh=0.2)
    with pytest.raises(ValueError, match="unknown key"):
        from_mapping(MemoryConfig, {"epsilon": 0.1})


def test_hippocampal_mean_is_exact_for_the_mean_init():
    # pre-activation = sum of M entries N(mu, sigma^2): exactly normal, so h-bar is exact.
    from ratslam2.model.memory import hippocampal_mean

    rng = np.random.default_rng(17)
    m, mu, sigma, theta = 2, -0.4, 0.8, 0.1
    x = rng.normal(mu, sigma, size=(300_000, m)).sum(axis=1)
    mc = np.maximum(x - theta, 0).mean()
    assert hippocampal_mean(m, theta, init="mean", mu=mu, sigma=sigma) == pytest.approx(mc, abs=3e-3)


def test_hippocampal_mean_of_sparse_init_uses_the_normal_approximation():
    # ERRATA 2: the true law has an atom at 0, so the closed form is only the approximation's mean.
    from ratslam2.model.memory import hippocampal_mean

    m, gamma, theta = 2, 0.1, 0.573
    rng = np.random.default_rng(18)
    approx = np.maximum(rng.normal(0, math.sqrt(m * gamma), 300_000) - theta, 0).mean()
    assert hippocampal_mean(m, theta, gamma=gamma) == pytest.approx(approx, abs=1e-3)
    true = np.maximum((rng.normal(size=(300_000, m)) * (rng.random((300_000, m)) < gamma)).sum(1) - theta, 0).mean()
    assert abs(true - approx) > 5e-3


@pytest.mark.parametrize("kind", KINDS)
def test_without_learn_views_w_hs_is_the_same_and_no_view_can_be_recalled(kind):
    s, h = _pairs(11, 6)
    both = make_learner(_config(kind), N_S, N_H)
    one = make_learner(_config(kind, learn_views=False), N_S, N_H)
    both.learn_sequence(s, h)
    one.learn_sequence(s, h)
    np.testing.assert_array_equal(one.weights_hs, both.weights_hs)
    np.testing.assert_array_equal(one.recall_h(s), both.recall_h(s))
    with pytest.raises(ValueError, match="learn_views"):
        one.recall_s(h)
    with pytest.raises(ValueError, match="learn_views"):
        one.weights_sh


def test_learn_views_off_is_refused_for_the_grid_loop():
    from ratslam2.model.loop_configs import GridLoopConfig, MapLoopConfig

    with pytest.raises(ValueError, match="learn_views"):
        GridLoopConfig(memory=MemoryConfig(learn_views=False))
    assert MapLoopConfig(memory=MemoryConfig(learn_views=False)).memory.learn_views is False
    with pytest.raises(ValueError, match="learn_views"):
        MemoryConfig(learn_views="no")
