"""Senses -> memory -> place: recalling where a view was stored, and storing views.

A camera image becomes a sensory vector ``s`` (:mod:`ratslam2.model.senses`). Recall (Algorithm 3):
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

The scaffold is drawn once per (configuration, seed) and shared read-only between estimators
(:func:`scaffold_for`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ratslam2.core.experience_map import ExperienceMap
from ratslam2.model.belief import GridBelief
from ratslam2.model.memory import make_learner
from ratslam2.model.scaffold import Scaffold, ScaffoldConfig
from ratslam2.model.senses import Senses

__all__ = ["Recollection", "Recall", "scaffold_for"]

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
    """The senses, the learner and the running mean view of one run.

    Parameters
    ----------
    config : ratslam2.model.slam_config.RatSLAM2Config
    scaffold : Scaffold
    belief : GridBelief
    image_shape : tuple of int
        (height, width) of the camera images.
    """

    def __init__(self, config, scaffold: Scaffold, belief: GridBelief, image_shape) -> None:
        self.scaffold = scaffold
        self.belief = belief
        self.place_mode = config.recall.place
        self.store_mode = config.policy.store
        self.senses = Senses(config.senses, image_shape)
        self.learner = make_learner(config.memory, config.senses.size, scaffold.n_h)
        self._w_hg_t = np.ascontiguousarray(scaffold.W_hg.T)  # rows: grid cells
        self._offsets = [int(o) for o in scaffold.modules.offsets]
        self.mean_view = np.zeros(config.senses.size)
        self.n_views = 0
        self.n_memories = 0
        self._rows: np.ndarray | None = None  # the grid cells grid_at was last asked for
        self._w_gh_rows: np.ndarray | None = None  # and those rows of W_gh

    def see(self, image) -> np.ndarray:
        """The sensory vector of ``image``; it joins the running mean view."""
        s = self.senses.vector(image)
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


def in_wake(map_: ExperienceMap, belief: GridBelief, place: np.ndarray, now: int, wake: int) -> bool:
    """Whether ``place`` (cells) is the label of a view stored in the last ``wake`` steps and of
    none stored before: the robot's own wake, no evidence of where it is (``docs/findings.md``)."""
    return (map_.in_wake(place, belief.wrapped, now, wake)
            and map_.candidates(place, belief.wrapped, now - wake).size == 0)
