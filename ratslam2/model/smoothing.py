"""The smoothers that keep a grid module's belief sharp after each shift (report section 2.5).

Each optional and combinable through :func:`smooth` (attractor dynamics first, then one of
argmax / softmax / polynomial):

- :func:`argmax_smooth` (eqs. 2-3), :func:`softmax_smooth` (eq. 4), :func:`polynomial_smooth`
  (eq. 5), :func:`subcell_argmax_smooth` (our addition: argmax that keeps the sub-cell position)
  and :func:`attractor_smooth` (RatSLAM's competitive attractor dynamics: spatial and
  orientation excitation with Gaussian kernels, global inhibition, normalisation).

All functions are pure: they take every parameter as an argument and return a new array. The
batch forms work on any leading shape: the last three axes are the module's (x, y, theta).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ratslam2.model.grid_shift import AXES, check_state

__all__ = [
    "SMOOTHINGS",
    "argmax_smooth",
    "subcell_argmax_smooth",
    "peak_mean",
    "softmax_smooth",
    "polynomial_smooth",
    "gaussian_circulant",
    "AttractorKernels",
    "attractor_kernels",
    "attractor_smooth",
    "smooth",
]

#: The point smoothers :func:`smooth` knows (``"none"`` leaves the state as it is).
SMOOTHINGS = ("argmax", "softmax", "polynomial", "subcell-argmax", "none")


def argmax_smooth(state: np.ndarray) -> np.ndarray:
    """Argmax smoothing (eqs. 2-3): a one-hot state at the most active cell (first on ties).

    Parameters
    ----------
    state : numpy.ndarray, shape (..., lambda_x, lambda_y, lambda_theta)
    """
    state = check_state(state)
    lead, cells = state.shape[:-3], state.shape[-3:]
    flat = state.reshape(lead + (-1,))
    out = np.zeros_like(flat)
    idx = np.argmax(flat, axis=-1)
    np.put_along_axis(out, idx[..., None], 1.0, axis=-1)
    return out.reshape(lead + cells)


def peak_mean(p: np.ndarray, window: int = 2) -> float:
    """Mean (cells) of a distribution ``p`` on a circle of ``n`` cells, taken around its peak.

    Offsets from the peak are weighted linearly (the neighbourhood unwrapped), so a two-cell
    distribution ``(1 - f, f)`` on ``lo, lo + 1`` gives exactly ``lo + f``. If ``window`` covers
    at least the whole circle but one cell (``2 window + 1 >= n - 1``), the circle is cut at its
    emptiest cell (the one with least mass, farthest from the peak on ties) instead, so a compact
    distribution is averaged over all of its support even on small, even-sized circles.

    Returns a value in ``[0, n)``.
    """
    p = np.asarray(p, dtype=float)
    n = p.shape[0]
    peak = int(np.argmax(p))
    if 2 * int(window) + 1 >= n - 1 and n > 2:
        dist = np.abs((np.arange(n) - peak + n / 2.0) % n - n / 2.0)
        cut = int(np.lexsort((-dist, p))[0])  # least mass, then farthest from the peak
        offsets = (np.arange(n) - cut - 1) % n - (peak - cut - 1) % n
        weights = p
    else:
        w = min(int(window), (n - 1) // 2)
        offsets = np.arange(-w, w + 1)
        weights = p[(peak + offsets) % n]
    total = weights.sum()
    if not total > 0:
        return float(peak)
    return float((peak + (weights @ offsets) / total) % n)


def subcell_argmax_smooth(state: np.ndarray, window: int = 2) -> np.ndarray:
    """Argmax with sub-cell precision (our addition): collapse the belief onto its peak, keeping
    the fractional position.

    For each axis the module's marginal is reduced to its mean ``mu`` around the marginal's peak
    (:func:`peak_mean`; offsets from the peak weighted linearly: the linear mean is what
    :func:`ratslam2.model.grid_shift.ratshift` moves by exactly ``v``; a circular mean on a 5-cell circle would be biased by
    a few hundredths of a cell per step, which accumulates); the state becomes the outer product
    over the axes of the two-cell distributions ``(1 - frac(mu), frac(mu))`` on ``floor(mu),
    floor(mu) + 1``: a one-hot state moved to ``mu`` by :func:`ratslam2.model.grid_shift.ratshift`. Like argmax it removes
    the spread that repeated shifts cause, but it does not lose odometry smaller than a cell (the
    report's complaint about argmax, section 2.5): a state that is already such a two-cell product
    is a fixed point, and one shift of it followed by this smoother moves its mean by exactly the
    shift (the three-cell support of the shifted state lies within two cells of its peak).

    Parameters
    ----------
    state : numpy.ndarray, shape (lambda_x, lambda_y, lambda_theta)
        One module's state (non-negative, some mass).
    window : int
        Half-width (cells, >= 0) of the neighbourhood of the peak whose mean is kept.
    """
    state = check_state(state)
    if state.ndim != 3:
        raise ValueError(f"subcell-argmax works on one module state (3 axes), got shape {state.shape}")
    axes_1d = []
    for axis in range(3):
        other = tuple(a for a in range(3) if a != axis)
        p = state.sum(axis=other)
        n = p.shape[0]
        mu = peak_mean(p, window)
        lo = math.floor(mu)
        f = mu - lo
        q = np.zeros(n)
        q[lo % n] += 1.0 - f
        q[(lo + 1) % n] += f
        axes_1d.append(q)
    return axes_1d[0][:, None, None] * axes_1d[1][None, :, None] * axes_1d[2][None, None, :]


def softmax_smooth(state: np.ndarray, temperature: float) -> np.ndarray:
    """Softmax smoothing with temperature ``tau`` (eq. 4), over each module's cells.

    .. math:: s'_{ijk} = e^{s_{ijk}/\\tau} / \\sum_{x y \\theta} e^{s_{x y \\theta}/\\tau}

    Computed with the maximum subtracted first, so small temperatures neither overflow nor divide
    by zero; as ``tau -> 0`` the result tends to the one-hot argmax (spread evenly over ties), as
    ``tau -> inf`` to the uniform distribution.
    """
    if not (temperature > 0 and math.isfinite(temperature)):
        raise ValueError(f"temperature must be a finite number > 0, got {temperature!r}")
    state = check_state(state)
    lead, cells = state.shape[:-3], state.shape[-3:]
    flat = state.reshape(lead + (-1,))
    z = (flat - flat.max(axis=-1, keepdims=True)) / temperature
    e = np.exp(np.maximum(z, -745.0))  # exp(-745) is the smallest subnormal: no underflow warning
    return (e / e.sum(axis=-1, keepdims=True)).reshape(lead + cells)


def polynomial_smooth(state: np.ndarray, exponent: float) -> np.ndarray:
    """Polynomial smoothing with exponent ``kappa`` (eq. 5): ``s^kappa / sum(s^kappa)``.

    Cells with no activity stay at zero (unlike softmax). The state is first divided by its
    maximum, so large exponents do not underflow; an all-zero state becomes uniform.
    """
    if not (exponent > 0 and math.isfinite(exponent)):
        raise ValueError(f"exponent must be a finite number > 0, got {exponent!r}")
    state = check_state(state)
    if np.any(state < 0):
        raise ValueError("polynomial smoothing needs a non-negative state")
    lead, cells = state.shape[:-3], state.shape[-3:]
    flat = state.reshape(lead + (-1,))
    peak = flat.max(axis=-1, keepdims=True)
    safe = np.where(peak > 0, peak, 1.0)
    scaled = flat / safe
    # Entries below ~1e-300 ** (1/kappa) would underflow to subnormals: clip them to zero.
    tiny = 1e-300 ** (1.0 / exponent)
    scaled = np.where(scaled > tiny, scaled, 0.0)
    p = scaled**exponent
    total = p.sum(axis=-1, keepdims=True)
    uniform = np.full_like(p, 1.0 / p.shape[-1])
    out = np.where(total > 0, p / np.where(total > 0, total, 1.0), uniform)
    return out.reshape(lead + cells)


def gaussian_circulant(size: int, sigma: float, radius: int | None = None) -> np.ndarray:
    """A circulant matrix ``C`` with ``(C @ a)[n] = sum_k w_k a[(n + k) mod size]``.

    ``w_k`` is a Gaussian of standard deviation ``sigma`` (cells) over the offsets
    ``k = -radius..radius`` (default ``radius = size // 2``: the whole circle), normalised to sum
    to one. Offsets that wrap onto the same cell add up, so the matrix columns sum to one too.

    Returns
    -------
    numpy.ndarray, shape (size, size)
    """
    if size < 1:
        raise ValueError(f"size must be >= 1, got {size}")
    if not (sigma > 0 and math.isfinite(sigma)):
        raise ValueError(f"sigma must be a finite number > 0 (cells), got {sigma!r}")
    r = size // 2 if radius is None else int(radius)
    if r < 0:
        raise ValueError(f"radius must be >= 0, got {radius}")
    offsets = np.arange(-r, r + 1)
    w = np.exp(-0.5 * (offsets / sigma) ** 2)
    w /= w.sum()
    c = np.zeros((size, size))
    rows = np.arange(size)
    for k, wk in zip(offsets, w):  # loop over kernel taps (at most `size`), not over cells
        c[rows, (rows + k) % size] += wk
    return c


@dataclass(frozen=True, eq=False)
class AttractorKernels:
    """Precomputed excitation matrices for one module shape (see :func:`attractor_kernels`).

    ``spatial_x`` (lambda_x, lambda_x), ``spatial_y`` (lambda_y, lambda_y) and ``orientation``
    (lambda_theta, lambda_theta) circulant matrices; ``inhibition`` the global inhibition constant.
    """

    spatial_x: np.ndarray
    spatial_y: np.ndarray
    orientation: np.ndarray
    inhibition: float


def attractor_kernels(
    shape: tuple[int, int, int],
    sigma_xy: float,
    sigma_theta: float,
    inhibition: float,
    theta_radius: int = 1,
) -> AttractorKernels:
    """Build the RatSLAM excitation kernels for a module of ``shape`` (report section 2.5).

    Parameters
    ----------
    shape : (lambda_x, lambda_y, lambda_theta)
    sigma_xy : float
        Standard deviation (cells) of the 2-D spatial Gaussian (Table 3: 0.3). The 2-D Gaussian is
        separable, so it is built as an x kernel and a y kernel over the whole circle
        (``r = floor(lambda / 2)``); the report's ``lambda_x = lambda_y`` is not needed.
    sigma_theta : float
        Standard deviation (cells) of the orientation Gaussian (Table 3: 0.3).
    inhibition : float
        Global inhibition constant (Table 3: 0.004), >= 0.
    theta_radius : int
        The orientation kernel's half-width gamma (Table 3's delta_gamma: 1).
    """
    if len(shape) != 3 or any(int(n) < 1 for n in shape):
        raise ValueError(f"shape must be 3 positive sizes, got {shape}")
    if not (inhibition >= 0 and math.isfinite(inhibition)):
        raise ValueError(f"inhibition must be a finite number >= 0, got {inhibition!r}")
    if int(theta_radius) < 0:
        raise ValueError(f"theta_radius must be >= 0, got {theta_radius}")
    lx, ly, lt = (int(n) for n in shape)
    return AttractorKernels(
        spatial_x=gaussian_circulant(lx, sigma_xy),
        spatial_y=gaussian_circulant(ly, sigma_xy),
        orientation=gaussian_circulant(lt, sigma_theta, radius=min(int(theta_radius), lt // 2)),
        inhibition=float(inhibition),
    )


def _apply_along(matrix: np.ndarray, state: np.ndarray, axis: int) -> np.ndarray:
    """``matrix`` applied to the vectors along ``axis`` (-3, -2 or -1) of ``state``.

    Written as broadcast matrix products (no ``moveaxis``): ``C @ s`` over the last two axes.
    """
    if axis == -1:
        return state @ matrix.T
    if axis == -2:
        return matrix @ state
    x, y, t = state.shape[-3:]
    lead = state.shape[:-3]
    return (matrix @ state.reshape(lead + (x, y * t))).reshape(state.shape)


def attractor_smooth(state: np.ndarray, kernels: AttractorKernels) -> np.ndarray:
    """RatSLAM's competitive attractor dynamics on a module state (report section 2.5).

    1. spatial excitation: ``s += eps * s`` per theta layer (2-D circular convolution),
    2. orientation excitation: ``s += delta * s`` along theta (circular),
    3. global inhibition: ``s = max(0, s + c (s - max s))``,
    4. normalisation: ``s /= sum s`` (an all-zero state becomes uniform).

    Parameters
    ----------
    state : numpy.ndarray, shape (..., lambda_x, lambda_y, lambda_theta)
    kernels : AttractorKernels
        From :func:`attractor_kernels` for this module's shape.
    """
    state = check_state(state)
    spatial = _apply_along(kernels.spatial_x, state, -3)
    spatial = _apply_along(kernels.spatial_y, spatial, -2)
    s = state + spatial
    s = s + _apply_along(kernels.orientation, s, -1)
    peak = s.max(axis=AXES, keepdims=True)
    s = np.maximum(0.0, s + kernels.inhibition * (s - peak))
    total = s.sum(axis=AXES, keepdims=True)
    n = math.prod(state.shape[-3:])
    return np.where(total > 0, s / np.where(total > 0, total, 1.0), 1.0 / n)


def smooth(
    state: np.ndarray,
    method: str = "none",
    *,
    temperature: float = 1.0,
    exponent: float = 2.0,
    kernels: AttractorKernels | None = None,
    window: int = 2,
) -> np.ndarray:
    """Apply the configured smoothing: attractor dynamics (if ``kernels``), then ``method``.

    The report applies its smoothers "on top of the RatSLAM-style CAN dynamics and global
    inhibition" (section 3.5), hence this order. ``method`` is one of :data:`SMOOTHINGS`.
    The result is normalised to sum to one over each module's cells.
    """
    if method not in SMOOTHINGS:
        raise ValueError(f"smoothing must be one of {', '.join(SMOOTHINGS)}, got {method!r}")
    s = check_state(state)
    if kernels is not None:
        s = attractor_smooth(s, kernels)
    if method == "argmax":
        return argmax_smooth(s)
    if method == "softmax":
        return softmax_smooth(s, temperature)
    if method == "polynomial":
        return polynomial_smooth(s, exponent)
    if method == "subcell-argmax":
        if s.ndim == 3:
            return subcell_argmax_smooth(s, window)
        flat = s.reshape((-1,) + s.shape[-3:])
        return np.stack([subcell_argmax_smooth(x, window) for x in flat]).reshape(s.shape)
    total = s.sum(axis=AXES, keepdims=True)
    n = math.prod(s.shape[-3:])
    return np.where(total > 0, s / np.where(total > 0, total, 1.0), 1.0 / n)
