"""The grid belief: module states over (x, y, theta) cells, shifted, smoothed and decoded.

The belief about the pose is held in ``M`` three-dimensional grid modules, each a categorical
distribution over its cells (report section 2.2). :class:`GridBelief` holds the geometry of one
run (the modules, the arena's metres <-> cells map) and computes, on
:mod:`ratslam2.model.grid`'s kernels and :mod:`ratslam2.model.dynamics`' shift and smoothers:

- **prediction** (section 2.4, Algorithm 6, erratum 5): the odometry ``(dx, dy)`` is in the robot
  frame of the previous pose; it is rotated into the world frame with the heading the estimator
  believes before the step (the decoded heading; the report's ``v cos(theta) k_x`` is the case
  ``dy = 0``), converted to cells (``k_x = k_y`` cells per metre, ``k_theta = R_theta / (2 pi)``
  cells per radian), and every module is shifted by the same number of cells (a cell is the same
  length in every module: module ``m`` holds the phase ``x mod lambda_x^(m)``), then smoothed
  (section 2.5: attractor dynamics, then the configured smoother);
- **certainty** (eq. 10, erratum 6): :func:`ratslam2.model.grid.certainty` of every module's marginals;
- **decode** per axis: the full-range Chinese-remainder marginal (erratum 7), then its local
  circular mean (erratum 6) around its peak, or the per-module means combined by
  :func:`ratslam2.model.grid.crt_mean`; back to metres and radians.
"""

from __future__ import annotations

import math

import numpy as np

from ratslam2.core.angles import wrap_angle
from ratslam2.model.dynamics import attractor_kernels, peak_mean, ratshift, smooth
from ratslam2.model.grid import (
    GridModules,
    certainty,
    crt_combine,
    crt_mean,
    full_range_marginal,
    module_marginals,
)

__all__ = ["GridBelief", "entropy"]


def entropy(states: list[np.ndarray]) -> float:
    """Shannon entropy (nats) of the module states, summed over modules."""
    total = 0.0
    for s in states:
        p = s[s > 0]
        total -= float(np.sum(p * np.log(p)))
    return total


class GridBelief:
    """Geometry and kernels of the grid belief for one arena (no run state).

    Parameters
    ----------
    modules : GridModules
        3-D modules (x, y, theta).
    bounds : tuple of float
        The arena ``(x_min, y_min, x_max, y_max)`` (m).
    belief : ratslam2.model.slam_config.BeliefConfig
    attractor : ratslam2.model.slam_config.AttractorConfig

    Attributes
    ----------
    ranges : numpy.ndarray, shape (3,)
        Full range ``R`` per axis (cells).
    scale : numpy.ndarray, shape (3,)
        Cells per metre (x, y) and per radian (theta).
    origin : numpy.ndarray, shape (3,)
        The world pose of cell 0 (the arena's corner less the margin).
    """

    def __init__(self, modules: GridModules, bounds, belief, attractor) -> None:
        self.modules = modules
        self.config = belief
        self.sizes = [tuple(s) for s in modules.sizes]
        self.ranges = np.asarray(modules.ranges, dtype=float)
        self._cell_index = [np.arange(int(r), dtype=float) for r in self.ranges]
        x0, y0, x1, y1 = bounds
        span = max(x1 - x0, y1 - y0)
        if belief.cells_per_metre is None:
            k_xy = min(self.ranges[0], self.ranges[1]) / (span * (1.0 + 2.0 * belief.margin))
        else:
            k_xy = float(belief.cells_per_metre)
        self.scale = np.array([k_xy, k_xy, self.ranges[2] / (2.0 * np.pi)])
        self.origin = np.array([x0 - belief.margin * span, y0 - belief.margin * span, 0.0])
        self.kernels = (
            [attractor_kernels(s, attractor.sigma_xy, attractor.sigma_theta, attractor.inhibition,
                               attractor.delta_gamma) for s in self.sizes]
            if attractor.enabled else [None] * modules.n_modules
        )

    # -- metres <-> cells ----------------------------------------------------------------------
    def cells(self, pose: np.ndarray) -> np.ndarray:
        """World pose (m, m, rad) to continuous cells in ``[0, R)`` per axis."""
        c = (np.asarray(pose, dtype=float) - self.origin) * self.scale
        return np.mod(c, self.ranges)

    def pose(self, cells: np.ndarray) -> np.ndarray:
        """Continuous cells to a world pose (m, m, rad), heading wrapped."""
        p = np.asarray(cells, dtype=float) / self.scale + self.origin
        p[2] = wrap_angle(p[2])
        return p

    def wrapped(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``a - b`` in cells, wrapped into ``[-R/2, R/2)`` per axis."""
        r = self.ranges
        return (np.asarray(a) - np.asarray(b) + r / 2.0) % r - r / 2.0

    def place(self, cells: np.ndarray) -> list[np.ndarray]:
        """Module states concentrated at the continuous cell position ``cells``: a one-hot state
        at the origin shifted there by ratshift, so the linear mean sits exactly at ``cells``."""
        out = []
        for size in self.sizes:
            s = np.zeros(size)
            s[0, 0, 0] = 1.0
            out.append(ratshift(s, np.mod(cells, size)))
        return out

    def label(self, states: list[np.ndarray]) -> np.ndarray:
        """The cell (per axis, in ``[0, R)``) of every module's largest cell, by the Chinese
        remainder: the hard label of a belief."""
        phases = [np.unravel_index(int(np.argmax(s)), size) for s, size in zip(states, self.sizes)]
        return self.crt_cells(phases)

    def crt_cells(self, phases) -> np.ndarray:
        """The cell (per axis, float) whose module phases are ``phases`` (one (3,) per module)."""
        ph = np.array([[int(v) for v in p] for p in phases], dtype=np.int64)  # (M, 3)
        return np.array([float(crt_combine(ph[:, d], [s[d] for s in self.sizes])) for d in range(3)])

    # -- one step --------------------------------------------------------------------------------
    def smooth(self, state: np.ndarray, kernels=None) -> np.ndarray:
        """The configured smoother (after attractor dynamics when ``kernels`` are given)."""
        c = self.config
        return smooth(state, c.smoothing, temperature=c.temperature, exponent=c.exponent,
                      kernels=kernels, window=c.subcell_window)

    def predict(self, states: list[np.ndarray], odometry, heading: float) -> list[np.ndarray]:
        """Shift every module by the odometry, rotated into the world with ``heading`` (rad), and
        smooth (sections 2.4-2.5; errata 5, 6)."""
        c, s = math.cos(heading), math.sin(heading)
        world = np.array([c * odometry.dx - s * odometry.dy, s * odometry.dx + c * odometry.dy,
                          odometry.dtheta])
        shift = world * self.scale
        return [self.smooth(ratshift(st, shift), k) for st, k in zip(states, self.kernels)]

    def marginals(self, states: list[np.ndarray], safe: bool = False) -> list[list[np.ndarray]]:
        """``out[axis][m]``: module ``m``'s normalised marginal along ``axis``.

        With ``safe``, a module without mass gives uniform marginals."""
        out: list[list[np.ndarray]] = [[], [], []]
        for s in states:
            total = s.sum()
            if safe and not total > 0:
                s = np.ones_like(s)
                total = s.sum()
            for axis, p in enumerate(module_marginals(s, total)):
                out[axis].append(p)
        return out

    def full_marginal(self, axis: int, margs: list[np.ndarray]) -> np.ndarray:
        """The full-range marginal of one axis (erratum 7); uniform where the modules share no
        support."""
        p = full_range_marginal(margs, self.modules.crt_indices[axis])
        if np.all(np.isfinite(p)):
            return p
        return np.full(p.shape[-1], 1.0 / p.shape[-1])

    def certainty(self, states: list[np.ndarray], k: float) -> float:
        """Eq. 10: the smallest, over modules and axes, of the mass within ``k`` cells of the
        circular mean."""
        return certainty([p for per_axis in self.marginals(states) for p in per_axis], k)

    def decode(self, states: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Decoded cell position per axis and the variance (cells^2) of each full-range marginal
        about it (plus 1/12 for the cell's width)."""
        c = self.config
        cells = np.empty(3)
        var = np.empty(3)
        for axis, margs in enumerate(self.marginals(states)):
            p = self.full_marginal(axis, margs)
            n = p.shape[-1]
            if c.decode == "crt-mean":
                mu = crt_mean([peak_mean(m, c.decode_window) for m in margs],
                              [m.shape[-1] for m in margs])
            else:
                mu = peak_mean(p, c.decode_window)
            d = (self._cell_index[axis] - mu + n / 2.0) % n - n / 2.0
            cells[axis] = mu
            var[axis] = float(p @ (d * d)) + 1.0 / 12.0
        return cells, var

    def belief_xy(self, states: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The x-y belief over the whole coded range: cell centres ``xs`` (R_x,), ``ys`` (R_y,)
        in metres and ``p`` (R_x, R_y) with ``p(x, y) ∝ prod_m p_m(x mod lambda_x^(m),
        y mod lambda_y^(m))`` (the 2-D form of erratum 7), summing to one."""
        rx, ry = int(self.ranges[0]), int(self.ranges[1])
        kx, ky = np.arange(rx), np.arange(ry)
        p = np.ones((rx, ry))
        for s, (lx, ly, _) in zip(states, self.sizes):
            p = p * s.sum(axis=2)[np.ix_(kx % lx, ky % ly)]
        total = p.sum()
        p = p / total if total > 0 else np.full((rx, ry), 1.0 / (rx * ry))
        return kx / self.scale[0] + self.origin[0], ky / self.scale[1] + self.origin[1], p
