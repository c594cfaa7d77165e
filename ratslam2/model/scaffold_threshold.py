"""The threshold of the scaffold's hippocampal layer for a target sparsity (Appendix 5.1).

Closed forms of eq. 15 (``"sparse"`` init, erratum 1) and eq. 19 (``"mean"`` init, erratum 3),
the exact quantile of the sparse init's pre-activation (a binomial mixture of normals with an
atom at zero; erratum 2) and the active fractions each threshold gives. ``psi`` is the fraction
of *inactive* cells. Everything here is pure.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize, stats

__all__ = ["theta_sparse", "mu_mean", "theta_sparse_exact", "sparse_active_fraction", "mean_active_fraction"]


def theta_sparse(n_modules: int, gamma: float, psi: float) -> float:
    """Threshold for inactive fraction ``psi`` under the normal approximation (eq. 15).

    erratum 1: ``theta = sqrt(M gamma) Phi^-1(psi)``; the report's "or" form with Erf is
    ``Phi(psi)``, not its inverse.
    """
    return float(math.sqrt(n_modules * gamma) * stats.norm.ppf(psi))


def mu_mean(n_modules: int, sigma: float, psi: float) -> float:
    """Mean of ``W_hg`` entries for inactive fraction ``psi`` with ``theta = 0`` (eq. 19).

    erratum 3: ``mu = -sigma / sqrt(M) Phi^-1(psi)``; the report's Erf form is wrong like eq. 15's.
    """
    return float(-sigma / math.sqrt(n_modules) * stats.norm.ppf(psi))


def _sparse_cdf(theta: float, n_modules: int, gamma: float) -> float:
    """``P(a <= theta)`` for ``a`` a sum of ``M`` iid ``N(0,1) Bern(gamma)`` (erratum 2)."""
    k = np.arange(n_modules + 1)
    w = stats.binom.pmf(k, n_modules, gamma)
    with np.errstate(divide="ignore", invalid="ignore"):
        cont = stats.norm.cdf(theta / np.sqrt(k[1:]))
    return float(w[0] * (theta >= 0) + np.sum(w[1:] * cont))


def sparse_active_fraction(theta: float, n_modules: int, gamma: float) -> float:
    """Expected fraction of active h cells, ``P(a > theta)``, for the sparse init (exact)."""
    return 1.0 - _sparse_cdf(theta, n_modules, gamma)


def mean_active_fraction(mu: float, sigma: float, n_modules: int) -> float:
    """Expected fraction of active h cells for the nonzero-mean init (exact, eq. 17)."""
    return float(stats.norm.sf(0.0, loc=n_modules * mu, scale=math.sqrt(n_modules) * sigma))


def theta_sparse_exact(n_modules: int, gamma: float, psi: float) -> float:
    """Threshold from the ``psi``-quantile of the true pre-activation distribution (erratum 2).

    The pre-activation ``a = sum_m W_{i j_m}`` is a binomial mixture of ``N(0, k)``, ``k = 0..M``,
    with an atom of mass ``(1-gamma)^M`` at 0. Returns the smallest ``theta`` with
    ``P(a <= theta) >= psi``; when ``psi`` falls inside the atom this is ``theta = 0``, and the
    realised inactive fraction is then ``P(a <= 0) >= psi`` (the closest attainable).
    """
    below0 = _sparse_cdf(-1e-300, n_modules, gamma)  # P(a < 0)
    at0 = _sparse_cdf(0.0, n_modules, gamma)  # P(a <= 0)
    if below0 < psi <= at0:
        return 0.0
    f = lambda t: _sparse_cdf(t, n_modules, gamma) - psi  # noqa: E731
    if psi > at0:
        hi = 1.0
        while f(hi) < 0:
            hi *= 2.0
        return float(optimize.brentq(f, 0.0, hi, xtol=1e-14, rtol=1e-14))
    lo = -1.0
    while f(lo) > 0:
        lo *= 2.0
    return float(optimize.brentq(f, lo, -1e-300, xtol=1e-14, rtol=1e-14))


# --- configuration ------------------------------------------------------------------------------
