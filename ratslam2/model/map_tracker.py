"""Where the robot is on the experience map: the last node and the odometry since.

The experience map's estimate of the robot's pose is the pose of the node it was last at
composed with the odometry since (RatSLAM's experience map; ours, the report has none). A
:class:`MapTracker` keeps that bookkeeping for one run: the node (or, before the first node, an
anchor pose), the odometry since it in the node's frame, how far (m) and how much (rad) of it
was driven, and the covariance of the map pose accumulated since the last loop closure; and,
per step recorded (:meth:`MapTracker.record`), the node and the odometry since it, from which
:meth:`MapTracker.final_trajectory` composes the map's final estimate of the trajectory. It is
part of the map loop's state (:class:`ratslam2.model.map_loop.MapLoopSLAM`) and used by the
``closure-ceiling`` experiment (:mod:`analysis.experiments.closure`).
"""

from __future__ import annotations

import math

import numpy as np

from ratslam2.core.angles import wrap_angle
from ratslam2.core.experience_map import ExperienceMap, Trail
from ratslam2.core.se2 import between, compose
from ratslam2.model.map_config import ExperienceMapConfig

__all__ = ["MapTracker", "squared_mahalanobis", "squared_mahalanobis_xy"]


def squared_mahalanobis(nu: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """``nu_k^T cov_k^-1 nu_k`` for innovations ``nu`` (k, 3) and symmetric positive definite
    covariances ``cov`` (k, 3, 3), by the closed-form inverse (cofactors over the determinant).
    """
    a, b, c = cov[:, 0, 0], cov[:, 0, 1], cov[:, 0, 2]
    d, e, f = cov[:, 1, 1], cov[:, 1, 2], cov[:, 2, 2]
    ca, cb, cc = d * f - e * e, c * e - b * f, b * e - c * d  # first row of the adjugate
    cd, ce, cf = a * f - c * c, b * c - a * e, a * d - b * b
    x, y, z = nu[:, 0], nu[:, 1], nu[:, 2]
    q = ca * x * x + cd * y * y + cf * z * z + 2.0 * (cb * x * y + cc * x * z + ce * y * z)
    return q / (a * ca + b * cb + c * cc)


def squared_mahalanobis_xy(nu: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """``nu_k^T cov_k^-1 nu_k`` for position innovations ``nu`` (k, 2) and symmetric positive
    definite covariances ``cov`` (k, 2, 2), by the closed-form inverse."""
    a, b, d = cov[:, 0, 0], cov[:, 0, 1], cov[:, 1, 1]
    x, y = nu[:, 0], nu[:, 1]
    return (d * x * x - 2.0 * b * x * y + a * y * y) / (a * d - b * b)


class MapTracker:
    """Mutable bookkeeping of the robot's place on an :class:`ExperienceMap`.

    Parameters
    ----------
    map_ : ExperienceMap
    anchor : numpy.ndarray, shape (3,)
        The pose (m, m, rad) the robot starts at, before it is at any node.
    noise : ratslam2.core.setup.OdometryNoise or None
        The odometry's calibrated noise (``SensorSetup.odometry_noise``): the per-step variances
        of the drift model. None (or all zero) uses the map configuration's
        :meth:`ExperienceMapConfig.odometry_variance`.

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
    var : numpy.ndarray, shape (2,)
        Position (m^2 per axis) and heading (rad^2) variance of the odometry since ``node``.
    trail : ratslam2.core.experience_map.Trail
        Each recorded step's ``node`` and ``delta`` (the anchor for steps before the first node).
    """

    def __init__(self, map_: ExperienceMap, anchor: np.ndarray, noise=None) -> None:
        self.map = map_
        self.noise = noise if noise is not None and np.any(noise.sigmas(1.0, 0.0, 1.0) > 0) else None
        self.var = np.zeros(2)
        self.node: int | None = None
        self.anchor = np.asarray(anchor, dtype=float)
        self.delta = np.zeros(3)
        self.path = 0.0
        self.turn = 0.0
        self.cov = np.zeros((3, 3))
        self.trail = Trail(self.anchor)

    def record(self) -> None:
        """Remember what the map pose is composed from now (the node and :attr:`delta`)."""
        self.trail.append(self.node, self.delta)

    def final_trajectory(self) -> np.ndarray:
        """Each recorded step's :attr:`delta` composed onto its node's pose as the map holds it
        now (after its last solve); steps before the first node are relative to the anchor,
        which no solve moves. ``(steps recorded, 3)``, headings wrapped."""
        return self.trail.trajectory(self.map.poses[: self.map.n])

    def pose(self) -> np.ndarray:
        """The map pose: the node's (or the anchor's) pose composed with :attr:`delta`."""
        base = self.map.poses[self.node] if self.node is not None else self.anchor
        return compose(base, self.delta)

    def heading(self) -> float:
        """The map pose's heading (rad): :meth:`pose`'s third entry, without its position."""
        base = self.map.poses[self.node] if self.node is not None else self.anchor
        th = float(base[2]) + float(self.delta[2])
        return math.pi - (math.pi - th) % (2.0 * math.pi)  # compose's wrap (ratslam2.core.se2)

    def step_variance(self, odometry: np.ndarray, config: ExperienceMapConfig) -> tuple[float, float]:
        """Variance (m^2 per axis, rad^2) of one odometry step ``(dx, dy, dtheta)``: from the
        calibrated noise where there is one, else the map configuration's drift model."""
        dx, dy, dth = (float(v) for v in odometry[:3])
        if self.noise is not None:
            sx, _, st = self.noise.sigmas(dx, dy, dth)
            return float(sx * sx), float(st * st)
        return config.odometry_variance(math.hypot(dx, dy), abs(dth))

    def propagate(self, odometry: np.ndarray, config: ExperienceMapConfig) -> None:
        """First-order propagation of :attr:`cov` by one odometry step ``(dx, dy, dtheta)``
        (robot frame) with :meth:`step_variance`, which also adds to :attr:`var`."""
        dx, dy = float(odometry[0]), float(odometry[1])
        th = self.heading()
        c, s = math.cos(th), math.sin(th)
        wx, wy = c * dx - s * dy, s * dx + c * dy
        var_xy, var_theta = self.step_variance(odometry, config)
        self.var += (var_xy, var_theta)
        cov = self.cov
        # F cov F^T with F = [[1, 0, -wy], [0, 1, wx], [0, 0, 1]], written out
        a = cov[0] - wy * cov[2]
        b = cov[1] + wx * cov[2]
        out = np.empty((3, 3))
        out[0, 0] = a[0] - wy * a[2] + var_xy
        out[0, 1] = out[1, 0] = a[1] + wx * a[2]
        out[1, 1] = b[1] + wx * b[2] + var_xy
        out[0, 2] = out[2, 0] = a[2]
        out[1, 2] = out[2, 1] = b[2]
        out[2, 2] = cov[2, 2] + var_theta
        self.cov = out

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
        self.var = np.zeros(2)

    def new_node(self, label: np.ndarray, step: int, view: np.ndarray | None) -> int:
        """Make a node at the map pose (labelled ``label`` at ``step``, with ``view``), link it
        to the last node by the odometry since, and arrive there; returns the node."""
        new = self.map.add(self.pose(), label, step, view, cov=self.cov)
        if self.node is not None:
            self.map.link(self.node, new, self.delta, self.path, self.turn, closure=False,
                          var=self._link_var(self.var))
        self.arrive(new)
        return new

    def _link_var(self, var: np.ndarray) -> tuple[float, float] | None:
        return None if self.noise is None else (float(var[0]), float(var[1]))

    def close(self, node: int, delta: np.ndarray, path: float, turn: float,
              var: np.ndarray | None = None, facing: float = 0.0) -> float:
        """Close the loop from the current node to ``node`` by the odometry ``delta`` (``path`` m,
        ``turn`` rad; ``var`` its variances, :attr:`var` when None), solve the map, and return
        the heading (rad) the chain of links gives the robot at ``node``. ``facing`` is the
        robot's heading relative to the node's then (rad; a panorama's view turn), so the link
        is ``delta`` then ``(0, 0, -facing)``. The tracker is left at the current node; call
        :meth:`arrive` next."""
        rel = compose(delta, np.array([0.0, 0.0, -facing])) if facing else delta
        self.map.link(self.node, node, rel, path, turn, closure=True,
                      var=self._link_var(self.var if var is None else var))
        self.map.solve()
        return float(compose(self.map.poses[self.node], delta)[2])

    def heading_offset(self, node: int, heading: float) -> np.ndarray:
        """The increment from ``node``'s pose to the robot's at its place with ``heading``."""
        return np.array([0.0, 0.0, wrap_angle(heading - self.map.poses[node, 2])])

    def relocate(self, node: int, delta: np.ndarray | None = None) -> None:
        """Put the robot at ``node`` (then ``delta`` on, in its frame), as uncertain as it was
        there (the node's covariance)."""
        self.arrive(node)
        self.cov = self.map.covs[node].copy()
        if delta is not None and np.any(delta):
            self.delta = np.asarray(delta, dtype=float).copy()

    def close_to(self, node: int, delta: np.ndarray, path: float, turn: float, var: np.ndarray,
                 facing: float = 0.0) -> None:
        """Close the loop to ``node``, recognised some steps ago when the odometry since the
        current node was ``delta`` (``path`` m, ``turn`` rad, variances ``var``) and the robot
        faced ``facing`` rad from the node's heading: link and solve (:meth:`close`), put the
        robot at ``node`` with the heading the chain gives it there, and carry the motion since
        then on."""
        since = between(delta, self.delta)  # the motion since then, in the frame of then
        path_since, turn_since, var_since = self.path - path, self.turn - turn, self.var - var
        heading = self.close(node, delta, path, turn, var, facing)
        self.relocate(node)
        # the robot was at the node's place then; its heading is the chain's (a label's heading is a
        # 9 degree cell, and views recognise a place over a range of headings)
        self.delta = compose(self.heading_offset(node, heading), since)
        self.path, self.turn, self.var = path_since, turn_since, var_since

