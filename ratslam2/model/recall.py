"""Sensory vector -> memory -> place: recalling where a view was stored, and storing views.

A step's readings become a sensory vector ``s`` (a sense: :mod:`ratslam2.model.sense`). Recall (Algorithm 3):
the hippocampal-sensory memory gives ``h_bar = W_hs s`` and the scaffold the grid state
``g_bar = ReLU(W_gh h_bar)``. Its *place* is, by ``recall.place``, the module-wise
winner-take-all with the Chinese remainder (Algorithm 3's DENOISE) or the peak of each axis's
full-range marginal (erratum 7). The *familiarity* of the view is the cosine similarity of ``s``
and the view ``s* = W_sh ReLU(W_hg g* - theta)`` recalled back from the clean code ``g*`` of that
place, both taken relative to the running mean of the views seen so far (ours: close to 1 for a
view stored at the place it recalls, near 0 for a new one; ``docs/findings.md``).

Storing (Algorithm 5): the grid state ``g`` of the belief, hard (module-wise argmax, the
scaffold's DENOISE) or soft (the belief itself), gives ``h = ReLU(W_hg g - theta)``, which the
learner associates with ``s``.

The grid loop ignores a recalled place that is the robot's own wake (:class:`WakeLabels`). The
scaffold is drawn once per (configuration, seed) and shared read-only between estimators
(:func:`scaffold_for`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ratslam2.model.grid_frame import GridFrame
from ratslam2.model.grid_scaffold import Scaffold, ScaffoldConfig
from ratslam2.model.memory import MemoryConfig, make_learner

__all__ = ["Recollection", "Recall", "WakeLabels", "scaffold_for"]

_SCAFFOLDS: dict = {}
_SCAFFOLDS_KEPT = 4


def scaffold_for(config: ScaffoldConfig, seed: np.random.SeedSequence) -> Scaffold:
    """The scaffold drawn from ``seed``, built once per (config, seed) and shared read-only.

    Building one streams all ``N_patts`` patterns through a QR (seconds for Table 3); a sweep
    resets many estimators with the same seed and scaffold. The scaffold is immutable (its
    arrays are made read-only) and a deterministic function of (config, seed), so sharing it
    changes no result. The four most recently used are kept.
    """
    key = (config, tuple(np.atleast_1d(seed.entropy).tolist()) if seed.entropy is not None else None,
           tuple(seed.spawn_key), seed.pool_size)
    hit = _SCAFFOLDS.pop(key, None)
    if hit is None:
        hit = Scaffold.build(config, np.random.default_rng(seed))
        for array in (hit.W_hg, hit.W_gh):
            array.flags.writeable = False
    _SCAFFOLDS[key] = hit  # most recently used last
    while len(_SCAFFOLDS) > _SCAFFOLDS_KEPT:
        _SCAFFOLDS.pop(next(iter(_SCAFFOLDS)))
    return hit


class Recollection(NamedTuple):
    """What a view recalls."""

    states: list  #: ``g_bar`` split into module states (non-negative, unnormalised)
    place: np.ndarray | None  #: the recalled place (cells per axis, integer-valued)
    familiarity: float  #: centred cosine similarity of the view and the view recalled back


class Recall:
    """The learner and the running mean view of one run.

    Parameters
    ----------
    scaffold : Scaffold
    frame : GridFrame
        The run's grid frame (the grid loop's belief).
    memory : MemoryConfig
    n_s : int
        Length of the sensory vector.
    store : str
        Algorithm 5: "hard" or "soft" (``policy.store``).
    place : str or None
        How a recalled grid state becomes a place (``recall.place``); None where the loop never
        asks for the place of a view (:meth:`recall` then refuses).
    """

    def __init__(self, scaffold: Scaffold, frame: GridFrame, memory: MemoryConfig, n_s: int, store: str,
                 place: str | None = None) -> None:
        self.scaffold = scaffold
        self.belief = frame
        self.place_mode = place
        self.store_mode = store
        self.learner = make_learner(memory, n_s, scaffold.n_h)
        self._w_hg_t = np.ascontiguousarray(scaffold.W_hg.T)  # rows: grid cells
        self._offsets = [int(o) for o in scaffold.modules.offsets]
        self.mean_view = np.zeros(n_s)
        self.n_views = 0
        self.n_memories = 0
        self._rows: np.ndarray | None = None  # the grid cells grid_at was last asked for
        self._w_gh_rows: np.ndarray | None = None  # and those rows of W_gh

    def see(self, s: np.ndarray) -> np.ndarray:
        """The sensory vector ``s`` joins the running mean view; returns it."""
        self.n_views += 1
        self.mean_view += (s - self.mean_view) / self.n_views
        return s

    def hippocampal(self, cols: np.ndarray) -> np.ndarray:
        """``ReLU(W_hg g - theta)`` for the one-hot-per-module ``g`` whose active cells are ``cols``."""
        return np.maximum(self._w_hg_t[cols].sum(axis=0) - self.scaffold.theta, 0.0)

    def recall(self, s: np.ndarray, familiarity: bool = True, place: bool = True) -> Recollection:
        """Algorithm 3 for the sensory vector ``s``: the recalled grid state, its place (unless
        ``place`` is False: then None) and its familiarity (unless ``familiarity`` or ``place``
        is False: then 0)."""
        b = self.belief
        g_raw = np.maximum(self.scaffold.grid_from_hippocampal(self.learner.recall_h(s)), 0.0)
        states = self.scaffold.modules.split(g_raw)
        if not place:
            return Recollection(states, None, 0.0)
        if self.place_mode is None:
            raise ValueError("Recall was built without a place mode (recall.place)")
        if self.place_mode == "marginal":
            fulls = [b.full_marginal(axis, m) for axis, m in enumerate(b.marginals(states, safe=True))]
            place = np.array([float(np.argmax(p)) for p in fulls])
            phases = [np.mod(place.astype(np.int64), size) for size in b.sizes]
        else:
            phases = [np.array(np.unravel_index(int(np.argmax(g_raw[sl])), size))
                      for sl, size in zip(self.scaffold.modules.slices, b.sizes)]
            place = b.crt_cells(phases)
        if not familiarity:
            return Recollection(states, place, 0.0)
        cols = np.array([off + np.ravel_multi_index(tuple(int(v) for v in ph), size)
                         for ph, size, off in zip(phases, b.sizes, self._offsets)])
        s_star = self.learner.recall_s(self.hippocampal(cols))
        x, y = s - self.mean_view, s_star - self.mean_view
        nx, ny = float(np.linalg.norm(x)), float(np.linalg.norm(y))
        familiarity = float(x @ y) / (nx * ny) if nx > 0 and ny > 0 else 0.0
        return Recollection(states, place, familiarity)

    def grid_at(self, s: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Algorithm 3's recalled grid code ``max(W_gh h, 0)``, ``h`` recalled from ``s``, at the
        grid cells ``rows`` only (flat indices into ``g``). The rows of ``W_gh`` are copied once
        for a set of cells and kept while the same set is asked for."""
        if self._rows is None or not np.array_equal(rows, self._rows):
            self._rows = np.array(rows, dtype=np.int64)
            self._w_gh_rows = np.ascontiguousarray(self.scaffold.W_gh[self._rows])
        h = np.asarray(self.learner.recall_h(s), dtype=self._w_gh_rows.dtype)
        return np.maximum(self._w_gh_rows @ h, 0.0)

    def store(self, states: list[np.ndarray], s: np.ndarray) -> None:
        """Algorithm 5: associate ``s`` with the hippocampal state of the belief ``states``."""
        if self.store_mode == "hard":
            cols = np.array([off + int(np.argmax(st)) for st, off in zip(states, self._offsets)])
            h = self.hippocampal(cols)
        else:
            h = self.scaffold.hippocampal(self.scaffold.modules.flatten(states))
        self.learner.learn(s, h)
        self.n_memories += 1


class WakeLabels:
    """The labels (cells per axis) and steps of the views a run stored, for the wake test.

    A recalled place is the robot's own wake, no evidence of where it is (``docs/findings.md``),
    when a view stored in the last ``wake`` steps has its label (within ``tolerance`` cells per
    axis) and none stored before does.
    """

    def __init__(self, tolerance: float) -> None:
        self.tolerance = float(tolerance)
        self.n = 0
        self.labels = np.empty((64, 3))
        self.steps = np.empty(64, dtype=np.int64)

    def add(self, label: np.ndarray, step: int) -> None:
        """A view stored with ``label`` (cells) at ``step``."""
        if self.n == len(self.steps):
            self.labels = np.concatenate([self.labels, np.empty_like(self.labels)])
            self.steps = np.concatenate([self.steps, np.empty_like(self.steps)])
        self.labels[self.n] = label
        self.steps[self.n] = step
        self.n += 1

    def in_wake(self, place: np.ndarray, wrapped, now: int, wake: int) -> bool:
        """Whether ``place`` (cells) is the label of a view stored in the last ``wake`` steps
        before ``now`` and of none stored before; ``wrapped(a, b)`` is the wrapped difference of
        cell positions."""
        if self.n == 0:
            return False
        labels, steps = self.labels[: self.n], self.steps[: self.n]
        recent = np.flatnonzero(steps >= now - wake)
        if recent.size == 0:
            return False
        if not np.any(np.all(np.abs(wrapped(labels[recent], place)) <= self.tolerance, axis=1)):
            return False
        ok = np.all(np.abs(wrapped(labels, place)) <= self.tolerance, axis=1) & (steps < now - wake)
        return not np.any(ok)
