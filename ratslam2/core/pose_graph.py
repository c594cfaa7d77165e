"""Least-squares relaxation of a 2-D pose graph (the experience map's solve,
:mod:`ratslam2.core.experience_map`).

:func:`solve_pose_graph` starts from the linear approximation of LAGO (Carlone et al. 2014) --
headings first, by weighted least squares on the link rotations with the wrap of each loop chosen
at the current estimate, then positions, by weighted least squares on the link translations
rotated with those headings, both sparse Laplacian systems -- and finishes with Gauss-Newton on
the full nonlinear problem (LAGO alone ignores what a loop's positions say about its headings).
The normal equations are assembled from each link's 3 x 3 blocks into a sparsity pattern found
once per solve, and solved by SuperLU in symmetric mode. The fixed nodes keep their poses. The
result is tested against ``scipy.optimize.least_squares``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from ratslam2.core.angles import wrap_angle

__all__ = ["solve_pose_graph"]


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
        #: the normal equations' matrix in this structure, its values replaced at each step
        self.matrix = sp.csc_matrix((np.zeros(self.n_slots), self.indices, self.indptr), shape=(size, size))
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
    and ``B^T A`` to the matrix and ``A^T e``, ``B^T e`` to the vector. The blocks' products are
    written out over their non-zero entries (``A``'s last row and ``B``'s last row and column are
    zero but for the heading's), each a sum over the residual's components in order.
    """
    c, s = np.cos(poses[i, 2]), np.sin(poses[i, 2])
    d = poses[j, :2] - poses[i, :2]
    s0, s1, s2 = sig[:, 0], sig[:, 1], sig[:, 2]
    e0 = (c * d[:, 0] + s * d[:, 1] - rel[:, 0]) * s0
    e1 = (-s * d[:, 0] + c * d[:, 1] - rel[:, 1]) * s1
    e2 = wrap_angle(poses[j, 2] - poses[i, 2] - rel[:, 2]) * s2
    # A = [[a00, a01, a02], [a10, a11, a12], [0, 0, a22]], B = [[b00, b01, 0], [b10, b11, 0], [0, 0, b22]]
    a00, a01, a02 = -c * s0, -s * s0, (-s * d[:, 0] + c * d[:, 1]) * s0
    a10, a11, a12 = s * s1, -c * s1, (-c * d[:, 0] - s * d[:, 1]) * s1
    a22 = -1.0 * s2
    b00, b01, b10, b11, b22 = c * s0, s * s0, -s * s1, c * s1, 1.0 * s2
    zero = np.zeros(len(i))
    aa01, aa02, aa12 = a00 * a01 + a10 * a11, a00 * a02 + a10 * a12, a01 * a02 + a11 * a12
    aa = (a00 * a00 + a10 * a10, aa01, aa02, aa01, a01 * a01 + a11 * a11, aa12, aa02, aa12,
          a02 * a02 + a12 * a12 + a22 * a22)
    bb01 = b00 * b01 + b10 * b11
    bb = (b00 * b00 + b10 * b10, bb01, zero, bb01, b01 * b01 + b11 * b11, zero, zero, zero, b22 * b22)
    ab = (a00 * b00 + a10 * b10, a00 * b01 + a10 * b11, zero,
          a01 * b00 + a11 * b10, a01 * b01 + a11 * b11, zero,
          a02 * b00 + a12 * b10, a02 * b01 + a12 * b11, a22 * b22)
    ba = tuple(ab[3 * (k % 3) + k // 3] for k in range(9))  # (A^T B)^T
    blocks = (aa, bb, ab, ba)
    vals = np.concatenate([np.full(pattern.size, 1e-9)]
                          + [np.stack(b, axis=1)[keep].ravel() for b, keep in zip(blocks, pattern.pairs)])
    h = pattern.matrix  # the structure found once per solve; only its values are new
    h.data = np.bincount(pattern.slot, weights=vals, minlength=pattern.n_slots)
    ga = np.stack([a00 * e0 + a10 * e1, a01 * e0 + a11 * e1, a02 * e0 + a12 * e1 + a22 * e2], axis=1)
    gb = np.stack([b00 * e0 + b10 * e1, b01 * e0 + b11 * e1, b22 * e2], axis=1)
    g = np.zeros(pattern.size)
    for grad, (keep, rows) in zip((ga, gb), pattern.ends):
        g += np.bincount(rows, weights=grad[keep].ravel(), minlength=pattern.size)
    return h, g
