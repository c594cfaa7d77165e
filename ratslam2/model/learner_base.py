"""What every hippocampal-sensory learner offers, and the validation and recall they share.

:class:`Learner` is the protocol (the RatSLAM 2.0 loops rely on it); :class:`LearnerBase` holds
the shape and finiteness checks, the dtype and the batched linear recall of every learner. The
learning rules are in :mod:`ratslam2.model.memory` (Hebbian) and :mod:`ratslam2.model.pseudoinverse`.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Learner", "LearnerBase"]


@runtime_checkable
class Learner(Protocol):
    """What every hippocampal-sensory learner offers (the RatSLAM 2.0 estimator relies on it)."""

    n_s: int
    n_h: int
    n_stored: int

    def learn(self, s, h) -> None:
        """Associate sensory vector ``s`` (n_s,) with hippocampal state ``h`` (n_h,)."""

    def recall_h(self, s) -> np.ndarray:
        """Hippocampal state(s) for sensory vector(s) ``s`` (..., n_s) -> (..., n_h)."""

    def recall_s(self, h) -> np.ndarray:
        """Sensory vector(s) for hippocampal state(s) ``h`` (..., n_h) -> (..., n_s)."""


class LearnerBase:
    """Shared validation, dtype handling and batched recall; subclasses implement the rule.

    ``config`` is a :class:`ratslam2.model.memory.MemoryConfig`.
    """

    def __init__(self, config, n_s: int, n_h: int):
        for name, n in (("n_s", n_s), ("n_h", n_h)):
            if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
                raise ValueError(f"{name} must be a positive integer, got {n!r}")
        self.config = config
        self.n_s = int(n_s)
        self.n_h = int(n_h)
        self.n_stored = 0
        self.dtype = np.dtype(config.dtype)
        self.learn_views = bool(config.learn_views)

    def _check_views(self) -> None:
        if not self.learn_views:
            raise ValueError("memory.learn_views is false: W_sh is not learned, so no view can be "
                             "recalled from a hippocampal state")

    # -- validation ----------------------------------------------------------------------
    def _vector(self, name: str, x, n: int) -> np.ndarray:
        a = np.asarray(x)
        if a.shape != (n,):
            raise ValueError(f"{name} must have shape ({n},), got {a.shape}")
        return self._finite(name, a)

    def _batch(self, name: str, x, n: int) -> np.ndarray:
        a = np.asarray(x)
        if a.ndim < 1 or a.shape[-1] != n:
            raise ValueError(f"{name} must have shape (..., {n}), got {a.shape}")
        return self._finite(name, a)

    def _finite(self, name: str, a: np.ndarray) -> np.ndarray:
        if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)
                or a.dtype == bool):
            raise ValueError(f"{name} must be numeric, got dtype {a.dtype}")
        a = a.astype(self.dtype, copy=False)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} contains NaN or infinite values")
        return a

    @property
    def weights_hs(self) -> np.ndarray:
        """W_hs, shape (n_h, n_s) (read-only view)."""
        v = self._w_hs.view()
        v.flags.writeable = False
        return v

    @property
    def weights_sh(self) -> np.ndarray:
        """W_sh, shape (n_s, n_h) (read-only view)."""
        self._check_views()
        v = self._w_sh.view()
        v.flags.writeable = False
        return v

    # -- public API ----------------------------------------------------------------------
    def learn(self, s, h) -> None:
        """Associate ``s`` (n_s,) with ``h`` (n_h,); ValueError on a bad shape or a NaN."""
        s = self._vector("s", s, self.n_s)
        h = self._vector("h", h, self.n_h)
        self._learn(s, h)
        self.n_stored += 1

    def learn_sequence(self, s, h) -> None:
        """Learn pairs ``s[i], h[i]`` one by one, in order (shapes (k, n_s) and (k, n_h))."""
        s = np.asarray(s)
        h = np.asarray(h)
        if s.ndim != 2 or h.ndim != 2 or s.shape[0] != h.shape[0]:
            raise ValueError(f"s and h must be (k, n_s) and (k, n_h), got {s.shape} and {h.shape}")
        for si, hi in zip(s, h):
            self.learn(si, hi)

    def recall_h(self, s) -> np.ndarray:
        """Recall h from s: (..., n_s) -> (..., n_h) (linear; centred kinds add h-bar)."""
        s = self._batch("s", s, self.n_s)
        return s @ self.weights_hs.T + self._h_offset

    def recall_s(self, h) -> np.ndarray:
        """Recall s from h: (..., n_h) -> (..., n_s) (centred kinds subtract h-bar first)."""
        h = self._batch("h", h, self.n_h)
        return (h - self._h_offset) @ self.weights_sh.T

    _h_offset = 0.0

    def __repr__(self) -> str:
        return f"{type(self).__name__}(kind={self.config.kind!r}, n_s={self.n_s}, n_h={self.n_h}, n_stored={self.n_stored})"
