"""Shifting a grid module's state by a velocity (report section 2.4, Algorithm 6).

A grid module's state is a non-negative array of shape ``(lambda_x, lambda_y, lambda_theta)``
that sums to one: a categorical belief over the module's cells (report section 2.2). Every axis
is a circle (index arithmetic modulo the module's size on that axis).

- :func:`integer_shift` is VectorHaSH's shift: ``new(n) = old(n - v)`` for integer ``v``.
- :func:`ratshift` is RatSLAM's shift with a fractional part (Algorithm 6, read as erratum 5):
  ``new(n) = old(n - v)`` with ``old`` linearly interpolated between its two neighbouring cells on
  every axis (trilinear over x, y, theta), wrapping around each axis. Mass is preserved.

The functions are pure and work on any leading shape: the last three axes are the module's.
"""

from __future__ import annotations

import numpy as np

__all__ = ["AXES", "check_state", "integer_shift", "ratshift", "ratshift_weights"]

AXES = (-3, -2, -1)


def check_state(state: np.ndarray) -> np.ndarray:
    state = np.asarray(state, dtype=float)
    if state.ndim < 3:
        raise ValueError(f"state must have at least 3 axes (x, y, theta), got shape {state.shape}")
    return state


def _check_shift(shift, owner: str = "shift") -> np.ndarray:
    v = np.asarray(shift, dtype=float).reshape(-1)
    if v.shape != (3,):
        raise ValueError(f"{owner} must have 3 components (x, y, theta cells), got {np.shape(shift)}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{owner} must be finite, got {v.tolist()}")
    return v


def integer_shift(state: np.ndarray, shift) -> np.ndarray:
    """VectorHaSH's velocity shift: translate the activity by a whole number of cells.

    Parameters
    ----------
    state : numpy.ndarray, shape (..., lambda_x, lambda_y, lambda_theta)
        Module state(s).
    shift : array_like of 3 numbers
        Shift ``v`` in cells along (x, y, theta); rounded to the nearest integer.

    Returns
    -------
    numpy.ndarray
        ``new[n] = old[(n - v) mod lambda]`` on every axis (same shape as ``state``).
    """
    state = check_state(state)
    v = np.rint(_check_shift(shift)).astype(int)
    out = state
    for axis, k in zip(AXES, v):
        n = out.shape[axis]
        out = out.take((np.arange(n) - k) % n, axis=axis)
    return out


def ratshift_weights(shift) -> tuple[np.ndarray, np.ndarray]:
    """The integer and fractional parts of a shift, as Algorithm 6 splits it.

    Returns ``(d, f)`` with ``d = floor(v)`` (int array of 3) and ``f = v - d`` in ``[0, 1)``.
    """
    v = _check_shift(shift)
    d = np.floor(v)
    return d.astype(int), v - d


def ratshift(state: np.ndarray, shift) -> np.ndarray:
    """RatSLAM's velocity shift with trilinear interpolation (Algorithm 6, erratum 5).

    .. math::

        s'(n) = \\sum_{i,j,k \\in \\{0,1\\}} \\alpha_{ijk}\\,
                 s\\big((n_x - d_x - i), (n_y - d_y - j), (n_\\theta - d_\\theta - k)\\big),
        \\qquad \\alpha_{ijk} = g(f_x, i)\\, g(f_y, j)\\, g(f_\\theta, k)

    with ``d = floor(v)``, ``f = v - d``, ``g(a, 0) = 1 - a``, ``g(a, 1) = a`` and every index
    taken modulo the module's size on its axis. This is ``new(n) = old(n - v)`` with ``old``
    linearly interpolated between neighbouring cells. Erratum 5: section 2.4's summation (with
    ``k'`` built from ``i``, and ``+ i`` instead of ``- i``) moves the fractional part the wrong
    way; Algorithm 6 is followed here. Mass is preserved exactly; the (linear) mean of a
    distribution away from the wrap point moves by exactly ``v``.

    The interpolation is separable, so it is applied one axis at a time: six shifted copies
    (gathers with modular indices, much cheaper than ``np.roll``) instead of the eight of the
    direct form, and two fewer per axis whose fraction is zero.

    Parameters
    ----------
    state : numpy.ndarray, shape (..., lambda_x, lambda_y, lambda_theta)
        Module state(s).
    shift : array_like of 3 floats
        Shift ``v`` in cells along (x, y, theta), any real numbers.

    Returns
    -------
    numpy.ndarray
        The shifted state, same shape.
    """
    state = check_state(state)
    d, f = ratshift_weights(shift)
    out = state
    for axis, di, fi in zip(AXES, d, f):
        n = out.shape[axis]
        idx = np.arange(n)
        if fi == 0.0:
            if di % n:
                out = out.take((idx - di) % n, axis=axis)
            continue
        lo = out.take((idx - di) % n, axis=axis)  # old(n - d)
        hi = out.take((idx - di - 1) % n, axis=axis)  # old(n - d - 1)
        out = (1.0 - fi) * lo + fi * hi
    return out if out is not state else state.copy()
