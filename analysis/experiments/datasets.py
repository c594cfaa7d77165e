"""Sensory datasets for the memory experiments (report section 3.4), and their whitening.

The report learns whitened MNIST. MNIST cannot be downloaded here, so three sources are offered:

- ``"digits"`` (default): scikit-learn's bundled 8x8 handwritten digits (1,797 images, 64 pixels,
  grey levels 0-16), shipped inside the installed package;
- ``"mnist"``: MNIST read from local IDX files (``--mnist DIR``; :func:`read_idx` parses the
  format, gzip or not);
- ``"camera:NAME"``: camera views recorded from scenario ``NAME``
  (``scenarios.record.episode_for``), turned into grey downsampled vectors by
  :class:`ratslam2.model.senses.Senses`.

Images are returned as rows of a ``(n, d)`` float64 array scaled to [0, 1]. :func:`whiten` applies
ZCA whitening (:func:`ratslam2.model.senses.fit_whitening`, the report's "whitened") or per-pixel
standardisation, fitted on the whole pool.
"""

from __future__ import annotations

import gzip
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ratslam2.model.senses import fit_whitening

__all__ = [
    "SensoryDataset",
    "WHITENINGS",
    "read_idx",
    "write_idx",
    "load_digits",
    "load_mnist",
    "load_camera_views",
    "load_sensory",
    "whiten",
]

WHITENINGS = ("zca", "standardise", "none")

# IDX type codes (third byte of the magic number) -> big-endian numpy dtype.
_IDX_TYPES = {
    0x08: np.dtype(">u1"),
    0x09: np.dtype(">i1"),
    0x0B: np.dtype(">i2"),
    0x0C: np.dtype(">i4"),
    0x0D: np.dtype(">f4"),
    0x0E: np.dtype(">f8"),
}


@dataclass(frozen=True, eq=False)
class SensoryDataset:
    """A pool of sensory vectors.

    Attributes
    ----------
    name : str
    vectors : ndarray, shape (n, d)
        One image a row (float64).
    image_shape : tuple of int
        Shape of one image, ``prod(image_shape) == d`` (for showing recalled images).
    labels : ndarray of int or None, shape (n,)
    """

    name: str
    vectors: np.ndarray
    image_shape: tuple[int, ...]
    labels: np.ndarray | None = None

    def __post_init__(self):
        v = self.vectors
        if v.ndim != 2 or v.shape[0] < 1 or int(np.prod(self.image_shape)) != v.shape[1]:
            raise ValueError(
                f"vectors must be (n, prod(image_shape)) = (n, {int(np.prod(self.image_shape))}), got {v.shape}"
            )

    @property
    def n(self) -> int:
        return self.vectors.shape[0]

    @property
    def dim(self) -> int:
        return self.vectors.shape[1]


def _open(path: Path):
    with path.open("rb") as fh:
        head = fh.read(2)
    return gzip.open(path, "rb") if head == b"\x1f\x8b" else path.open("rb")


def read_idx(path: str | Path) -> np.ndarray:
    """Read an IDX file (the MNIST format), plain or gzip-compressed.

    The format: two zero bytes, a type code (0x08 ubyte, 0x09 byte, 0x0B short, 0x0C int,
    0x0D float, 0x0E double), the number of dimensions, then one big-endian int32 per dimension,
    then the data in C order, big-endian.

    Raises
    ------
    ValueError
        On a missing file, a bad magic number, or a size that disagrees with the header.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such IDX file")
    with _open(path) as fh:
        data = fh.read()
    if len(data) < 4 or data[0] != 0 or data[1] != 0 or data[2] not in _IDX_TYPES:
        raise ValueError(f"{path}: not an IDX file (bad magic number {data[:4]!r})")
    dtype, ndim = _IDX_TYPES[data[2]], data[3]
    header = 4 + 4 * ndim
    if len(data) < header:
        raise ValueError(f"{path}: truncated IDX header")
    dims = struct.unpack(f">{ndim}i", data[4:header])
    if any(d < 0 for d in dims):
        raise ValueError(f"{path}: negative dimension in IDX header {dims}")
    count = int(np.prod(dims, dtype=np.int64))
    if len(data) - header != count * dtype.itemsize:
        raise ValueError(
            f"{path}: IDX header says {dims} ({count * dtype.itemsize} bytes) but the file holds "
            f"{len(data) - header} bytes of data"
        )
    array = np.frombuffer(data, dtype=dtype, count=count, offset=header).reshape(dims)
    return array.astype(dtype.newbyteorder("="))


def write_idx(path: str | Path, array: np.ndarray) -> Path:
    """Write ``array`` as an IDX file (uint8, int8, int16, int32, float32 or float64)."""
    array = np.asarray(array)
    codes = {d.newbyteorder("="): c for c, d in _IDX_TYPES.items()}
    native = array.dtype.newbyteorder("=")
    if native not in codes:
        raise ValueError(f"IDX cannot hold dtype {array.dtype}")
    code = codes[native]
    header = bytes([0, 0, code, array.ndim]) + struct.pack(f">{array.ndim}i", *array.shape)
    payload = array.astype(_IDX_TYPES[code], copy=False).tobytes(order="C")
    from analysis.run.io import atomic_write_bytes

    return atomic_write_bytes(path, header + payload)


def load_digits() -> SensoryDataset:
    """scikit-learn's 8x8 digits, scaled to [0, 1] (1,797 images, 64 pixels)."""
    from sklearn.datasets import load_digits as _load

    bunch = _load()
    return SensoryDataset("digits", bunch.data.astype(float) / 16.0, (8, 8), bunch.target.astype(int))


_MNIST_NAMES = {
    "train": ("train-images-idx3-ubyte", "train-images.idx3-ubyte", "train-labels-idx1-ubyte",
              "train-labels.idx1-ubyte"),
    "test": ("t10k-images-idx3-ubyte", "t10k-images.idx3-ubyte", "t10k-labels-idx1-ubyte",
             "t10k-labels.idx1-ubyte"),
}


def _find(folder: Path, names: tuple[str, ...]) -> Path | None:
    for name in names:
        for candidate in (folder / name, folder / f"{name}.gz"):
            if candidate.is_file():
                return candidate
    return None


def load_mnist(folder: str | Path, split: str = "train") -> SensoryDataset:
    """MNIST from local IDX files in ``folder`` (``train-images-idx3-ubyte[.gz]`` and labels).

    Images are scaled to [0, 1], one 784-pixel row each; labels are attached when found.
    """
    if split not in _MNIST_NAMES:
        raise ValueError(f"split must be 'train' or 'test', got {split!r}")
    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"--mnist {folder}: no such folder")
    names = _MNIST_NAMES[split]
    images_path = _find(folder, names[:2])
    if images_path is None:
        raise ValueError(f"--mnist {folder}: no {names[0]}[.gz] in the folder")
    images = read_idx(images_path)
    if images.ndim != 3:
        raise ValueError(f"{images_path}: expected (n, rows, cols) images, got shape {images.shape}")
    labels_path = _find(folder, names[2:])
    labels = read_idx(labels_path).astype(int) if labels_path is not None else None
    if labels is not None and labels.shape != (images.shape[0],):
        raise ValueError(f"{labels_path}: {labels.shape[0]} labels for {images.shape[0]} images")
    scale = 255.0 if images.dtype == np.uint8 else max(float(images.max()), 1.0)
    vectors = images.reshape(images.shape[0], -1).astype(float) / scale
    return SensoryDataset(f"mnist-{split}", vectors, tuple(images.shape[1:]), labels)


def load_camera_views(scenario: str, seed: int = 0, rows: int = 24, cols: int = 32) -> SensoryDataset:
    """Camera views of scenario ``scenario`` (recorded with ``seed``), grey and area-downsampled
    to ``rows x cols`` by :class:`ratslam2.model.senses.Senses` (no normalisation: values in [0, 1])."""
    from ratslam2.model.senses import Senses, SensesConfig

    try:
        from scenarios.record import episode_for
    except ImportError as exc:  # pragma: no cover - depends on another engineer's module
        raise ValueError(f"camera views need scenarios.record.episode_for ({exc})") from None
    episode = episode_for(scenario, seed)
    images = getattr(episode, "images", None)
    if images is None or len(images) == 0:
        raise ValueError(f"scenario {scenario!r} recorded no camera images")
    images = np.asarray(images)
    senses = Senses(SensesConfig(rows=rows, cols=cols, normalisation="none"), images.shape[1:3])
    vectors = np.stack([senses.vector(im) for im in images])
    return SensoryDataset(f"camera-{scenario}", vectors, (rows, cols))


def load_sensory(source: str = "digits", mnist: str | Path | None = None, seed: int = 0) -> SensoryDataset:
    """The dataset named ``source``: ``"digits"``, ``"mnist"`` (needs ``mnist``, a folder) or
    ``"camera:NAME"``. A given ``mnist`` folder with the default source selects MNIST."""
    if mnist is not None and source in ("digits", "mnist"):
        return load_mnist(mnist)
    if source == "digits":
        return load_digits()
    if source == "mnist":
        raise ValueError("source 'mnist' needs a folder of IDX files (--mnist DIR)")
    if source.startswith("camera:") and len(source) > len("camera:"):
        return load_camera_views(source.split(":", 1)[1], seed)
    raise ValueError(f"unknown sensory source {source!r}; allowed: digits, mnist, camera:NAME")


def whiten(vectors: np.ndarray, method: str = "zca", eps: float = 1e-2) -> np.ndarray:
    """Whiten the rows of ``vectors`` (n, d), fitted on those same rows.

    ``"zca"``: :math:`(x - \\bar x) U (\\Lambda + \\epsilon)^{-1/2} U^T` (ZCA, as the report's
    whitened MNIST); ``"standardise"``: zero mean, unit variance per pixel (constant pixels stay
    0); ``"none"``: unchanged (a copy).
    """
    x = np.asarray(vectors, dtype=float)
    if x.ndim != 2:
        raise ValueError(f"vectors must be (n, d), got shape {x.shape}")
    if method == "zca":
        return fit_whitening(x, eps).apply(x)
    if method == "standardise":
        centred = x - x.mean(axis=0)
        sd = x.std(axis=0)
        return np.where(sd > 1e-12, centred / np.where(sd > 1e-12, sd, 1.0), 0.0)
    if method == "none":
        return x.copy()
    raise ValueError(f"whitening must be one of {', '.join(WHITENINGS)}, got {method!r}")
