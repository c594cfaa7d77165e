"""Image kernels every camera front end shares: grey level and area downsampling.

The RatSLAM 2.0 senses (:mod:`ratslam2.model.senses`), the original RatSLAM's local-view cells
(:mod:`baselines.ratslam.local_view`), the visual pose graph's descriptor
(:mod:`baselines.place_recognition`), the place-recognition benchmark and the bag importer all
reduce a camera image with these two functions.
"""

from __future__ import annotations

import numpy as np

#: ITU-R BT.601 luma weights of red, green and blue.
LUMA = np.array([0.299, 0.587, 0.114])


def area_matrix(n_in: int, n_out: int) -> np.ndarray:
    """Averaging matrix ``(n_out, n_in)``: row ``i`` averages the input span it covers.

    Output pixel ``i`` covers ``[i * n_in / n_out, (i + 1) * n_in / n_out)`` of the input; each
    input pixel contributes the length of its overlap with that span, so rows sum to one.
    """
    if n_in < 1 or n_out < 1:
        raise ValueError(f"sizes must be >= 1, got n_in={n_in}, n_out={n_out}")
    edges = np.arange(n_out + 1) * (n_in / n_out)
    lo, hi = edges[:-1, None], edges[1:, None]
    px = np.arange(n_in)[None, :]
    overlap = np.clip(np.minimum(hi, px + 1) - np.maximum(lo, px), 0.0, None)
    return overlap / overlap.sum(axis=1, keepdims=True)


def grey(image: np.ndarray) -> np.ndarray:
    """Luma of an ``(height, width, 3)`` uint8 (or float in [0, 255]) image, in [0, 1]."""
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"image must have shape (height, width, 3), got {img.shape}")
    return (img.astype(float) @ LUMA) / 255.0
