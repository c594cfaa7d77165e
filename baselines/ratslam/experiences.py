"""RatSLAM's experience map: nodes made when the pose-cell peak or the view changes, loop closures.

An experience is a node of :class:`ratslam2.core.experience_map.ExperienceMap` (the experience map
both RatSLAMs keep, relaxed by least squares) with the pose cell and view template it was made at. Each view
decides one action (OpenRatSLAM's ``PosecellNetwork::get_action`` and ``ExperienceMap``, Ball et
al. 2013, sections 4.3-4.4):

- no experience yet: make the first one at the dead-reckoned pose;
- the view's template has no experience: make one;
- the peak moved more than ``exp_delta_pc_threshold`` cells from the current experience's cell, or
  the template changed: of the template's experiences other than the current one, take the one
  nearest the peak in pose-cell space. Nearer than the threshold, it is recognised: a link from
  the current experience to it carrying the odometry since the current one (a loop closure, if
  the pair was not linked yet; the map is then relaxed) and it becomes the current experience.
  Otherwise a new experience is made;
- else: nothing.

A new experience is placed at the current one's pose composed with the odometry since, and
linked to it by that odometry. The estimate is the current experience's (relaxed) pose composed
with the odometry since it became current. OpenRatSLAM relaxes the map by ``exp_loops``
iterations of springs (``exp_correction`` 0.5) after every step; here it is solved by least
squares (:func:`ratslam2.core.pose_graph.solve_pose_graph`, node 0 fixed) whenever a loop closure adds
a link, which is where the optimum changes: a new experience's link closes no cycle.

Each step's estimate is recorded as the experience it was composed from and the odometry since
(:meth:`Experiences.record`, a :class:`ratslam2.core.experience_map.Trail`), so the final
trajectory (:meth:`Experiences.final_trajectory`) is every step's odometry since its experience
composed onto that experience's relaxed pose; steps before the first experience (a run's first
steps without an image) are relative to the start pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ratslam2.core import se2
from ratslam2.core.config import check_positive
from ratslam2.core.experience_map import ExperienceGraphConfig, ExperienceMap, Trail

from .pose_cells import pc_distance

__all__ = ["ExperienceConfig", "Experiences", "CREATE_NODE", "CREATE_EDGE", "SET_NODE", "NO_ACTION"]

_OWNER = "ratslam.experience"
NO_ACTION, CREATE_NODE, CREATE_EDGE, SET_NODE = "none", "create-node", "create-edge", "set-node"


@dataclass(frozen=True)
class ExperienceConfig:
    """When experiences are made and how stiff the map's links are.

    Parameters
    ----------
    exp_delta_pc_threshold : float
        Pose-cell distance (cells) beyond which the current experience no longer describes the
        robot, and within which an experience of the view's template is recognised
        (OpenRatSLAM default 2).
    drift, drift_turn, heading_drift, heading_drift_path : float
        A link's odometry variance: m^2 per metre driven and per radian turned, rad^2 per radian
        turned and per metre driven (> 0). The values fitted to the simulated Husky's skid-steer
        slip (``docs/findings.md``), as :class:`ratslam2.core.experience_map.ExperienceGraphConfig`'s
        defaults are; OpenRatSLAM weighs every link alike.
    recognition_sigma, recognition_heading : float
        Uncertainty of a recognition (m, rad; > 0), added to a closure link's variance: ours, a
        cell (``pc_cell_x_size``, 0.25 m) and 0.2 rad, chosen a priori.
    """

    exp_delta_pc_threshold: float = 2.0  # cells; OpenRatSLAM default
    drift: float = 0.02  # m^2/m; fitted to the Husky's slip (docs/findings.md)
    drift_turn: float = 0.05  # m^2/rad; fitted
    heading_drift: float = 0.12  # rad^2/rad; fitted
    heading_drift_path: float = 4e-5  # rad^2/m; fitted
    recognition_sigma: float = 0.25  # m; ours
    recognition_heading: float = 0.2  # rad; ours

    def __post_init__(self) -> None:
        for name in ("exp_delta_pc_threshold", "drift", "drift_turn", "heading_drift",
                     "heading_drift_path", "recognition_sigma", "recognition_heading"):
            check_positive(_OWNER, name, getattr(self, name))

    def map_config(self) -> ExperienceGraphConfig:
        """The experience map's configuration: these link variances; a graph solved at every closure."""
        return ExperienceGraphConfig(
            drift=self.drift, drift_turn=self.drift_turn,
            heading_drift=self.heading_drift, heading_drift_path=self.heading_drift_path,
            recognition_sigma=self.recognition_sigma, recognition_heading=self.recognition_heading,
            solve_above=0.0)


class Experiences:
    """The experience map of one run and the odometry since its current experience.

    Parameters
    ----------
    config : ExperienceConfig
    initial_pose : numpy.ndarray, shape (3,)
        The known start pose (m, rad); the first experience is made from it.
    dims : (int, int)
        The pose-cell network's ``(pc_dim_xy, pc_dim_th)``, for wrapped pose-cell distances.
    """

    def __init__(self, config: ExperienceConfig, initial_pose: np.ndarray, dims: tuple[int, int]) -> None:
        self.config = config
        self.map = ExperienceMap(config.map_config(), 0, keep_views=False)
        self.dims = dims
        self.by_template: dict[int, list[int]] = {}  # template -> its experiences
        self.current: int | None = None
        self._origin = np.asarray(initial_pose, dtype=float).copy()
        self._since = np.zeros(3)  # odometry since the current experience (its frame)
        self._path = 0.0
        self._turn = 0.0
        self._linked: set[tuple[int, int]] = set()
        self.n_closures = 0
        self.trail = Trail(self._origin)

    def record(self) -> None:
        """Remember what the estimate is composed from now (the current experience and the
        odometry since)."""
        self.trail.append(self.current, self._since)

    def final_trajectory(self) -> np.ndarray:
        """Each recorded step's odometry since its experience composed onto that experience's
        pose as the map holds it now: ``(steps recorded, 3)``, headings wrapped."""
        return self.trail.trajectory(self.map.poses[: self.map.n])

    def accumulate(self, odometry: np.ndarray) -> None:
        """Compose one step's robot-frame odometry ``(dx, dy, dtheta)``."""
        self._since = se2.compose(self._since, odometry)
        self._path += math.hypot(float(odometry[0]), float(odometry[1]))
        self._turn += abs(float(odometry[2]))

    def pose(self) -> np.ndarray:
        """The estimate: the current experience's pose composed with the odometry since."""
        base = self._origin if self.current is None else self.map.poses[self.current]
        return se2.compose(base, self._since)

    def act(self, vt: int, prev_vt: int | None, peak: np.ndarray, step: int) -> str:
        """Decide and apply this view's action (module docstring); returns its name."""
        thr = self.config.exp_delta_pc_threshold
        if self.current is None:
            self._create(vt, peak, step)
            return CREATE_NODE
        own = self.by_template.get(vt, [])
        if not own:
            self._create(vt, peak, step)
            return CREATE_NODE
        moved = float(pc_distance(peak, self.map.labels[self.current], *self.dims))
        if not (moved > thr or vt != prev_vt):
            return NO_ACTION
        others = np.array([e for e in own if e != self.current], dtype=np.int64)
        if others.size:
            d = pc_distance(self.map.labels[others], peak, *self.dims)
            best = int(np.argmin(d))
            if d[best] < thr:
                return self._recognise(int(others[best]))
        self._create(vt, peak, step)
        return CREATE_NODE

    def _reset_since(self) -> None:
        self._since = np.zeros(3)
        self._path = self._turn = 0.0

    def _create(self, vt: int, peak: np.ndarray, step: int) -> None:
        m = self.map
        pose = self.pose()
        k = m.add(pose, peak, step, None)
        self.by_template.setdefault(vt, []).append(k)
        if self.current is not None:
            m.link(self.current, k, self._since, self._path, self._turn, closure=False)
            self._linked.add((min(self.current, k), max(self.current, k)))
        self.current = k
        self._reset_since()

    def _recognise(self, k: int) -> str:
        pair = (min(self.current, k), max(self.current, k))
        action = SET_NODE
        if pair not in self._linked:
            self.map.link(self.current, k, self._since, self._path, self._turn, closure=True)
            self._linked.add(pair)
            self.n_closures += 1
            self.map.solve()
            action = CREATE_EDGE
        self.current = k
        self._reset_since()
        return action
