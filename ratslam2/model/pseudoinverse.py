"""Pseudoinverse hippocampal-sensory learners: ``analytic-pinv`` and ``iterative-pinv``.

Section 2.6 of the report. The two kinds of :class:`ratslam2.model.memory.MemoryConfig` that learn
the least-squares minimum-norm maps, :math:`W_{hs} = H S^+` and :math:`W_{sh} = S H^+`, rather
than summing Hebbian outer products. They share the interface, validation and batched recall of
every learner (:class:`ratslam2.model.learner_base.Learner`) and are built by
:func:`ratslam2.model.memory.make_learner`; the kernels :func:`pinv_weights` (the SVD solve) and
:func:`greville_update` (one step of the recursion) are pure functions of arrays.

Kinds (``MemoryConfig.kind``):

``analytic-pinv``
    :math:`W_{hs} = H S^+`, :math:`W_{sh} = S H^+` over the pairs seen so far, by SVD with a
    relative singular-value cutoff ``rcond``. ``learn`` appends the pair (O(n)); the weights are
    recomputed lazily on the next recall, so learning a run of pairs costs one SVD.
    ``analytic_reading="zero-padded"`` is the report's literal reading: H is the matrix of *all*
    hippocampal fixed points (given to :func:`ratslam2.model.memory.make_learner` as
    ``fixed_points``) and S is zero in the columns not seen yet. It leaves ``W_hs`` unchanged
    (zero columns of S add zero rows to :math:`S^+`) but makes ``W_sh = S_pad H_all^+``, which
    treats every unseen place as a zero image and does not recall even a single stored pair
    exactly.
``iterative-pinv``
    Greville's recursion as stated by Tapson and van Schaik (OPIUM), Algorithm 1 (stationary) or,
    with ``forgetting=True``, Algorithm 4. See :func:`greville_update` for the equations and the
    mapping of Table 1's hyperparameters onto them.

References
----------
J. Tapson and A. van Schaik, "Learning the pseudoinverse solution to network weights",
Neural Networks 45 (2013) 94-100.
T. N. E. Greville, "Some applications of the pseudoinverse of a matrix", SIAM Review 2 (1960).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import blas as _blas

from ratslam2.model.learner_base import LearnerBase

__all__ = [
    "AnalyticPinvLearner",
    "IterativePinvLearner",
    "greville_update",
    "pinv_weights",
]


# --------------------------------------------------------------------------------------------
# Kernels
# --------------------------------------------------------------------------------------------


def greville_update(weights, inhibition, x, target, *, alpha=None, m_norm=1.0, blas=None):
    """One step of Greville's recursion (Algorithm 1) or OPIUM with forgetting (Algorithm 4).

    Updates ``weights`` and ``inhibition`` **in place** (O(n^2), no matrix inverse):

    .. math::

        \\psi = \\Theta x, \\quad b = \\psi / (1 + x^T \\psi), \\quad e = y - W x,

        \\Theta \\leftarrow \\Theta - \\psi b^T, \\qquad W \\leftarrow W + e\\, b^T.

    The inhibition is *decreased*: with :math:`\\Theta_0 = I/\\varepsilon^2` this is the
    Sherman-Morrison update of :math:`\\Theta_k = (X_k X_k^T + \\varepsilon^2 I)^{-1}`, so
    :math:`W_k = Y_k X_k^T (X_k X_k^T + \\varepsilon^2 I)^{-1}`, which tends to the pseudoinverse
    solution :math:`Y_k X_k^+` as :math:`\\varepsilon \\to 0` (adding :math:`\\psi b^T` instead, as
    one public re-implementation does, diverges from it; a test checks the sign).

    With ``alpha`` given (Algorithm 4, forgetting), :math:`E = \\lVert e\\rVert_2 / M`,
    :math:`c = \\alpha (1 - e^{-E})` and

    .. math:: \\Theta \\leftarrow (\\Theta - \\psi b^T + c I) / (1 + c),

    i.e. Algorithm 4's :math:`\\gamma = 1/(1 + (1-e^{-E})/\\varepsilon)` with
    :math:`\\alpha = 1/\\varepsilon`; a large error re-opens the inhibition towards I so new pairs
    overwrite old ones (Tapson and van Schaik's dynamic OPIUM; their code takes M as the number of
    outputs, Table 1 gives M = 1 x the number of input neurons).

    Parameters
    ----------
    weights : ndarray, shape (n_out, n_in), Fortran-ordered
        W, updated in place.
    inhibition : ndarray, shape (n_in, n_in), Fortran-ordered
        Theta; only its upper triangle is read and kept current (symmetric storage).
    x : ndarray, shape (n_in,)
        Input.
    target : ndarray, shape (n_out,)
        Desired output y.
    alpha : float, optional
        Forgetting rate :math:`1/\\varepsilon` of Algorithm 4; None for the stationary Algorithm 1.
    m_norm : float
        M, the normaliser of the error in E (Algorithm 4).
    blas : tuple, optional
        ``(symv, syr, ger)`` BLAS routines for the dtype (looked up when None).

    Returns
    -------
    ndarray, shape (n_out,)
        The error e before the update.
    """
    if blas is None:
        blas = _blas.get_blas_funcs(("symv", "syr", "ger"), dtype=weights.dtype)
    symv, syr, ger = blas
    psi = symv(1.0, inhibition, x)  # Theta x from the upper triangle
    denom = 1.0 + float(x @ psi)
    error = target - weights @ x
    syr(-1.0 / denom, psi, a=inhibition, overwrite_a=1)  # Theta -= psi psi^T / denom
    ger(1.0 / denom, error, psi, a=weights, overwrite_a=1)  # W += e b^T
    if alpha is not None:
        c = alpha * (-math.expm1(-float(np.linalg.norm(error)) / m_norm))
        if c > 0.0:
            idx = np.arange(inhibition.shape[0])
            inhibition[idx, idx] += c
            inhibition *= 1.0 / (1.0 + c)
    return error


def pinv_weights(inputs, outputs, rcond=None):
    """Least-squares minimum-norm map ``W = outputs @ pinv(inputs)`` by SVD with a relative cutoff.

    Parameters
    ----------
    inputs : ndarray, shape (n_in, k)
        Input vectors as columns (X).
    outputs : ndarray, shape (n_out, k)
        Output vectors as columns (Y).
    rcond : float, optional
        Singular values below ``rcond * sigma_max`` are treated as zero; default
        ``max(n_in, k) * machine epsilon`` (the LAPACK/NumPy convention).

    Returns
    -------
    ndarray, shape (n_out, n_in)
        :math:`Y X^+`.
    """
    n_in, k = inputs.shape
    if k == 0:
        return np.zeros((outputs.shape[0], n_in), dtype=inputs.dtype)
    u, sv, vt = np.linalg.svd(inputs, full_matrices=False)
    if rcond is None:
        rcond = max(n_in, k) * np.finfo(inputs.dtype).eps
    keep = sv > rcond * (sv[0] if sv.size else 0.0)
    if not np.any(keep):
        return np.zeros((outputs.shape[0], n_in), dtype=inputs.dtype)
    u, sv, vt = u[:, keep], sv[keep], vt[keep]
    return ((outputs @ vt.T) / sv) @ u.T


# --------------------------------------------------------------------------------------------
# Learners
# --------------------------------------------------------------------------------------------


class AnalyticPinvLearner(LearnerBase):
    """``analytic-pinv``: W_hs = H S^+, W_sh = S H^+ over the pairs seen so far (lazy SVD)."""

    def __init__(self, config, n_s: int, n_h: int, fixed_points=None):
        super().__init__(config, n_s, n_h)
        self._s = np.zeros((self.n_s, 16), dtype=self.dtype)
        self._h = np.zeros((self.n_h, 16), dtype=self.dtype)
        self._w_hs: np.ndarray | None = None
        self._w_sh: np.ndarray | None = None
        self._padded = config.analytic_reading == "zero-padded"
        if self._padded:
            if fixed_points is None:
                raise ValueError("analytic_reading 'zero-padded' needs fixed_points, shape (n_h, N_patts)")
            fp = np.asarray(fixed_points, dtype=self.dtype)
            if fp.ndim != 2 or fp.shape[0] != self.n_h or not np.all(np.isfinite(fp)):
                raise ValueError(f"fixed_points must be finite with shape ({self.n_h}, N_patts), got {fp.shape}")
            self._fixed = fp
            # H_all^+ once (N_patts, n_h); W_sh = S_pad H_all^+ = S_seen H_all^+[seen rows].
            self._fixed_pinv = pinv_weights(fp, np.eye(fp.shape[1], dtype=self.dtype), config.rcond)
            self._fixed_sqnorm = np.einsum("ij,ij->j", fp, fp)
            self._index: list[int] = []
        elif fixed_points is not None:
            raise ValueError("fixed_points is only used with analytic_reading 'zero-padded'")

    def _learn(self, s: np.ndarray, h: np.ndarray) -> None:
        k = self.n_stored
        if k == self._s.shape[1]:
            self._s = np.concatenate([self._s, np.zeros_like(self._s)], axis=1)
            self._h = np.concatenate([self._h, np.zeros_like(self._h)], axis=1)
        self._s[:, k] = s
        self._h[:, k] = h
        if self._padded:
            # Which fixed point is this h? The nearest column of H_all.
            d = self._fixed_sqnorm - 2.0 * (h @ self._fixed)
            self._index.append(int(np.argmin(d)))
        self._w_hs = self._w_sh = None

    def _solve(self) -> None:
        k = self.n_stored
        s, h = self._s[:, :k], self._h[:, :k]
        self._w_hs = pinv_weights(s, h, self.config.rcond)
        if not self.learn_views:
            return
        if self._padded:
            # A place seen twice keeps its latest image (S_pad has one column per place).
            last = {}
            for j, idx in enumerate(self._index):
                last[idx] = j
            idx = np.fromiter(last.keys(), dtype=int)
            cols = np.fromiter(last.values(), dtype=int)
            self._w_sh = s[:, cols] @ self._fixed_pinv[idx]
        else:
            self._w_sh = pinv_weights(h, s, self.config.rcond)

    @property
    def weights_hs(self) -> np.ndarray:
        """W_hs = H S^+, shape (n_h, n_s) (read-only view; solved first if stale)."""
        if self._w_hs is None:
            self._solve()
        return super().weights_hs

    @property
    def weights_sh(self) -> np.ndarray:
        """W_sh = S H^+, shape (n_s, n_h) (read-only view; solved first if stale)."""
        self._check_views()
        if self._w_sh is None:
            self._solve()
        return super().weights_sh


class IterativePinvLearner(LearnerBase):
    """``iterative-pinv``: Greville/OPIUM (Algorithm 1, or Algorithm 4 with ``forgetting``).

    State: ``W_hs`` (n_h, n_s) and ``W_sh`` (n_s, n_h) start at zero, the inhibitions
    ``Theta_hs`` (n_s, n_s) and ``Theta_sh`` (n_h, n_h) at ``I / epsilon**2``. One update costs
    O(n_s^2 + n_h^2 + n_s n_h) and is done in place with BLAS rank-1 routines.
    """

    def __init__(self, config, n_s: int, n_h: int):
        super().__init__(config, n_s, n_h)
        dt = self.dtype
        self._w_hs = np.zeros((self.n_h, self.n_s), dtype=dt, order="F")
        self._theta_hs = np.asfortranarray(np.eye(self.n_s, dtype=dt) / config.epsilon_hs**2)
        if self.learn_views:
            self._w_sh = np.zeros((self.n_s, self.n_h), dtype=dt, order="F")
            self._theta_sh = np.asfortranarray(np.eye(self.n_h, dtype=dt) / config.epsilon_sh**2)
        self._blas = _blas.get_blas_funcs(("symv", "syr", "ger"), dtype=dt)
        if config.forgetting:
            self._alpha_hs, self._alpha_sh = 1.0 / config.epsilon_hs, 1.0 / config.epsilon_sh
        else:
            self._alpha_hs = self._alpha_sh = None
        self._m_hs = config.m_hs * self.n_s  # M in multiples of the input neurons (Table 1)
        self._m_sh = config.m_sh * self.n_h

    def _learn(self, s: np.ndarray, h: np.ndarray) -> None:
        greville_update(self._w_hs, self._theta_hs, s, h, alpha=self._alpha_hs,
                        m_norm=self._m_hs, blas=self._blas)
        if not self.learn_views:
            return
        greville_update(self._w_sh, self._theta_sh, h, s, alpha=self._alpha_sh,
                        m_norm=self._m_sh, blas=self._blas)

    @staticmethod
    def _symmetric(theta: np.ndarray) -> np.ndarray:
        upper = np.triu(theta)
        return upper + np.triu(theta, 1).T

    @property
    def inhibition_hs(self) -> np.ndarray:
        """Theta_hs, shape (n_s, n_s) (a symmetric copy)."""
        return self._symmetric(self._theta_hs)

    @property
    def inhibition_sh(self) -> np.ndarray:
        """Theta_sh, shape (n_h, n_h) (a symmetric copy)."""
        self._check_views()
        return self._symmetric(self._theta_sh)
