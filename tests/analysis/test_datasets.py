"""Sensory datasets: the IDX reader on files written here, MNIST folder loading, digits, whitening."""

import gzip
import struct

import numpy as np
import pytest

from analysis.experiments.datasets import (
    load_digits,
    load_mnist,
    load_sensory,
    read_idx,
    whiten,
    write_idx,
)


def _idx_bytes(array: np.ndarray, code: int, be_dtype: str) -> bytes:
    # Written by hand from the format description (independent of write_idx).
    header = bytes([0, 0, code, array.ndim]) + struct.pack(">" + "i" * array.ndim, *array.shape)
    return header + array.astype(be_dtype).tobytes()


def test_read_idx_parses_a_hand_written_ubyte_image_file(tmp_path):
    images = np.arange(2 * 3 * 4, dtype=np.uint8).reshape(2, 3, 4) * 7
    path = tmp_path / "imgs-idx3-ubyte"
    path.write_bytes(_idx_bytes(images, 0x08, ">u1"))
    out = read_idx(path)
    assert out.shape == (2, 3, 4) and out.dtype == np.uint8
    np.testing.assert_array_equal(out, images)


def test_read_idx_reads_big_endian_int32_and_gzip(tmp_path):
    labels = np.array([1, -2, 70000, 3], dtype=np.int32)
    path = tmp_path / "lab.gz"
    with gzip.open(path, "wb") as fh:
        fh.write(_idx_bytes(labels, 0x0C, ">i4"))
    np.testing.assert_array_equal(read_idx(path), labels)


def test_write_then_read_idx_round_trips(tmp_path):
    a = np.random.default_rng(0).normal(size=(3, 5)).astype(np.float32)
    np.testing.assert_array_equal(read_idx(write_idx(tmp_path / "a.idx", a)), a)


def test_read_idx_rejects_bad_magic_and_wrong_size(tmp_path):
    bad = tmp_path / "bad"
    bad.write_bytes(b"\x01\x02\x08\x01\x00\x00\x00\x01\x05")
    with pytest.raises(ValueError, match="not an IDX file"):
        read_idx(bad)
    short = tmp_path / "short"
    short.write_bytes(_idx_bytes(np.zeros((2, 2), np.uint8), 0x08, ">u1")[:-1])
    with pytest.raises(ValueError, match="IDX header says"):
        read_idx(short)
    with pytest.raises(ValueError, match="no such IDX file"):
        read_idx(tmp_path / "missing")


def test_load_mnist_from_a_folder_of_idx_files(tmp_path):
    rng = np.random.default_rng(1)
    images = rng.integers(0, 256, size=(5, 28, 28), dtype=np.uint8)
    labels = rng.integers(0, 10, size=5).astype(np.uint8)
    (tmp_path / "train-images-idx3-ubyte").write_bytes(_idx_bytes(images, 0x08, ">u1"))
    with gzip.open(tmp_path / "train-labels-idx1-ubyte.gz", "wb") as fh:
        fh.write(_idx_bytes(labels, 0x08, ">u1"))
    ds = load_mnist(tmp_path)
    assert ds.vectors.shape == (5, 784) and ds.image_shape == (28, 28)
    np.testing.assert_allclose(ds.vectors[3].reshape(28, 28), images[3] / 255.0)
    np.testing.assert_array_equal(ds.labels, labels)
    assert load_sensory("digits", mnist=tmp_path).name == "mnist-train"
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match="no train-images"):
        load_mnist(empty)


def test_digits_ship_with_scikit_learn_scaled_to_unit_range():
    ds = load_digits()
    assert ds.vectors.shape == (1797, 64) and ds.image_shape == (8, 8)
    assert ds.vectors.min() == 0.0 and ds.vectors.max() == 1.0


def test_unknown_source_is_rejected():
    with pytest.raises(ValueError, match="unknown sensory source"):
        load_sensory("cifar")
    with pytest.raises(ValueError, match="needs a folder"):
        load_sensory("mnist")


def test_zca_whitening_gives_identity_covariance_for_full_rank_data():
    rng = np.random.default_rng(2)
    x = rng.normal(size=(4000, 6)) @ rng.normal(size=(6, 6)) + 3.0
    w = whiten(x, "zca", eps=1e-9)
    np.testing.assert_allclose(w.mean(axis=0), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.cov(w, rowvar=False), np.eye(6), atol=1e-6)
    # ZCA (not PCA) whitening: the transform is symmetric
    t = np.linalg.lstsq(x - x.mean(0), w, rcond=None)[0]
    np.testing.assert_allclose(t, t.T, atol=1e-8)


def test_standardise_keeps_constant_pixels_at_zero():
    x = np.column_stack([np.arange(10.0), np.full(10, 4.0)])
    w = whiten(x, "standardise")
    np.testing.assert_allclose(w[:, 1], 0.0)
    np.testing.assert_allclose(w[:, 0].std(), 1.0)
    with pytest.raises(ValueError, match="whitening must be one of"):
        whiten(x, "pca")


def test_camera_views_are_the_grey_levels_of_the_recorded_images(tmp_path, monkeypatch):
    # 'tiny' renders 32 x 24 images, so a 24 x 32 downsample is the identity: vector = luma / 255.
    monkeypatch.setenv("RATSLAM2_CACHE", str(tmp_path))
    from scenarios.record import episode_for

    ds = load_sensory("camera:tiny")
    images = episode_for("tiny", 0).images
    assert ds.vectors.shape == (images.shape[0], 24 * 32) and ds.image_shape == (24, 32)
    luma = images.astype(float) @ np.array([0.299, 0.587, 0.114]) / 255.0
    np.testing.assert_allclose(ds.vectors, luma.reshape(images.shape[0], -1), atol=1e-12)
    assert np.ptp(ds.vectors, axis=0).max() > 0.05  # the views change along the drive
