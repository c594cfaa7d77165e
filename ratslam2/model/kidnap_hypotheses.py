"""The map loop's kidnap logic: competing place hypotheses. The loop relocalises only when a
sequence of views and the odometry between them explain one other place, and the current belief
does not (ours; ``docs/design.md``).

A recognition of a far node on one view, or on a short streak of views, is not evidence of a
kidnap in a world with look-alike places. :class:`Hypotheses` keeps the current belief (``H0``:
the experience map's pose) and up to ``max_candidates`` other places the robot may be at. Each
candidate is a pose carried with the robot by the odometry. Every step with a view, each
hypothesis is tested on the map's nodes *near it* (within ``radius`` m and ``heading`` rad):

- *explained*: one of those nodes' stored views matches the view (cosine similarity of the views
  less the running mean, at least ``experience_map.view_match``); a candidate then moves to that
  node's pose (the node is a landmark of the map);
- *contradicted*: nodes are near it, and none of their views reaches ``miss_below``;
- otherwise *neutral* (nothing is known of the place: unvisited ground).

A candidate is dropped when it is contradicted ``min_misses`` times without support in between,
when ``H0`` explains a view (the belief holds), or ``patience`` steps after its last support.
Candidates within ``merge`` m of each other are one. A recognised node that the drift model allows
but that lies farther than a loop closure bridges is a candidate too. The robot resets to the best
candidate once it has explained ``min_support`` views of at least ``min_nodes`` distinct nodes and
no rival has at least ``rival`` times its support (two places explaining the views alike: wait for
a view that tells them apart). A candidate the drift model allows is a correction, not a kidnap; it
needs its support to extend over ``correction_path`` m driven (a short burst of matches would
otherwise pull the map pose to a look-alike, or to a node mapped far from its place:
``docs/findings.md``). Any other candidate is a kidnap, and needs its support to extend
over ``min_path`` m driven and either ``H0`` contradicted at least ``min_misses`` times since it
was proposed (the belief is in mapped ground and does not see what the map says it should) or its
evidence to run over ``long_path`` m (the belief is in unmapped ground, where only a long
consistent sequence outweighs the odometry). A view ``H0`` explains drops every candidate.

While a candidate has support and ``H0`` none, the map stores nothing: views are not labelled
with a belief in doubt.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ratslam2.core.config import check_integer, check_positive
from ratslam2.core.se2 import compose

__all__ = ["HypothesesConfig", "Candidate", "Hypotheses", "near_nodes"]


@dataclass(frozen=True)
class HypothesesConfig:
    """Thresholds of :class:`Hypotheses` (ours; every value chosen on the families' ``tune``
    split: ``docs/findings.md``).

    Parameters
    ----------
    radius : float
        Distance (m, > 0) within which a node is *near* a hypothesis.
    heading : float
        Heading difference (rad, > 0) within which a node's view can be compared with the view.
    miss_below : float
        Best view similarity (cosine, in (-1, 1]) below which near nodes contradict a hypothesis.
    min_support : int
        Views a candidate must explain (>= 1).
    min_nodes : int
        Distinct nodes among them (>= 1).
    min_path : float
        Metres driven (>= 0) over which a kidnap candidate's support must extend.
    correction_path : float
        Metres driven (>= 0) over which the support of a candidate the drift model allows (a
        correction) must extend.
    long_path : float
        Metres (> 0) of support that relocalise without the belief being contradicted (the
        relocalisation knob of the map loop: ``MapLoopConfig.relocalisation_knob``).
    min_misses : int
        Contradictions of the belief that, with a candidate's support, mean a kidnap, and of a
        candidate (without support in between) that drop it (>= 1).
    rival : float
        Support ratio (in (0, 1]) of a second candidate that holds a relocalisation back.
    patience : int
        Steps (>= 1) a candidate survives without support.
    merge : float
        Distance (m, > 0) within which two candidates are one.
    max_candidates : int
        Candidates kept (>= 1; the best supported).
    """

    radius: float = 1.0
    heading: float = 0.6
    miss_below: float = 0.5
    min_support: int = 4
    min_nodes: int = 3
    min_path: float = 0.8
    correction_path: float = 1.5
    long_path: float = 2.0
    min_misses: int = 3
    rival: float = 0.5
    patience: int = 30
    merge: float = 0.6
    max_candidates: int = 4

    def __post_init__(self) -> None:
        o = "hypotheses"
        for name in ("radius", "heading", "long_path", "merge"):
            check_positive(o, name, getattr(self, name))
        for name in ("min_path", "correction_path"):
            check_positive(o, name, getattr(self, name), allow_zero=True)
        for name, low in (("min_support", 1), ("min_nodes", 1), ("min_misses", 1), ("patience", 1),
                          ("max_candidates", 1)):
            check_integer(o, name, getattr(self, name), minimum=low)
        v = self.miss_below
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not -1.0 < v <= 1.0:
            raise ValueError(f"hypotheses.miss_below must be in (-1, 1], got {v!r}")
        r = self.rival
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not 0.0 < r <= 1.0:
            raise ValueError(f"hypotheses.rival must be in (0, 1], got {r!r}")


def near_nodes(poses: np.ndarray, pose: np.ndarray, radius: float, heading: float,
               usable: np.ndarray) -> np.ndarray:
    """Indices of the nodes (rows of ``poses``, (m, m, rad)) within ``radius`` m and ``heading``
    rad of ``pose`` among the boolean mask ``usable``."""
    d = poses[:, :2] - pose[:2]
    ok = usable & (np.einsum("ij,ij->i", d, d) <= radius * radius)
    ok &= np.abs((poses[:, 2] - pose[2] + math.pi) % (2.0 * math.pi) - math.pi) <= heading
    return np.nonzero(ok)[0]


@dataclass
class Candidate:
    """One place the robot may be at, and the evidence for it since it was proposed."""

    pose: np.ndarray  #: (m, m, rad), carried by the odometry
    node: int  #: the node it last explained a view at
    support: int = 1  #: views explained
    nodes: set = field(default_factory=set)  #: distinct nodes that explained them
    path: float = 0.0  #: metres driven since proposed
    idle: int = 0  #: steps since its last support
    misses: int = 0  #: contradictions of the belief since proposed
    against: int = 0  #: contradictions of the candidate since its last support


class Hypotheses:
    """The candidates of one run and the belief's own evidence (mutable run state).

    Parameters
    ----------
    config : HypothesesConfig
    view_match : float
        Similarity that recognises a node (``experience_map.view_match``).
    """

    def __init__(self, config: HypothesesConfig, view_match: float) -> None:
        self.config = config
        self.view_match = float(view_match)
        self.candidates: list[Candidate] = []
        self.h0_misses = 0  #: contradictions of the belief since its last support

    @property
    def doubt(self) -> bool:
        """Whether the belief is in doubt (store nothing): a candidate has support."""
        return any(c.support >= 2 for c in self.candidates)

    def move(self, odometry: np.ndarray) -> None:
        """Carry every candidate by one odometry step ``(dx, dy, dtheta)``; age them."""
        d = math.hypot(float(odometry[0]), float(odometry[1]))
        keep = []
        for c in self.candidates:
            c.pose = compose(c.pose, odometry)
            c.path += d
            c.idle += 1
            if c.idle <= self.config.patience:
                keep.append(c)
        self.candidates = keep

    def belief(self, explained: bool, contradicted: bool) -> None:
        """The belief's evidence this step: a view it explains drops every candidate."""
        if explained:
            self.candidates = []
            self.h0_misses = 0
        elif contradicted:
            self.h0_misses += 1
            for c in self.candidates:
                c.misses += 1

    def propose(self, pose: np.ndarray, node: int) -> None:
        """A far node recognised by recall: a candidate at its pose (or support for one there)."""
        cfg = self.config
        for c in self.candidates:
            if math.hypot(c.pose[0] - pose[0], c.pose[1] - pose[1]) <= cfg.merge:
                return  # tested below like every candidate
        c = Candidate(np.asarray(pose, dtype=float).copy(), int(node), support=0, idle=0)
        self.candidates.append(c)

    def test(self, score_near) -> None:
        """Test every candidate on the view: ``score_near(pose)`` returns ``(node, best, any)``:
        the best-matching near node (or None), its similarity, and whether any node is near."""
        cfg = self.config
        keep = []
        for c in self.candidates:
            node, best, near = score_near(c.pose)
            if node is not None and best >= self.view_match:
                c.support += 1
                c.nodes.add(int(node))
                c.node = int(node)
                c.idle = 0
                c.against = 0
                keep.append(c)
            elif near and best < cfg.miss_below:
                c.against += 1
                if c.against < cfg.min_misses:
                    keep.append(c)  # dropped once contradicted min_misses times running
            else:
                keep.append(c)
        # one candidate per place, the best supported first
        keep.sort(key=lambda c: (-c.support, c.idle))
        merged: list[Candidate] = []
        for c in keep:
            if all(math.hypot(c.pose[0] - m.pose[0], c.pose[1] - m.pose[1]) > cfg.merge for m in merged):
                merged.append(c)
        self.candidates = merged[: cfg.max_candidates]

    def decide(self, gated=None) -> Candidate | None:
        """The candidate to relocalise to now, or None. ``gated(pose)`` says whether the drift
        model allows a place; such a candidate needs ``correction_path`` m of support, and
        neither the belief's contradictions nor the long path (it is a correction, not a
        kidnap)."""
        cfg = self.config
        if not self.candidates:
            return None
        best = self.candidates[0]
        if best.support < cfg.min_support or len(best.nodes) < cfg.min_nodes:
            return None
        rivals = [c for c in self.candidates[1:] if c.support >= cfg.rival * best.support]
        if rivals:
            return None
        if gated is not None and gated(best.pose):
            return best if best.path >= cfg.correction_path else None
        if best.path < cfg.min_path:
            return None
        if best.misses >= cfg.min_misses or best.path >= cfg.long_path:
            return best
        return None

    def clear(self) -> None:
        """Forget every candidate and the belief's misses (after a relocalisation)."""
        self.candidates = []
        self.h0_misses = 0

