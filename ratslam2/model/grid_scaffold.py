"""The grid-hippocampal scaffold of VectorHaSH, extended to D-dimensional non-square modules.

Report sections 2.1-2.3 and Appendix 5.1, with errata 1-3. The scaffold is a pair of
projections between the grid code ``g`` (:class:`ratslam2.model.grid.GridModules`, length ``N_g``) and
``N_h`` hippocampal cells:

.. math::

    h = \\mathrm{ReLU}(W_{hg} g - \\theta) \\quad (12), \\qquad
    W_{gh} = G H^+ \\;\\text{(pseudoinverse, default)} \\;\\text{or}\\; \\tfrac1N G H^T
    \\;\\text{(Hebbian, VectorHaSH's code default)}

with ``G`` (N_g, N) the one-hot codes of the ``N`` learned patterns (all ``N_patts`` by default)
and ``H = ReLU(W_hg G - theta)`` (N_h, N) their hippocampal states. Recall is
``g -> h -> W_gh h -> denoise`` where :func:`denoise` is module-wise winner-take-all.

``W_hg`` initialisations (section 2.3, Appendix 5.1):

- ``"sparse"`` (VectorHaSH): entries ``N(0, 1) Bern(gamma)``, threshold ``theta`` for a target
  inactive fraction ``psi``: ``theta = sqrt(M gamma) Phi^-1(psi)`` (eq. 15, erratum 1). The normal
  approximation behind it is poor for small ``M gamma`` (erratum 2), so ``calibration="exact"``
  takes ``theta`` from the quantile of the true pre-activation distribution, a binomial mixture
  of normals with an atom at zero.
- ``"mean"``: entries ``N(mu, sigma^2)``, ``theta = 0``, ``mu = -sigma/sqrt(M) Phi^-1(psi)``
  (eq. 19, erratum 3). Here the pre-activation is exactly ``N(M mu, M sigma^2)``, so the closed
  form is already exact.

``psi`` is the fraction of *inactive* cells (the report's convention: psi = 0.9 means 10 % of h
active). The realised active fraction over all learned patterns is measured and kept.

Building ``W_gh`` never forms the dense ``G`` nor all of ``H``: patterns are streamed in chunks;
``G H^T`` is a scatter-add of the columns of ``H`` by module phase (``G`` is one-hot per module),
and ``H^T`` is reduced to its triangular factor ``R`` by a chunked (TSQR) QR decomposition, so

.. math:: W_{gh} = G H^+ = (G H^T)\\, V S^{-2} V^T,\\qquad R = U S V^T

with singular values below ``rcond * s_max`` dropped. This keeps the accuracy of an SVD-based
pseudoinverse (error ~ cond(H) eps, not cond(H)^2 eps as with the normal equations) and does not
break down near ``N_h = N``. ``solver="normal"`` uses the eigendecomposition of ``H H^T``
instead: faster, less accurate for ill-conditioned ``H``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse

from ratslam2.model.grid import GridModules, parse_modules
from ratslam2.model.scaffold_recall import (
    basin_fraction,
    chunk_cells,
    chunk_hidden,
    denoise,
    hippocampal_state,
    iterate,
    recall,
)
from ratslam2.model.scaffold_threshold import (
    mean_active_fraction,
    mu_mean,
    sparse_active_fraction,
    theta_sparse,
    theta_sparse_exact,
)

__all__ = [
    "ScaffoldConfig",
    "Scaffold",
    "ScaffoldStatistics",
    "init_w_hg",
    "scaffold_statistics",
    "pinv_from_statistics",
    "dense_pinv_w_gh",
]


_INITS = ("sparse", "mean")
_CALIBRATIONS = ("closed-form", "exact")
_W_GH = ("pinv", "hebbian")
_SOLVERS = ("qr", "normal")
_DTYPES = ("float64", "float32")


@dataclass(frozen=True)
class ScaffoldConfig:
    """Configuration of a scaffold (report Tables 2 and 3).

    Parameters
    ----------
    modules : tuple of tuple of int, or str
        Grid module sizes lambda (section 2.1), e.g. ``((3, 3, 3), (4, 4, 4))`` or
        ``"3x3x3,4x4x4"``; pairwise coprime per axis.
    n_h : int
        Number of hippocampal cells ``N_h`` (>= 1).
    init : {"sparse", "mean"}
        ``W_hg`` initialisation (section 2.3).
    psi : float
        Target fraction of *inactive* h cells, in (0, 1) (report's ψ; 0.9 in Table 2).
    gamma : float
        Density of the sparse init, in (0, 1] (report's γ; 0.1).
    sigma : float
        Standard deviation of the mean init's entries, > 0 (report's σ).
    calibration : {"closed-form", "exact"}
        ``theta`` (sparse) from eq. 15 or from the exact mixture quantile (erratum 2). For the mean
        init both give eq. 19, which is exact.
    w_gh : {"pinv", "hebbian"}
        ``W_gh = G H^+`` (report) or ``(1/N) G H^T`` (VectorHaSH code default).
    solver : {"qr", "normal"}
        How the pseudoinverse is formed (see the module docstring).
    rcond : float or None
        Relative singular-value cutoff of the pseudoinverse; None: ``eps * max(N, N_h)``.
    chunk : int
        Patterns per chunk while streaming (memory ~ chunk * N_h).
    dtype : {"float64", "float32"}
        Storage and compute type of ``W_hg``, ``W_gh`` and ``h`` (statistics are float64).
    """

    modules: tuple = ((3, 3, 3), (4, 4, 4))
    n_h: int = 400
    init: str = "sparse"
    psi: float = 0.9
    gamma: float = 0.1
    sigma: float = 1.0
    calibration: str = "closed-form"
    w_gh: str = "pinv"
    solver: str = "qr"
    rcond: float | None = None
    chunk: int = 4096
    dtype: str = "float64"

    def __post_init__(self):
        mods = parse_modules(self.modules) if isinstance(self.modules, str) else self.modules
        object.__setattr__(self, "modules", GridModules(mods).sizes)
        if not isinstance(self.n_h, (int, np.integer)) or self.n_h < 1:
            raise ValueError(f"n_h must be an integer >= 1, got {self.n_h!r}")
        for name, allowed in (("init", _INITS), ("calibration", _CALIBRATIONS), ("w_gh", _W_GH),
                              ("solver", _SOLVERS), ("dtype", _DTYPES)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")
        if not 0.0 < self.psi < 1.0:
            raise ValueError(f"psi (inactive fraction) must be in (0, 1), got {self.psi}")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma}")
        if not (self.sigma > 0 and math.isfinite(self.sigma)):
            raise ValueError(f"sigma must be finite and > 0, got {self.sigma}")
        if self.rcond is not None and not 0.0 <= self.rcond < 1.0:
            raise ValueError(f"rcond must be None or in [0, 1), got {self.rcond}")
        if not isinstance(self.chunk, (int, np.integer)) or self.chunk < 1:
            raise ValueError(f"chunk must be an integer >= 1, got {self.chunk!r}")


# --- kernels ------------------------------------------------------------------------------------


def init_w_hg(config: ScaffoldConfig, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """Draw ``W_hg`` (N_h, N_g) and the threshold ``theta`` for ``config`` (section 2.3)."""
    modules = GridModules(config.modules)
    M, shape = modules.n_modules, (config.n_h, modules.n_g)
    if config.init == "sparse":
        w = rng.standard_normal(shape) * (rng.random(shape) < config.gamma)  # eq. 11
        if config.calibration == "exact":
            theta = theta_sparse_exact(M, config.gamma, config.psi)
        else:
            theta = theta_sparse(M, config.gamma, config.psi)
    else:
        w = rng.normal(mu_mean(M, config.sigma, config.psi), config.sigma, shape)  # eq. 16, 19
        theta = 0.0
    return w.astype(config.dtype), float(theta)


def _onehot_sparse(cells: np.ndarray, n_g: int) -> scipy.sparse.csr_matrix:
    c, M = cells.shape
    return scipy.sparse.csr_matrix(
        (np.ones(c * M), (cells.ravel(), np.repeat(np.arange(c), M))), shape=(n_g, c)
    )


@dataclass(frozen=True)
class ScaffoldStatistics:
    """Streamed sufficient statistics of the learned patterns.

    ``GHt`` (N_g, N_h) is ``G H^T``; ``factor`` is ``R`` (k, N_h) with ``R^T R = H H^T``
    (solver "qr") or ``H H^T`` itself (solver "normal"); ``n_patterns`` the N learned;
    ``active_fraction`` the fraction of entries of ``H`` that are > 0.
    """

    GHt: np.ndarray
    factor: np.ndarray
    solver: str
    n_patterns: int
    active_fraction: float


def scaffold_statistics(modules: GridModules, W_hg: np.ndarray, theta: float, patterns=None,
                        solver: str = "qr", chunk: int = 4096) -> ScaffoldStatistics:
    """Stream the patterns in chunks and accumulate ``G H^T`` and ``R`` (or ``H H^T``).

    Parameters
    ----------
    patterns : array_like of int, optional
        Pattern indices (see :meth:`GridModules.pattern_positions`); all ``N_patts`` if None.
    """
    if solver not in _SOLVERS:
        raise ValueError(f"solver must be one of {_SOLVERS}, got {solver!r}")
    n_h = W_hg.shape[0]
    idx_all = np.arange(modules.n_patterns) if patterns is None else np.asarray(patterns, np.int64)
    if idx_all.ndim != 1 or idx_all.size == 0:
        raise ValueError("patterns must be a non-empty 1-D array of pattern indices")
    GHt = np.zeros((modules.n_g, n_h))
    factor = np.zeros((0, n_h)) if solver == "qr" else np.zeros((n_h, n_h))
    n_active = 0
    for start in range(0, idx_all.size, chunk):
        cells = chunk_cells(modules, idx_all[start:start + chunk])
        H = chunk_hidden(W_hg, theta, cells)  # (N_h, c)
        n_active += int(np.count_nonzero(H))
        GHt += _onehot_sparse(cells, modules.n_g) @ H.T
        if solver == "qr":
            factor = np.linalg.qr(np.vstack([factor, H.T]), mode="r")
        else:
            factor += H @ H.T
    return ScaffoldStatistics(GHt, factor, solver, int(idx_all.size), n_active / (idx_all.size * n_h))


def pinv_from_statistics(st: ScaffoldStatistics, rcond: float | None = None) -> np.ndarray:
    """``W_gh = G H^+`` (N_g, N_h) from the streamed statistics (see the module docstring)."""
    n_h = st.GHt.shape[1]
    if rcond is None:
        rcond = np.finfo(float).eps * max(st.n_patterns, n_h)
    if st.solver == "qr":
        _, s, vt = np.linalg.svd(st.factor, full_matrices=False)
        s2 = s**2
        keep = s > rcond * (s[0] if s.size else 0.0)
    else:
        s2, v = np.linalg.eigh(st.factor)
        s2 = np.clip(s2, 0.0, None)[::-1]
        vt = v[:, ::-1].T
        # the eigenvalues are squared singular values: cut at rcond relative to s, i.e. rcond^2,
        # but never below what the squared-condition normal equations can resolve
        cut = max(rcond, math.sqrt(np.finfo(float).eps * n_h))
        keep = np.sqrt(s2) > cut * math.sqrt(s2[0] if s2.size else 0.0)
    vt = vt[keep]
    return ((st.GHt @ vt.T) / s2[keep]) @ vt


def dense_pinv_w_gh(modules: GridModules, W_hg: np.ndarray, theta: float, patterns=None) -> np.ndarray:
    """The textbook construction ``G @ pinv(H)`` with dense G and H: the reference for tests and
    the baseline of the benchmark. Memory ~ (N_g + 3 N_h) N."""
    idx = np.arange(modules.n_patterns) if patterns is None else np.asarray(patterns, np.int64)
    G = modules.grid_state(modules.pattern_positions(idx)).T  # (N_g, N)
    H = hippocampal_state(W_hg.astype(np.float64), theta, G.T).T  # (N_h, N)
    return G @ np.linalg.pinv(H)


@dataclass(frozen=True, eq=False)
class Scaffold:
    """A built scaffold. Make one with :meth:`Scaffold.build`.

    Attributes
    ----------
    config : ScaffoldConfig
    modules : GridModules
    W_hg : numpy.ndarray, shape (N_h, N_g)
    theta : float
    W_gh : numpy.ndarray, shape (N_g, N_h)
    active_fraction : float
        Realised fraction of active h cells over the learned patterns (erratum 2).
    expected_active_fraction : float
        Its exact expectation for the drawn init (mixture / normal law), for comparison with
        ``1 - psi``.
    patterns : numpy.ndarray of int or None
        Learned pattern indices (None: all N_patts).
    build_seconds : float
    """

    config: ScaffoldConfig
    modules: GridModules
    W_hg: np.ndarray
    theta: float
    W_gh: np.ndarray
    active_fraction: float
    expected_active_fraction: float
    patterns: np.ndarray | None
    build_seconds: float

    @classmethod
    def build(cls, config: ScaffoldConfig | None, rng: np.random.Generator, patterns=None) -> "Scaffold":
        """Draw ``W_hg`` with ``rng`` and learn ``W_gh`` over ``patterns`` (default: all)."""
        config = ScaffoldConfig() if config is None else config
        t0 = time.perf_counter()
        modules = GridModules(config.modules)
        W_hg, theta = init_w_hg(config, rng)
        st = scaffold_statistics(modules, W_hg, theta, patterns, config.solver, config.chunk)
        if config.w_gh == "pinv":
            W_gh = pinv_from_statistics(st, config.rcond)
        else:
            W_gh = st.GHt / st.n_patterns
        M = modules.n_modules
        if config.init == "sparse":
            expected = sparse_active_fraction(theta, M, config.gamma)
        else:
            expected = mean_active_fraction(mu_mean(M, config.sigma, config.psi), config.sigma, M)
        pats = None if patterns is None else np.asarray(patterns, dtype=np.int64)
        return cls(config, modules, W_hg, theta, W_gh.astype(config.dtype), st.active_fraction,
                   expected, pats, time.perf_counter() - t0)

    @property
    def n_h(self) -> int:
        return self.W_hg.shape[0]

    def hippocampal(self, g) -> np.ndarray:
        """``h = ReLU(W_hg g - theta)``: g (..., N_g) -> h (..., N_h)."""
        return hippocampal_state(self.W_hg, self.theta, g)

    def grid_from_hippocampal(self, h) -> np.ndarray:
        """``W_gh h``: h (..., N_h) -> g (..., N_g), not denoised."""
        return np.asarray(h, dtype=self.W_gh.dtype) @ self.W_gh.T

    def denoise(self, g) -> np.ndarray:
        """Module-wise winner-take-all to one-hot, (..., N_g)."""
        return denoise(g, self.modules)

    def recall(self, g) -> np.ndarray:
        """One step ``denoise(W_gh h(g))``, (..., N_g)."""
        return self.denoise(self.grid_from_hippocampal(self.hippocampal(g)))

    def iterate(self, g, max_iter: int = 20):
        """Iterate ``g -> denoise(W_gh h(g))`` from ``g`` (any real state) to a fixed point.

        Returns ``(g, converged, n_iter)``: g (..., N_g), converged bool (...), steps taken.
        """
        return iterate(self.modules, self.W_hg, self.theta, self.W_gh, np.asarray(g), max_iter)

    def evaluate(self, patterns=None, l1_threshold: float = 0.02) -> dict[str, float]:
        """:func:`recall` statistics over ``patterns`` (default: the learned ones)."""
        pats = self.patterns if patterns is None else patterns
        return recall(self.modules, self.W_hg, self.theta, self.W_gh, pats, self.config.chunk,
                      l1_threshold)

    def fixed_point_fraction(self, patterns=None) -> float:
        """Fraction of ``patterns`` (default: all N_patts) that are fixed points of the dynamics."""
        pats = np.arange(self.modules.n_patterns) if patterns is None else patterns
        return self.evaluate(pats)["frac_recovered"]

    def basin(self, noise_levels, n_trials: int, rng: np.random.Generator, space: str = "g",
              max_iter: int = 20) -> np.ndarray:
        """:func:`basin_fraction` of this scaffold."""
        return basin_fraction(self.modules, self.W_hg, self.theta, self.W_gh, noise_levels,
                              n_trials, rng, space, max_iter)
