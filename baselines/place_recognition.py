"""Appearance-based place recognition: a global descriptor per camera view and sequence matching.

Each view becomes a global descriptor: the image, cropped to a band of rows (as OpenRatSLAM crops
its views), area-downsampled to a few rows and columns (:func:`ratslam2.core.images.area_matrix`;
colour channels kept by default, else the grey level of
:func:`ratslam2.core.images.grey`), each row of each channel made zero-mean across the columns
(what is the same in every direction, such as the sky and the floor, says nothing about the
place), and the whole scaled to unit norm.

Two descriptors are compared by their cosine similarity over the columns they share when one is
shifted sideways by up to ``max_shift`` columns (a small turn moves the scene sideways in the
image); the best shift gives the heading difference between the two views,
``shift * field_of_view / cols``. For a panoramic camera (a 360-degree field of view,
:func:`ratslam2.core.panorama.full_circle`) the columns wrap around: two descriptors are compared at
every circular shift (:func:`ratslam2.core.panorama.best_roll`), so a view is recognised at any
heading, and ``max_shift`` is not used.

A revisit is recognised SeqSLAM-style: the current view ``i`` matches a stored view ``j`` only if
the last ``sequence_length`` views ``i - l`` all match the views ``j - l`` (one consistent
offset ``i - j``), each with a similarity of at least ``threshold``; views of the recent past
(``j > i - exclude_recent``, the robot's own wake) are never candidates. Among the candidates the
one with the highest mean similarity along its run wins.

Every view is compared with every stored view once, when it arrives (one matrix product over
the stored descriptors for all shifts at once); the similarities of the last ``sequence_length`` views are kept for the
sequence test.

References
----------
M. Milford, G. Wyeth, "SeqSLAM: Visual route-based navigation for sunny summer days and stormy
winter nights", ICRA 2012.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from ratslam2.core.config import check_bool, check_integer, check_range
from ratslam2.core.images import area_matrix, grey
from ratslam2.core.panorama import best_roll, full_circle

__all__ = ["PlaceRecognitionConfig", "PlaceMatch", "PlaceRecognizer", "shifted_similarities"]


@dataclass(frozen=True)
class PlaceRecognitionConfig:
    """How views become descriptors and when a run of views is a recognised place.

    Parameters
    ----------
    rows, cols : int
        Size of the downsampled view (>= 1 each; ours, 6 x 16: small enough that nearby views
        look alike, large enough to tell the walls' panels and the pillars apart).
    colour : bool
        Keep the R, G, B channels (ours: the worlds' walls and pillars differ in colour more
        than in brightness).
    crop : tuple of float
        The band of image rows described, ``(top, bottom)`` as fractions of the image height
        from the top, ``0 <= top < bottom <= 1`` (ours, chosen on the ``tune`` split).
    max_shift : int
        Largest sideways shift tried, in descriptor columns (``0 <= max_shift < cols``; ours:
        2 columns = 11 degrees at 16 columns over a 90 degree field of view). A panorama is
        compared at every circular shift instead.
    sequence_length : int
        Consecutive views that must match with one offset (>= 1; ours, chosen on the ``tune``
        split).
    threshold : float
        Cosine similarity every view of the run must reach, in [-1, 1] (ours, chosen on the
        ``tune`` split).
    exclude_recent : int
        Views of the recent past that are never candidates (>= 1 view; ours: the robot's wake).
    """

    rows: int = 6
    cols: int = 16
    colour: bool = True
    crop: tuple[float, float] = (0.0, 0.6)  # fractions of the image height, from the top
    max_shift: int = 2  # descriptor columns
    sequence_length: int = 3  # views
    threshold: float = 0.9  # cosine similarity, every view of the run
    exclude_recent: int = 20  # views

    def __post_init__(self) -> None:
        owner = "PlaceRecognitionConfig"
        check_integer(owner, "rows", self.rows, minimum=1)
        check_integer(owner, "cols", self.cols, minimum=1)
        check_bool(owner, "colour", self.colour)
        crop = tuple(self.crop) if isinstance(self.crop, (tuple, list)) else ()
        if len(crop) != 2 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in crop) \
                or not 0.0 <= crop[0] < crop[1] <= 1.0:
            raise ValueError(f"{owner}.crop must be (top, bottom) with 0 <= top < bottom <= 1, got {self.crop!r}")
        object.__setattr__(self, "crop", (float(crop[0]), float(crop[1])))
        check_integer(owner, "max_shift", self.max_shift, minimum=0, maximum=self.cols - 1)
        check_integer(owner, "sequence_length", self.sequence_length, minimum=1)
        check_range(owner, "threshold", self.threshold, -1.0, 1.0)
        check_integer(owner, "exclude_recent", self.exclude_recent, minimum=1)


@dataclass(frozen=True)
class PlaceMatch:
    """A recognised revisit: view ``query`` is the place of stored view ``view``.

    ``score`` is the mean similarity along the run; ``shift`` the best sideways shift of the
    last pair (columns; positive: the scene moved right, the robot turned left) and
    ``heading_offset`` the heading of the query relative to the stored view (rad).
    """

    query: int
    view: int
    score: float
    shift: int
    heading_offset: float


def shift_operators(cols: int, f: int, max_shift: int) -> tuple[np.ndarray, np.ndarray]:
    """Index and mask of the sideways shifts ``-max_shift .. max_shift`` as matrix products.

    Returns ``take`` of shape ``(2 * max_shift + 1, cols)`` (for shift ``s``, stored column ``b``
    is compared with query column ``b + s``; clipped where that column does not exist) and
    ``overlap`` of shape ``(cols, 2 * max_shift + 1)``, 1 where stored column ``b`` takes part in
    shift ``s`` (the columns both descriptors share), else 0.
    """
    shifts = np.arange(-max_shift, max_shift + 1)
    b = np.arange(cols)
    partner = b[None, :] + shifts[:, None]  # (shifts, cols): the query column of stored column b
    overlap = ((partner >= 0) & (partner < cols)).T.astype(float)
    return np.clip(partner, 0, cols - 1), overlap


def shifted_similarities(stored: np.ndarray, stored_sq: np.ndarray, query: np.ndarray, max_shift: int):
    """Cosine similarity of ``query`` with each stored descriptor, best over sideways shifts.

    Parameters
    ----------
    stored : numpy.ndarray, shape (n, cols, f)
        Descriptors laid out by column (``f`` values per column).
    stored_sq : numpy.ndarray, shape (n, cols)
        The squared norm of each column of each stored descriptor.
    query : numpy.ndarray, shape (cols, f)
    max_shift : int
        Shifts ``-max_shift .. max_shift`` are tried; for shift ``s`` query column ``a`` is
        compared with stored column ``a - s``.

    Returns
    -------
    similarity : numpy.ndarray, shape (n,)
    shift : numpy.ndarray of int, shape (n,)
        The best shift; the smallest of equally good ones.

    Notes
    -----
    Every shift is one column of a single matrix product: the query, shifted and zero outside
    the shared columns, against the stored descriptors flattened to ``(n, cols * f)``; the
    norms over the shared columns are another product, of the column norms with a 0/1 mask.
    """
    n, cols = stored_sq.shape
    query = np.asarray(query, dtype=float)
    f = query.shape[1]
    take, overlap = shift_operators(cols, f, max_shift)
    shifted = query[take] * overlap.T[:, :, None]  # (shifts, cols, f): zero outside the overlap
    dots = np.asarray(stored, dtype=float).reshape(n, cols * f) @ shifted.reshape(len(take), cols * f).T
    q_sq = np.sum(query * query, axis=1)
    q_norm = q_sq[take] * overlap.T  # the query's columns that take part in each shift
    norm = np.sqrt((stored_sq @ overlap) * q_norm.sum(axis=1))
    sim = np.where(norm > 1e-12, dots / np.where(norm > 1e-12, norm, 1.0), 0.0)
    best = np.argmax(sim, axis=1)
    return sim[np.arange(n), best], best - max_shift


class PlaceRecognizer:
    """Stores every view's descriptor and recognises revisits by sequence matching.

    Parameters
    ----------
    config : PlaceRecognitionConfig
    image_shape : (height, width)
        The camera's image size in pixels.
    field_of_view : float
        The camera's horizontal field of view (rad, > 0): turns a shift into a heading offset;
        a whole turn makes the descriptors' columns wrap around.
    """

    def __init__(self, config: PlaceRecognitionConfig, image_shape: tuple[int, int], field_of_view: float) -> None:
        self.config = config
        h, w = (int(v) for v in image_shape)
        self._r0 = min(int(round(config.crop[0] * h)), h - 1)
        self._r1 = max(int(round(config.crop[1] * h)), self._r0 + 1)
        self._image_shape = (h, w)
        self._A_r = area_matrix(self._r1 - self._r0, config.rows)
        self._A_c = area_matrix(w, config.cols)
        self._rad_per_column = float(field_of_view) / config.cols
        self.panoramic = full_circle(field_of_view)
        self._feat = config.rows * (3 if config.colour else 1)
        self._stored = np.empty((64, config.cols, self._feat))
        self._stored_sq = np.empty((64, config.cols))
        self._n = 0
        # similarities (and shifts) of each recent view with the views stored before it, newest first
        self._recent: deque[tuple[np.ndarray, np.ndarray]] = deque(maxlen=config.sequence_length)

    def __len__(self) -> int:
        return self._n

    def describe(self, image: np.ndarray) -> np.ndarray:
        """The descriptor of one image laid out by column, shape ``(cols, f)``."""
        img = np.asarray(image)
        if img.shape != self._image_shape + (3,):
            raise ValueError(f"image must have shape {self._image_shape + (3,)}, got {img.shape}")
        band = img[self._r0:self._r1]
        band = band.astype(float) / 255.0 if self.config.colour else grey(band)[:, :, None]
        # (rows, channels, cols): area averages of the band
        rows = np.tensordot(self._A_r, band, axes=(1, 0))  # (rows, width, channels)
        small = rows.transpose(0, 2, 1) @ self._A_c.T  # (rows, channels, cols)
        small = small - small.mean(axis=2, keepdims=True)  # each row of each channel zero-mean
        v = small.transpose(2, 1, 0).reshape(self.config.cols, self._feat)
        norm = np.linalg.norm(v)
        return v / norm if norm > 1e-12 else np.zeros_like(v)

    def add(self, image: np.ndarray) -> PlaceMatch | None:
        """Describe ``image``, match it against the stored views, store it; the match or None."""
        q = self.describe(image)
        n = self._n
        if self.panoramic:
            sim, shift = best_roll(self._stored[:n].transpose(0, 2, 1), q.T)
        else:
            sim, shift = shifted_similarities(self._stored[:n], self._stored_sq[:n], q, self.config.max_shift)
        self._recent.appendleft((sim, shift))
        match = self._match(n)
        if n == len(self._stored):
            self._stored = np.concatenate([self._stored, np.empty_like(self._stored)])
            self._stored_sq = np.concatenate([self._stored_sq, np.empty_like(self._stored_sq)])
        self._stored[n] = q
        self._stored_sq[n] = np.sum(q * q, axis=1)
        self._n = n + 1
        return match

    def _match(self, i: int) -> PlaceMatch | None:
        cfg = self.config
        length = cfg.sequence_length
        lo, hi = length - 1, i - cfg.exclude_recent + 1  # candidates j in [lo, hi)
        if len(self._recent) < length or hi <= lo:
            return None
        run = np.stack([self._recent[l][0][lo - l:hi - l] for l in range(length)])
        ok = run.min(axis=0) >= cfg.threshold
        if not np.any(ok):
            return None
        score = np.where(ok, run.mean(axis=0), -np.inf)
        j = lo + int(np.argmax(score))
        shift = int(self._recent[0][1][j])
        return PlaceMatch(i, j, float(score[j - lo]), shift, shift * self._rad_per_column)
