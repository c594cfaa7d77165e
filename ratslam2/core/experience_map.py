"""An experience map: stored views as a pose graph that closes loops (RatSLAM's, both RatSLAMs').

RatSLAM (Milford & Wyeth 2008) keeps an *experience map*: a graph whose nodes are the places the
robot has been (each with a pose estimate, a label in the estimator's own code, the step it was
made at and, optionally, the view seen there), linked by the odometry between them; recognising
an old node adds a link (a loop closure) and relaxing the graph spreads the loop's error back
over the nodes that made it. The original RatSLAM baseline (:mod:`baselines.ratslam`) and
RatSLAM 2.0's map loop (:mod:`ratslam2.model`) both keep one; each decides for itself when to
make a node and what to recognise, and configures the map with an :class:`ExperienceGraphConfig`
(how stiff a link is, how uncertain a recognition, how near two labels are one place).

The graph is solved by least squares (:func:`ratslam2.core.pose_graph.solve_pose_graph`: LAGO's
linear estimate, then Gauss-Newton), not by RatSLAM's spring iterations, which converge along a
chain of ``n`` nodes only after ``~n^2`` sweeps. Node 0, the known initial pose, is held fixed.

A :class:`Trail` keeps, per step, the node the robot's estimate was composed from and its pose
relative to that node, so the map's *final* estimate of the whole trajectory (each step's
relative pose composed onto its node's relaxed pose, :meth:`Trail.trajectory`) is one vectorised
composition at the end of a run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ratslam2.core.angles import wrap_angle
from ratslam2.core.config import check_positive
from ratslam2.core.panorama import best_roll
from ratslam2.core.pose_graph import solve_pose_graph
from ratslam2.core.se2 import compose

__all__ = ["ExperienceGraphConfig", "ExperienceMap", "Trail"]

_OWNER = "experience_graph"


@dataclass(frozen=True)
class ExperienceGraphConfig:
    """What an experience map needs: its links' drift model, a recognition's uncertainty, labels.

    The drift defaults are the Husky's skid-steer slip in the physics scenarios, fitted as
    ``docs/findings.md`` says; the recognition and label defaults are RatSLAM 2.0's (a grid cell
    of Table 3's modules); an estimator sets its own (the original RatSLAM baseline does).

    Parameters
    ----------
    recognition_sigma, recognition_heading : float
        Uncertainty (m, rad; > 0) of recognising a node, added to a loop closure link's variance.
    drift, drift_turn : float
        A link's position variance per metre driven and per radian turned (m^2/m, m^2/rad; > 0).
    heading_drift, heading_drift_path : float
        A link's heading variance per radian turned and per metre driven (rad^2/rad, rad^2/m; > 0).
    label_tolerance : float
        How far (label units, per axis; >= 0) two labels may be apart and name one place
        (:meth:`ExperienceMap.in_wake`, :meth:`ExperienceMap.candidates`).
    solve_above : float
        Squared whitened residual (>= 0; chi-square, 3 degrees of freedom) of a loop closure's
        link at the current poses below which the graph is not solved again (0: every closure).
    """

    recognition_sigma: float = 0.15  # m; the label is a grid cell (0.3 m in Table 3's modules)
    recognition_heading: float = 0.3  # rad; a view is recognised over a range of headings (docs/findings.md)
    drift: float = 0.02  # m^2/m; fitted to the Husky's slip (docs/findings.md)
    drift_turn: float = 0.05  # m^2/rad; fitted
    heading_drift: float = 0.12  # rad^2/rad; fitted
    heading_drift_path: float = 4e-5  # rad^2/m; fitted
    label_tolerance: float = 1.0  # label units (grid cells) per axis
    solve_above: float = 0.0  # chi-square(3); 0: solve at every closure

    def __post_init__(self) -> None:
        for name in ("recognition_sigma", "recognition_heading", "drift", "drift_turn", "heading_drift",
                     "heading_drift_path"):
            check_positive(_OWNER, name, getattr(self, name))
        check_positive(_OWNER, "label_tolerance", self.label_tolerance, allow_zero=True)
        check_positive(_OWNER, "solve_above", self.solve_above, allow_zero=True)

    def odometry_variance(self, path: float, turn: float) -> tuple[float, float]:
        """Variance (m^2 per axis, rad^2) of odometry over ``path`` m and ``turn`` rad."""
        return (_FLOOR_XY + self.drift * path + self.drift_turn * turn,
                _FLOOR_THETA + self.heading_drift * turn + self.heading_drift_path * path)


_FLOOR_XY, _FLOOR_THETA = 1e-4, 1e-6  # so a link over no motion is not an infinitely stiff one
_LAGO_ABOVE = 0.2  # rad: a closure that turns the map less than this starts from the map itself


class ExperienceMap:
    """Nodes (stored views with a pose, a grid label and the step they were made at) and links.

    The map is mutable state of one estimator run; arrays grow by doubling. ``columns`` is
    given for a panoramic camera's views: each view is then ``(n_s / columns, columns)``
    (features by image column) and views are compared at their best circular column shift
    (:func:`ratslam2.core.panorama.best_roll`), a change of heading being a roll of the columns.
    """

    def __init__(self, config: ExperienceGraphConfig, n_s: int, keep_views: bool,
                 columns: int | None = None) -> None:
        if columns is not None and (columns < 1 or n_s % columns):
            raise ValueError(f"ExperienceMap: columns must divide the view length {n_s}, got {columns!r}")
        self.config = config
        self.columns = columns
        self.n = 0
        self._cap = 64
        self.poses = np.empty((self._cap, 3))
        self.labels = np.empty((self._cap, 3))
        self.steps = np.empty(self._cap, dtype=np.int64)
        self.views = np.empty((self._cap, n_s)) if keep_views else None
        self.covs = np.empty((self._cap, 3, 3))
        self._links_i: list[int] = []
        self._links_j: list[int] = []
        self._links_rel: list[np.ndarray] = []
        self._links_var: list[tuple[float, float]] = []
        self.n_closures = 0

    @property
    def n_links(self) -> int:
        return len(self._links_i)

    def add(self, pose: np.ndarray, label: np.ndarray, step: int, view: np.ndarray | None,
            cov: np.ndarray | None = None) -> int:
        """Append a node; returns its index. ``cov`` is how uncertain the robot's pose was when
        it made the node (3 x 3, since its last loop closure)."""
        if self.n == self._cap:
            self._cap *= 2
            self.poses = np.resize(self.poses, (self._cap, 3))
            self.labels = np.resize(self.labels, (self._cap, 3))
            self.steps = np.resize(self.steps, self._cap)
            if self.views is not None:
                self.views = np.resize(self.views, (self._cap, self.views.shape[1]))
            self.covs = np.resize(self.covs, (self._cap, 3, 3))
        k = self.n
        self.poses[k] = pose
        self.labels[k] = label
        self.steps[k] = step
        if self.views is not None and view is not None:
            self.views[k] = view
        self.covs[k] = np.zeros((3, 3)) if cov is None else cov
        self.n += 1
        return k

    def link(self, i: int, j: int, rel: np.ndarray, path: float, turn: float, closure: bool,
             var: tuple[float, float] | None = None) -> None:
        """Link node ``i`` to node ``j`` by the odometry ``rel`` (``path`` m and ``turn`` rad of
        it, with the variances ``var`` (m^2, rad^2) or, when None, the configured drift model's);
        a ``closure`` link (``j`` recognised) adds the recognition variance."""
        cfg = self.config
        if var is None:
            var_xy, var_theta = cfg.odometry_variance(path, turn)
        else:
            var_xy = max(float(var[0]), _FLOOR_XY)
            var_theta = max(float(var[1]), _FLOOR_THETA)
        if closure:  # where the robot is, is a recognition too
            var_xy += cfg.recognition_sigma ** 2
            var_theta += cfg.recognition_heading ** 2
        self._links_i.append(int(i))
        self._links_j.append(int(j))
        self._links_rel.append(np.asarray(rel, dtype=float).copy())
        self._links_var.append((var_xy, var_theta))
        self.n_closures += int(closure)

    def link_residual(self, k: int = -1) -> float:
        """Squared whitened residual of link ``k`` (the last by default) at the current poses:
        how much the map disagrees with it (chi-square with 3 degrees of freedom)."""
        i, j, rel = self._links_i[k], self._links_j[k], self._links_rel[k]
        var_xy, var_theta = self._links_var[k]
        pi, pj = self.poses[i], self.poses[j]
        c, s = np.cos(pi[2]), np.sin(pi[2])
        d = pj[:2] - pi[:2]
        ex = c * d[0] + s * d[1] - rel[0]
        ey = -s * d[0] + c * d[1] - rel[1]
        et = wrap_angle(pj[2] - pi[2] - rel[2])
        return float((ex * ex + ey * ey) / var_xy + et * et / var_theta)

    def solve(self) -> None:
        """Relax every node's pose (:func:`solve_pose_graph`, node 0 fixed), unless the last
        link is one the map already agrees with (residual below ``solve_above``): a solve then
        moves no node by more than a fraction of the link's own uncertainty."""
        if not self._links_i:
            return
        if self.link_residual() < self.config.solve_above:
            return
        var = np.array(self._links_var)
        self.poses[: self.n] = solve_pose_graph(
            self.poses[: self.n], self._links_i, self._links_j, np.array(self._links_rel),
            var[:, 0], var[:, 1], fixed=(0,), lago_above=_LAGO_ABOVE)

    def in_wake(self, place: np.ndarray, wrapped, now: int, wake: int) -> bool:
        """Whether a node made in the last ``wake`` steps has the label ``place`` (the robot's
        own wake: :meth:`ratslam2.model.recall.Recall.in_wake`)."""
        if self.n == 0:
            return False
        recent = np.flatnonzero(self.steps[: self.n] >= now - wake)
        if recent.size == 0:
            return False
        d = np.abs(wrapped(self.labels[recent], place))
        return bool(np.any(np.all(d <= self.config.label_tolerance, axis=1)))

    def candidates(self, place: np.ndarray, wrapped, before: int) -> np.ndarray:
        """Indices of the nodes made before step ``before`` whose label is ``place`` (within
        ``label_tolerance`` cells per axis); ``wrapped(a, b)`` is the wrapped difference of cell
        positions."""
        if self.n == 0:
            return np.empty(0, dtype=np.int64)
        d = np.abs(wrapped(self.labels[: self.n], place))
        ok = np.all(d <= self.config.label_tolerance, axis=1) & (self.steps[: self.n] < before)
        return np.flatnonzero(ok)

    def made_before(self, before: int) -> np.ndarray:
        """Indices of the nodes made before step ``before``."""
        return np.flatnonzero(self.steps[: self.n] < before)

    def label_rows(self, nodes: np.ndarray, sizes, offsets) -> np.ndarray:
        """The grid cells of the labels of ``nodes``: ``(len(nodes), M)`` flat indices into a
        grid code whose module ``m`` (cells ``sizes[m]``) starts at ``offsets[m]``."""
        lab = self.labels[nodes].astype(np.int64)
        return np.stack([int(off) + np.ravel_multi_index(tuple(lab[:, a] % int(size[a]) for a in range(3)),
                                                         tuple(int(v) for v in size))
                         for size, off in zip(sizes, offsets)], axis=1)

    def recalled_nodes(self, g: np.ndarray, rows: np.ndarray, slices, k: int) -> np.ndarray:
        """The ``k`` nodes, of the first ``len(rows)``, whose labels the recalled grid code ``g``
        supports most.

        ``g`` is the flat code (non-negative, ``N_g``), ``slices`` each module's part of it and
        ``rows[i, m]`` the flat index in ``g`` of node ``i``'s label cell in module ``m``
        (:meth:`label_rows`). A node's support is ``prod_m g[rows[i, m]] / max g_m``: the
        recalled code read out at the node's label, as the full-range marginal (erratum 7) would
        be there. A blend of several stored codes still supports the labels it came from where
        the marginal's peak can be a ghost (``docs/findings.md``). Only the values at those
        labels matter: the peaks scale every node's support alike, so a code read only at the
        labels' cells (zero elsewhere) gives the same nodes.
        """
        rows = np.asarray(rows, dtype=np.int64)
        if len(rows) == 0:
            return np.empty(0, dtype=np.int64)
        support = np.ones(len(rows))
        for m, sl in enumerate(slices):
            peak = float(g[sl].max())
            if not peak > 0:
                return np.empty(0, dtype=np.int64)
            support *= g[rows[:, m]] / peak
        old = np.flatnonzero(support > 0)
        top = np.argsort(support[old])[::-1][:k]
        return old[top]

    def best_view(self, cand: np.ndarray, view: np.ndarray, mean: np.ndarray | float = 0.0
                  ) -> tuple[int | None, float]:
        """Of the nodes ``cand``, the one whose stored view is most like ``view`` and that cosine
        similarity (of the views less ``mean``; for a panorama, at the best column shift, less
        ``mean`` averaged over the columns, the same at every heading); (None, 0) for no
        candidates."""
        if len(cand) == 0 or self.views is None:
            return None, 0.0
        if self.columns is not None:
            score, _ = self._rolled(cand, view, mean)
            best = int(np.argmax(score))
            return int(cand[best]), float(score[best])
        v = self.views[cand] - mean
        q = np.asarray(view, dtype=float) - mean
        norms = np.sqrt(np.einsum("ij,ij->i", v, v) * float(q @ q))
        some = norms > 0
        score = np.where(some, (v @ q) / np.where(some, norms, 1.0), 0.0)
        best = int(np.argmax(score))
        return int(cand[best]), float(score[best])

    def view_turn(self, node: int, view: np.ndarray, mean: np.ndarray | float = 0.0) -> float:
        """The heading (rad) of ``view`` relative to node ``node``'s stored view: for a panorama,
        the best column shift (:func:`ratslam2.core.panorama.best_roll`) times ``2 pi / columns``
        (a positive shift is a turn to the left); 0 for views that do not roll."""
        if self.columns is None or self.views is None:
            return 0.0
        _, shift = self._rolled(np.array([int(node)]), view, mean)
        return float(shift[0]) * 2.0 * math.pi / self.columns

    def _rolled(self, cand: np.ndarray, view: np.ndarray, mean) -> tuple[np.ndarray, np.ndarray]:
        """:func:`ratslam2.core.panorama.best_roll` of ``view`` with the panoramic views of
        ``cand``, both less ``mean`` averaged over the columns (the mean over every heading)."""
        c = self.columns
        mean = np.broadcast_to(np.asarray(mean, dtype=float), (self.views.shape[1],))
        mean = np.repeat(mean.reshape(-1, c).mean(axis=1), c)
        v = self.views[cand] - mean
        q = np.asarray(view, dtype=float) - mean
        return best_roll(v.reshape(len(v), -1, c), q.reshape(-1, c))


class Trail:
    """What each step's estimate was composed from: a node of the map and the pose relative to it.

    Step ``k``'s estimate is ``poses[node_k] (+) offset_k``, or ``origin (+) offset_k`` before the
    robot is at any node (``node_k = -1``). :meth:`append` records one step (a list append);
    :meth:`trajectory` composes every step's offset onto its node's pose as the map holds it
    now (after its last solve): the map's final estimate of the trajectory.

    Parameters
    ----------
    origin : array_like, shape (3,)
        The pose (m, m, rad) the offsets of steps before the first node are relative to (the
        start pose, which no solve moves).
    """

    def __init__(self, origin) -> None:
        self.origin = np.array(origin, dtype=float).reshape(3)
        self._nodes: list[int] = []
        self._offsets: list[np.ndarray] = []

    def __len__(self) -> int:
        return len(self._nodes)

    def append(self, node: int | None, offset: np.ndarray) -> None:
        """Record a step: the estimate is node ``node``'s pose (None: the origin) composed with
        ``offset`` (``(dx, dy, dtheta)`` in its frame; copied)."""
        self._nodes.append(-1 if node is None else int(node))
        self._offsets.append(np.array(offset, dtype=float))

    def trajectory(self, poses: np.ndarray) -> np.ndarray:
        """Every recorded step's pose from the node poses ``poses`` (``(n_nodes, 3)``): an
        ``(n_steps, 3)`` array, headings wrapped to (-pi, pi]."""
        nodes = np.array(self._nodes, dtype=np.int64)
        if nodes.size == 0:
            return np.empty((0, 3))
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        if nodes.max() >= len(poses):
            raise ValueError(f"Trail.trajectory: a step is at node {int(nodes.max())}, "
                             f"the map holds {len(poses)}")
        base = np.repeat(self.origin[None], nodes.size, axis=0)
        at = nodes >= 0
        base[at] = poses[nodes[at]]
        return compose(base, np.array(self._offsets))
