"""The grid modules' frame: metres <-> continuous cells, and module states formed at a cell.

:class:`GridFrame` holds the geometry of one run's grid (the modules, the arena's metres <->
cells map): a world pose as continuous cells in ``[0, R)`` per axis and back, wrapped cell
differences, the module states concentrated at a cell (a one-hot state ratshifted there) and the
Chinese-remainder label of module states, and the x-y belief over the coded range of module
states. Both loops use it; the grid loop's belief
(:class:`ratslam2.model.grid_belief.GridBelief`) extends it with prediction and decoding.
"""

from __future__ import annotations

import math

import numpy as np

from ratslam2.core.angles import wrap_angle
from ratslam2.model.grid import GridModules
from ratslam2.model.grid_marginals import crt_combine
from ratslam2.model.grid_shift import ratshift

__all__ = ["GridFrame"]


class GridFrame:
    """Metres <-> cells of the grid modules for one arena (no run state).

    Parameters
    ----------
    modules : GridModules
        3-D modules (x, y, theta).
    bounds : tuple of float
        The arena ``(x_min, y_min, x_max, y_max)`` (m).
    frame : ratslam2.model.sections.GridFrameConfig

    Attributes
    ----------
    ranges : numpy.ndarray, shape (3,)
        Full range ``R`` per axis (cells).
    scale : numpy.ndarray, shape (3,)
        Cells per metre (x, y) and per radian (theta).
    origin : numpy.ndarray, shape (3,)
        The world pose of cell 0 (the arena's corner less the margin).
    """

    def __init__(self, modules: GridModules, bounds, frame) -> None:
        self.modules = modules
        self.sizes = [tuple(s) for s in modules.sizes]
        self.ranges = np.asarray(modules.ranges, dtype=float)
        x0, y0, x1, y1 = bounds
        span = max(x1 - x0, y1 - y0)
        if frame.cells_per_metre is None:
            k_xy = min(self.ranges[0], self.ranges[1]) / (span * (1.0 + 2.0 * frame.margin))
        else:
            k_xy = float(frame.cells_per_metre)
        self.scale = np.array([k_xy, k_xy, self.ranges[2] / (2.0 * np.pi)])
        self.origin = np.array([x0 - frame.margin * span, y0 - frame.margin * span, 0.0])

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

    def shift_cells(self, cells: np.ndarray, odometry: np.ndarray) -> np.ndarray:
        """``cells`` moved by the robot-frame ``odometry`` (dx, dy, dtheta), rotated into the
        labels' frame with the heading of ``cells`` (the grid's shift of a point: section 2.4)."""
        th = cells[2] / self.scale[2] + self.origin[2]
        c, s = math.cos(th), math.sin(th)
        dx, dy, dth = float(odometry[0]), float(odometry[1]), float(odometry[2])
        moved = cells + np.array([c * dx - s * dy, s * dx + c * dy, dth]) * self.scale
        return np.mod(moved, self.ranges)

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
