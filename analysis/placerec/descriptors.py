"""The camera front ends scored by the place-recognition benchmark, and the descriptor protocol.

A *descriptor* turns camera images into one description per view and scores every pair of
views at once. The protocol (a class, checked when it is loaded, :func:`load_descriptor`)::

    class MyDescriptor:
        name = "mine"                                  # labels its rows in the tables

        def __init__(self, camera):                    # a ratslam2.core.setup.CameraSetup
            self.panoramic = ratslam2.core.panorama.is_panoramic(camera)

        def describe(self, images):                    # (n, height, width, 3) uint8
            return ...                                 # an array (n, ...), one row per view

        def similarity(self, queries, stored):         # two outputs of describe
            return ...                                 # (len(queries), len(stored)), higher = more alike

``similarity`` is asked for whole matrices (the queries are the later views of each pair), so a
descriptor vectorises over pairs. For a panoramic camera a change of heading rolls the image's
columns (:mod:`ratslam2.core.panorama`); the built-ins then compare views at every circular shift.

Built-ins (:data:`BUILTIN_DESCRIPTORS`), each the estimator's own code on its shipped preset:

- ``ratslam``: RatSLAM's local-view template (:class:`baselines.ratslam.local_view.LocalView`),
  scored by minus the mean absolute difference at the best shift (the estimator's
  :func:`~baselines.ratslam.local_view.template_errors`; its mean pre-test, which only skips
  templates that cannot reach its threshold, is left out so that every pair has a score);
- ``visual-graph``: :class:`baselines.place_recognition.PlaceRecognizer`'s descriptor and its
  shifted cosine (one view against one, before the sequence test);
- ``ratslam2``: the ``ratslam2`` preset's sensory vector for the camera
  (:class:`ratslam2.model.senses.Senses`, :meth:`ratslam2.model.senses.SensesConfig.for_camera`), less
  the episode's mean view (for a panorama averaged over the columns), by cosine, as
  :meth:`ratslam2.core.experience_map.ExperienceMap.best_view` compares views (the estimator subtracts
  the running mean);
- ``hog``: scikit-image's histogram of oriented gradients (Dalal and Triggs 2005) of the grey
  image, 8 x 8-pixel cells, 2 x 2-cell blocks, 9 orientations, L2-Hys, by cosine; a panorama is
  padded from its other edge (one cell on the left, a block on the right) so that gradients and
  blocks wrap around, keeps the blocks that start at each of its own cell columns, and is
  compared at every circular block-column shift.
"""

from __future__ import annotations

import inspect

import numpy as np
from scipy.spatial.distance import cdist

from ratslam2.core.panorama import is_panoramic, roll_similarity_matrix

__all__ = ["BUILTIN_DESCRIPTORS", "load_descriptor", "cosine_matrix", "RatSLAMTemplates", "ratslam2_senses",
           "VisualGraphDescriptor", "RatSLAM2Senses", "HOGDescriptor"]


def cosine_matrix(queries: np.ndarray, stored: np.ndarray) -> np.ndarray:
    """Cosine similarity of every row of ``queries`` (n, d) with every row of ``stored`` (m, d)."""
    q = np.asarray(queries, dtype=float).reshape(len(queries), -1)
    s = np.asarray(stored, dtype=float).reshape(len(stored), -1)
    qn = np.linalg.norm(q, axis=1)
    sn = np.linalg.norm(s, axis=1)
    norms = qn[:, None] * sn[None, :]
    ok = norms > 1e-12
    return np.where(ok, (q @ s.T) / np.where(ok, norms, 1.0), 0.0)


class RatSLAMTemplates:
    """RatSLAM's local-view templates (the ``ratslam`` preset), minus their best mean absolute difference."""

    name = "ratslam"

    def __init__(self, camera) -> None:
        from baselines.ratslam import RatSLAM

        self.config = RatSLAM.presets["default"].local_view
        self.config.crop(camera.height, camera.width)  # a crop that does not fit fails here
        self.panoramic = is_panoramic(camera)

    def describe(self, images: np.ndarray) -> np.ndarray:
        from baselines.ratslam.local_view import LocalView

        lv = LocalView(self.config, 0.0, wrap=self.panoramic)
        return np.stack([lv.view(im) for im in images])

    def similarity(self, queries: np.ndarray, stored: np.ndarray) -> np.ndarray:
        cfg = self.config
        n, rows, cols = queries.shape
        best = np.full((n, len(stored)), np.inf)
        if self.panoramic:  # the whole view against each template rolled by o columns
            q = queries.reshape(n, -1)
            for o in range(0, cols, cfg.vt_step_match):
                t = np.roll(stored, -o, axis=2).reshape(len(stored), -1)
                np.minimum(best, cdist(q, t, "cityblock") / q.shape[1], out=best)
            return -best
        s = cfg.vt_shift_match
        width = cols - 2 * s
        q = queries[:, :, s:s + width].reshape(n, -1)
        for o in range(0, 2 * s + 1, cfg.vt_step_match):
            t = stored[:, :, o:o + width].reshape(len(stored), -1)
            np.minimum(best, cdist(q, t, "cityblock") / q.shape[1], out=best)
        return -best


class VisualGraphDescriptor:
    """``visual-graph``'s global descriptor and its shifted cosine (the ``default`` preset)."""

    name = "visual-graph"

    def __init__(self, camera) -> None:
        from baselines.place_recognition import PlaceRecognizer
        from baselines.visual_graph import VisualGraph

        self.config = VisualGraph.presets["default"].recognition
        self._recognizer = PlaceRecognizer(self.config, (camera.height, camera.width), camera.field_of_view)
        self.panoramic = self._recognizer.panoramic

    def describe(self, images: np.ndarray) -> np.ndarray:
        return np.stack([self._recognizer.describe(im) for im in images])  # (n, cols, f)

    def similarity(self, queries: np.ndarray, stored: np.ndarray) -> np.ndarray:
        if self.panoramic:
            return roll_similarity_matrix(queries.transpose(0, 2, 1), stored.transpose(0, 2, 1))
        n, cols, _ = queries.shape
        q_sq = np.sum(queries * queries, axis=2)  # (n, cols)
        s_sq = np.sum(stored * stored, axis=2)
        best = np.full((n, len(stored)), -np.inf)
        m = self.config.max_shift
        for s in range(-m, m + 1):  # query column a against stored column a - s
            a0, a1 = max(0, s), cols + min(0, s)
            b0, b1 = a0 - s, a1 - s
            dot = queries[:, a0:a1].reshape(n, -1) @ stored[:, b0:b1].reshape(len(stored), -1).T
            norm = np.sqrt(q_sq[:, a0:a1].sum(axis=1)[:, None] * s_sq[:, b0:b1].sum(axis=1)[None, :])
            ok = norm > 1e-12
            np.maximum(best, np.where(ok, dot / np.where(ok, norm, 1.0), 0.0), out=best)
        return best


class RatSLAM2Senses:
    """The ``ratslam2`` preset's sensory vector less the episode's mean view, by cosine."""

    name = "ratslam2"
    #: the senses configuration (:class:`ratslam2.model.senses.SensesConfig`); None: the preset's
    config = None

    def __init__(self, camera) -> None:
        from ratslam2.model.presets import PRESETS
        from ratslam2.model.senses import Senses

        # the senses the estimator uses with this camera (a panorama's own, where set)
        self.config = (type(self).config or PRESETS["default"].senses).for_camera(camera)
        self._senses = Senses(self.config, (camera.height, camera.width))
        self.panoramic = is_panoramic(camera)

    def describe(self, images: np.ndarray) -> np.ndarray:
        v = np.stack([self._senses.vector(im) for im in images]).reshape(len(images), -1, self.config.cols)
        mean = v.mean(axis=0)  # the views less the mean view (for a panorama, the same at every heading)
        return v - (mean.mean(axis=1, keepdims=True) if self.panoramic else mean)  # (n, features, cols)

    def similarity(self, queries: np.ndarray, stored: np.ndarray) -> np.ndarray:
        if self.panoramic:
            return roll_similarity_matrix(queries, stored)
        return cosine_matrix(queries, stored)


def ratslam2_senses(config, name: str) -> type:
    """:class:`RatSLAM2Senses` with the senses ``config`` instead of the preset's (a candidate
    front end of RatSLAM 2.0), its rows labelled ``name``."""
    label = "".join(c if c.isalnum() else "_" for c in name)
    return type(f"RatSLAM2Senses_{label}", (RatSLAM2Senses,), {"name": name, "config": config,
                                                                "__qualname__": f"RatSLAM2Senses_{label}"})


class HOGDescriptor:
    """scikit-image's HOG of the grey image, by cosine (at every block-column shift for a panorama)."""

    name = "hog"
    cell = 8  # pixels per cell side (Dalal and Triggs' 8 x 8)
    block = 2  # cells per block side (Dalal and Triggs' 2 x 2)
    orientations = 9  # gradient orientation bins (Dalal and Triggs' 9)

    def __init__(self, camera) -> None:
        self.panoramic = is_panoramic(camera)
        need = self.cell * self.block
        if camera.height < need or camera.width < need:
            raise ValueError(f"descriptor hog needs images of at least {need} x {need} pixels, "
                             f"got {camera.width} x {camera.height}")

    def describe(self, images: np.ndarray) -> np.ndarray:
        from skimage.color import rgb2gray
        from skimage.feature import hog

        out = []
        c = self.cell
        for im in images:
            g = rgb2gray(im)
            if self.panoramic:  # padded from the other edge, so that gradients and blocks wrap around
                cells = g.shape[1] // c
                g = np.concatenate([g[:, cells * c - c:cells * c], g[:, :cells * c], g[:, :c * self.block]],
                                   axis=1)
            h = hog(g, orientations=self.orientations, pixels_per_cell=(c, c),
                    cells_per_block=(self.block, self.block), block_norm="L2-Hys", feature_vector=False)
            if self.panoramic:  # the blocks starting at each of the image's own cells
                h = h[:, 1:cells + 1]
            # (block rows, block cols, cell, cell, orientations) -> (features, block cols)
            out.append(np.moveaxis(h, 1, -1).reshape(-1, h.shape[1]))
        return np.stack(out)

    def similarity(self, queries: np.ndarray, stored: np.ndarray) -> np.ndarray:
        if self.panoramic:
            return roll_similarity_matrix(queries, stored)
        return cosine_matrix(queries, stored)


#: The built-in descriptors by name: every camera front end of the project, and HOG.
BUILTIN_DESCRIPTORS: dict[str, type] = {
    cls.name: cls for cls in (RatSLAMTemplates, VisualGraphDescriptor, RatSLAM2Senses, HOGDescriptor)
}


def load_descriptor(name: str) -> type:
    """A built-in descriptor's class by name, or a user's ``package.module:Class``, checked.

    Raises ``ValueError`` (one line, naming the class) for a path that does not import or a
    class that does not follow the protocol (see the module docstring).
    """
    text = str(name)
    if text in BUILTIN_DESCRIPTORS:
        return BUILTIN_DESCRIPTORS[text]
    module_name, sep, attr = text.partition(":")
    if not sep or not module_name or not attr:
        raise ValueError(f"descriptor {text!r} is neither a built-in ({', '.join(BUILTIN_DESCRIPTORS)}) "
                         f"nor 'package.module:Class'")
    from analysis.run.estimators import _import_module

    try:
        module = _import_module(module_name)
    except Exception as exc:  # a user's module failing at import time is the user's
        raise ValueError(f"descriptor {text!r}: cannot import module {module_name!r} "
                         f"({type(exc).__name__}: {exc})") from exc
    cls = getattr(module, attr, None)
    if cls is None:
        raise ValueError(f"descriptor {text!r}: module {module_name!r} has no {attr!r}")
    problems = descriptor_problems(cls)
    if problems:
        raise ValueError(f"descriptor {text!r} is not a descriptor: {'; '.join(problems)}")
    return cls


def descriptor_problems(cls) -> list[str]:
    """What keeps ``cls`` from being a descriptor class (empty when it is one)."""
    if not inspect.isclass(cls):
        return [f"it is a {type(cls).__name__}, not a class"]
    problems = []
    if not isinstance(getattr(cls, "name", None), str) or not cls.name:
        problems.append("it has no class attribute 'name' (a non-empty str)")
    for method in ("describe", "similarity"):
        if not callable(getattr(cls, method, None)):
            problems.append(f"it has no method {method!r}")
    try:
        inspect.signature(cls).bind(None)
    except TypeError:
        problems.append("its constructor does not take one argument (the CameraSetup)")
    except ValueError:
        pass  # a signature Python cannot read: take the constructor on trust
    return problems
