"""Grid-module geometry: validation, the Chinese-remainder code, continuous states (ERRATA 6, 7)."""

import math

import numpy as np
import pytest

from ratslam2.core.angles import circular_mean as angular_mean
from ratslam2.model.grid import GridModules, parse_modules
from ratslam2.model.grid_marginals import crt_combine

CONFIGS = [((5,), (7,), (3,)), ((3, 5), (4, 7)), ((3, 3, 3), (4, 4, 4)), ((5, 7, 3), (8, 9, 4))]


def test_non_coprime_sizes_rejected_naming_axis_and_pair():
    with pytest.raises(ValueError, match=r"axis 1 .*modules 0 and 2 have 4 and 6"):
        GridModules(((3, 4), (5, 7), (7, 6)))


def test_inconsistent_dimensions_rejected():
    with pytest.raises(ValueError, match="same number"):
        GridModules(((3, 3, 3), (4, 4)))
    with pytest.raises(ValueError, match="at least one"):
        GridModules(())
    with pytest.raises(ValueError, match="'3x3x3,4x4x4'"):
        parse_modules("3x3x,4")


def test_sizes_and_counts():
    gm = GridModules(parse_modules("5x7x3,8x9x4"))
    assert gm.n_modules == 2 and gm.dims == 3
    assert gm.module_sizes == (105, 288)
    assert gm.n_g == 393 and gm.n_patterns == 105 * 288
    assert gm.ranges == (40, 63, 12)
    assert gm.slices == (slice(0, 105), slice(105, 393))
    assert gm.label() == "5x7x3,8x9x4"


@pytest.mark.parametrize("sizes", CONFIGS)
def test_crt_round_trip_random_positions(sizes):
    gm = GridModules(sizes)
    rng = np.random.default_rng(1)
    pos = rng.integers(-1000, 1000, size=(200, gm.dims))
    phases = gm.phases(pos)
    for ph, s in zip(phases, gm.sizes):
        assert np.array_equal(ph, pos % np.array(s))  # phases are positions mod lambda
    back = gm.position_from_phases(phases)
    assert np.array_equal(back, pos % np.array(gm.ranges))
    assert np.array_equal(gm.decode_grid_state(gm.grid_state(pos)), back)


def test_crt_combine_against_search():
    moduli = (4, 9, 5)
    for x in range(math.prod(moduli)):
        assert crt_combine([x % n for n in moduli], moduli) == x


@pytest.mark.parametrize("sizes", CONFIGS[:3])
def test_all_patterns_give_distinct_one_hot_states(sizes):
    gm = GridModules(sizes)
    g = gm.grid_state(gm.pattern_positions(np.arange(gm.n_patterns)))
    assert g.shape == (gm.n_patterns, gm.n_g)
    for sl in gm.slices:
        assert np.all(g[:, sl].sum(axis=1) == 1)
    assert np.unique(g, axis=0).shape[0] == gm.n_patterns
    assert np.array_equal(gm.pattern_index(gm.pattern_positions(np.arange(gm.n_patterns))),
                          np.arange(gm.n_patterns))


def test_split_flatten_round_trip_batched():
    gm = GridModules(((5, 7, 3), (8, 9, 4)))
    g = np.random.default_rng(2).random((2, 3, gm.n_g))
    parts = gm.split(g)
    assert [p.shape for p in parts] == [(2, 3, 5, 7, 3), (2, 3, 8, 9, 4)]
    assert np.array_equal(gm.flatten(parts), g)


def _random_states(gm, rng, lead=()):
    return [rng.random(lead + tuple(s)) ** 4 for s in gm.sizes]


@pytest.mark.parametrize("sizes", CONFIGS)
def test_marginal_matches_brute_force(sizes):
    gm = GridModules(sizes)
    rng = np.random.default_rng(3)
    states = _random_states(gm, rng)
    for axis in range(gm.dims):
        p = gm.marginal(states, axis)
        # reference: a plain loop over the full range, product of the module marginals
        ref = np.zeros(gm.ranges[axis])
        for k in range(gm.ranges[axis]):
            val = 1.0
            for st, s in zip(states, gm.sizes):
                others = tuple(d for d in range(gm.dims) if d != axis)
                pm = st.sum(axis=others)
                val *= pm[k % s[axis]] / pm.sum()
            ref[k] = val
        assert np.allclose(p, ref / ref.sum(), rtol=1e-12, atol=0)
        assert np.isclose(p.sum(), 1.0)


def test_marginal_of_one_hot_states_is_the_crt_position():
    gm = GridModules(((5, 7, 3), (8, 9, 4)))
    pos = np.array([[17, 50, 7], [3, 0, 11]])
    states = gm.split(gm.grid_state(pos))  # batched
    for axis in range(3):
        p = gm.marginal(states, axis)
        assert p.shape == (2, gm.ranges[axis])
        assert np.array_equal(np.argmax(p, axis=-1), pos[:, axis])
        assert np.allclose(p.max(axis=-1), 1.0)
    assert np.allclose(gm.decode(states), pos)


def test_circular_mean_matches_direct_angle_computation():
    gm = GridModules(((5, 7, 3), (8, 9, 4)))
    rng = np.random.default_rng(4)
    for m, s in enumerate(gm.sizes):
        state = rng.random(tuple(s))
        for axis in range(3):
            lam = s[axis]
            others = tuple(d for d in range(3) if d != axis)
            w = state.sum(axis=others)
            direct = angular_mean(2 * np.pi * np.arange(lam) / lam, weights=w)
            expect = (direct * lam / (2 * np.pi)) % lam
            got = gm.circular_mean(state, axis, module=m)
            diff = (got - expect + lam / 2) % lam - lam / 2
            assert abs(diff) < 1e-9


def test_circular_mean_of_a_delta_is_its_cell_and_wraps():
    # ERRATA 6: the uncorrected reading Arg(sum p_k e^{i k}) would give cell k only for k < pi
    gm = GridModules(((8,), (9,)))
    for k in range(8):
        state = np.zeros(8)
        state[k] = 1
        assert np.isclose(gm.circular_mean(state, 0), k)
    state = np.zeros(8)
    state[[7, 0]] = 0.5
    assert np.isclose(gm.circular_mean(state, 0), 7.5)


def test_certainty_bound_matches_eq10_loop():
    gm = GridModules(((11,), (13,)))
    rng = np.random.default_rng(5)
    for _ in range(20):
        p = rng.random(13) ** 6
        k = float(rng.uniform(0, 5))
        mu = gm.circular_mean(p, 0)
        pn = p / p.sum()
        inside = {i % 13 for i in range(math.ceil(mu - k), math.floor(mu + k) + 1)}
        ref = sum(pn[i] for i in range(13) if i not in inside)
        assert np.isclose(gm.certainty_bound(p, 0, k), ref)
        assert np.isclose(gm.window_mass(p, 0, k), 1 - ref)


def test_decode_circular_of_a_peaked_belief():
    gm = GridModules(((5, 7), (8, 9)))
    pos = np.array([38, 2])
    g = gm.grid_state(pos)
    states = [st + 1e-3 for st in gm.split(g)]  # a peaked but not one-hot belief
    assert np.allclose(gm.decode(states, "argmax"), pos)
    assert np.allclose(gm.decode(states, "circular"), pos, atol=0.5)


def test_crt_mean_ignores_the_ghost_peaks_of_two_cell_states():
    # position 16.5 cells in modules of 5 and 8: the modules' local means are 1.5 and 0.5, and
    # the product marginal of (0.5, 0.5) states has four equal peaks (16, 17, 32, 1); only 16.5
    # is consistent with both phases
    from ratslam2.model.grid_marginals import crt_mean, full_range_marginal

    m5 = np.zeros(5)
    m5[[1, 2]] = 0.5
    m8 = np.zeros(8)
    m8[[0, 1]] = 0.5
    p = full_range_marginal([m5, m8])
    assert sorted(np.flatnonzero(p == p.max()).tolist()) == [1, 16, 17, 32]
    assert crt_mean([1.5, 0.5], [5, 8]) == pytest.approx(16.5)
    assert crt_mean([4.5, 7.5], [5, 8]) == pytest.approx(39.5)  # wraps around R = 40


def test_full_range_marginal_with_precomputed_indices_is_the_same():
    from ratslam2.model.grid_marginals import full_range_marginal

    mods = GridModules(((3, 4, 5), (4, 5, 7)))
    rng = np.random.default_rng(2)
    for axis in range(3):
        margs = [rng.random(s[axis]) for s in mods.sizes]
        np.testing.assert_array_equal(full_range_marginal(margs, mods.crt_indices[axis]),
                                      full_range_marginal(margs))


def test_module_marginals_and_certainty_of_a_known_state():
    from ratslam2.model.grid_marginals import min_window_mass, module_marginals

    state = np.zeros((4, 5, 6))
    state[1, 2, 3] = 0.6
    state[2, 2, 0] = 0.4  # three cells away from theta = 3 on a circle of 6
    px, py, pt = module_marginals(state)
    np.testing.assert_allclose(px, [0, 0.6, 0.4, 0])
    np.testing.assert_allclose(py, [0, 0, 1.0, 0, 0])
    np.testing.assert_allclose(pt, [0.4, 0, 0, 0.6, 0, 0])
    # x: the mean lies between cells 1 and 2, both within 1 cell of it; theta: cells 3 and 0 are
    # opposite on the circle of 6, the circular mean is cell 3 and within k = 1 only its 0.6 lies
    assert min_window_mass([px, py], 1.0) == pytest.approx(1.0)
    assert min_window_mass([px, py, pt], 1.0) == pytest.approx(0.6)
