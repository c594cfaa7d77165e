"""The original RatSLAM's pose cells: one stable packet, path integration by the odometry."""

import math

import numpy as np
import pytest
from scipy import ndimage

from baselines.ratslam.pose_cells import (
    PoseCellConfig,
    PoseCells,
    find_peak,
    gaussian_kernel,
    pc_distance,
    shift_theta,
    shift_xy,
)

CFG = PoseCellConfig()


def _n_peaks(a, floor=1e-3):
    local = ndimage.maximum_filter(a, size=3, mode="wrap") == a
    return int(np.sum(local & (a > floor * a.max())))


def _wrapped(a, b, n):
    d = (a - b) % n
    return d - n if d > n / 2 else d


def test_the_attractor_keeps_one_stable_peak_where_it_started():
    cells = PoseCells(CFG)
    start = cells.peak.copy()
    for _ in range(100):
        peak = cells.update(0.0, 0.0, 0.0)
    a = cells.activity
    assert a.min() >= 0 and a.sum() == pytest.approx(1.0)
    assert _n_peaks(a) == 1
    assert pc_distance(peak, start, CFG.pc_dim_xy, CFG.pc_dim_th) < 1e-6
    # the packet is compact: almost all activity within 3 cells of the peak on every axis
    idx = [(int(round(p)) + np.arange(-3, 4)) % n for p, n in zip(peak, a.shape)]
    assert a[np.ix_(*idx)].sum() > 0.99


def test_of_two_packets_the_stronger_one_survives_alone():
    cells = PoseCells(CFG)
    for _ in range(20):
        cells.update(0.0, 0.0, 0.0)
    strong = cells.peak.copy()
    cells.inject((2, 3, 5), 0.3 * cells.activity.max())  # a weaker packet far away
    for _ in range(200):
        cells.update(0.0, 0.0, 0.0)
    assert _n_peaks(cells.activity) == 1
    assert pc_distance(cells.peak, strong, CFG.pc_dim_xy, CFG.pc_dim_th) < 0.5


def _settled(heading=0.0):
    cells = PoseCells(CFG, heading=heading)
    for _ in range(20):
        cells.update(0.0, 0.0, 0.0)
    return cells


def _centroid(a, axis):
    w = a.sum(axis=tuple(i for i in range(3) if i != axis))
    return (w @ np.arange(a.shape[axis])) / w.sum()


@pytest.mark.parametrize("heading", [0.0, 0.7, -2.4])
def test_path_integration_moves_the_activity_by_the_odometry_in_closed_form(heading):
    cells = _settled(heading)
    a = cells.activity  # a packet in the middle of the network, clear of the wrap
    d, dtheta = 0.2, 0.13
    moved = cells.integrate(a, d, 0.0, 0.0)
    # each heading layer k moves by d (cos phi_k, sin phi_k) / cell size: the centroid by their mean
    m = a.sum(axis=(0, 1))
    phi = heading + (np.arange(CFG.pc_dim_th) - CFG.pc_dim_th // 2) * CFG.th_size
    for axis, f in ((0, np.cos), (1, np.sin)):
        expected = (m @ (d * f(phi) / CFG.pc_cell_x_size)) / m.sum()
        assert _centroid(moved, axis) - _centroid(a, axis) == pytest.approx(expected, abs=1e-9)
    turned = cells.integrate(a, 0.0, 0.0, dtheta)
    assert _centroid(turned, 2) - _centroid(a, 2) == pytest.approx(dtheta / CFG.th_size, abs=1e-9)
    assert turned.sum() == pytest.approx(1.0) and moved.sum() == pytest.approx(1.0)


@pytest.mark.parametrize("heading", [0.0, 0.7, -2.4])
def test_the_peak_follows_the_odometry_through_the_attractor(heading):
    cells = _settled(heading)
    start = cells.peak.copy()
    n, d = 20, 0.1  # 2 m (8 cells) along the start heading
    for _ in range(n):
        peak = cells.update(d, 0.0, 0.0)
    size = CFG.pc_cell_x_size
    expected = np.array([n * d * math.cos(heading), n * d * math.sin(heading)]) / size
    moved = np.array([_wrapped(peak[i], start[i], CFG.pc_dim_xy) for i in (0, 1)])
    # the attractor drags the packet back a little each step (a few per cent of the motion)
    assert np.linalg.norm(moved - expected) < 0.08 * np.linalg.norm(expected)
    assert abs(_wrapped(peak[2], start[2], CFG.pc_dim_th)) < 0.2
    for _ in range(20):  # turn on the spot by 1 rad
        peak2 = cells.update(0.0, 0.0, 0.05)
    turn = 1.0 / CFG.th_size
    assert _wrapped(peak2[2], peak[2], CFG.pc_dim_th) == pytest.approx(turn, rel=0.08)
    assert pc_distance(peak2[:2].tolist() + [0], peak[:2].tolist() + [0], CFG.pc_dim_xy, CFG.pc_dim_th) < 0.2


def test_a_fractional_shift_conserves_mass_and_moves_each_layer_centre_exactly():
    rng = np.random.default_rng(0)
    a = np.zeros((21, 21, 4))
    a[6:12, 5:10, :] = rng.random((6, 5, 4))
    sx, sy = np.array([0.3, -1.7, 2.25, 0.0]), np.array([0.6, 0.4, -0.9, 3.0])
    out = shift_xy(a, sx, sy)
    assert out.sum() == pytest.approx(a.sum())
    grid = np.arange(21)
    for k in range(4):
        for axis, s in ((0, sx[k]), (1, sy[k])):
            w_in, w_out = a[:, :, k].sum(axis=1 - axis), out[:, :, k].sum(axis=1 - axis)
            assert (w_out @ grid) / w_out.sum() - (w_in @ grid) / w_in.sum() == pytest.approx(s, abs=1e-9)
    th = shift_theta(a, 1.5)
    assert th.sum() == pytest.approx(a.sum())
    assert np.allclose(th[..., 0], 0.5 * a[..., 3] + 0.5 * a[..., 2])


def test_kernels_and_peak_decoding():
    w = gaussian_kernel(7, 1.0)
    assert w.sum() == pytest.approx(1.0) and w[3] / w[2] == pytest.approx(math.exp(0.5))
    a = np.zeros((21, 21, 36))
    a[20, 0, 35] = a[0, 0, 35] = 1.0  # a packet straddling the wrap in x: centre at 20.5
    assert find_peak(a, 3) == pytest.approx([20.5, 0.0, 35.0], abs=1e-9)
    assert pc_distance([20.5, 0, 35], [0.5, 0, 1], 21, 36) == pytest.approx(math.hypot(1.0, 2.0))


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("pc_w_e_dim", 6, r"ratslam\.pose_cells\.pc_w_e_dim must be odd"),
        ("pc_dim_xy", 2, r"ratslam\.pose_cells\.pc_dim_xy must be an integer >= 3"),
        ("pc_cell_x_size", 0.0, r"ratslam\.pose_cells\.pc_cell_x_size must be > 0"),
        ("pc_global_inhib", -1.0, r"ratslam\.pose_cells\.pc_global_inhib must be >= 0"),
    ],
)
def test_bad_pose_cell_settings_are_one_line_errors(field, value, message):
    with pytest.raises(ValueError, match=message) as err:
        PoseCellConfig(**{field: value})
    assert "\n" not in str(err.value)


def test_shift_xy_equals_the_written_out_gather_and_interpolation_to_the_last_bit():
    def by_hand(activity, sx, sy):
        nx, ny, nth = activity.shape
        fx, fy = np.floor(sx), np.floor(sy)
        ax, ay = sx - fx, sy - fy
        out = np.empty_like(activity)
        for k in range(nth):  # each layer rolled by its whole shift
            out[:, :, k] = np.roll(activity[:, :, k], (int(fx[k]), int(fy[k])), axis=(0, 1))
        on_x = np.roll(out, 1, axis=0)
        return ((1 - ax) * (1 - ay) * out + ax * (1 - ay) * on_x
                + (1 - ax) * ay * np.roll(out, 1, axis=1) + ax * ay * np.roll(on_x, 1, axis=1))

    rng = np.random.default_rng(12)
    for trial in range(200):
        shape = tuple(int(v) for v in rng.integers(1, 10, 3))
        a = rng.random(shape)
        sx, sy = rng.normal(0, 3, shape[2]), rng.normal(0, 3, shape[2])
        if trial % 3 == 0:
            sx = np.round(sx)  # whole shifts along x
        for _ in range(2):  # the second time from the kept gather
            assert np.array_equal(shift_xy(a, sx, sy), by_hand(a, sx, sy))
