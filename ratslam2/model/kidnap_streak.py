"""The grid loop's kidnap detection: a streak of consistent recognitions that contradict the belief (ours).

The report's section 4 proposes the remedy its experiments lacked (erratum 10): detect a kidnap
from the disagreement of the odometric belief and the place recalled from the senses, then
relocalise from the senses. :class:`KidnapDetector` is the grid loop's detector
(:mod:`ratslam2.model.grid_loop`; the map loop weighs competing places instead:
:mod:`ratslam2.model.kidnap_hypotheses`). A place contradicts the belief when
:meth:`ratslam2.model.sections.ContradictionConfig.contradiction` exceeds 1. Each step the loop offers it a place (m, m, rad) that a
recognised view puts the robot at and that contradicts the belief; the detector keeps that
place as the *candidate*, moved with the robot by the odometry, and counts the *streak* of
offers that agree with it (within ``consistency`` m and ``consistency_heading`` rad). Steps with
no offer are neutral; the candidate expires ``patience`` steps after its last offer, and a view
that confirms the belief drops it. Once the streak reaches ``steps`` the loop relocalises. While
a candidate is pending, the loop stores nothing, so a kidnapped robot does not label views with
its wrong belief.
"""

from __future__ import annotations

import math

import numpy as np

from ratslam2.core.angles import wrap_angle
from ratslam2.core.se2 import compose

__all__ = ["KidnapDetector"]


class KidnapDetector:
    """Candidate place, its age and the streak of views supporting it (one run's state).

    Parameters
    ----------
    config : ratslam2.model.sections.RelocalisationConfig
    """

    def __init__(self, config) -> None:
        self.config = config
        self.candidate: np.ndarray | None = None  # (m, m, rad)
        self.streak = 0
        self.age = 0

    @property
    def pending(self) -> bool:
        """Whether a candidate is waiting for support (nothing is stored meanwhile)."""
        return self.candidate is not None

    def move(self, odometry) -> None:
        """Carry the candidate with the robot by one odometry step and age it; drop it after
        ``patience`` steps without support. ``odometry`` is an :class:`ratslam2.core.interface.Odometry`."""
        if self.candidate is None:
            return
        self.candidate = compose(self.candidate, odometry.as_array())
        self.age += 1
        if self.age > self.config.patience:
            self.clear()

    def support(self, place: np.ndarray) -> bool:
        """Offer a contradicting ``place`` (m, m, rad). A place inconsistent with the candidate
        starts a new streak. Returns whether the streak has reached ``steps``."""
        rc = self.config
        place = np.asarray(place, dtype=float)
        if self.candidate is not None:
            d = place - self.candidate
            if math.hypot(d[0], d[1]) > rc.consistency or abs(wrap_angle(d[2])) > rc.consistency_heading:
                self.streak = 0  # a different place: start again from this one
        self.streak += 1
        self.candidate, self.age = place.copy(), 0
        return self.streak >= rc.steps

    def clear(self) -> None:
        """Drop the candidate (the belief was confirmed, or the robot relocalised)."""
        self.candidate, self.streak = None, 0
