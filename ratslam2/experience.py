"""RatSLAM's experience map for RatSLAM 2.0: stored views as a pose graph that closes loops.

The hippocampal-sensory memory recalls the grid *label* a view was stored with: the belief at
the time, drifted by the odometry up to then. Pulling the belief back to that label bounds the
drift by the drift of the first visit, never below it. RatSLAM (Milford & Wyeth 2008) adds an
*experience map*: a graph whose nodes are the stored views, each with a pose estimate, linked by
the odometry between them; recognising an old node adds a link (a loop closure) and relaxing the
graph spreads the loop's error back over the nodes that made it. RatSLAM 2.0's report has no
such map; this is its discussion's remedy for drift, in RatSLAM's own form.

The graph is solved by least squares, not by RatSLAM's spring iterations (which converge along
a chain of ``n`` nodes only after ``~n^2`` sweeps): :func:`solve_pose_graph` starts from the
linear approximation of LAGO (Carlone et al. 2014) -- headings first, by weighted least squares
on the link rotations with the wrap of each loop chosen at the current estimate, then positions,
by weighted least squares on the link translations rotated with those headings, both sparse
Laplacian systems (scipy) -- and finishes with Gauss-Newton on the full nonlinear problem (LAGO
alone ignores what a loop's positions say about its headings). Node 0, the known initial pose,
is held fixed. The result is tested against ``scipy.optimize.least_squares``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from ratslam2.angles import wrap_angle
from ratslam2.config import check_integer, check_positive

__all__ = ["ExperienceMapConfig", "ExperienceMap", "solve_pose_graph"]


@dataclass(frozen=True)
class ExperienceMapConfig:
    """Configuration of the experience map (our addition; off in the report's configuration).

    The drift model (variances of a link's odometry, and of the map pose since the last loop
    closure) defaults to the Husky's skid-steer slip in the physics scenarios, fitted as
    ``docs/findings.md`` says.

    Parameters
    ----------
    enabled : bool
        Whether the estimate comes from the map (the current node's pose composed with the
        odometry since) rather than from the grid decode.
    recognition_sigma, recognition_heading : float
        Uncertainty (m, rad; > 0) of recognising a node: the label is a grid cell (0.3 m and 9
        degrees in Table 3's modules on a 10 m arena), and a view is recognised over a range of
        headings (``docs/findings.md``).
    drift, drift_turn : float
        Position variance per metre driven and per radian turned (m^2/m, m^2/rad; > 0).
    heading_drift, heading_drift_path : float
        Heading variance per radian turned and per metre driven (rad^2/rad, rad^2/m; > 0).
    label_tolerance : float
        How far (cells, per axis) two labels may be apart and name one place (the wake test:
        :meth:`ExperienceMap.in_wake`, :meth:`ExperienceMap.candidates`).
    propose : str
        Where candidate nodes come from: ``"memory"`` (the ``proposals`` nodes whose labels the
        grid code recalled by the hippocampal-sensory memory supports most:
        :meth:`ExperienceMap.recalled_nodes`) or ``"views"`` (every node: classic RatSLAM's
        local view cells, an ablation that shows what a perfect recall would give). The
        candidate whose stored view is most like the view is recognised if the similarity
        reaches ``view_match``.
    proposals : int
        Candidates the memory proposes (>= 1).
    view_match : float
        Cosine similarity (of views less the running mean view, in (-1, 1]) of the view and a
        candidate node's stored view needed to recognise the node.
    gate : float
        Squared Mahalanobis distance of a recognition from the map pose beyond which the drift
        model cannot explain it (> 0; 16.27 is chi-square with 3 degrees of freedom at 0.999).
    solve_above : float
        Squared whitened residual (>= 0; chi-square, 3 degrees of freedom) of a loop closure's
        link at the current poses below which the graph is not solved again (0: every closure).
    drift_from_setup : bool
        Take the drift model from the robot's calibrated odometry noise
        (``SensorSetup.odometry_noise``: its per-step variances) instead of ``drift`` ...
        ``heading_drift_path``, where the setup has one.
    closure_contradiction : float
        Largest distance of a recognised node from the map pose that a loop closure may bridge,
        in units of the relocalisation thresholds (``relocalisation.distance`` m and
        ``relocalisation.heading`` rad; > 0). A farther recognition is evidence of a reset.

    Every field is ours (the report has no experience map); the drift defaults are fitted as
    said above, the others chosen on ``square-loop`` and ``long-tour`` (``docs/findings.md``).
    """

    enabled: bool = False
    recognition_sigma: float = 0.15
    recognition_heading: float = 0.3
    drift: float = 0.02
    drift_turn: float = 0.05
    heading_drift: float = 0.12
    heading_drift_path: float = 4e-5
    label_tolerance: float = 1.0
    view_match: float = 0.9
    propose: str = "memory"
    proposals: int = 8
    gate: float = 16.27
    closure_contradiction: float = 1.0
    drift_from_setup: bool = False
    solve_above: float = 0.0

    def __post_init__(self) -> None:
        for name in ("enabled", "drift_from_setup"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"experience_map.{name} must be true or false, got {getattr(self, name)!r}")
        for name in ("recognition_sigma", "recognition_heading", "drift", "drift_turn", "heading_drift",
                     "heading_drift_path", "gate", "closure_contradiction"):
            check_positive("experience_map", name, getattr(self, name))
        check_positive("experience_map", "label_tolerance", self.label_tolerance, allow_zero=True)
        check_positive("experience_map", "solve_above", self.solve_above, allow_zero=True)
        if self.propose not in ("memory", "views"):
            raise ValueError(f"experience_map.propose must be one of memory, views, got {self.propose!r}")
        check_integer("experience_map", "proposals", self.proposals, minimum=1)
        v = self.view_match
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not -1.0 < v <= 1.0:
            raise ValueError(f"experience_map.view_match must be in (-1, 1], got {v!r}")

    def odometry_variance(self, path: float, turn: float) -> tuple[float, float]:
        """Variance (m^2 per axis, rad^2) of odometry over ``path`` m and ``turn`` rad."""
        return (_FLOOR_XY + self.drift * path + self.drift_turn * turn,
                _FLOOR_THETA + self.heading_drift * turn + self.heading_drift_path * path)


_FLOOR_XY, _FLOOR_THETA = 1e-4, 1e-6  # so a link over no motion is not an infinitely stiff one
_LAGO_ABOVE = 0.2  # rad: a closure that turns the map less than this starts from the map itself


def _laplacian_solve(n, i, j, w, target, fixed, prior):
    """Least squares ``min sum_k w_k (u_j - u_i - target_k)^2`` with ``u[fixed] = prior[fixed]``.

    ``target`` is ``(L,)`` or ``(L, c)``; returns ``(n,)`` or ``(n, c)``. The normal equations
    (a weighted graph Laplacian) are built over the free nodes only; a node not connected to a
    fixed one keeps its ``prior`` through a vanishing pull towards it.
    """
    target = np.asarray(target, dtype=float)
    t = target.reshape(len(i), -1)
    prior = np.asarray(prior, dtype=float).reshape(n, -1)
    free = np.ones(n, dtype=bool)
    free[list(fixed)] = False
    nf = int(free.sum())
    col = np.full(n, -1, dtype=np.int64)
    col[free] = np.arange(nf)
    ci, cj = col[i], col[j]
    fi, fj = ci >= 0, cj >= 0
    both = fi & fj
    eps = 1e-9 * max(float(w.max()), 1.0)
    diag = np.arange(nf)
    rows = np.concatenate([ci[fi], cj[fj], ci[both], cj[both], diag])
    cols = np.concatenate([ci[fi], cj[fj], cj[both], ci[both], diag])
    vals = np.concatenate([w[fi], w[fj], -w[both], -w[both], np.full(nf, eps)])
    a = sp.csc_matrix((vals, (rows, cols)), shape=(nf, nf))  # duplicates are summed
    rhs = eps * prior[free]
    # row j: w (u_j - u_i) = w t, with a fixed u_i moved to the right; row i likewise
    np.add.at(rhs, cj[fj], w[fj, None] * (t[fj] + np.where(fi[fj, None], 0.0, prior[i[fj]])))
    np.add.at(rhs, ci[fi], w[fi, None] * (-t[fi] + np.where(fj[fi, None], 0.0, prior[j[fi]])))
    sol = prior.copy()
    if nf:
        sol[free] = _spd_solve(a, rhs).reshape(nf, -1)
    return sol.reshape((n,) + target.shape[1:])


def solve_pose_graph(poses, i, j, rel, var_xy, var_theta, fixed=(0,), iterations: int = 10,
                     tolerance: float = 1e-4, lago_above: float = 0.0) -> np.ndarray:
    """Least-squares relaxation of a 2-D pose graph: LAGO's linear estimate, then Gauss-Newton.

    Parameters
    ----------
    poses : array_like, shape (n, 3)
        Current estimates (m, m, rad); the values of the ``fixed`` nodes are kept, and the
        heading of each loop is unwrapped at the current estimate.
    i, j : array_like of int, shape (L,)
        Each link goes from node ``i`` to node ``j`` ...
    rel : array_like, shape (L, 3)
        ... and says ``pose_j = pose_i ⊕ rel`` (``rel`` in ``i``'s frame).
    var_xy, var_theta : array_like, shape (L,)
        Variance of each link's translation (m^2, per axis) and rotation (rad^2).
    fixed : sequence of int
        Nodes held at their current pose.
    iterations, tolerance : int, float
        At most ``iterations`` Gauss-Newton steps, stopping once no coordinate moves by more
        than ``tolerance``.
    lago_above : float
        Start Gauss-Newton from LAGO's estimate only if some link's heading residual at
        ``poses`` exceeds this (rad); else from ``poses`` (a graph relaxed before and given one
        more link is near its optimum, and two linear solves are saved). 0 always uses LAGO.

    Returns
    -------
    numpy.ndarray, shape (n, 3)
        The relaxed poses, headings wrapped to (-pi, pi].
    """
    poses = np.array(poses, dtype=float)
    n = len(poses)
    i = np.asarray(i, dtype=np.int64)
    j = np.asarray(j, dtype=np.int64)
    rel = np.asarray(rel, dtype=float).reshape(-1, 3)
    if len(i) == 0:
        return poses
    fixed = np.asarray(fixed, dtype=np.int64)
    # 1. headings: the rotation of each link, unwrapped by the loop's current residual
    residual = poses[j, 2] - poses[i, 2] - rel[:, 2]
    out = poses.copy()
    if float(np.abs(wrap_angle(residual)).max()) > lago_above or lago_above <= 0:
        dtheta = rel[:, 2] + 2.0 * np.pi * np.round(residual / (2.0 * np.pi))
        # solved as a continuous variable from the fixed nodes' headings
        theta = _laplacian_solve(n, i, j, 1.0 / np.asarray(var_theta, float), dtheta, fixed, poses[:, 2])
        # 2. positions: each link's translation rotated into the world with the solved heading of i
        c, s = np.cos(theta[i]), np.sin(theta[i])
        t = np.stack([c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]], axis=1)
        out[:, :2] = _laplacian_solve(n, i, j, 1.0 / np.asarray(var_xy, float), t, fixed, poses[:, :2])
        out[:, 2] = theta
    # 3. Gauss-Newton on the full problem from there: LAGO ignores what the loop's positions say
    # about the headings, which is much of what a long odometric loop knows
    sig = np.concatenate([np.repeat(1.0 / np.sqrt(np.asarray(var_xy, float))[:, None], 2, axis=1),
                          1.0 / np.sqrt(np.asarray(var_theta, float))[:, None]], axis=1)  # (L, 3)
    free = np.ones(n, dtype=bool)
    free[fixed] = False
    col = np.full(n, -1, dtype=np.int64)
    col[free] = np.arange(int(free.sum()))
    pattern = _Pattern(i, j, col, int(free.sum()))
    for _ in range(iterations):
        h, g = _normal_equations(out, i, j, rel, sig, pattern)
        dx = _spd_solve(h, -g).reshape(-1, 3)
        out[free] += dx
        if float(np.abs(dx).max(initial=0.0)) < tolerance:
            break
    out[:, 2] = wrap_angle(out[:, 2])
    return out


def _spd_solve(a, b):
    """``a^-1 b`` for a sparse symmetric positive definite ``a`` (CSC): SuperLU with a symmetric
    ordering and no pivoting, which keeps the fill of a pose graph's normal equations small."""
    return splu(a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                options={"SymmetricMode": True}).solve(b)


class _Pattern:
    """Where each link's four 3 x 3 blocks go in the normal equations over the ``nf`` free nodes
    (``col``: a node's index among them, -1 if fixed): the same for every Gauss-Newton step of a
    solve, so the CSC structure is found once and each step only sums values into it."""

    def __init__(self, i: np.ndarray, j: np.ndarray, col: np.ndarray, nf: int) -> None:
        size = 3 * nf
        r3 = np.arange(3)
        self.size = size
        self.pairs = []  # for (i, i), (j, j), (i, j), (j, i): the links whose both ends are free
        rows, cols = [np.arange(size)], [np.arange(size)]  # the diagonal's regulariser first
        for p, q in ((i, i), (j, j), (i, j), (j, i)):
            keep = (col[p] >= 0) & (col[q] >= 0)
            self.pairs.append(keep)
            k = int(keep.sum())
            rows.append(np.broadcast_to((3 * col[p][keep])[:, None, None] + r3[None, :, None], (k, 3, 3)).ravel())
            cols.append(np.broadcast_to((3 * col[q][keep])[:, None, None] + r3[None, None, :], (k, 3, 3)).ravel())
        key = np.concatenate(cols) * size + np.concatenate(rows)
        unique, self.slot = np.unique(key, return_inverse=True)  # entries of one place are summed
        self.indices = unique % size
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(unique // size, minlength=size))])
        self.n_slots = len(unique)
        self.ends = []  # for i and j: the free ends and the rows of the vector they add to
        for node in (i, j):
            keep = col[node] >= 0
            self.ends.append((keep, (3 * col[node][keep][:, None] + r3).ravel()))


def _normal_equations(poses, i, j, rel, sig, pattern: _Pattern):
    """The Gauss-Newton normal equations ``(J^T J + 1e-9 I, J^T e)`` of every link's whitened
    residual, over the free nodes of ``pattern``.

    For the link ``i -> j`` measuring ``z``: ``e = [R_i^T (t_j - t_i) - z_t, wrap(theta_j -
    theta_i - z_theta)]``, whitened by ``sig`` (one over each component's standard deviation);
    its Jacobian blocks ``A = de/dx_i`` and ``B = de/dx_j`` add ``A^T A``, ``B^T B``, ``A^T B``
    and ``B^T A`` to the matrix and ``A^T e``, ``B^T e`` to the vector.
    """
    c, s = np.cos(poses[i, 2]), np.sin(poses[i, 2])
    d = poses[j, :2] - poses[i, :2]
    n_links = len(i)
    e = np.empty((n_links, 3))
    e[:, 0] = c * d[:, 0] + s * d[:, 1] - rel[:, 0]
    e[:, 1] = -s * d[:, 0] + c * d[:, 1] - rel[:, 1]
    e[:, 2] = wrap_angle(poses[j, 2] - poses[i, 2] - rel[:, 2])
    e *= sig
    a = np.zeros((n_links, 3, 3))
    a[:, 0, 0], a[:, 0, 1], a[:, 0, 2] = -c, -s, -s * d[:, 0] + c * d[:, 1]
    a[:, 1, 0], a[:, 1, 1], a[:, 1, 2] = s, -c, -c * d[:, 0] - s * d[:, 1]
    a[:, 2, 2] = -1.0
    b = np.zeros((n_links, 3, 3))
    b[:, 0, 0], b[:, 0, 1], b[:, 1, 0], b[:, 1, 1] = c, s, -s, c
    b[:, 2, 2] = 1.0
    a *= sig[:, :, None]
    b *= sig[:, :, None]
    ab = np.einsum("lki,lkj->lij", a, b)
    blocks = (np.einsum("lki,lkj->lij", a, a), np.einsum("lki,lkj->lij", b, b), ab, ab.transpose(0, 2, 1))
    vals = np.concatenate([np.full(pattern.size, 1e-9)]
                          + [block[keep].ravel() for block, keep in zip(blocks, pattern.pairs)])
    h = sp.csc_matrix((np.bincount(pattern.slot, weights=vals, minlength=pattern.n_slots),
                       pattern.indices, pattern.indptr), shape=(pattern.size, pattern.size))
    g = np.zeros(pattern.size)
    for jac, (keep, rows) in zip((a, b), pattern.ends):
        g += np.bincount(rows, weights=np.einsum("lki,lk->li", jac[keep], e[keep]).ravel(),
                         minlength=pattern.size)
    return h, g


class ExperienceMap:
    """Nodes (stored views with a pose, a grid label and the step they were made at) and links.

    The map is mutable state of one estimator run; arrays grow by doubling.
    """

    def __init__(self, config: ExperienceMapConfig, n_s: int, keep_views: bool) -> None:
        self.config = config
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
        own wake: :meth:`ratslam2.recall.Recall.in_wake`)."""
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

    def recalled_nodes(self, states: list[np.ndarray], sizes, before: int, k: int) -> np.ndarray:
        """The ``k`` nodes made before step ``before`` whose labels the recalled grid state
        ``states`` (one non-negative array per module) supports most.

        A node's support is ``prod_m g_m[label mod lambda_m] / max g_m``: the recalled code read
        out at the node's label, as the full-range marginal (erratum 7) would be there. A blend
        of several stored codes still supports the labels it came from where the marginal's
        peak can be a ghost (``docs/findings.md``). Only the values at those labels matter: the
        peaks scale every node's support alike, so a code read only at the labels' cells
        (:meth:`label_rows`, zero elsewhere) gives the same nodes.
        """
        old = self.made_before(before)
        if old.size == 0:
            return old
        lab = self.labels[old].astype(np.int64)
        support = np.ones(old.size)
        for g, size in zip(states, sizes):
            peak = float(g.max())
            if not peak > 0:
                return np.empty(0, dtype=np.int64)
            support *= g[lab[:, 0] % size[0], lab[:, 1] % size[1], lab[:, 2] % size[2]] / peak
        keep = support > 0
        old, support = old[keep], support[keep]
        top = np.argsort(support)[::-1][:k]
        return old[top]

    def best_view(self, cand: np.ndarray, view: np.ndarray, mean: np.ndarray | float = 0.0
                  ) -> tuple[int | None, float]:
        """Of the nodes ``cand``, the one whose stored view is most like ``view`` and that cosine
        similarity (of the views less ``mean``); (None, 0) for no candidates."""
        if len(cand) == 0 or self.views is None:
            return None, 0.0
        v = self.views[cand] - mean
        q = np.asarray(view, dtype=float) - mean
        norms = np.sqrt(np.einsum("ij,ij->i", v, v) * float(q @ q))
        score = np.where(norms > 0, (v @ q) / np.where(norms > 0, norms, 1.0), 0.0)
        best = int(np.argmax(score))
        return int(cand[best]), float(score[best])
