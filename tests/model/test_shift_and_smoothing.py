"""Velocity shifts (ratslam2.model.grid_shift) and smoothers (ratslam2.model.smoothing) against direct
loops and their properties."""

import math

import numpy as np
import pytest

from ratslam2.model.grid_shift import integer_shift, ratshift
from ratslam2.model.smoothing import (
    argmax_smooth,
    attractor_kernels,
    attractor_smooth,
    gaussian_circulant,
    polynomial_smooth,
    smooth,
    softmax_smooth,
)


def _g(a, b):  # Algorithm 7
    return 1.0 - a if b == 0 else a


def _algorithm6(pose_cells, v, theta, omega, kx, ky, kt):
    """Algorithm 6 of the report, transcribed loop for loop (slow reference)."""
    lx, ly, lt = pose_cells.shape
    new = pose_cells.copy()
    for gx in range(lx):
        for gy in range(ly):
            for gt in range(lt):
                dx = math.floor(-v * math.cos(theta) * kx)
                dy = math.floor(-v * math.sin(theta) * ky)
                dt = math.floor(-kt * omega)
                fx = -kx * v * math.cos(theta) - dx
                fy = -ky * v * math.sin(theta) - dy
                ft = -kt * omega - dt
                alpha = np.zeros((2, 2, 2))
                for i in (0, 1):
                    for j in (0, 1):
                        for k in (0, 1):
                            alpha[i, j, k] = _g(fx, i) * _g(fy, j) * _g(ft, k)
                change = 0.0
                for x in (dx, dx + 1):
                    for y in (dy, dy + 1):
                        for t in (dt, dt + 1):
                            change += (
                                alpha[x - dx, y - dy, t - dt]
                                * pose_cells[(gx + x) % lx, (gy + y) % ly, (gt + t) % lt]
                            )
                new[gx, gy, gt] = change
    return new


def _section_2_4_literal(s, v):
    """Section 2.4's summation taken literally (the form erratum 5 rejects), for contrast."""
    lx, ly, lt = s.shape
    d = np.floor(v).astype(int)
    f = v - d
    new = np.zeros_like(s)
    for n in range(lx):
        for l in range(ly):
            for m in range(lt):
                acc = 0.0
                for i in (0, 1):
                    for j in (0, 1):
                        for k in (0, 1):
                            a = _g(f[0], i) * _g(f[1], j) * _g(f[2], k)
                            acc += a * s[(n + i - d[0]) % lx, (l + j - d[1]) % ly, (m + i - d[2]) % lt]
                new[n, l, m] = acc
    return new


def _random_state(rng, shape=(5, 4, 7)):
    s = rng.random(shape)
    return s / s.sum()


def test_ratshift_matches_a_direct_loop_of_algorithm_6():
    rng = np.random.default_rng(1)
    for _ in range(12):
        s = _random_state(rng)
        v, theta, omega = rng.uniform(-3, 3), rng.uniform(-np.pi, np.pi), rng.uniform(-2, 2)
        kx, ky, kt = rng.uniform(0.2, 3, size=3)
        shift = np.array([v * math.cos(theta) * kx, v * math.sin(theta) * ky, omega * kt])
        np.testing.assert_allclose(ratshift(s, shift), _algorithm6(s, v, theta, omega, kx, ky, kt), atol=1e-14)


def test_ratshift_differs_from_the_literal_section_2_4_form():
    # Erratum 5: the summation of section 2.4 moves the fractional part the wrong way.
    rng = np.random.default_rng(2)
    s = _random_state(rng)
    v = np.array([0.3, 1.6, -0.4])
    assert np.abs(ratshift(s, v) - _section_2_4_literal(s, v)).max() > 1e-3


def test_ratshift_preserves_mass_and_non_negativity():
    rng = np.random.default_rng(3)
    for _ in range(20):
        s = _random_state(rng) * rng.uniform(0.5, 2)
        out = ratshift(s, rng.uniform(-10, 10, size=3))
        assert out.sum() == pytest.approx(s.sum(), rel=1e-13)
        assert out.min() >= 0


def test_integer_shift_then_its_inverse_is_the_identity():
    rng = np.random.default_rng(4)
    for _ in range(10):
        s = _random_state(rng)
        v = rng.integers(-9, 10, size=3)
        np.testing.assert_array_equal(integer_shift(integer_shift(s, v), -v), s)
        np.testing.assert_allclose(ratshift(ratshift(s, v), -v), s, atol=1e-15)


def test_integer_shift_equals_ratshift_for_integer_shifts_and_moves_cells():
    rng = np.random.default_rng(5)
    s = _random_state(rng)
    v = np.array([2, -1, 3])
    out = integer_shift(s, v)
    np.testing.assert_array_equal(out, ratshift(s, v))
    assert out[(0 + 2) % 5, (0 - 1) % 4, (0 + 3) % 7] == s[0, 0, 0]


def _circular_mean_cell(p, axis):
    lam = p.shape[axis]
    other = tuple(a for a in range(3) if a != axis)
    marg = p.sum(axis=other)
    m1 = np.sum(marg * np.exp(2j * np.pi * np.arange(lam) / lam))  # erratum 6
    return lam / (2 * np.pi) * np.angle(m1) % lam


def _wrapped_diff(a, b, lam):
    return (a - b + lam / 2) % lam - lam / 2


def test_circular_mean_moves_by_an_integer_shift_exactly():
    rng = np.random.default_rng(6)
    s = _random_state(rng, (7, 9, 11)) ** 4
    s /= s.sum()
    v = np.array([3, -4, 5])
    out = ratshift(s, v)
    for axis in range(3):
        lam = s.shape[axis]
        moved = _wrapped_diff(_circular_mean_cell(out, axis), _circular_mean_cell(s, axis), lam)
        assert moved == pytest.approx(v[axis], abs=1e-9)


def test_mean_of_a_compact_blob_moves_by_a_fractional_shift():
    # Linear interpolation moves the (linear) mean exactly by v while the blob does not straddle
    # the wrap point; the circular mean then agrees to the interpolation's small bias.
    lam = 16
    s = np.zeros((lam, lam, lam))
    s[3:6, 4:7, 2:5] = np.random.default_rng(7).random((3, 3, 3))
    s /= s.sum()
    v = np.array([2.3, 4.75, 1.5])
    out = ratshift(s, v)
    for axis in range(3):
        other = tuple(a for a in range(3) if a != axis)
        idx = np.arange(lam)
        lin_before = np.sum(s.sum(axis=other) * idx)
        lin_after = np.sum(out.sum(axis=other) * idx)
        assert lin_after - lin_before == pytest.approx(v[axis], abs=1e-12)
        circ = _wrapped_diff(_circular_mean_cell(out, axis), _circular_mean_cell(s, axis), lam)
        assert circ == pytest.approx(v[axis], abs=0.05)


def test_argmax_is_one_hot_at_the_maximum():
    rng = np.random.default_rng(8)
    s = _random_state(rng)
    out = argmax_smooth(s)
    assert out.sum() == 1.0 and np.count_nonzero(out) == 1
    assert out.flat[np.argmax(s)] == 1.0


def test_softmax_tends_to_argmax_at_low_and_uniform_at_high_temperature():
    rng = np.random.default_rng(9)
    s = _random_state(rng)
    np.testing.assert_allclose(softmax_smooth(s, 1e-6), argmax_smooth(s), atol=1e-12)
    np.testing.assert_allclose(softmax_smooth(s, 1e6), np.full(s.shape, 1 / s.size), rtol=1e-6)
    mid = softmax_smooth(s, 0.01)
    assert mid.sum() == pytest.approx(1.0) and np.argmax(mid) == np.argmax(s)
    # Lower temperature, sharper belief (entropy decreases).
    ent = [-(p * np.log(p)).sum() for p in (softmax_smooth(s, t) for t in (0.1, 0.01, 0.001))]
    assert ent[0] > ent[1] > ent[2]


def test_polynomial_keeps_zeros_zero_and_sharpens():
    rng = np.random.default_rng(10)
    s = _random_state(rng)
    s[s < np.median(s)] = 0.0
    out = polynomial_smooth(s, 3.0)
    assert np.all(out[s == 0] == 0)
    assert out.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(out, s**3 / np.sum(s**3), rtol=1e-12)
    assert out.max() > s.max() / s.sum()
    np.testing.assert_allclose(polynomial_smooth(s, 1.0), s / s.sum(), rtol=1e-12)


def test_gaussian_circulant_is_a_circular_convolution():
    c = gaussian_circulant(7, 0.8)
    a = np.random.default_rng(11).random(7)
    r = 3
    w = np.exp(-0.5 * (np.arange(-r, r + 1) / 0.8) ** 2)
    w /= w.sum()
    ref = np.array([sum(w[k + r] * a[(n + k) % 7] for k in range(-r, r + 1)) for n in range(7)])
    np.testing.assert_allclose(c @ a, ref, atol=1e-15)
    np.testing.assert_allclose(c.sum(axis=0), 1.0)


def _attractor_direct(s, sigma_xy, sigma_t, inhibition, gamma):
    """The four steps of section 2.5 as direct loops over cells (slow reference)."""
    lx, ly, lt = s.shape

    def kernel(sigma, r):
        w = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
        return w / w.sum()

    rx, ry = lx // 2, ly // 2
    wx, wy = kernel(sigma_xy, rx), kernel(sigma_xy, ry)
    new = s.copy()
    for x in range(lx):
        for y in range(ly):
            for t in range(lt):
                acc = 0.0
                for i in range(-rx, rx + 1):
                    for j in range(-ry, ry + 1):
                        acc += wx[i + rx] * wy[j + ry] * s[(x + i) % lx, (y + j) % ly, t]
                new[x, y, t] += acc
    s = new
    wt = kernel(sigma_t, gamma)
    new = s.copy()
    for x in range(lx):
        for y in range(ly):
            for t in range(lt):
                new[x, y, t] += sum(wt[k + gamma] * s[x, y, (t + k) % lt] for k in range(-gamma, gamma + 1))
    s = np.maximum(0, new + inhibition * (new - new.max()))
    return s / s.sum()


def test_attractor_matches_the_direct_four_steps():
    rng = np.random.default_rng(12)
    s = _random_state(rng, (5, 6, 7))
    k = attractor_kernels(s.shape, 0.7, 0.5, 0.3, theta_radius=2)
    np.testing.assert_allclose(attractor_smooth(s, k), _attractor_direct(s, 0.7, 0.5, 0.3, 2), atol=1e-14)


def test_attractor_keeps_normalisation_and_sharpens():
    rng = np.random.default_rng(13)
    s = _random_state(rng, (8, 8, 8))
    s[2, 5, 6] += 0.01  # a clear peak among uniform noise
    s /= s.sum()
    k = attractor_kernels(s.shape, 0.3, 0.3, 0.5)
    out = s
    for _ in range(30):
        out = attractor_smooth(out, k)
        assert out.sum() == pytest.approx(1.0, abs=1e-12) and out.min() >= 0
    assert out.max() > 5 * s.max()
    assert np.argmax(out) == np.argmax(s)


def test_smooth_combines_attractor_and_point_smoother():
    rng = np.random.default_rng(14)
    s = _random_state(rng, (5, 5, 5))
    k = attractor_kernels(s.shape, 0.3, 0.3, 0.004)
    np.testing.assert_allclose(
        smooth(s, "softmax", temperature=0.01, kernels=k), softmax_smooth(attractor_smooth(s, k), 0.01)
    )
    np.testing.assert_allclose(smooth(s, "none"), s / s.sum())
    batch = np.stack([s, s[::-1]])
    np.testing.assert_allclose(smooth(batch, "polynomial", exponent=2.0)[1], polynomial_smooth(s[::-1], 2.0))
    with pytest.raises(ValueError, match="smoothing"):
        smooth(s, "median")
    with pytest.raises(ValueError, match="temperature"):
        softmax_smooth(s, 0.0)


def test_peak_mean_is_exact_for_compact_distributions_on_small_circles():
    from ratslam2.model.smoothing import peak_mean

    for n in (3, 4, 5, 8, 11):
        for lo in range(n):
            for f in (0.0, 0.1, 0.5, 0.9):
                for g in (0.0, 0.3, 0.8):  # a two-cell state shifted once more: three cells
                    p = np.zeros(n)
                    p[lo % n] += (1 - f) * (1 - g)
                    p[(lo + 1) % n] += (1 - f) * g + f * (1 - g)
                    p[(lo + 2) % n] += f * g
                    if n < 4 and f * g > 0:
                        continue  # three cells fill a 3-circle: no mean is exact there
                    expected = (lo + f + g) % n
                    got = peak_mean(p, 2)
                    assert min(abs(got - expected), n - abs(got - expected)) < 1e-12


def test_subcell_argmax_keeps_the_sub_cell_position_through_shifts():
    from ratslam2.model.smoothing import subcell_argmax_smooth

    s = np.zeros((4, 5, 7))
    s[0, 0, 0] = 1.0
    rng = np.random.default_rng(15)
    total = np.zeros(3)
    for _ in range(200):
        v = rng.uniform(-0.9, 0.9, size=3)
        total += v
        s = subcell_argmax_smooth(ratshift(s, v))
        assert np.count_nonzero(s) <= 8 and s.sum() == pytest.approx(1.0)
    for axis, n in enumerate(s.shape):
        other = tuple(a for a in range(3) if a != axis)
        p = s.sum(axis=other)
        lo = int(np.flatnonzero(p)[0]) if p[0] == 0 or p[-1] == 0 else n - 1
        mean = (lo + p[(lo + 1) % n]) % n
        assert min(abs(mean - total[axis] % n), n - abs(mean - total[axis] % n)) < 1e-9
