"""Range-only beacon models shared by the range EKF, particle filter and factor graph.

A beacon at ``m = (m_x, m_y)`` read from a pose ``(x, y, theta)`` gives the distance

.. math::

    h(x, m) = \\sqrt{(m_x - x)^2 + (m_y - y)^2}

plus the sensor's constant ``range_bias`` (:class:`ratslam2.core.setup.RangeSensorSetup`), which
estimators subtract from a reading before using it. A range carries no bearing, so one reading
constrains the robot to a circle; a beacon whose position is unknown is initialised by
trilateration from readings at several poses (:func:`trilaterate`, robust least squares with
:func:`scipy.optimize.least_squares`), gathered per beacon by :class:`BeaconInitialiser` until the
poses span enough of the plane for the solution to be unique.

References
----------
J. Djugash, S. Singh, "Motion-aided network SLAM with range", IJRR 31(5), 2012 (range-only SLAM
and beacon initialisation from several poses).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ratslam2.core.config import check_integer, require_positive

__all__ = [
    "range_model",
    "range_jacobians",
    "trilaterate",
    "InitialiserConfig",
    "BeaconInitialiser",
]


def range_model(poses, beacons) -> np.ndarray:
    """Distances from poses ``(..., 3)`` (or positions ``(..., 2)``) to beacons ``(..., 2)``, broadcast."""
    p = np.asarray(poses, dtype=float)[..., :2]
    m = np.asarray(beacons, dtype=float)
    return np.hypot(m[..., 0] - p[..., 0], m[..., 1] - p[..., 1])


def range_jacobians(pose, beacon) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians of :func:`range_model` for one pose and beacon: ``(1, 3)`` by pose, ``(1, 2)`` by beacon.

    ``dh/dx = -(m - p)^T / h``, ``dh/dm = (m - p)^T / h``; at zero distance both are zero.
    """
    p = np.asarray(pose, dtype=float)
    m = np.asarray(beacon, dtype=float)
    d = m - p[:2]
    h = float(np.hypot(*d))
    g = d / h if h > 0 else np.zeros(2)
    return np.array([[-g[0], -g[1], 0.0]]), g.reshape(1, 2)


def trilaterate(positions, ranges, sigma: float, kernel_width: float = 2.0):
    """The beacon position that best explains ``ranges`` read from ``positions`` (robust).

    A linear least-squares solution (differences of the circle equations against their mean)
    starts :func:`scipy.optimize.least_squares` on the range residuals with a Huber loss of
    width ``kernel_width * sigma``, so a few outlier readings do not drag the solution.

    Parameters
    ----------
    positions : array_like, shape (k, 2)
        Where the readings were taken (m), k >= 3.
    ranges : array_like, shape (k,)
        The readings, bias removed (m).
    sigma : float
        Standard deviation of a reading (m, > 0).
    kernel_width : float
        Huber width in sigmas.

    Returns
    -------
    position : numpy.ndarray, shape (2,)
    covariance : numpy.ndarray, shape (2, 2)
        ``sigma^2 (J^T J)^{-1}`` at the solution (the inlier readings' information).
    """
    p = np.asarray(positions, dtype=float).reshape(-1, 2)
    r = np.asarray(ranges, dtype=float).reshape(-1)
    if len(p) < 3 or len(p) != len(r):
        raise ValueError("trilaterate needs at least 3 positions with one range each")
    mean_p = p.mean(axis=0)
    # |m - p_i|^2 = r_i^2 gives 2 p_i.m = |m|^2 + |p_i|^2 - r_i^2; less its mean over i, linear in m:
    # 2 (p_i - pbar).m = (|p_i|^2 - r_i^2) - mean(|p|^2 - r^2)
    sq = np.sum(p * p, axis=1) - r * r
    A = 2.0 * (p - mean_p)
    b = sq - sq.mean()
    guess, *_ = np.linalg.lstsq(A, b, rcond=None)

    def residual(m):
        return range_model(p, m[None, :]) - r

    fit = least_squares(residual, guess, loss="huber", f_scale=kernel_width * sigma)
    d = fit.x[None, :] - p
    J = d / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)[:, None]
    inlier = np.abs(fit.fun) <= 3.0 * kernel_width * sigma
    info = J[inlier].T @ J[inlier] if inlier.sum() >= 2 else J.T @ J
    cov = sigma**2 * np.linalg.pinv(info)
    return fit.x, 0.5 * (cov + cov.T)


@dataclass(frozen=True)
class InitialiserConfig:
    """When a beacon of unknown position is initialised (the ``initialiser`` section).

    Parameters
    ----------
    min_readings : int
        Readings of the beacon gathered before trying (>= 3; ours).
    min_spread : float
        Smallest standard deviation (m, > 0) of the readings' positions along their minor axis:
        below it the poses are nearly collinear and the circle intersections have a mirror
        solution (ours).
    max_position_sigma : float
        Largest standard deviation (m, > 0) of the trilaterated position accepted; a worse fit
        waits for more readings (ours).
    kernel_width : float
        Huber width of the trilateration, in reading sigmas (> 0; ours).
    """

    min_readings: int = 15
    min_spread: float = 3.0
    max_position_sigma: float = 2.0
    kernel_width: float = 2.0

    def __post_init__(self) -> None:
        check_integer("InitialiserConfig", "min_readings", self.min_readings, minimum=3)
        require_positive("InitialiserConfig", self, ("min_spread", "max_position_sigma", "kernel_width"))


class BeaconInitialiser:
    """Gathers readings of not-yet-initialised beacons and trilaterates each when it can.

    :meth:`add` records a reading with the position it was taken from (and any caller data, a
    pose key for instance); :meth:`try_initialise` returns ``(position, covariance, readings)``
    once the beacon's readings satisfy :class:`InitialiserConfig`, else None.
    """

    def __init__(self, config: InitialiserConfig, sigma: float) -> None:
        self.config = config
        self.sigma = float(sigma)
        self._pending: dict[int, list[tuple[np.ndarray, float, object]]] = {}

    def add(self, beacon: int, position, reading: float, tag: object = None) -> None:
        self._pending.setdefault(int(beacon), []).append(
            (np.asarray(position, dtype=float)[:2].copy(), float(reading), tag))

    def try_initialise(self, beacon: int):
        cfg = self.config
        readings = self._pending.get(int(beacon), [])
        if len(readings) < cfg.min_readings:
            return None
        p = np.array([r[0] for r in readings])
        spread = np.sqrt(np.linalg.eigvalsh(np.cov(p.T))[0]) if len(p) > 2 else 0.0
        if not spread >= cfg.min_spread:
            return None
        position, cov = trilaterate(p, [r[1] for r in readings], self.sigma, cfg.kernel_width)
        if not np.all(np.isfinite(position)) or np.sqrt(np.max(np.linalg.eigvalsh(cov))) > cfg.max_position_sigma:
            return None
        del self._pending[int(beacon)]
        return position, cov, readings

    def pending(self, beacon: int) -> int:
        """How many readings of ``beacon`` wait."""
        return len(self._pending.get(int(beacon), []))
