"""The camera sense: from a camera image to a sensory vector (grey, area-downsample, normalise).

The sensory layer of RatSLAM 2.0 (report section 2.6) learns associations between hippocampal
states and sensory vectors ``s``. Here ``s`` is made from a camera image of shape
``(height, width, 3)`` (uint8):

1. grey level: ITU-R BT.601 luma ``0.299 R + 0.587 G + 0.114 B``, scaled to [0, 1] (or, with
   ``colour``, the three channels kept, each handled as below and concatenated: colour tells
   apart places that look alike in grey, such as the two halves of a point-symmetric arena);
2. area downsampling of the band of image rows ``crop`` (the whole image by default) to
   ``(rows, cols)``: each output pixel is the mean of the input area it covers (fractional
   overlaps weighted), done as ``A_r @ grey @ A_c.T`` with precomputed averaging matrices, so
   any input and output size work;
3. with ``centre = "rows"``, each row of each channel less its mean across the columns (what is
   the same in every direction, such as the floor and the sky, says nothing about the place:
   the centring of ``visual-graph``'s descriptor, :mod:`baselines.place_recognition`);
4. normalisation: ``"unit"`` zero-mean unit-norm (default), ``"zscore"`` zero-mean unit standard
   deviation, or ``"none"``.

The ZCA whitening the report applies to its MNIST inputs (section 3.4) is
:func:`fit_whitening` (a kernel of the memory experiments: the loops fit none).

Zero-mean unit-norm vectors make the memory's reconstruction error comparable across views:
``||s - s_hat||`` of a reconstruction ``s_hat`` is then a fraction of the view's own size.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ratslam2.core.config import check_integer
from ratslam2.core.images import LUMA, area_matrix
from ratslam2.core.interface import Step
from ratslam2.core.panorama import is_panoramic
from ratslam2.core.setup import CameraSetup, SensorSetup

__all__ = [
    "NORMALISATIONS",
    "CENTRES",
    "SensesConfig",
    "downsample",
    "normalise",
    "Whitening",
    "fit_whitening",
    "Senses",
    "CameraSense",
    "camera_sense",
]

#: The normalisations :func:`normalise` knows.
NORMALISATIONS = ("unit", "zscore", "none")
#: What is made zero-mean before the normalisation: the whole vector only, or each row first.
CENTRES = ("vector", "rows")



@dataclass(frozen=True)
class SensesConfig:
    """How an image becomes a sensory vector.

    Parameters
    ----------
    rows, cols : int
        Size of the downsampled grey image (the sensory vector has ``rows * cols`` entries), >= 1.
    normalisation : str
        One of :data:`NORMALISATIONS`.
    colour : bool
        Keep the R, G, B channels (vector length ``3 * rows * cols``) instead of the grey level.
    crop : tuple of float
        The band of image rows described, ``(top, bottom)`` as fractions of the image height
        from the top, ``0 <= top < bottom <= 1`` (default the whole image, the report's).
    centre : str
        One of :data:`CENTRES`: ``"vector"`` (the normalisation's own zero mean, the report's) or
        ``"rows"`` (each row of each channel zero-mean across the columns first).
    panoramic_rows, panoramic_cols : int or None
        With a panoramic camera, the size used instead of ``rows`` and ``cols`` (None: the
        same); :meth:`for_camera`.
    panoramic_crop : tuple of float or None
        With a panoramic camera, the band of rows used instead of ``crop`` (None: the same).
    """

    rows: int = 8
    cols: int = 12
    normalisation: str = "unit"
    colour: bool = False
    crop: tuple[float, float] = (0.0, 1.0)  # fractions of the image height; the whole image
    centre: str = "vector"
    panoramic_rows: int | None = None
    panoramic_cols: int | None = None
    panoramic_crop: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for name in ("rows", "cols"):
            check_integer("SensesConfig", name, getattr(self, name), minimum=1)
        for name in ("panoramic_rows", "panoramic_cols"):
            if getattr(self, name) is not None:
                check_integer("SensesConfig", name, getattr(self, name), minimum=1)
        if self.panoramic_crop is not None:
            object.__setattr__(self, "panoramic_crop", _crop("panoramic_crop", self.panoramic_crop))
        if self.normalisation not in NORMALISATIONS:
            raise ValueError(
                f"SensesConfig.normalisation must be one of {', '.join(NORMALISATIONS)}, "
                f"got {self.normalisation!r}"
            )
        if not isinstance(self.colour, bool):
            raise ValueError(f"SensesConfig.colour must be true or false, got {self.colour!r}")
        object.__setattr__(self, "crop", _crop("crop", self.crop))
        if self.centre not in CENTRES:
            raise ValueError(f"SensesConfig.centre must be one of {', '.join(CENTRES)}, got {self.centre!r}")

    @property
    def size(self) -> int:
        """Length of the sensory vector."""
        return self.rows * self.cols * (3 if self.colour else 1)

    def for_camera(self, camera: CameraSetup | None) -> SensesConfig:
        """The senses for ``camera``: with a panoramic one, the ``panoramic_*`` values in place
        of ``rows``, ``cols`` and ``crop`` where they are set; else these senses."""
        if camera is None or not is_panoramic(camera) or (
                self.panoramic_rows is None and self.panoramic_cols is None and self.panoramic_crop is None):
            return self
        return dataclasses.replace(
            self, rows=self.panoramic_rows or self.rows, cols=self.panoramic_cols or self.cols,
            crop=self.panoramic_crop or self.crop, panoramic_rows=None, panoramic_cols=None,
            panoramic_crop=None)


def _crop(name: str, value) -> tuple[float, float]:
    """``value`` as a band of image rows ``(top, bottom)``, ``0 <= top < bottom <= 1``, or a
    ValueError naming ``SensesConfig.<name>``."""
    crop = tuple(value) if isinstance(value, (tuple, list)) else ()
    if len(crop) != 2 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in crop) \
            or not 0.0 <= crop[0] < crop[1] <= 1.0:
        raise ValueError(f"SensesConfig.{name} must be (top, bottom) with 0 <= top < bottom <= 1, got {value!r}")
    return float(crop[0]), float(crop[1])


def downsample(grey_image: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """Area-average a ``(height, width)`` image to ``(rows, cols)``."""
    g = np.asarray(grey_image, dtype=float)
    return area_matrix(g.shape[0], rows) @ g @ area_matrix(g.shape[1], cols).T


def normalise(vector: np.ndarray, method: str = "unit") -> np.ndarray:
    """Normalise sensory vector(s) along the last axis (see :data:`NORMALISATIONS`).

    A constant vector (no contrast) becomes zeros under ``"unit"`` and ``"zscore"``.
    """
    if method not in NORMALISATIONS:
        raise ValueError(f"normalisation must be one of {', '.join(NORMALISATIONS)}, got {method!r}")
    v = np.asarray(vector, dtype=float)
    if method == "none":
        return v.copy()
    if v.ndim == 1:  # one vector (every step's view): the same, without the batch's broadcasting
        centred = v - float(v.sum()) / v.size
        scale = math.sqrt(float(centred @ centred)) if method == "unit" else float(centred.std())
        return centred / scale if scale > 1e-12 else np.zeros_like(centred)
    centred = v - v.mean(axis=-1, keepdims=True)
    if method == "unit":
        scale = np.linalg.norm(centred, axis=-1, keepdims=True)
    else:
        scale = centred.std(axis=-1, keepdims=True)
    return np.where(scale > 1e-12, centred / np.where(scale > 1e-12, scale, 1.0), 0.0)


@dataclass(frozen=True, eq=False)
class Whitening:
    """A fitted ZCA whitening transform ``w(x) = (x - mean) @ matrix`` (``matrix`` symmetric).

    ``mean`` has shape ``(n,)``, ``matrix`` ``(n, n)``.
    """

    mean: np.ndarray
    matrix: np.ndarray

    def apply(self, vectors: np.ndarray) -> np.ndarray:
        return (np.asarray(vectors, dtype=float) - self.mean) @ self.matrix


def fit_whitening(vectors: np.ndarray, eps: float = 1e-2) -> Whitening:
    """Fit ZCA whitening on ``vectors`` of shape ``(n_samples, n)``.

    .. math:: W = U\\,\\mathrm{diag}\\big((\\lambda + \\epsilon)^{-1/2}\\big)\\,U^T

    with ``C = U diag(lambda) U^T`` the sample covariance. With ``eps -> 0`` and a full-rank
    covariance the whitened samples have identity covariance.
    """
    x = np.asarray(vectors, dtype=float)
    if x.ndim != 2 or x.shape[0] < 2:
        raise ValueError(f"whitening needs a (n_samples >= 2, n) array, got shape {x.shape}")
    if not (eps > 0 and math.isfinite(eps)):
        raise ValueError(f"eps must be a finite number > 0, got {eps!r}")
    mean = x.mean(axis=0)
    cov = np.cov(x - mean, rowvar=False, bias=False).reshape(x.shape[1], x.shape[1])
    vals, vecs = np.linalg.eigh(cov)
    vals = np.clip(vals, 0.0, None)
    return Whitening(mean=mean, matrix=(vecs / np.sqrt(vals + eps)) @ vecs.T)


class Senses:
    """The sensory pathway for one camera size: precomputed averaging matrices.

    Parameters
    ----------
    config : SensesConfig
    image_shape : (height, width)
        The camera's image size in pixels.
    """

    def __init__(self, config: SensesConfig, image_shape: tuple[int, int]) -> None:
        h, w = (int(v) for v in image_shape)
        if h < 1 or w < 1:
            raise ValueError(f"image_shape must be positive (height, width), got {image_shape}")
        self.config = config
        self.image_shape = (h, w)
        # the band of rows described (as visual-graph's descriptor rounds it)
        self._r0 = min(round(config.crop[0] * h), h - 1)
        self._r1 = max(round(config.crop[1] * h), self._r0 + 1)
        self._rows = area_matrix(self._r1 - self._r0, config.rows)
        self._cols_t = area_matrix(w, config.cols).T
        # luma weights folded in: (h, w, 3) @ luma / 255
        self._luma = LUMA / 255.0

    @property
    def size(self) -> int:
        return self.config.size

    def _raw(self, image: np.ndarray) -> np.ndarray:
        img = np.asarray(image)
        if img.shape[:2] != self.image_shape or img.ndim != 3 or img.shape[2] != 3:
            raise ValueError(
                f"image must have shape ({self.image_shape[0]}, {self.image_shape[1]}, 3), got {img.shape}"
            )
        img = img[self._r0:self._r1]
        if self.config.colour:  # rows of every channel at once, then the columns of all three
            h, w = self._r1 - self._r0, self.image_shape[1]
            r = (self._rows @ img.reshape(h, 3 * w)).reshape(-1, w, 3)
            r = np.ascontiguousarray(r.transpose(2, 0, 1)).reshape(-1, w)
            return (r @ self._cols_t).reshape(-1) / 255.0
        g = img.astype(float) @ self._luma
        return (self._rows @ g @ self._cols_t).reshape(-1)

    def vector(self, image: np.ndarray) -> np.ndarray:
        """The sensory vector of one image, shape ``(size,)``: channels by rows by columns."""
        raw = self._raw(image)
        if self.config.centre == "rows":  # each (channel, row) less its mean over the columns
            by_row = raw.reshape(-1, self.config.cols)
            raw = (by_row - by_row.mean(axis=1, keepdims=True)).reshape(-1)
        return normalise(raw, self.config.normalisation)


class CameraSense:
    """The camera's sense (a :class:`ratslam2.model.sense.Sense`): the sensory vector
    (:class:`Senses`) of each step's image."""

    def __init__(self, config: SensesConfig, camera: CameraSetup) -> None:
        self.senses = Senses(config, (camera.height, camera.width))
        self.size = config.size
        self.columns = config.cols if is_panoramic(camera) else None

    def vector(self, step: Step) -> np.ndarray | None:
        return None if step.image is None else self.senses.vector(step.image)


def camera_sense(config: SensesConfig, setup: SensorSetup) -> CameraSense | None:
    """The camera sense of ``setup``'s camera (with the senses :meth:`SensesConfig.for_camera`
    gives it), or None without a camera."""
    return None if setup.camera is None else CameraSense(config.for_camera(setup.camera), setup.camera)
