"""The grid-hippocampal scaffold: closed forms (ERRATA 1-3), structured W_gh, recall, basins."""

import math

import numpy as np
import pytest
from scipy import special

from ratslam2.model.grid import GridModules
from ratslam2.model.grid_scaffold import (
    Scaffold,
    ScaffoldConfig,
    dense_pinv_w_gh,
    init_w_hg,
    pinv_from_statistics,
    scaffold_statistics,
)
from ratslam2.model.scaffold_recall import denoise, hippocampal_state
from ratslam2.model.scaffold_threshold import (
    mean_active_fraction,
    mu_mean,
    sparse_active_fraction,
    theta_sparse,
    theta_sparse_exact,
)


# --- closed forms ------------------------------------------------------------------------------
def test_theta_sparse_is_the_inverse_cdf_not_the_erf_form():
    # ERRATA 1: for M=2, gamma=0.1, psi=0.9 the right threshold is 0.573; the report's Erf
    # "or" form, sqrt(M gamma) (1 + erf(psi/sqrt 2))/2 = Phi(psi), gives 0.365
    erf_form = math.sqrt(0.2) * (1 + special.erf(0.9 / math.sqrt(2))) / 2
    assert abs(erf_form - 0.365) < 1e-3
    theta = theta_sparse(2, 0.1, 0.9)
    assert abs(theta - 0.573) < 1e-3
    # Monte Carlo of the normal approximation N(0, M gamma) of eq. 13
    z = np.random.default_rng(0).normal(0, math.sqrt(0.2), 400_000)
    assert abs(np.mean(z <= theta) - 0.9) < 0.003
    assert abs(np.mean(z <= erf_form) - 0.9) > 0.03


def test_mu_mean_matches_monte_carlo_and_not_the_erf_form():
    M, sigma, psi = 3, 1.5, 0.8
    mu = mu_mean(M, sigma, psi)
    a = np.random.default_rng(1).normal(mu, sigma, (400_000, M)).sum(axis=1)
    assert abs(np.mean(a <= 0) - psi) < 0.003  # ERRATA 3
    mu_erf = -sigma / math.sqrt(M) * special.erf(1 + psi / math.sqrt(2)) / 2
    a_erf = np.random.default_rng(1).normal(mu_erf, sigma, (400_000, M)).sum(axis=1)
    assert abs(np.mean(a_erf <= 0) - psi) > 0.05
    assert np.isclose(mean_active_fraction(mu, sigma, M), 1 - psi)


def _mixture_samples(M, gamma, n, seed):
    rng = np.random.default_rng(seed)
    return (rng.standard_normal((n, M)) * (rng.random((n, M)) < gamma)).sum(axis=1)


@pytest.mark.parametrize("M,gamma,psi", [(2, 0.1, 0.9), (3, 0.3, 0.9), (2, 0.5, 0.1), (4, 0.2, 0.95)])
def test_exact_sparse_calibration_matches_the_true_mixture(M, gamma, psi):
    a = _mixture_samples(M, gamma, 400_000, 2)
    theta = theta_sparse_exact(M, gamma, psi)
    inactive = np.mean(a <= theta)
    atom = (1 - gamma) ** M
    below0 = (1 - atom) / 2
    if below0 < psi <= below0 + atom:
        assert theta == 0.0 and inactive >= psi - 0.003  # psi falls in the atom at 0
    else:
        assert abs(inactive - psi) < 0.003
    # the exact active fraction of the closed-form threshold also matches Monte Carlo
    th_cf = theta_sparse(M, gamma, psi)
    assert abs(sparse_active_fraction(th_cf, M, gamma) - np.mean(a > th_cf)) < 0.003


def test_closed_form_sparse_threshold_misses_target_for_small_m_gamma():
    # ERRATA 2: lambda = [(3,3,3),(4,4,4)], gamma = 0.1, psi = 0.9 realises ~5.5 % active, not 10 %
    sc = Scaffold.build(ScaffoldConfig(n_h=400), np.random.default_rng(3))
    assert abs(sc.active_fraction - 0.055) < 0.005
    assert abs(sc.expected_active_fraction - 0.0544) < 1e-3
    exact = Scaffold.build(ScaffoldConfig(n_h=400, calibration="exact"), np.random.default_rng(3))
    assert abs(exact.active_fraction - 0.095) < 0.01  # psi = 0.9 sits in the atom: theta = 0


# --- the structured pseudoinverse -------------------------------------------------------------
@pytest.mark.parametrize("sizes,n_h,init", [
    (((3, 5), (4, 7)), 40, "sparse"),
    (((3, 5), (4, 7)), 420, "mean"),  # N_h = N_patts: square H
    (((3,), (5,), (7,)), 150, "mean"),  # N_h > N_patts
    (((3, 3, 3), (4, 4, 4)), 100, "sparse"),
])
@pytest.mark.parametrize("solver", ["qr", "normal"])
def test_structured_pinv_equals_dense_pinv(sizes, n_h, init, solver):
    gm = GridModules(sizes)
    cfg = ScaffoldConfig(modules=sizes, n_h=n_h, init=init, psi=0.7)
    W, theta = init_w_hg(cfg, np.random.default_rng(4))
    dense = dense_pinv_w_gh(gm, W, theta)
    st = scaffold_statistics(gm, W, theta, solver=solver, chunk=97)  # odd chunk on purpose
    got = pinv_from_statistics(st)
    tol = 1e-8 if solver == "qr" else 1e-5
    scale = np.abs(dense).max()
    if solver == "normal" and n_h >= gm.n_patterns:
        # the normal equations are ill-posed at N_h >= N; compare what matters: W_gh H = G H^+ H
        G = gm.grid_state(gm.pattern_positions(np.arange(gm.n_patterns)))
        H = hippocampal_state(W, theta, G)
        assert np.allclose(H @ got.T, H @ dense.T, atol=1e-6)
    else:
        assert np.abs(got - dense).max() <= tol * scale


def test_structured_pinv_on_a_subset_of_patterns():
    sizes = ((3, 5), (4, 7))
    gm = GridModules(sizes)
    W, theta = init_w_hg(ScaffoldConfig(modules=sizes, n_h=60), np.random.default_rng(5))
    pats = np.random.default_rng(6).choice(gm.n_patterns, 90, replace=False)
    dense = dense_pinv_w_gh(gm, W, theta, pats)
    got = pinv_from_statistics(scaffold_statistics(gm, W, theta, pats, chunk=32))
    assert np.abs(got - dense).max() <= 1e-8 * np.abs(dense).max()


def test_hebbian_w_gh_is_mean_outer_product():
    sizes = ((3, 5), (4, 7))
    gm = GridModules(sizes)
    cfg = ScaffoldConfig(modules=sizes, n_h=30, w_gh="hebbian", chunk=50)
    sc = Scaffold.build(cfg, np.random.default_rng(7))
    G = gm.grid_state(gm.pattern_positions(np.arange(gm.n_patterns)))
    H = sc.hippocampal(G)
    assert np.allclose(sc.W_gh, G.T @ H / gm.n_patterns)


# --- recall, fixed points, basins ------------------------------------------------------------
@pytest.mark.parametrize("init", ["sparse", "mean"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_all_1728_patterns_are_fixed_points_at_nh_400(init, seed):
    sc = Scaffold.build(ScaffoldConfig(n_h=400, init=init), np.random.default_rng(seed))
    assert sc.modules.n_patterns == 1728
    assert sc.fixed_point_fraction() == 1.0
    # and they are distinct states of the iterated dynamics
    G = sc.modules.grid_state(sc.modules.pattern_positions(np.arange(1728)))
    g_end, converged, n_iter = sc.iterate(G, max_iter=3)
    assert converged.all() and n_iter == 1
    assert np.array_equal(g_end, G)
    assert np.unique(sc.hippocampal(G), axis=0).shape[0] == 1728


def test_too_few_hippocampal_cells_lose_fixed_points():
    sc = Scaffold.build(ScaffoldConfig(n_h=20), np.random.default_rng(0))
    assert sc.fixed_point_fraction() < 0.9


def test_recall_statistics_match_a_dense_computation():
    sizes = ((3, 5), (4, 7))
    sc = Scaffold.build(ScaffoldConfig(modules=sizes, n_h=25, psi=0.8, chunk=64),
                        np.random.default_rng(8))
    gm = sc.modules
    G = gm.grid_state(gm.pattern_positions(np.arange(gm.n_patterns)))
    H = sc.hippocampal(G)
    G_rec = sc.grid_from_hippocampal(H)
    G_wta = sc.denoise(G_rec)
    H_back = sc.hippocampal(G_wta)
    res = sc.evaluate()
    assert np.isclose(res["frac_recovered"], np.mean(np.all(G_wta == G, axis=1)))
    assert np.isclose(res["mean_abs_h_error"], np.abs(H - H_back).mean())
    l1 = np.abs(G - G_rec).sum(axis=1)
    assert np.isclose(res["mean_l1_g_error"], l1.mean())
    assert np.isclose(res["mean_abs_h"], H.mean())
    assert np.isclose(res["frac_recovered_l1"], np.mean(l1 < 0.02))
    assert 0 < res["frac_recovered"] < 1  # the case is non-trivial


def test_denoise_is_module_wise_one_hot_and_batched():
    gm = GridModules(((3, 5), (4, 7)))
    g = np.random.default_rng(9).random((2, 4, gm.n_g))
    d = denoise(g, gm)
    assert d.shape == g.shape
    for sl in gm.slices:
        assert np.all(d[..., sl].sum(axis=-1) == 1)
        assert np.array_equal(np.argmax(d[..., sl], -1), np.argmax(g[..., sl], -1))


def test_basin_shrinks_with_noise():
    sc = Scaffold.build(ScaffoldConfig(n_h=400), np.random.default_rng(10))
    rng = np.random.default_rng(11)
    for space in ("g", "h"):
        frac = sc.basin([0.0, 0.2, 5.0], 200, rng, space=space)
        assert frac[0] == 1.0
        assert frac[2] < 0.2 and frac[1] >= frac[2]


def test_float32_scaffold_recovers_like_float64():
    sc = Scaffold.build(ScaffoldConfig(n_h=400, dtype="float32"), np.random.default_rng(0))
    assert sc.W_hg.dtype == np.float32 and sc.W_gh.dtype == np.float32
    assert sc.hippocampal(sc.modules.grid_state([1, 2, 3])).dtype == np.float32
    assert sc.fixed_point_fraction() == 1.0


@pytest.mark.parametrize("field,value,match", [
    ("modules", ((3, 3), (6, 5)), "axis 0"),
    ("n_h", 0, "n_h"),
    ("init", "dense", "init"),
    ("psi", 1.0, "psi"),
    ("gamma", 0.0, "gamma"),
    ("sigma", -1.0, "sigma"),
    ("calibration", "guess", "calibration"),
    ("w_gh", "lstsq", "w_gh"),
    ("dtype", "float16", "dtype"),
])
def test_config_rejects_bad_values(field, value, match):
    with pytest.raises(ValueError, match=match):
        ScaffoldConfig(**{field: value})


def test_config_accepts_module_strings():
    assert ScaffoldConfig(modules="3x3x3,4x4x4").modules == ((3, 3, 3), (4, 4, 4))


def test_rcond_cut_keeps_fixed_points_and_widens_the_h_basin():
    exact = Scaffold.build(ScaffoldConfig(n_h=400), np.random.default_rng(0))
    cut = Scaffold.build(ScaffoldConfig(n_h=400, rcond=1e-2), np.random.default_rng(0))
    assert cut.fixed_point_fraction() == 1.0
    assert np.linalg.norm(cut.W_gh, 2) < np.linalg.norm(exact.W_gh, 2)
    frac = cut.basin([0.3], 300, np.random.default_rng(1), space="h")
    assert frac[0] > 0.9
