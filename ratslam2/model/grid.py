"""Grid-module geometry: module sizes, the Chinese-remainder code, and continuous module states.

A grid code is ``M`` modules, each a periodic lattice of ``lambda^(m) = (lambda_1, ..., lambda_D)``
cells over ``D`` axes (report section 2.1: ``D = 3`` for ``(x, y, theta)``, non-square sizes
allowed). Along each axis the module periods are pairwise coprime, so a position
``x in [0, R_d)`` with ``R_d = prod_m lambda_d^(m)`` is coded without ambiguity by its phases
``x mod lambda_d^(m)`` (Chinese remainder theorem), and there are ``N_patts = prod_d R_d`` codes.

The grid state ``g`` (eq. 1) concatenates the flattened (C order) one-hot state of every module;
its length is ``N_g = sum_m prod_d lambda_d^(m)``.

Continuous states (section 2.2): a module state is a non-negative array of the module's shape,
read as a distribution over its cells. :class:`GridModules` reads its marginal over the full
range (erratum 7), circular means (erratum 6) and the window mass of eq. 10 with the kernels of
:mod:`ratslam2.model.grid_marginals`.

Everything here is pure: functions and a frozen dataclass, no randomness.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ratslam2.model.grid_marginals import (
    axis_marginals,
    circular_mean_cells,
    circular_window_mass,
    crt_combine,
    full_range_marginal,
)

__all__ = ["GridModules", "parse_modules"]


def parse_modules(text: str) -> tuple[tuple[int, ...], ...]:
    """Parse ``"3x3x3,4x4x4"`` into ``((3, 3, 3), (4, 4, 4))`` (no validation of coprimality)."""
    try:
        sizes = tuple(tuple(int(v) for v in part.strip().split("x")) for part in text.split(","))
    except ValueError:
        raise ValueError(
            f"modules must look like '3x3x3,4x4x4' (sizes joined by 'x', modules by ','), got {text!r}"
        ) from None
    return sizes


@dataclass(frozen=True)
class GridModules:
    """``M`` grid modules of dimension ``D`` with per-axis pairwise coprime sizes.

    Parameters
    ----------
    sizes : tuple of tuple of int
        ``sizes[m][d] = lambda_d^(m)``, the number of cells of module ``m`` along axis ``d``; every
        module has the same number of axes ``D`` (1, 2, 3, ...) and every size is >= 1. Along each
        axis the sizes of the modules must be pairwise coprime.

    Attributes
    ----------
    n_modules : int
        ``M``.
    dims : int
        ``D``.
    module_sizes : tuple of int
        Cells per module, ``prod_d lambda_d^(m)``.
    n_g : int
        ``N_g = sum_m prod_d lambda_d^(m)``, the length of ``g``.
    n_patterns : int
        ``N_patts = prod_m prod_d lambda_d^(m)``.
    ranges : tuple of int
        Per-axis full range ``R_d = prod_m lambda_d^(m)``.
    slices : tuple of slice
        Where module ``m`` lies in ``g``.
    offsets : numpy.ndarray of int, shape (M,)
        Start of each module in ``g``.
    """

    sizes: tuple[tuple[int, ...], ...]

    def __post_init__(self):
        try:
            sizes = tuple(tuple(int(v) for v in module) for module in self.sizes)
        except TypeError:
            raise ValueError(
                f"sizes must be a sequence of per-module size tuples, got {self.sizes!r}"
            ) from None
        if len(sizes) == 0:
            raise ValueError("sizes must hold at least one module")
        dims = {len(s) for s in sizes}
        if len(dims) != 1 or 0 in dims:
            raise ValueError(
                f"sizes: every module needs the same number (>= 1) of axes, got {sizes!r}"
            )
        for m, module in enumerate(sizes):
            for d, lam in enumerate(module):
                if lam < 1:
                    raise ValueError(f"sizes: module {m} axis {d} has {lam} cells; need >= 1")
        D = len(sizes[0])
        for d in range(D):
            for a in range(len(sizes)):
                for b in range(a + 1, len(sizes)):
                    la, lb = sizes[a][d], sizes[b][d]
                    if math.gcd(la, lb) != 1:
                        raise ValueError(
                            f"sizes: axis {d} sizes must be pairwise coprime across modules; "
                            f"modules {a} and {b} have {la} and {lb} (gcd {math.gcd(la, lb)})"
                        )
        object.__setattr__(self, "sizes", sizes)

    # --- sizes -------------------------------------------------------------------------------
    @property
    def n_modules(self) -> int:
        return len(self.sizes)

    @property
    def dims(self) -> int:
        return len(self.sizes[0])

    @property
    def module_sizes(self) -> tuple[int, ...]:
        return tuple(math.prod(s) for s in self.sizes)

    @property
    def n_g(self) -> int:
        return sum(self.module_sizes)

    @property
    def n_patterns(self) -> int:
        return math.prod(self.module_sizes)

    @property
    def ranges(self) -> tuple[int, ...]:
        return tuple(math.prod(s[d] for s in self.sizes) for d in range(self.dims))

    @cached_property
    def offsets(self) -> np.ndarray:
        return np.concatenate([[0], np.cumsum(self.module_sizes)[:-1]]).astype(np.int64)

    @cached_property
    def crt_indices(self) -> tuple[tuple[np.ndarray, ...], ...]:
        """``crt_indices[d][m] = k mod lambda_d^(m)`` for ``k in [0, R_d)``: the gather of
        :func:`full_range_marginal`, precomputed once per module set."""
        return tuple(tuple(np.arange(r) % s[d] for s in self.sizes) for d, r in enumerate(self.ranges))

    @property
    def slices(self) -> tuple[slice, ...]:
        return tuple(slice(int(o), int(o) + n) for o, n in zip(self.offsets, self.module_sizes))

    def axis_sizes(self, axis: int) -> tuple[int, ...]:
        """``(lambda_axis^(1), ..., lambda_axis^(M))``."""
        self._check_axis(axis)
        return tuple(s[axis] for s in self.sizes)

    def label(self) -> str:
        """``"3x3x3,4x4x4"``."""
        return ",".join("x".join(str(v) for v in s) for s in self.sizes)

    def _check_axis(self, axis: int) -> None:
        if not 0 <= int(axis) < self.dims:
            raise ValueError(f"axis must be in [0, {self.dims}), got {axis}")

    # --- the code: positions, phases, grid states ----------------------------------------------
    def _positions(self, position) -> np.ndarray:
        p = np.asarray(position)
        if not np.issubdtype(p.dtype, np.integer):
            if not np.all(np.isfinite(p)) or not np.all(p == np.round(p)):
                raise ValueError("position must hold integers (grid cells)")
            p = p.astype(np.int64)
        if p.ndim == 0 or p.shape[-1] != self.dims:
            raise ValueError(f"position must have a last axis of length {self.dims}, got {p.shape}")
        return p.astype(np.int64)

    def phases(self, position) -> list[np.ndarray]:
        """Per-module phases ``x mod lambda^(m)`` of integer position(s).

        Parameters
        ----------
        position : array_like of int, shape (..., D)
            Positions in grid cells (any integers; they wrap with period ``ranges``).

        Returns
        -------
        list of M arrays of int64, each shape (..., D)
        """
        p = self._positions(position)
        return [np.mod(p, np.asarray(s, dtype=np.int64)) for s in self.sizes]

    def position_from_phases(self, phases) -> np.ndarray:
        """Chinese-remainder inverse of :meth:`phases`.

        Parameters
        ----------
        phases : sequence of M arrays of int, each shape (..., D)

        Returns
        -------
        numpy.ndarray of int64, shape (..., D), each axis in ``[0, R_d)``
        """
        if len(phases) != self.n_modules:
            raise ValueError(f"phases must hold {self.n_modules} module phases, got {len(phases)}")
        stacked = np.stack([np.asarray(p, dtype=np.int64) for p in phases], axis=-1)  # (..., D, M)
        if stacked.shape[-2] != self.dims:
            raise ValueError(f"each phase must have a last axis of length {self.dims}")
        return np.stack(
            [crt_combine(stacked[..., d, :], self.axis_sizes(d)) for d in range(self.dims)], axis=-1
        )

    def active_cells(self, position) -> np.ndarray:
        """Indices into ``g`` of the active cell of every module, shape (..., M)."""
        cols = [
            np.ravel_multi_index(tuple(np.moveaxis(ph, -1, 0)), s) + off
            for ph, s, off in zip(self.phases(position), self.sizes, self.offsets)
        ]
        return np.stack(cols, axis=-1).astype(np.int64)

    def pattern_positions(self, index) -> np.ndarray:
        """Positions of pattern index(es) ``0 .. N_patts-1`` (C order over ``ranges``), (..., D)."""
        idx = np.asarray(index, dtype=np.int64)
        if np.any(idx < 0) or np.any(idx >= self.n_patterns):
            raise ValueError(f"pattern index must be in [0, {self.n_patterns})")
        return np.stack(np.unravel_index(idx, self.ranges), axis=-1).astype(np.int64)

    def pattern_index(self, position) -> np.ndarray:
        """Inverse of :meth:`pattern_positions` (positions wrapped into ``ranges``), shape (...)."""
        p = np.mod(self._positions(position), np.asarray(self.ranges, dtype=np.int64))
        return np.ravel_multi_index(tuple(np.moveaxis(p, -1, 0)), self.ranges).astype(np.int64)

    def grid_state(self, position, dtype=np.float64) -> np.ndarray:
        """Concatenated one-hot module states ``g`` (eq. 1) of integer position(s), (..., N_g)."""
        cells = self.active_cells(position)
        g = np.zeros(cells.shape[:-1] + (self.n_g,), dtype=dtype)
        np.put_along_axis(g, cells, 1, axis=-1)
        return g

    def split(self, g) -> list[np.ndarray]:
        """Split ``g`` of shape (..., N_g) into M arrays of shape (..., *lambda^(m)) (views)."""
        g = np.asarray(g)
        if g.ndim == 0 or g.shape[-1] != self.n_g:
            raise ValueError(f"g must have a last axis of length N_g={self.n_g}, got {g.shape}")
        lead = g.shape[:-1]
        return [g[..., sl].reshape(lead + tuple(s)) for sl, s in zip(self.slices, self.sizes)]

    def flatten(self, states) -> np.ndarray:
        """Inverse of :meth:`split`: M arrays of shape (..., *lambda^(m)) to ``g`` (..., N_g)."""
        if len(states) != self.n_modules:
            raise ValueError(f"states must hold {self.n_modules} module states, got {len(states)}")
        parts = []
        for st, s in zip(states, self.sizes):
            st = np.asarray(st)
            if st.shape[st.ndim - self.dims:] != tuple(s):
                raise ValueError(f"module state of shape {st.shape} does not end with {s}")
            parts.append(st.reshape(st.shape[: st.ndim - self.dims] + (-1,)))
        return np.concatenate(parts, axis=-1)

    def module_phases_of(self, g) -> list[np.ndarray]:
        """Phase (cell coordinates) of the largest cell of every module of ``g``; (..., D) each."""
        out = []
        for part, s in zip(np.split(np.asarray(g), np.cumsum(self.module_sizes)[:-1], axis=-1), self.sizes):
            flat = np.argmax(part, axis=-1)
            out.append(np.stack(np.unravel_index(flat, s), axis=-1).astype(np.int64))
        return out

    def decode_grid_state(self, g) -> np.ndarray:
        """Position (..., D) coded by ``g``: per-module argmax, then the Chinese remainder."""
        return self.position_from_phases(self.module_phases_of(g))

    # --- continuous states (section 2.2) --------------------------------------------------------
    def _module_axis_marginals(self, states, axis: int) -> list[np.ndarray]:
        self._check_axis(axis)
        if len(states) != self.n_modules:
            raise ValueError(f"states must hold {self.n_modules} module states, got {len(states)}")
        out = []
        for st, s in zip(states, self.sizes):
            st = np.asarray(st, dtype=float)
            if st.shape[st.ndim - self.dims:] != tuple(s):
                raise ValueError(f"module state of shape {st.shape} does not end with {s}")
            out.append(axis_marginals(st, self.dims, axis))
        return out

    def marginal(self, states, axis: int) -> np.ndarray:
        """Marginal over the full range of one axis (section 2.2, erratum 7).

        .. math:: p(x = k) \\propto \\prod_m p^{(m)}(x = k \\bmod \\lambda_x^{(m)}),\\;
                  k \\in [0, R_x)

        Parameters
        ----------
        states : sequence of M arrays, each shape (..., *lambda^(m))
            Non-negative module states (need not be normalised).
        axis : int

        Returns
        -------
        numpy.ndarray, shape (..., R_axis), summing to 1 over the last axis (NaN where the
        modules' marginals share no support).
        """
        return full_range_marginal(self._module_axis_marginals(states, axis))

    def circular_mean(self, state, axis: int, module: int | None = None) -> np.ndarray:
        """Mean cell of a module state along ``axis`` (erratum 6), in ``[0, lambda)``.

        ``state`` is one module's state (..., *lambda^(m)); ``module`` says which (inferred from
        the shape when omitted and unique). Returns shape (...).
        """
        self._check_axis(axis)
        state = np.asarray(state, dtype=float)
        s = self._module_shape(state, module)
        return circular_mean_cells(axis_marginals(state, self.dims, axis), s[axis])

    def certainty_bound(self, state, axis: int, k: float, module: int | None = None) -> np.ndarray:
        """Eq. 10: mass of the cells farther than ``k`` cells (circularly) from the circular mean.

        .. math:: P(|X - \\mu| > k) \\le \\sum_{i \\notin \\{\\lceil\\mu-k\\rceil, \\dots,
                  \\lfloor\\mu+k\\rfloor\\}} P(X = i)

        Returns shape (...); the certainty of the belief is ``1 - certainty_bound``.
        """
        self._check_axis(axis)
        state = np.asarray(state, dtype=float)
        s = self._module_shape(state, module)
        p = axis_marginals(state, self.dims, axis)
        mu = circular_mean_cells(p, s[axis])
        return 1.0 - circular_window_mass(p, mu, k)

    def window_mass(self, state, axis: int, k: float, module: int | None = None) -> np.ndarray:
        """``1 - certainty_bound``: the mass within ``k`` cells of the circular mean."""
        return 1.0 - self.certainty_bound(state, axis, k, module)

    def decode(self, states, method: str = "argmax") -> np.ndarray:
        """Full-range position (..., D) from module states, axis by axis.

        ``method="argmax"``: the argmax of the full-range marginal (MAP cell, integer-valued).
        ``method="circular"``: the circular mean of the full-range marginal on the circle of
        ``R_d`` cells (continuous, in ``[0, R_d)``; good for unimodal beliefs only).
        """
        if method not in ("argmax", "circular"):
            raise ValueError(f"method must be 'argmax' or 'circular', got {method!r}")
        cols = []
        for d in range(self.dims):
            p = self.marginal(states, d)
            if method == "argmax":
                cols.append(np.argmax(p, axis=-1).astype(float))
            else:
                cols.append(circular_mean_cells(p, self.ranges[d]))
        return np.stack(cols, axis=-1)

    def _module_shape(self, state: np.ndarray, module: int | None) -> tuple[int, ...]:
        tail = state.shape[state.ndim - self.dims:]
        if module is None:
            matches = [s for s in self.sizes if tuple(s) == tail]
            if not matches:
                raise ValueError(f"state of shape {state.shape} matches no module {self.sizes}")
            return matches[0]  # coprime sizes make equal shapes impossible (unless all 1)
        if not 0 <= module < self.n_modules:
            raise ValueError(f"module must be in [0, {self.n_modules}), got {module}")
        if tail != tuple(self.sizes[module]):
            raise ValueError(f"state of shape {state.shape} is not module {module} {self.sizes[module]}")
        return self.sizes[module]


# --- pure kernels -----------------------------------------------------------------------------
