"""The grid loop's belief: module states over (x, y, theta) cells, shifted, smoothed and decoded.

The belief about the pose is held in ``M`` three-dimensional grid modules, each a categorical
distribution over its cells (report section 2.2). :class:`GridBelief` extends the run's
:class:`ratslam2.model.grid_frame.GridFrame` with, on :mod:`ratslam2.model.grid_marginals`' kernels,
:mod:`ratslam2.model.grid_shift`'s shift and :mod:`ratslam2.model.smoothing`'s smoothers:

- **prediction** (section 2.4, Algorithm 6, erratum 5): the odometry ``(dx, dy)`` is in the robot
  frame of the previous pose; it is rotated into the world frame with the heading the estimator
  believes before the step (the decoded heading; the report's ``v cos(theta) k_x`` is the case
  ``dy = 0``), converted to cells (``k_x = k_y`` cells per metre, ``k_theta = R_theta / (2 pi)``
  cells per radian), and every module is shifted by the same number of cells (a cell is the same
  length in every module: module ``m`` holds the phase ``x mod lambda_x^(m)``), then smoothed
  (section 2.5: attractor dynamics, then the configured smoother);
- **certainty** (eq. 10, erratum 6): :func:`ratslam2.model.grid_marginals.min_window_mass` of
  every module's marginals;
- **decode** per axis: the full-range Chinese-remainder marginal (erratum 7), then its local
  circular mean (erratum 6) around its peak, or the per-module means combined by
  :func:`ratslam2.model.grid_marginals.crt_mean`; back to metres and radians.
"""

from __future__ import annotations

import math

import numpy as np

from ratslam2.model.grid import GridModules
from ratslam2.model.grid_frame import GridFrame
from ratslam2.model.grid_marginals import (
    crt_mean,
    full_range_marginal,
    min_window_mass,
    module_marginals,
)
from ratslam2.model.grid_shift import ratshift
from ratslam2.model.smoothing import attractor_kernels, peak_mean, smooth

__all__ = ["GridBelief", "entropy"]


def entropy(states: list[np.ndarray]) -> float:
    """Shannon entropy (nats) of the module states, summed over modules."""
    total = 0.0
    for s in states:
        p = s[s > 0]
        total -= float(np.sum(p * np.log(p)))
    return total


class GridBelief(GridFrame):
    """The frame, the smoothers' kernels and the decode of the grid loop's belief (no run state).

    Parameters
    ----------
    modules : GridModules
        3-D modules (x, y, theta).
    bounds : tuple of float
        The arena ``(x_min, y_min, x_max, y_max)`` (m).
    belief : ratslam2.model.sections.BeliefConfig
    attractor : ratslam2.model.sections.AttractorConfig
    """

    def __init__(self, modules: GridModules, bounds, belief, attractor) -> None:
        super().__init__(modules, bounds, belief)
        self.config = belief
        self._cell_index = [np.arange(int(r), dtype=float) for r in self.ranges]
        self.kernels = (
            [attractor_kernels(s, attractor.sigma_xy, attractor.sigma_theta, attractor.inhibition,
                               attractor.delta_gamma) for s in self.sizes]
            if attractor.enabled else [None] * modules.n_modules
        )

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
        return min_window_mass([p for per_axis in self.marginals(states) for p in per_axis], k)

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
