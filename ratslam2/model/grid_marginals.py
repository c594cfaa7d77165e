"""Kernels on grid-module states: the Chinese remainder, marginals, circular means, eq. 10.

- :func:`crt_combine`: the Chinese-remainder inverse of per-module residues;
- :func:`axis_marginals`, :func:`module_marginals`: a module state's marginal along an axis;
- :func:`full_range_marginal`: the marginal over the full range ``R`` of one axis, the product
  of the modules' marginals at each position's phases (erratum 7);
- :func:`circular_mean_cells`, :func:`circular_window_mass`: a marginal's circular mean on its
  circle and the mass within ``k`` cells of a point (erratum 6);
- :func:`min_window_mass`: eq. 10's certainty of a set of marginals, the smallest mass within
  ``k`` cells of its circular mean;
- :func:`crt_mean`: a continuous Chinese-remainder decode from sub-cell phases (ours).

Everything here is pure.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

__all__ = [
    "crt_combine",
    "axis_marginals",
    "module_marginals",
    "full_range_marginal",
    "circular_mean_cells",
    "circular_window_mass",
    "min_window_mass",
    "crt_mean",
]


def crt_combine(residues, moduli) -> np.ndarray:
    """Chinese-remainder inverse: the ``x in [0, prod(moduli))`` with ``x = r_m (mod n_m)``.

    Parameters
    ----------
    residues : array_like of int, shape (..., M)
        Residues ``r_m`` (any integers; reduced modulo ``n_m``).
    moduli : sequence of int, length M
        Pairwise coprime moduli ``n_m``.

    Returns
    -------
    numpy.ndarray of int64, shape (...)
    """
    residues = np.asarray(residues, dtype=np.int64)
    moduli = [int(n) for n in moduli]
    total = math.prod(moduli)
    x = np.zeros(residues.shape[:-1], dtype=np.int64)
    for m, n in enumerate(moduli):
        rest = total // n
        coef = (rest * pow(rest, -1, n)) % total  # = 1 mod n, = 0 mod every other modulus
        # products stay below total**2; fine for int64 ranges up to ~3e9
        x = (x + (np.mod(residues[..., m], n) * coef) % total) % total
    return x


def axis_marginals(state: np.ndarray, dims: int, axis: int) -> np.ndarray:
    """Normalised marginal of a module state (..., *shape) along one of its ``dims`` axes.

    Returns shape (..., shape[axis]) summing to 1 (NaN for an all-zero state).
    """
    state = np.asarray(state, dtype=float)
    lead = state.ndim - dims
    others = tuple(lead + d for d in range(dims) if d != axis)
    p = state.sum(axis=others) if others else state
    total = p.sum(axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return p / total


def module_marginals(state: np.ndarray, total: float | None = None) -> tuple[np.ndarray, ...]:
    """The x, y and theta marginals of one 3-D module state, each divided by ``total``.

    ``total`` defaults to the state's mass, so each marginal sums to one. Shapes
    ``(lambda_x,)``, ``(lambda_y,)``, ``(lambda_theta,)``.
    """
    if total is None:
        total = state.sum()
    sx = state.sum(axis=2)
    return sx.sum(axis=1) / total, sx.sum(axis=0) / total, state.sum(axis=(0, 1)) / total


def full_range_marginal(module_marginals, index=None) -> np.ndarray:
    """erratum 7: ``p(k) ∝ prod_m p_m[k mod lambda_m]`` for ``k in [0, prod lambda_m)``, normalised.

    Parameters
    ----------
    module_marginals : sequence of arrays, shape (..., lambda_m)
        Per-module marginals along one axis (pairwise coprime ``lambda_m``).
    index : sequence of int arrays, optional
        ``k mod lambda_m`` per module (:attr:`GridModules.crt_indices` of the axis); computed
        when omitted.

    Returns
    -------
    numpy.ndarray, shape (..., prod lambda_m)
    """
    lams = [np.shape(p)[-1] for p in module_marginals]
    if index is None:
        k = np.arange(math.prod(lams))
        index = [k % lam for lam in lams]
    p = None
    for pm, idx in zip(module_marginals, index):
        term = np.asarray(pm, dtype=float)[..., idx]
        p = term if p is None else p * term
    total = p.sum(axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return p / total


@lru_cache(maxsize=64)
def _phasors(period: int) -> np.ndarray:
    """``exp(2 pi i k / period)`` for ``k = 0 .. period - 1`` (read-only, cached)."""
    out = np.exp(1j * (2.0 * np.pi * np.arange(period) / period))
    out.flags.writeable = False
    return out


def circular_mean_cells(p, period: int) -> np.ndarray:
    """Circular mean cell of a distribution over ``period`` cells on a circle (erratum 6).

    .. math:: m_1 = \\sum_k p_k e^{2\\pi i k/\\lambda},\\quad
              \\mu = \\frac{\\lambda}{2\\pi}\\operatorname{Arg}(m_1) \\bmod \\lambda

    ``p`` has shape (..., period); returns shape (...) in ``[0, period)`` (0 for ``m_1 = 0``).
    """
    p = np.asarray(p, dtype=float)
    m1 = p @ _phasors(int(period))
    mu = np.mod(period / (2.0 * np.pi) * np.angle(m1), period)
    return np.where(mu >= period, 0.0, mu)  # mod can round up to period itself


def circular_window_mass(p, mu, k: float) -> np.ndarray:
    """Mass of the cells ``i`` with circular distance ``|i - mu| <= k`` (the set of eq. 10).

    ``p`` (..., period), ``mu`` broadcastable to (...); returns (...).
    """
    p = np.asarray(p, dtype=float)
    period = p.shape[-1]
    i = np.arange(period)
    diff = np.mod(i - np.asarray(mu, dtype=float)[..., None] + period / 2.0, period) - period / 2.0
    inside = np.abs(diff) <= k + 1e-12
    return np.sum(np.where(inside, p, 0.0), axis=-1)


def min_window_mass(marginals, k: float) -> float:
    """Eq. 10 over a set of marginals: the smallest mass within ``k`` cells of its circular mean.

    ``marginals`` is a sequence of 1-D distributions (each module's normalised marginal along
    each axis); each is read on its circle (:func:`circular_mean_cells`,
    :func:`circular_window_mass`, erratum 6). Marginals of equal length are evaluated together.
    """
    groups: dict[int, list[np.ndarray]] = {}
    for p in marginals:
        groups.setdefault(np.shape(p)[-1], []).append(p)
    worst = 1.0
    for n, ps in groups.items():
        p = np.stack(ps)
        worst = min(worst, float(circular_window_mass(p, circular_mean_cells(p, n), k).min()))
    return worst


def crt_mean(phases, moduli) -> float:
    """Continuous Chinese-remainder decode of one axis from per-module sub-cell phases.

    Module ``m`` says the position is ``mu_m`` modulo ``lambda_m`` (a phase in ``[0, lambda_m)``,
    e.g. its local mean). For every integer candidate ``k`` of the full range ``[0, R)`` the
    position each module implies near ``k`` is ``c_m(k) = k + wrap(mu_m - k, lambda_m)``; the
    candidate whose modules agree best (smallest spread of ``c_m(k)``) wins and the decode is the
    mean of its ``c_m(k)``, modulo ``R``. Unlike the peak of the product marginal (erratum 7),
    this is not fooled by the ghost modes that two-cell module states create in the product:
    ``(0.5, 0.5)`` in every module makes four equal peaks, only one of which the modules agree on.
    """
    lams = np.asarray(moduli, dtype=float)
    mus = np.asarray(phases, dtype=float)
    total = int(np.prod(lams))
    k = np.arange(total, dtype=float)[:, None]
    c = k + (mus[None, :] - k + lams / 2.0) % lams - lams / 2.0  # (R, M)
    spread = c.max(axis=1) - c.min(axis=1)
    best = int(np.argmin(spread))
    return float(np.mean(c[best]) % total)
