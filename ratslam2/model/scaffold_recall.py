"""The scaffold's recall: hippocampal states, module-wise winner-take-all, and its basins.

``h = ReLU(W_hg g - theta)`` (eq. 12, :func:`hippocampal_state`), :func:`denoise` (module-wise
winner-take-all), one recall step over the learned patterns (:func:`recall`) and the fraction of
noisy patterns the iteration ``g -> denoise(W_gh h(g))`` brings back (:func:`basin_fraction`);
the chunked pattern helpers the weights' construction shares. Everything here is pure.
"""

from __future__ import annotations

import numpy as np

from ratslam2.model.grid import GridModules

__all__ = ["hippocampal_state", "denoise", "chunk_cells", "chunk_hidden", "recall", "iterate", "basin_fraction"]


def hippocampal_state(W_hg: np.ndarray, theta: float, g: np.ndarray) -> np.ndarray:
    """``h = ReLU(W_hg g - theta)`` (eq. 12), batched: g (..., N_g) -> h (..., N_h)."""
    return np.maximum(np.asarray(g, dtype=W_hg.dtype) @ W_hg.T - theta, 0)


def denoise(g: np.ndarray, modules: GridModules) -> np.ndarray:
    """Module-wise winner-take-all: each module's largest cell set to 1, the rest 0. (..., N_g).

    Ties go to the first cell (``argmax``).
    """
    g = np.asarray(g)
    out = np.zeros(g.shape, dtype=g.dtype if g.dtype.kind == "f" else np.float64)
    for sl in modules.slices:
        idx = np.argmax(g[..., sl], axis=-1)[..., None] + sl.start
        np.put_along_axis(out, idx, 1, axis=-1)
    return out


def chunk_cells(modules: GridModules, patterns: np.ndarray) -> np.ndarray:
    return modules.active_cells(modules.pattern_positions(patterns))  # (c, M)


def chunk_hidden(W_hg: np.ndarray, theta: float, cells: np.ndarray) -> np.ndarray:
    """H chunk (N_h, c) from the active cells (c, M): a sum of M columns of W_hg, no dense G."""
    pre = W_hg[:, cells[:, 0]].astype(np.float64)
    for m in range(1, cells.shape[1]):
        pre += W_hg[:, cells[:, m]]
    return np.maximum(pre - theta, 0.0)


def recall(modules: GridModules, W_hg: np.ndarray, theta: float, W_gh: np.ndarray, patterns=None,
           chunk: int = 4096, l1_threshold: float = 0.02) -> dict[str, float]:
    """One recall step for each pattern: ``g -> h -> g' = W_gh h -> denoise -> h'``.

    Returns a dict with

    - ``frac_recovered``: fraction with ``denoise(g') == g`` (these are exactly the fixed points
      of ``g -> denoise(W_gh h(g))``);
    - ``frac_recovered_l1``: fraction with ``||g - g'||_1 < l1_threshold`` (the report's
      criterion of Figures 3 and 5, no denoising);
    - ``mean_abs_h_error``: mean over patterns and cells of ``|h - h'|`` (Figure 1);
    - ``mean_l1_g_error``: mean of ``||g - g'||_1``;
    - ``mean_abs_h``: mean of ``|h|`` (the scale of the h error);
    - ``n_patterns``: the number evaluated.
    """
    idx_all = np.arange(modules.n_patterns) if patterns is None else np.asarray(patterns, np.int64)
    n_ok = n_ok_l1 = 0
    h_err = g_err = h_abs = 0.0
    W64 = W_hg.astype(np.float64)
    for start in range(0, idx_all.size, chunk):
        cells = chunk_cells(modules, idx_all[start:start + chunk])
        H = chunk_hidden(W64, theta, cells).T  # (c, N_h)
        g_rec = H @ W_gh.T.astype(np.float64)  # (c, N_g)
        g = np.zeros_like(g_rec)
        np.put_along_axis(g, cells, 1.0, axis=1)
        l1 = np.abs(g - g_rec).sum(axis=1)
        g_err += float(l1.sum())
        n_ok_l1 += int(np.count_nonzero(l1 < l1_threshold))
        win = np.stack([np.argmax(g_rec[:, sl], axis=1) + sl.start for sl in modules.slices], axis=1)
        n_ok += int(np.count_nonzero(np.all(win == cells, axis=1)))
        h_back = chunk_hidden(W64, theta, win).T
        h_err += float(np.abs(H - h_back).mean(axis=1).sum())
        h_abs += float(H.mean(axis=1).sum())
    n = idx_all.size
    return {"frac_recovered": n_ok / n, "frac_recovered_l1": n_ok_l1 / n,
            "mean_abs_h_error": h_err / n, "mean_l1_g_error": g_err / n, "mean_abs_h": h_abs / n,
            "n_patterns": float(n)}


def iterate(modules, W_hg, theta, W_gh, g, max_iter):
    # the first step reads g as given (a noisy or continuous state goes through the scaffold,
    # not through a winner-take-all of its own)
    g = np.asarray(g, dtype=W_gh.dtype)
    converged = np.zeros(g.shape[:-1], dtype=bool)
    n = 0
    for n in range(1, max_iter + 1):
        g_new = denoise(hippocampal_state(W_hg, theta, g) @ W_gh.T, modules)
        converged = np.all(g_new == g, axis=-1)
        g = g_new
        if np.all(converged):
            break
    return g, converged, n


def basin_fraction(modules: GridModules, W_hg: np.ndarray, theta: float, W_gh: np.ndarray,
                   noise_levels, n_trials: int, rng: np.random.Generator, space: str = "g",
                   max_iter: int = 20) -> np.ndarray:
    """Fraction of perturbed patterns that the scaffold dynamics return to the original.

    For each noise level ``s``, ``n_trials`` random patterns are perturbed by iid Gaussian noise:
    in ``space="g"`` ``g + s N(0, 1)`` (fed to the scaffold as it is, no winner-take-all first);
    in ``space="h"`` ``h + s * rms(h) N(0, 1)`` then projected with ``W_gh`` (``s`` relative to
    the pattern's rms activity) and denoised. The result is iterated with ``g -> denoise(W_gh h(g))`` to a
    fixed point (at most ``max_iter`` steps). Returns shape (len(noise_levels),).

    The exact pseudoinverse (``rcond`` None) of a sparse-init scaffold keeps tiny singular values
    of H and amplifies h noise (``||W_gh||_2`` ~ 500 for Table 2); ``rcond = 1e-2`` keeps every
    fixed point and makes the h basin wide.
    """
    if space not in ("g", "h"):
        raise ValueError(f"space must be 'g' or 'h', got {space!r}")
    out = []
    for s in np.asarray(noise_levels, dtype=float):
        idx = rng.integers(0, modules.n_patterns, n_trials)
        g0 = modules.grid_state(modules.pattern_positions(idx))
        if space == "g":
            g_start = g0 + s * rng.standard_normal(g0.shape)
        else:
            h = hippocampal_state(W_hg, theta, g0)
            rms = np.sqrt(np.mean(h**2, axis=-1, keepdims=True))
            g_start = denoise((h + s * rms * rng.standard_normal(h.shape)) @ W_gh.T, modules)
        g_end, _, _ = iterate(modules, W_hg, theta, W_gh, g_start, max_iter)
        out.append(float(np.mean(np.all(g_end == g0, axis=-1))))
    return np.asarray(out)


