"""Comparing views of a panoramic camera: a change of heading is a circular shift of the columns.

A panorama covers 360 degrees: its centre column looks straight ahead, the image wraps around
(column 0 and column ``W - 1`` are neighbours), and a pure rotation of the robot by
``2 pi k / W`` rolls the columns by ``k``. Two views of one place at different headings are then
compared at their best circular shift, as OpenRatSLAM's template matching assumes of its
panoramic robots (Ball et al. 2013, section 4.1).

A view here is an array ``(features, columns)``: any per-column description (a downsampled
image's rows and channels stacked as features) whose columns roll with the heading. The kernels
score a query against many stored views at once, one matrix product per shift.

Shift convention (as :func:`baselines.place_recognition.shifted_similarities`): at shift ``s``
query column ``a`` is compared with stored column ``a - s`` (mod the columns); a positive shift
means the scene moved right in the image, the robot turned left, by ``s`` columns.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PANORAMA_TOLERANCE", "is_panoramic", "full_circle", "column_rolls", "best_roll", "roll_similarity_matrix",
           "signed_shift"]

#: A camera whose field of view is at least ``2 pi`` less this (rad) is a panorama.
PANORAMA_TOLERANCE = 1e-9


def full_circle(field_of_view: float) -> bool:
    """Whether a horizontal field of view (rad) is a whole turn: ``>= 2 pi - PANORAMA_TOLERANCE``."""
    return float(field_of_view) >= 2.0 * np.pi - PANORAMA_TOLERANCE


def is_panoramic(camera) -> bool:
    """Whether a :class:`ratslam2.core.setup.CameraSetup` (or None) is a 360-degree panorama
    (:attr:`ratslam2.core.setup.CameraSetup.panoramic`)."""
    return camera is not None and camera.panoramic


def column_rolls(view: np.ndarray) -> np.ndarray:
    """Every circular column shift of a ``(features, cols)`` view, flattened: ``(cols, features * cols)``.

    Row ``s`` is the query rolled so that its dot product with a flattened stored view is the
    comparison at shift ``s`` (query column ``a`` against stored column ``a - s``).
    """
    v = np.asarray(view, dtype=float)
    cols = v.shape[1]
    idx = (np.arange(cols)[None, :] + np.arange(cols)[:, None]) % cols  # [s, b] -> b + s
    return v[:, idx].transpose(1, 0, 2).reshape(cols, -1)


def signed_shift(shift, cols: int):
    """A shift in ``0 .. cols - 1`` as the equivalent one in ``(-cols / 2, cols / 2]``."""
    s = np.asarray(shift)
    return np.where(s > cols // 2, s - cols, s)


def best_roll(stored: np.ndarray, query: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cosine similarity of ``query`` with each stored view at its best circular shift.

    Parameters
    ----------
    stored : numpy.ndarray, shape (n, features, cols)
    query : numpy.ndarray, shape (features, cols)

    Returns
    -------
    similarity : numpy.ndarray, shape (n,)
        The largest cosine over the ``cols`` shifts (0 where either view has no norm).
    shift : numpy.ndarray of int, shape (n,)
        The best shift, in ``(-cols / 2, cols / 2]`` columns.
    """
    s = np.asarray(stored, dtype=float)
    n, f, cols = s.shape
    flat = s.reshape(n, f * cols)
    q = np.asarray(query, dtype=float)
    dots = flat @ column_rolls(q).T  # (n, cols)
    norms = np.sqrt(np.einsum("ij,ij->i", flat, flat) * float(np.sum(q * q)))
    ok = norms > 1e-12
    sims = np.where(ok[:, None], dots / np.where(ok, norms, 1.0)[:, None], 0.0)
    best = np.argmax(sims, axis=1)
    return sims[np.arange(n), best], signed_shift(best, cols).astype(int)


def roll_similarity_matrix(queries: np.ndarray, stored: np.ndarray) -> np.ndarray:
    """Cosine similarity of every query with every stored view, each at its best circular shift.

    ``queries`` ``(n, features, cols)``, ``stored`` ``(m, features, cols)``; returns ``(n, m)``
    (0 where a view has no norm). One ``(n, F) @ (F, m)`` product per shift.
    """
    q = np.asarray(queries, dtype=float)
    s = np.asarray(stored, dtype=float)
    n, f, cols = q.shape
    if s.shape[1:] != (f, cols):
        raise ValueError(f"stored views must have shape (m, {f}, {cols}), got {s.shape}")
    s_flat = s.reshape(len(s), f * cols)
    best = np.full((n, len(s)), -np.inf)
    for shift in range(cols):  # one matrix product per shift, each over every pair
        rolled = np.roll(q, -shift, axis=2).reshape(n, f * cols)
        np.maximum(best, rolled @ s_flat.T, out=best)
    norms = np.sqrt(np.einsum("ij,ij->i", q.reshape(n, -1), q.reshape(n, -1))[:, None]
                    * np.einsum("ij,ij->i", s_flat, s_flat)[None, :])
    ok = norms > 1e-12
    return np.where(ok, best / np.where(ok, norms, 1.0), 0.0)
