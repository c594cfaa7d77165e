"""Comparing a view with RatSLAM's stored templates: the mean absolute difference at the best shift.

:func:`template_errors` is the comparison of :mod:`baselines.ratslam.local_view`: the view's
central columns against each template's columns shifted by ``-s .. s`` (a forward camera), or
the whole view against each template rolled by every column shift (a panorama), scored by the
mean absolute difference, the smallest over the shifts kept.

:func:`best_template` gives the best template and its error as the first smallest entry of
:func:`template_errors` gives them, comparing fewer templates at every shift. A lower bound of
each template's error (:func:`lower_bounds`, from :func:`template_keys` kept per template) orders
them; the :data:`FIRST` of least bound are compared in full, then every other whose bound is not
above the best error found by more than :data:`BOUND_SLACK`. A template left out has a bound, and
so an error, larger than the best one's, so the answer is the full comparison's. The bounds:

- forward camera: for each shift, a window's columns are cut into blocks of :data:`BLOCK`, and
  the sum of absolute differences is at least the sum over rows and blocks of the absolute
  difference of the block sums (the triangle inequality); block sums come from each template's
  running column sums;
- panorama: rolling a template's columns permutes each row, and the sum of absolute differences
  between a row and any permutation of another is at least that between the two rows sorted (the
  sorted pairing is the optimal one on a line); the key is each template's rows sorted.
"""

from __future__ import annotations

import numpy as np

__all__ = ["template_errors", "template_keys", "lower_bounds", "best_template", "FIRST", "BLOCK",
           "BOUND_SLACK"]

#: Templates of least bound compared in full first.
FIRST = 8
#: Columns in a block of the forward camera's bound.
BLOCK = 7
#: How far (mean absolute difference, grey levels in [0, 1]) a template's bound may lie above the
#: best error found and still be compared: far above the bounds' rounding (about 1e-14 here).
BOUND_SLACK = 1e-9


def template_errors(templates: np.ndarray, view: np.ndarray, shift: int, step: int,
                    wrap: bool = False) -> np.ndarray:
    """Mean absolute difference of ``view`` to each of ``templates`` at its best shift.

    Parameters
    ----------
    templates : numpy.ndarray, shape (T, rows, cols)
    view : numpy.ndarray, shape (rows, cols)
    shift, step : int
        The view's columns ``[shift, cols - shift)`` are compared with each template's columns
        ``[o, o + cols - 2 shift)`` for ``o = 0, step, ..., <= 2 shift``.
    wrap : bool
        A panorama's template: the whole view is compared with each template rolled by
        ``o = 0, step, ...`` columns (column ``b`` against template column ``b + o`` mod
        ``cols``); ``shift`` is not used.

    Returns
    -------
    numpy.ndarray, shape (T,)
        The smallest mean absolute difference over the shifts.
    """
    templates = np.asarray(templates, dtype=float)
    view = np.asarray(view, dtype=float)
    n, rows, cols = templates.shape
    if wrap:
        # column b of the template rolled by o is column b + o of the template laid twice
        source = np.concatenate([templates, templates], axis=2)
        offsets, width, centre = range(0, cols, step), cols, view[None]
    else:
        source, offsets, width = templates, range(0, 2 * shift + 1, step), cols - 2 * shift
        centre = view[None, :, shift:shift + width]
    diff = np.empty((n, rows, width))
    best = np.full(n, np.inf)
    for o in offsets:
        np.subtract(source[:, :, o:o + width], centre, out=diff)
        np.abs(diff, out=diff)
        np.minimum(best, np.add.reduce(diff, axis=(1, 2)), out=best)
    return best / (rows * width)


def _block_edges(width: int) -> tuple[np.ndarray, np.ndarray]:
    edges = np.unique(np.r_[np.arange(0, width, BLOCK), width])
    return edges[:-1], edges[1:]


def template_keys(templates: np.ndarray, shift: int, step: int, wrap: bool) -> np.ndarray:
    """What :func:`lower_bounds` needs of each template (module docstring).

    Forward camera: ``(T, shifts, rows, blocks)``, the sums of each block of each shifted
    window's columns; panorama: ``(T, rows, cols)``, each row sorted.
    """
    templates = np.asarray(templates, dtype=float)
    if wrap:
        return np.sort(templates, axis=2)
    n, rows, cols = templates.shape
    lo, hi = _block_edges(cols - 2 * shift)
    running = np.zeros((n, rows, cols + 1))
    np.cumsum(templates, axis=2, out=running[:, :, 1:])
    starts = np.arange(0, 2 * shift + 1, step)[:, None]  # (shifts, 1)
    blocks = running[:, :, starts + hi] - running[:, :, starts + lo]  # (T, rows, shifts, blocks)
    return np.ascontiguousarray(blocks.transpose(0, 2, 1, 3))


def lower_bounds(keys: np.ndarray, view: np.ndarray, shift: int, step: int, wrap: bool) -> np.ndarray:
    """A lower bound of each template's :func:`template_errors` entry, from its
    :func:`template_keys` (module docstring); shape ``(T,)``."""
    view = np.asarray(view, dtype=float)
    rows, cols = view.shape
    if wrap:
        return np.add.reduce(np.abs(keys - np.sort(view, axis=1)), axis=(1, 2)) / view.size
    width = cols - 2 * shift
    centre = template_keys(view[None, :, shift:cols - shift], 0, 1, False)[0, 0]  # (rows, blocks)
    gap = np.abs(keys - centre)
    return np.add.reduce(gap, axis=(2, 3)).min(axis=1) / (rows * width)


def best_template(templates: np.ndarray, keys: np.ndarray, view: np.ndarray, shift: int, step: int,
                  wrap: bool = False, among=None) -> tuple[int, float]:
    """The index of the first smallest entry of :func:`template_errors` and that entry.

    ``templates`` and their ``keys`` (:func:`template_keys`); ``among``: the increasing indices
    of the templates to consider (at least one; default all), the answer's index is one of them.
    The other arguments as for :func:`template_errors`. Templates whose bound rules them out are
    not compared (module docstring); only those compared are gathered.
    """
    among = np.arange(len(templates)) if among is None else np.asarray(among)
    if len(among) <= 2 * FIRST:  # too few for the bound to pay
        err = template_errors(templates[among], view, shift, step, wrap)
        best = int(np.argmin(err))
        return int(among[best]), float(err[best])
    bound = lower_bounds(keys[among], view, shift, step, wrap)
    order = np.argsort(bound, kind="stable")
    compared = order[:FIRST]
    err = template_errors(templates[among[compared]], view, shift, step, wrap)
    rest = order[FIRST:]
    rest = rest[bound[rest] <= float(err.min()) + BOUND_SLACK]
    if rest.size:
        compared = np.concatenate([compared, rest])
        err = np.concatenate([err, template_errors(templates[among[rest]], view, shift, step, wrap)])
    least = err.min()
    return int(among[compared[err == least].min()]), float(least)
