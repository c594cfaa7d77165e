"""The one home of angle arithmetic: wrapping and differences of headings.

Every heading that is compared, averaged or differenced anywhere in the project goes through
these functions, so the convention (theta in (-pi, pi]) is defined once.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["wrap_angle", "angle_diff", "circular_mean"]


def wrap_angle(angle):
    """Wrap an angle (radians, scalar or array) to the half-open interval (-pi, pi].

    Parameters
    ----------
    angle : float or array_like
        Angle(s) in radians.

    Returns
    -------
    float or numpy.ndarray
        The same angle(s) in (-pi, pi]; a Python float for scalar input. An angle a rounding
        error above an odd multiple of pi (``pi + 4e-16``) can come out as -pi.
    """
    if isinstance(angle, float):  # a scalar: Python's float modulo is numpy's (fmod, then the sign of 2 pi)
        return float(math.pi - (math.pi - angle) % (2.0 * math.pi))
    a = np.asarray(angle, dtype=float)
    wrapped = np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    if wrapped.ndim == 0:
        return float(wrapped)
    return wrapped


def angle_diff(a, b):
    """Return the wrapped difference ``a - b`` in (-pi, pi] (radians, scalar or array)."""
    return wrap_angle(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))


def circular_mean(angles, weights=None, axis=None):
    """Weighted circular mean of angles (radians), wrapped to (-pi, pi].

    Parameters
    ----------
    angles : array_like
        Angles in radians.
    weights : array_like, optional
        Non-negative weights broadcastable to ``angles``; uniform if omitted.
    axis : int, optional
        Axis to reduce over; all axes if omitted.
    """
    a = np.asarray(angles, dtype=float)
    w = np.ones_like(a) if weights is None else np.broadcast_to(np.asarray(weights, float), a.shape)
    s = np.sum(w * np.sin(a), axis=axis)
    c = np.sum(w * np.cos(a), axis=axis)
    return wrap_angle(np.arctan2(s, c))
