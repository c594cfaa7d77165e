"""Where the robot is on the experience map: the last node and the odometry since.

The experience map's estimate of the robot's pose is the pose of the node it was last at
composed with the odometry since (RatSLAM's experience map; ours, the report has none). A
:class:`MapTracker` keeps that bookkeeping for one run: the node (or, before the first node, an
anchor pose), the odometry since it in the node's frame, how far (m) and how much (rad) of it
was driven, and the covariance of the map pose accumulated since the last loop closure. It is
shared by :class:`ratslam2.slam.RatSLAM2` and the ``closure-ceiling`` experiment
(:mod:`analysis.experiments.closure`).
"""

from __future__ import annotations

import math

import numpy as np

from ratslam2.angles import wrap_angle
from ratslam2.experience import ExperienceMap, ExperienceMapConfig
from ratslam2.se2 import compose

__all__ = ["MapTracker"]


class MapTracker:
    """Mutable bookkeeping of the robot's place on an :class:`ExperienceMap`.

    Parameters
    ----------
    map_ : ExperienceMap
    anchor : numpy.ndarray, shape (3,)
        The pose (m, m, rad) the robot starts at, before it is at any node.

    Attributes
    ----------
    node : int or None
        The node the robot was last at.
    delta : numpy.ndarray, shape (3,)
        Odometry since ``node`` (or the anchor), in its frame.
    path, turn : float
        Metres driven and radians turned since (the drift model's inputs).
    cov : numpy.ndarray, shape (3, 3)
        Covariance of the map pose accumulated since the last closure.
    """

    def __init__(self, map_: ExperienceMap, anchor: np.ndarray) -> None:
        self.map = map_
        self.node: int | None = None
        self.anchor = np.asarray(anchor, dtype=float)
        self.delta = np.zeros(3)
        self.path = 0.0
        self.turn = 0.0
        self.cov = np.zeros((3, 3))

    def pose(self) -> np.ndarray:
        """The map pose: the node's (or the anchor's) pose composed with :attr:`delta`."""
        base = self.map.poses[self.node] if self.node is not None else self.anchor
        return compose(base, self.delta)

    def propagate(self, odometry: np.ndarray, config: ExperienceMapConfig) -> None:
        """First-order propagation of :attr:`cov` by one odometry step ``(dx, dy, dtheta)``
        (robot frame) with the drift model :meth:`ExperienceMapConfig.odometry_variance`."""
        dx, dy, dth = (float(v) for v in odometry)
        th = float(self.pose()[2])
        c, s = math.cos(th), math.sin(th)
        wx, wy = c * dx - s * dy, s * dx + c * dy
        f = np.array([[1.0, 0.0, -wy], [0.0, 1.0, wx], [0.0, 0.0, 1.0]])
        var_xy, var_theta = config.odometry_variance(math.hypot(dx, dy), abs(dth))
        self.cov = f @ self.cov @ f.T + np.diag([var_xy, var_xy, var_theta])

    def advance(self, odometry: np.ndarray) -> None:
        """Add one odometry step ``(dx, dy, dtheta)`` to :attr:`delta`, :attr:`path`, :attr:`turn`."""
        odometry = np.asarray(odometry, dtype=float)
        self.delta = compose(self.delta, odometry)
        self.path += math.hypot(odometry[0], odometry[1])
        self.turn += abs(odometry[2])

    def arrive(self, node: int) -> None:
        """The robot is at ``node``: the odometry since starts again from zero."""
        self.node = node
        self.delta = np.zeros(3)
        self.path = self.turn = 0.0

    def new_node(self, label: np.ndarray, step: int, view: np.ndarray | None) -> int:
        """Make a node at the map pose (labelled ``label`` at ``step``, with ``view``), link it
        to the last node by the odometry since, and arrive there; returns the node."""
        new = self.map.add(self.pose(), label, step, view, cov=self.cov)
        if self.node is not None:
            self.map.link(self.node, new, self.delta, self.path, self.turn, closure=False)
        self.arrive(new)
        return new

    def close(self, node: int, delta: np.ndarray, path: float, turn: float) -> float:
        """Close the loop from the current node to ``node`` by the odometry ``delta`` (``path`` m,
        ``turn`` rad), solve the map, and return the heading (rad) the chain of links gives the
        robot at ``node``. The tracker is left at the current node; call :meth:`arrive` next."""
        self.map.link(self.node, node, delta, path, turn, closure=True)
        self.map.solve()
        return float(compose(self.map.poses[self.node], delta)[2])

    def heading_offset(self, node: int, heading: float) -> np.ndarray:
        """The increment from ``node``'s pose to the robot's at its place with ``heading``."""
        return np.array([0.0, 0.0, wrap_angle(heading - self.map.poses[node, 2])])
