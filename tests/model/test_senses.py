"""The sensory pathway: grey, area downsampling, normalisation, whitening."""

import numpy as np
import pytest

from ratslam2.core.images import area_matrix, grey
from ratslam2.model.senses import (
    Senses,
    SensesConfig,
    downsample,
    fit_whitening,
    normalise,
)


def test_area_matrix_rows_sum_to_one_and_blocks_for_divisible_sizes():
    a = area_matrix(48, 12)
    np.testing.assert_allclose(a.sum(axis=1), 1.0)
    img = np.random.default_rng(0).random((48, 64))
    block = img.reshape(12, 4, 16, 4).mean(axis=(1, 3))
    np.testing.assert_allclose(downsample(img, 12, 16), block, atol=1e-14)


def test_area_downsampling_keeps_the_image_mean_for_any_size():
    img = np.random.default_rng(1).random((48, 64))
    for rows, cols in ((7, 11), (5, 9), (48, 64), (1, 1)):
        assert downsample(img, rows, cols).mean() == pytest.approx(img.mean(), rel=1e-12)
    # a 1-pixel output of a 3-pixel input with unequal overlaps: weights 1, 1, 1 over thirds
    np.testing.assert_allclose(area_matrix(3, 2), [[2 / 3, 1 / 3, 0], [0, 1 / 3, 2 / 3]])


def test_grey_is_luma_in_unit_range():
    img = np.zeros((2, 2, 3), dtype=np.uint8)
    img[0, 0] = (255, 255, 255)
    img[1, 1] = (255, 0, 0)
    g = grey(img)
    assert g[0, 0] == pytest.approx(1.0) and g[0, 1] == 0.0
    assert g[1, 1] == pytest.approx(0.299)


def test_unit_normalisation_is_zero_mean_unit_norm():
    v = np.random.default_rng(2).random(30) * 5 + 2
    u = normalise(v, "unit")
    assert u.mean() == pytest.approx(0.0, abs=1e-14)
    assert np.linalg.norm(u) == pytest.approx(1.0)
    z = normalise(v, "zscore")
    assert z.std() == pytest.approx(1.0)
    np.testing.assert_array_equal(normalise(np.full(5, 3.0), "unit"), np.zeros(5))


def test_whitening_gives_identity_covariance():
    rng = np.random.default_rng(3)
    mix = rng.normal(size=(6, 6))
    x = rng.normal(size=(4000, 6)) @ mix
    w = fit_whitening(x, eps=1e-12)
    np.testing.assert_allclose(np.cov(w.apply(x), rowvar=False), np.eye(6), atol=1e-6)
    np.testing.assert_allclose(w.matrix, w.matrix.T)


def test_senses_vector_shape_and_validation():
    rng = np.random.default_rng(4)
    images = rng.integers(0, 256, size=(20, 48, 64, 3), dtype=np.uint8)
    senses = Senses(SensesConfig(rows=6, cols=8), (48, 64))
    v = senses.vector(images[0])
    assert v.shape == (48,) and np.linalg.norm(v) == pytest.approx(1.0)
    ref = normalise(downsample(grey(images[0]), 6, 8).reshape(-1))
    np.testing.assert_allclose(v, ref, atol=1e-13)
    with pytest.raises(ValueError, match="image must have shape"):
        senses.vector(images[0][:10])
    with pytest.raises(ValueError, match="rows"):
        SensesConfig(rows=0)


def test_colour_keeps_the_channels():
    img = np.zeros((4, 4, 3), dtype=np.uint8)
    img[..., 0] = 200  # red only
    senses = Senses(SensesConfig(rows=2, cols=2, colour=True, normalisation="none"), (4, 4))
    v = senses.vector(img)
    assert v.shape == (12,)
    np.testing.assert_allclose(v[:4], 200 / 255)
    np.testing.assert_allclose(v[4:], 0.0)
    grey_twin = img[..., [1, 0, 2]]  # same luma ordering differs: green image
    assert not np.allclose(Senses(SensesConfig(rows=2, cols=2, colour=True), (4, 4)).vector(grey_twin),
                           Senses(SensesConfig(rows=2, cols=2, colour=True), (4, 4)).vector(img))


def _area_mean_slow(channel, rows, cols):
    """Each output pixel as the overlap-weighted mean of the input pixels under it (direct loop)."""
    h, w = channel.shape
    out = np.zeros((rows, cols))
    for r in range(rows):
        y0, y1 = r * h / rows, (r + 1) * h / rows
        for c in range(cols):
            x0, x1 = c * w / cols, (c + 1) * w / cols
            total = weight = 0.0
            for y in range(h):
                wy = max(0.0, min(y1, y + 1) - max(y0, y))
                for x in range(w):
                    wx = max(0.0, min(x1, x + 1) - max(x0, x))
                    total += wy * wx * channel[y, x]
                    weight += wy * wx
            out[r, c] = total / weight
    return out


def test_colour_vector_is_each_channel_area_averaged_in_turn():
    img = np.random.default_rng(3).integers(0, 256, size=(7, 9, 3), dtype=np.uint8)
    senses = Senses(SensesConfig(rows=3, cols=4, colour=True, normalisation="none"), (7, 9))
    expected = np.concatenate([_area_mean_slow(img[:, :, k].astype(float) / 255.0, 3, 4).ravel()
                               for k in range(3)])
    np.testing.assert_allclose(senses.vector(img), expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("method", ["unit", "zscore"])
def test_one_vector_and_a_batch_normalise_alike(method):
    rows = np.random.default_rng(4).random((3, 20)) * 4 - 1
    rows[2] = 0.7  # a constant row has no contrast
    batch = normalise(rows, method)
    for row, expected in zip(rows, batch):
        np.testing.assert_allclose(normalise(row, method), expected, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(batch[2], np.zeros(20))


def _direct(img, top, bottom, rows, cols, centre):
    """A slow loop: block means of the band of rows [top, bottom) per channel, each row less its
    mean over the columns (``centre = "rows"``), the whole less its mean, unit norm."""
    band = img[top:bottom].astype(float) / 255.0
    bh, bw = band.shape[0] // rows, band.shape[1] // cols
    v = np.empty((3, rows, cols))
    for c in range(3):
        for r in range(rows):
            for k in range(cols):
                v[c, r, k] = band[r * bh:(r + 1) * bh, k * bw:(k + 1) * bw, c].mean()
            if centre == "rows":
                v[c, r] -= v[c, r].mean()
    v = v.ravel() - v.mean()
    return v / np.linalg.norm(v)


@pytest.mark.parametrize("centre", ["vector", "rows"])
@pytest.mark.parametrize("crop,top,bottom", [((0.0, 1.0), 0, 48), ((0.0, 0.5), 0, 24), ((0.25, 0.75), 12, 36)])
def test_a_cropped_row_centred_view_matches_a_direct_loop(crop, top, bottom, centre):
    img = np.random.default_rng(5).integers(0, 256, size=(48, 64, 3), dtype=np.uint8)
    cfg = SensesConfig(rows=4, cols=16, colour=True, crop=crop, centre=centre)
    np.testing.assert_allclose(Senses(cfg, (48, 64)).vector(img), _direct(img, top, bottom, 4, 16, centre),
                               atol=1e-12)


def test_row_centring_removes_what_every_direction_shares():
    """A colour band the same across the columns (a floor, a sky) leaves a row-centred view
    unchanged and a whole-vector-centred one changed."""
    rng = np.random.default_rng(6)
    img = rng.integers(0, 200, size=(48, 64, 3)).astype(np.uint8)
    floor = img.copy()
    floor[36:] = np.minimum(floor[36:].astype(int) + np.array([40, 10, 0]), 255).astype(np.uint8)
    rows = Senses(SensesConfig(rows=4, cols=16, colour=True, centre="rows"), (48, 64))
    whole = Senses(SensesConfig(rows=4, cols=16, colour=True), (48, 64))
    np.testing.assert_allclose(rows.vector(img), rows.vector(floor), atol=1e-12)
    assert not np.allclose(whole.vector(img), whole.vector(floor), atol=1e-3)


@pytest.mark.parametrize("field,value,match", [
    ("crop", (0.6, 0.2), "SensesConfig.crop must be"),
    ("crop", (0.0, 1.5), "SensesConfig.crop must be"),
    ("crop", "top", "SensesConfig.crop must be"),
    ("centre", "columns", "SensesConfig.centre must be one of vector, rows"),
])
def test_a_bad_crop_or_centre_is_named(field, value, match):
    with pytest.raises(ValueError, match=match):
        SensesConfig(**{field: value})


def test_a_panoramic_camera_takes_the_panoramic_senses_and_a_forward_one_the_others():
    import math

    from ratslam2.core.setup import CameraSetup, SensorSetup
    from ratslam2.model.senses import camera_sense

    cfg = SensesConfig(rows=8, cols=12, colour=True, panoramic_cols=24, panoramic_crop=(0.0, 0.6))
    forward, panorama = CameraSetup(64, 48, math.radians(90)), CameraSetup(96, 20, 2 * math.pi)
    assert cfg.for_camera(forward) is cfg and cfg.for_camera(None) is cfg
    wide = cfg.for_camera(panorama)
    assert (wide.rows, wide.cols, wide.crop, wide.colour) == (8, 24, (0.0, 0.6), True)
    assert wide.panoramic_cols is None and wide.for_camera(panorama) == wide
    assert SensesConfig(rows=5).for_camera(panorama) == SensesConfig(rows=5)  # nothing set: the same
    # the sense built for each camera: its size, and a panorama's columns roll with the heading
    bounds = (0.0, 0.0, 10.0, 10.0)
    wide_sense = camera_sense(cfg, SensorSetup(1.0, bounds, camera=panorama))
    assert wide_sense.size == 8 * 24 * 3 and wide_sense.columns == 24
    ahead = camera_sense(cfg, SensorSetup(1.0, bounds, camera=forward))
    assert ahead.size == 8 * 12 * 3 and ahead.columns is None
    image = np.random.default_rng(0).integers(0, 256, size=(20, 96, 3), dtype=np.uint8)
    direct = Senses(SensesConfig(rows=8, cols=24, colour=True, crop=(0.0, 0.6)), (20, 96)).vector(image)
    np.testing.assert_array_equal(wide_sense.senses.vector(image), direct)


@pytest.mark.parametrize("field,value,match", [
    ("panoramic_cols", 0, "SensesConfig.panoramic_cols must be"),
    ("panoramic_rows", 2.5, "SensesConfig.panoramic_rows must be"),
    ("panoramic_crop", (0.5, 0.5), "SensesConfig.panoramic_crop must be"),
])
def test_a_bad_panoramic_sense_is_named(field, value, match):
    with pytest.raises(ValueError, match=match):
        SensesConfig(**{field: value})
