"""A robot's pose from range-bearing readings of landmarks whose positions are known.

:func:`pose_from_landmarks` is Gauss-Newton least squares on the range-bearing observation model
(:func:`baselines.range_bearing.observation_model`), started from eight headings around the
circle so that one reading, which leaves the pose undetermined, cannot trap it. The factor graph
uses it to re-guess the pose after a kidnap (:class:`baselines.factor_graph.FactorGraph`).
"""

from __future__ import annotations

import numpy as np

try:  # the gufunc numpy.linalg.lstsq calls; private, so a numpy without it solves one by one
    from numpy.linalg import _umath_linalg
except ImportError:  # pragma: no cover - numpy 2.4 has it
    _umath_linalg = None

from baselines.range_bearing import observation_model
from ratslam2.core.angles import angle_diff, wrap_angle

__all__ = ["pose_from_landmarks"]


def pose_from_landmarks(landmarks, measurements, guess, iterations: int = 10) -> np.ndarray:
    """The pose that best explains range-bearing readings of known landmarks (Gauss-Newton).

    Parameters
    ----------
    landmarks : array_like, shape (K, 2)
    measurements : array_like, shape (K, 2)
        ``(range, bearing)``.
    guess : array_like, shape (3,)
        Only its heading seeds the search; the position is placed from the first reading.

    Returns
    -------
    numpy.ndarray, shape (3,)
    """
    m = np.asarray(landmarks, dtype=float)
    z = np.asarray(measurements, dtype=float)
    # With one reading the pose is not determined; try headings around the circle and keep the
    # best fit, so a guess that is pi off cannot trap the search. The starts are iterated side
    # by side (one Gauss-Newton step of each per pass; each its own least-squares solve, all
    # of a pass in one call of the solver numpy.linalg.lstsq uses).
    th0 = wrap_angle(float(guess[2]) + np.linspace(0, 2 * np.pi, 8, endpoint=False))
    a = th0 + z[0, 1]
    x = np.column_stack([m[0, 0] - z[0, 0] * np.cos(a), m[0, 1] - z[0, 0] * np.sin(a), th0])
    n, k = len(x), len(m)
    r = np.empty((n, 2 * k))
    J = np.zeros((n, 2 * k, 3))
    J[:, 1::2, 2] = -1.0
    for _ in range(iterations):
        zhat = observation_model(x[:, None, :], m)  # (starts, readings, 2)
        r[:, 0::2] = z[:, 0] - zhat[..., 0]
        r[:, 1::2] = angle_diff(z[:, 1], zhat[..., 1])
        d = m - x[:, None, :2]
        q = np.sum(d * d, axis=2)
        rr = np.sqrt(q)
        J[:, 0::2, 0], J[:, 0::2, 1] = -d[..., 0] / rr, -d[..., 1] / rr
        J[:, 1::2, 0], J[:, 1::2, 1] = d[..., 1] / q, -d[..., 0] / q
        x = x + _stacked_lstsq(J, r)
        x[:, 2] = wrap_angle(x[:, 2])
    zhat = observation_model(x[:, None, :], m)
    costs = np.sum((z[:, 0] - zhat[..., 0]) ** 2 + angle_diff(z[:, 1], zhat[..., 1]) ** 2, axis=1)
    best, best_cost = None, np.inf
    for pose, cost in zip(x, costs):
        if cost < best_cost:
            best, best_cost = pose, float(cost)
    return best


def _raise_lstsq(err, flag):
    raise np.linalg.LinAlgError("SVD did not converge in Linear Least Squares")


def _stacked_lstsq(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.stack([np.linalg.lstsq(a[i], b[i], rcond=None)[0] for i in ...])`` in one call.

    ``numpy.linalg.lstsq`` hands a single system to the gufunc ``_umath_linalg.lstsq`` (LAPACK's
    ``gelsd``), which broadcasts over leading axes; this calls it once for the stack, with the
    same ``rcond`` and the same error on a failed SVD, so each solution is the one a separate call
    gives. ``a``: ``(n, m, k)``, ``b``: ``(n, m)``; returns ``(n, k)``.
    """
    if _umath_linalg is None:
        return np.stack([np.linalg.lstsq(a[i], b[i], rcond=None)[0] for i in range(len(a))])
    m, k = a.shape[-2:]
    rcond = np.finfo(np.float64).eps * max(m, k)
    with np.errstate(call=_raise_lstsq, invalid="call", over="ignore", divide="ignore", under="ignore"):
        x = _umath_linalg.lstsq(a, b[..., None], rcond, signature="ddd->ddid")[0]
    return x[..., 0]
