"""The state of one RatSLAM 2.0 run: what :meth:`ratslam2.model.slam.RatSLAM2.reset` makes.

:class:`RunState` gathers the parts built for a run (the belief's geometry, the recall and
memory, the kidnap detector, the experience-map tracker) and the few variables a step carries to
the next. The loops (:mod:`ratslam2.model.policy`, :mod:`ratslam2.model.map_loop`) read and update it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ratslam2.core.interface import Pose2
from ratslam2.model.belief import GridBelief
from ratslam2.model.hypotheses import Hypotheses
from ratslam2.model.recall import Recall
from ratslam2.model.relocalise import KidnapDetector
from ratslam2.model.tracking import MapTracker

__all__ = ["RunState", "PendingClosure", "store_view"]


@dataclass(frozen=True)
class PendingClosure:
    """A loop closure waiting for the peak of its view match (:mod:`ratslam2.model.map_loop`)."""

    node: int  #: the recognised node
    match: float  #: its view similarity when recognised
    delta: np.ndarray  #: the odometry since the current node then (its frame)
    path: float  #: metres of it
    turn: float  #: radians of it
    var: np.ndarray  #: its variances (m^2, rad^2; :attr:`ratslam2.model.tracking.MapTracker.var`)


@dataclass
class RunState:
    """One run's parts and step-to-step variables.

    Attributes
    ----------
    belief : GridBelief
    recall : Recall or None
        None without a camera.
    detector : KidnapDetector
    tracker : MapTracker or None
        The experience map and the robot's place on it (with the map or the wake test).
    bounds : tuple of float
        The arena (m).
    states : list of numpy.ndarray or None
        The module states of the belief (the grid loop; None with the map).
    cells : numpy.ndarray, shape (3,)
        With the map: the grid's position (continuous cells per axis, the labels' frame), the
        point its module states would concentrate on (:mod:`ratslam2.model.map_loop`).
    hypotheses : ratslam2.model.hypotheses.Hypotheses or None
        With the map: the competing places.
    pose : Pose2
        The grid belief's decoded pose (in the labels' frame).
    t : int
        Steps taken.
    last_store : numpy.ndarray or None
        The decoded cells at the last "on-change" store.
    pending : PendingClosure or None
    n_relocalisations : int
    """

    belief: GridBelief
    recall: Recall | None
    detector: KidnapDetector
    tracker: MapTracker | None
    bounds: tuple
    states: list | None
    pose: Pose2
    cells: np.ndarray | None = None
    hypotheses: Hypotheses | None = None
    t: int = 0
    last_store: np.ndarray | None = None
    pending: PendingClosure | None = None
    n_relocalisations: int = 0

    @property
    def n_memories(self) -> int:
        return 0 if self.recall is None else self.recall.n_memories

    def moved_since_store(self, cells: np.ndarray, limits) -> bool:
        """Whether ``cells`` is farther than ``limits`` (cells per axis) from the last store."""
        return self.last_store is None or bool(np.any(
            np.abs(self.belief.wrapped(cells, self.last_store)) > np.asarray(limits)))


    def shift_cells(self, cells: np.ndarray, odometry: np.ndarray) -> np.ndarray:
        """``cells`` moved by the robot-frame ``odometry`` (dx, dy, dtheta), rotated into the
        labels' frame with the heading of ``cells`` (the grid's shift of a point: section 2.4)."""
        b = self.belief
        th = cells[2] / b.scale[2] + b.origin[2]
        c, s = math.cos(th), math.sin(th)
        dx, dy, dth = float(odometry[0]), float(odometry[1]), float(odometry[2])
        moved = cells + np.array([c * dx - s * dy, s * dx + c * dy, dth]) * b.scale
        return np.mod(moved, b.ranges)

    def store(self, s: np.ndarray) -> None:
        """Store the view ``s`` at the grid position :attr:`cells` (the map's loop)."""
        store_view(self, self.belief.place(self.cells), s)
        self.last_store = self.cells.copy()

    def grid_states(self) -> list[np.ndarray]:
        """The module states: the belief's (grid loop) or formed at :attr:`cells` (map)."""
        return self.states if self.cells is None else self.belief.place(self.cells)


def store_view(run: RunState, states: list[np.ndarray], s: np.ndarray) -> None:
    """Store the view ``s`` with the belief ``states`` (Algorithm 5) and, with a map, make it a
    node linked to the last one by the odometry since."""
    run.recall.store(states, s)
    if run.tracker is not None:
        run.tracker.new_node(run.belief.label(states), run.t, s)
