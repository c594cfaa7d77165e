"""The state of one RatSLAM 2.0 run: what :meth:`ratslam2.slam.RatSLAM2.reset` makes.

:class:`RunState` gathers the parts built for a run (the belief's geometry, the recall and
memory, the kidnap detector, the experience-map tracker) and the few variables a step carries to
the next. The loops (:mod:`ratslam2.policy`, :mod:`ratslam2.map_loop`) read and update it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ratslam2.belief import GridBelief
from ratslam2.interface import Pose2
from ratslam2.recall import Recall
from ratslam2.relocalise import KidnapDetector
from ratslam2.tracking import MapTracker

__all__ = ["RunState", "PendingClosure", "store_view"]


@dataclass(frozen=True)
class PendingClosure:
    """A loop closure waiting for the peak of its view match (:mod:`ratslam2.map_loop`)."""

    node: int  #: the recognised node
    match: float  #: its view similarity when recognised
    delta: np.ndarray  #: the odometry since the current node then (its frame)
    path: float  #: metres of it
    turn: float  #: radians of it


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
    states : list of numpy.ndarray
        The module states of the belief.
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
    states: list
    pose: Pose2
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


def store_view(run: RunState, states: list[np.ndarray], s: np.ndarray) -> None:
    """Store the view ``s`` with the belief ``states`` (Algorithm 5) and, with a map, make it a
    node linked to the last one by the odometry since."""
    run.recall.store(states, s)
    if run.tracker is not None:
        run.tracker.new_node(run.belief.label(states), run.t, s)
