"""Hippocampal-sensory memory: learners that associate a sensory vector s with a hippocampal state h.

Section 2.6 of the report. Every learner holds two linear maps, ``W_hs`` (s -> h, shape
``(n_h, n_s)``) and ``W_sh`` (h -> s, shape ``(n_s, n_h)``), updated one pair at a time by
:meth:`Learner.learn`; :meth:`Learner.recall_h` and :meth:`Learner.recall_s` apply them (batched
over leading axes). Recall is linear, as in the report; a caller that wants a rectified h applies
``max(h, 0)`` itself.

Kinds (``MemoryConfig.kind``):

``hebbian``
    :math:`W_{sh} \\mathrel{+}= s h^T / \\lVert h\\rVert^2`,
    :math:`W_{hs} \\mathrel{+}= h s^T / \\lVert s\\rVert^2`. The report divides by the norm in the
    rule but by the squared norm in its derivation (eq. 7-8); erratum 8: the squared norm is
    used, so one stored pair is recalled exactly (``normalisation="report"`` gives the uncorrected
    rule, for comparison).
``hebbian-centred``
    Zero-centring with :math:`\\bar h` (erratum 4, :func:`rectified_normal_mean`):
    :math:`W_{sh} \\mathrel{+}= s (h-\\bar h)^T / \\lVert h-\\bar h\\rVert^2`,
    :math:`W_{hs} \\mathrel{+}= (h-\\bar h) s^T / \\lVert s\\rVert^2`, recall
    :math:`h = W_{hs} s + \\bar h` and :math:`s = W_{sh}(h-\\bar h)` (the report's modified recall
    equations). The report normalises by :math:`\\lVert h\\rVert`; the squared norm of the centred
    vector is what makes one pair recall exactly (erratum 8 applied to the centred rule).
``hebbian-reinforced``
    Past-input reinforcement: learn the residual of the current map rather than the raw target,
    :math:`W_{sh} \\mathrel{+}= (s - W_{sh} h) h^T / \\lVert h\\rVert^2`,
    :math:`W_{hs} \\mathrel{+}= (h - W_{hs} s) s^T / \\lVert s\\rVert^2` (the normalised delta rule:
    the newest pair is always recalled exactly). The report's printed formulas put the other
    direction's residual into each update (:math:`U_{sh} = s (h - W_{hs}s)^T/\\lVert h\\rVert`);
    ``reinforcement="literal"`` implements that reading (with squared norms).
``hebbian-centred-reinforced``
    Both: the delta rule on the centred h.
``analytic-pinv``, ``iterative-pinv``
    The pseudoinverse learners, by SVD and by Greville's recursion (OPIUM): see
    :mod:`ratslam2.model.pseudoinverse`, which holds them, their kernels and their references.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import blas as _blas
from scipy.special import ndtr

from ratslam2.model.learner_base import Learner, LearnerBase
from ratslam2.model.pseudoinverse import AnalyticPinvLearner, IterativePinvLearner

__all__ = [
    "KINDS",
    "MemoryConfig",
    "HebbianLearner",
    "make_learner",
    "rectified_normal_mean",
    "hippocampal_mean",
]

KINDS = (
    "hebbian",
    "hebbian-centred",
    "hebbian-reinforced",
    "hebbian-centred-reinforced",
    "analytic-pinv",
    "iterative-pinv",
)
_DTYPES = ("float64", "float32")


# --------------------------------------------------------------------------------------------
# Kernels
# --------------------------------------------------------------------------------------------


def rectified_normal_mean(mu, sigma):
    """Mean of a rectified normal, :math:`E[\\max(0, X)]` for :math:`X \\sim N(\\mu, \\sigma^2)`.

    .. math:: E[\\mathrm{ReLU}(X)] = \\mu\\,\\Phi(\\mu/\\sigma) + \\sigma\\,\\varphi(\\mu/\\sigma)

    with :math:`\\Phi` the standard normal CDF and :math:`\\varphi` its density. erratum 4: the
    report's eq. 22 writes :math:`\\Phi^{-1}` (and an Erf form), both wrong. A threshold is handled
    by shifting the mean, :math:`\\mathrm{ReLU}(X - \\theta)` has mean
    ``rectified_normal_mean(mu - theta, sigma)`` (section 5.2). For the sparse initialisation
    (eq. 14-15) the pre-activation is approximately :math:`N(0, M\\gamma)`, so
    :math:`\\bar h` = ``rectified_normal_mean(-theta, sqrt(M * gamma))`` (an approximation, see
    erratum 2).

    Parameters
    ----------
    mu : float or array_like
        Mean of the normal.
    sigma : float or array_like
        Standard deviation, >= 0 (0 gives ``max(mu, 0)``).
    """
    mu = np.asarray(mu, dtype=float)
    sigma = np.asarray(sigma, dtype=float)
    if np.any(sigma < 0) or not np.all(np.isfinite(sigma)) or not np.all(np.isfinite(mu)):
        raise ValueError("rectified_normal_mean: sigma must be finite and >= 0, mu finite")
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(sigma > 0, mu / np.where(sigma > 0, sigma, 1.0), 0.0)
        value = mu * ndtr(z) + sigma * np.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi)
    value = np.where(sigma > 0, value, np.maximum(mu, 0.0))
    return float(value) if value.ndim == 0 else value


def hippocampal_mean(n_modules: int, theta: float, *, init: str = "sparse", gamma: float = 0.1,
                     mu: float = 0.0, sigma: float = 1.0) -> float:
    r""":math:`\bar h`, the expected activity of one hippocampal cell, for the zero-centred rules.

    The pre-activation of a cell is the sum of one ``W_hg`` entry per module (g is one-hot per
    module): for the ``"sparse"`` init (entries ``N(0,1) Bern(gamma)``) the report approximates it
    by :math:`N(0, M\gamma)` (eq. 14; only approximate, erratum 2); for the ``"mean"`` init
    (entries ``N(mu, sigma^2)``) it is exactly :math:`N(M\mu, M\sigma^2)` (eq. 17). Then
    :math:`\bar h` = :func:`rectified_normal_mean` of that law shifted by ``-theta``
    (section 5.2, erratum 4).
    """
    if init == "sparse":
        return rectified_normal_mean(-theta, math.sqrt(n_modules * gamma))
    if init == "mean":
        return rectified_normal_mean(n_modules * mu - theta, math.sqrt(n_modules) * sigma)
    raise ValueError(f"init must be 'sparse' or 'mean', got {init!r}")


# --------------------------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MemoryConfig:
    """Which hippocampal-sensory learner, and its hyperparameters (section 2.6, Table 1).

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    h_mean : float or None
        :math:`\\bar h`, the expected activity of one hippocampal cell, for the centred kinds
        (required there). Compute it with :func:`rectified_normal_mean` (erratum 4).
    normalisation : {"squared", "report"}
        Hebbian denominators: squared norm (erratum 8, default) or the report's plain norm.
    reinforcement : {"delta", "literal"}
        Reading of past-input reinforcement (see the module docstring).
    rcond : float or None
        Relative singular-value cutoff of ``analytic-pinv`` (None: ``max(shape) * eps``).
    analytic_reading : {"seen", "zero-padded"}
        ``analytic-pinv`` over the pairs seen so far, or the report's zero-padded reading.
    epsilon_hs, epsilon_sh : float
        Table 1's :math:`\\varepsilon` (> 0) for the s -> h and h -> s maps of ``iterative-pinv``:
        initial inhibition :math:`\\Theta_0 = I/\\varepsilon^2` (ridge :math:`\\varepsilon^2`) and,
        with forgetting, the rate :math:`1/\\varepsilon` of Algorithm 4.
    forgetting : bool
        ``iterative-pinv`` with forgetting (Algorithm 4) instead of stationary (Algorithm 1).
    m_hs, m_sh : float
        Table 1's M (> 0) in multiples of the map's number of input neurons
        (n_s for W_hs, n_h for W_sh): the normaliser of the error norm in Algorithm 4.
    dtype : {"float64", "float32"}
        Floating type of the weights and of recall.
    learn_views : bool
        Learn the h -> s map W_sh as well (the report learns both directions; Algorithm 3's
        familiarity test recalls a view from a place with it). False: only W_hs is learned, and
        ``recall_s`` and ``weights_sh`` raise ValueError. The experience-map loop never recalls
        a view, and the n_h x n_h inhibition update of W_sh is most of the cost of a store
        (``docs/findings.md``), so the ``ratslam2`` preset turns it off.
    """

    kind: str = "iterative-pinv"
    h_mean: float | None = None
    normalisation: str = "squared"
    reinforcement: str = "delta"
    rcond: float | None = None
    analytic_reading: str = "seen"
    epsilon_hs: float = 0.1
    epsilon_sh: float = 0.1
    forgetting: bool = False
    m_hs: float = 1.0
    m_sh: float = 1.0
    dtype: str = "float64"
    learn_views: bool = True

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {', '.join(KINDS)}; got {self.kind!r}")
        if self.h_mean is not None and not (math.isfinite(self.h_mean) and self.h_mean >= 0):
            raise ValueError(f"h_mean must be a finite number >= 0, got {self.h_mean!r}")
        if "centred" in self.kind and self.h_mean is None:
            raise ValueError(
                f"h_mean is required for kind {self.kind!r} (use rectified_normal_mean)"
            )
        if self.normalisation not in ("squared", "report"):
            raise ValueError(f"normalisation must be 'squared' or 'report', got {self.normalisation!r}")
        if self.reinforcement not in ("delta", "literal"):
            raise ValueError(f"reinforcement must be 'delta' or 'literal', got {self.reinforcement!r}")
        if self.rcond is not None and not (math.isfinite(self.rcond) and 0 <= self.rcond < 1):
            raise ValueError(f"rcond must be in [0, 1) or None, got {self.rcond!r}")
        if self.analytic_reading not in ("seen", "zero-padded"):
            raise ValueError(
                f"analytic_reading must be 'seen' or 'zero-padded', got {self.analytic_reading!r}"
            )
        for name in ("epsilon_hs", "epsilon_sh", "m_hs", "m_sh"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
        if not isinstance(self.forgetting, bool):
            raise ValueError(f"forgetting must be true or false, got {self.forgetting!r}")
        if self.dtype not in _DTYPES:
            raise ValueError(f"dtype must be one of {', '.join(_DTYPES)}, got {self.dtype!r}")
        if not isinstance(self.learn_views, bool):
            raise ValueError(f"learn_views must be true or false, got {self.learn_views!r}")


# --------------------------------------------------------------------------------------------
# Learners
# --------------------------------------------------------------------------------------------


class HebbianLearner(LearnerBase):
    """The four Hebbian kinds (section 2.6); see the module docstring for the rules."""

    def __init__(self, config: MemoryConfig, n_s: int, n_h: int):
        super().__init__(config, n_s, n_h)
        self._centred = "centred" in config.kind
        self._reinforced = "reinforced" in config.kind
        self._h_offset = self.dtype.type(config.h_mean) if self._centred else 0.0
        # Fortran order: the rank-1 updates are done in place by BLAS ger
        self._w_hs = np.zeros((self.n_h, self.n_s), dtype=self.dtype, order="F")
        self._w_sh = np.zeros((self.n_s, self.n_h), dtype=self.dtype, order="F")
        self._ger = _blas.get_blas_funcs("ger", dtype=self.dtype)

    def _denominator(self, v: np.ndarray) -> float:
        sq = float(v @ v)
        return sq if self.config.normalisation == "squared" else math.sqrt(sq)

    def _learn(self, s: np.ndarray, h: np.ndarray) -> None:
        hc = h - self._h_offset if self._centred else h
        d_h = self._denominator(hc)
        d_s = self._denominator(s)
        # A zero input carries no association (its outer product is zero): skip that direction.
        if self._reinforced and self.config.reinforcement == "delta":
            out_s = s - self._w_sh @ hc  # residual of the map being updated
            out_h = hc - self._w_hs @ s
            upd_sh = (out_s, hc, d_h)
            upd_hs = (out_h, s, d_s)
        elif self._reinforced:  # the report's printed formulas, literally
            res_h = hc - self._w_hs @ s
            res_s = s - self._w_sh @ hc
            upd_sh = (s, res_h, d_h)
            upd_hs = (hc, res_s, d_s)
        else:
            upd_sh = (s, hc, d_h)
            upd_hs = (hc, s, d_s)
        for w, (left, right, d) in ((self._w_sh, upd_sh), (self._w_hs, upd_hs)):
            if w is self._w_sh and not self.learn_views:
                continue
            if d > 0.0:
                self._ger(1.0 / d, left, right, a=w, overwrite_a=1)  # w += left right^T / d


def make_learner(config: MemoryConfig, n_s: int, n_h: int, *, fixed_points=None) -> Learner:
    """Build the learner ``config.kind`` for ``n_s`` sensory and ``n_h`` hippocampal neurons.

    Parameters
    ----------
    config : MemoryConfig
    n_s, n_h : int
        Numbers of sensory and hippocampal neurons (> 0).
    fixed_points : ndarray, shape (n_h, N_patts), optional
        All hippocampal fixed points; only for ``analytic-pinv`` with the zero-padded reading.
    """
    if not isinstance(config, MemoryConfig):
        raise ValueError(f"config must be a MemoryConfig, got {type(config).__name__}")
    if config.kind.startswith("hebbian"):
        learner: LearnerBase = HebbianLearner(config, n_s, n_h)
    elif config.kind == "analytic-pinv":
        return AnalyticPinvLearner(config, n_s, n_h, fixed_points=fixed_points)
    else:
        learner = IterativePinvLearner(config, n_s, n_h)
    if fixed_points is not None:
        raise ValueError("fixed_points is only used by analytic-pinv with analytic_reading 'zero-padded'")
    return learner
