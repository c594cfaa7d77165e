"""RatSLAM's local view cells: camera views as templates, matched by mean absolute difference.

Each image becomes a template (OpenRatSLAM's ``LocalViewMatch``, Ball et al. 2013, section 4.1):

1. grey level (:func:`ratslam2.core.images.grey`, ITU-R BT.601 luma in [0, 1]; OpenRatSLAM averages
   R, G and B), or, with ``vt_colour`` (ours, off by default), the R, G and B channels in [0, 1]
   each handled as below and stacked as rows (a template of ``3 template_y_size`` rows);
2. crop to ``[image_crop_x_min, image_crop_x_max) x [image_crop_y_min, image_crop_y_max)`` pixels
   (``-1``: to the image's edge);
3. area downsampling to ``template_y_size x template_x_size`` (:func:`ratslam2.core.images.area_matrix`;
   OpenRatSLAM averages whole pixel blocks);
4. optional global normalisation (``vt_normalisation > 0``): scale to that mean, clip to [0, 1].

The template is compared with every stored one (:mod:`baselines.ratslam.template_match`): the view's central
columns ``[s, x_size - s)`` (``s = vt_shift_match``) against each template's columns shifted by
``-s .. s`` in steps of ``vt_step_match``, scored by the mean absolute difference; a template
whose mean differs from the view's by more than ``vt_match_threshold + 0.005`` cannot match and
is skipped, as in OpenRatSLAM. The best template is the view's match if its error is at most
``vt_match_threshold``; otherwise the view is stored as a new template. For a panoramic camera
(a 360-degree field of view) the columns wrap around, as in OpenRatSLAM's panoramic mode: the
whole view is compared with each template rolled by every ``vt_step_match``-th column shift,
so a place is recognised at any heading (``vt_shift_match`` is not used). The best template is
found as the full comparison finds it, skipping the templates a lower bound of their error
rules out (:func:`baselines.ratslam.template_match.best_template`).

Each template also remembers the pose cell it was learned at and a decay that limits how much
energy it injects when seen again (:meth:`LocalView.energy`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ratslam2.core.config import check_bool, check_integer, check_positive
from ratslam2.core.images import area_matrix, grey

from .template_match import best_template, template_errors, template_keys

__all__ = ["LocalViewConfig", "LocalView", "template_errors"]

_OWNER = "ratslam.local_view"
_MEAN_SLACK = 0.005  # OpenRatSLAM's epsilon on the mean pre-test
_ENERGY_CAP, _ENERGY_RATE = 30.0, 1.2  # OpenRatSLAM's injection law (30 - exp(1.2 decay)) / 30


@dataclass(frozen=True)
class LocalViewConfig:
    """The view template: crop, size, comparison.

    Parameters
    ----------
    image_crop_x_min, image_crop_x_max, image_crop_y_min, image_crop_y_max : int
        Crop window in pixels, max exclusive; ``-1`` for a max means the image's edge
        (OpenRatSLAM defaults 0, -1, 0, -1).
    template_x_size, template_y_size : int
        Template size in pixels. Scaled: OpenRatSLAM's datasets use 60 x 10 or 60 x 20 templates
        of 640 x 480 images; 32 x 12 here from our 64 x 48 camera.
    vt_shift_match : int
        Largest horizontal shift tried, template pixels. Scaled: OpenRatSLAM's iRat uses 4 of 60
        template columns; 2 of 32 here (about 6 degrees of our 90-degree camera).
    vt_step_match : int
        Step between the shifts tried, pixels (iRat and St Lucia: 1).
    vt_match_threshold : float
        Largest mean absolute difference (grey levels in [0, 1]) of a match. Tuned: 0.02, chosen
        from 0.015, 0.02 and 0.03 (OpenRatSLAM's default) on the ``rooms`` family's ``tune`` split.
    vt_normalisation : float
        Target mean of the global normalisation; 0 disables it (default 0).
    vt_colour : bool
        Keep the colour channels instead of the grey level (ours; OpenRatSLAM is grey, the
        default). Tells apart places that look alike in grey, as in a point-symmetric arena.
    """

    image_crop_x_min: int = 0  # px; OpenRatSLAM default
    image_crop_x_max: int = -1  # px; OpenRatSLAM default
    image_crop_y_min: int = 0  # px; OpenRatSLAM default
    image_crop_y_max: int = -1  # px; OpenRatSLAM default
    template_x_size: int = 32  # px; scaled (see above)
    template_y_size: int = 12  # px; scaled (see above)
    vt_shift_match: int = 2  # px; scaled (see above)
    vt_step_match: int = 1  # px; OpenRatSLAM dataset configs
    vt_match_threshold: float = 0.02  # grey level; tuned on rooms:tune (OpenRatSLAM 0.03)
    vt_normalisation: float = 0.0  # grey level; OpenRatSLAM default (off)
    vt_colour: bool = False  # ours; OpenRatSLAM default is grey

    def __post_init__(self) -> None:
        for name in ("image_crop_x_min", "image_crop_y_min"):
            check_integer(_OWNER, name, getattr(self, name), minimum=0, unit="px")
        for name, low in (("image_crop_x_max", "image_crop_x_min"), ("image_crop_y_max", "image_crop_y_min")):
            value = getattr(self, name)
            check_integer(_OWNER, name, value, minimum=-1, unit="px")
            if value != -1 and value <= getattr(self, low):
                raise ValueError(f"{_OWNER}.{name} must be -1 or > {low} ({getattr(self, low)}), got {value!r}")
        check_integer(_OWNER, "template_y_size", self.template_y_size, minimum=1, unit="px")
        check_integer(_OWNER, "template_x_size", self.template_x_size, minimum=1, unit="px")
        check_integer(_OWNER, "vt_shift_match", self.vt_shift_match, minimum=0,
                      maximum=(self.template_x_size - 1) // 2, unit="px")
        check_integer(_OWNER, "vt_step_match", self.vt_step_match, minimum=1, unit="px")
        check_positive(_OWNER, "vt_match_threshold", self.vt_match_threshold, allow_zero=True)
        check_positive(_OWNER, "vt_normalisation", self.vt_normalisation, allow_zero=True)
        check_bool(_OWNER, "vt_colour", self.vt_colour)

    @property
    def rows(self) -> int:
        """Rows of a template: ``template_y_size``, three times that in colour."""
        return self.template_y_size * (3 if self.vt_colour else 1)

    def crop(self, height: int, width: int) -> tuple[int, int, int, int]:
        """The crop ``(y0, y1, x0, x1)`` for an image of that size; ``ValueError`` if it is empty."""
        x1 = width if self.image_crop_x_max == -1 else self.image_crop_x_max
        y1 = height if self.image_crop_y_max == -1 else self.image_crop_y_max
        if x1 > width or y1 > height or self.image_crop_x_min >= x1 or self.image_crop_y_min >= y1:
            raise ValueError(
                f"{_OWNER}: crop x [{self.image_crop_x_min}, {x1}), y [{self.image_crop_y_min}, {y1}) "
                f"does not fit a {width} x {height} image")
        return self.image_crop_y_min, y1, self.image_crop_x_min, x1


class LocalView:
    """The templates of one run, with each template's pose cell and injection decay.

    ``wrap``: the camera is a panorama, templates are compared at every circular column shift.
    """

    def __init__(self, config: LocalViewConfig, decay_floor: float, wrap: bool = False) -> None:
        self.config = config
        self.wrap = bool(wrap)
        self.n = 0
        rows, cols = config.rows, config.template_x_size
        self._cap = 256
        self.templates = np.empty((self._cap, rows, cols))
        self.means = np.empty(self._cap)
        self.cells = np.empty((self._cap, 3))
        self.decay = np.empty(self._cap)
        key = template_keys(np.zeros((1, rows, cols)), config.vt_shift_match, config.vt_step_match, self.wrap)
        self.keys = np.empty((self._cap,) + key.shape[1:])
        self._floor = decay_floor
        self._shape: tuple[int, int] | None = None
        self._rows = self._cols_t = None
        self._crop = (0, 0, 0, 0)

    def view(self, image: np.ndarray) -> np.ndarray:
        """The template of an ``(height, width, 3)`` image (steps 1-4 above)."""
        cfg = self.config
        shape = image.shape[:2]
        if shape != self._shape:
            self._crop = cfg.crop(*shape)
            y0, y1, x0, x1 = self._crop
            self._rows = area_matrix(y1 - y0, cfg.template_y_size)
            self._cols_t = area_matrix(x1 - x0, cfg.template_x_size).T
            self._shape = shape
        y0, y1, x0, x1 = self._crop
        crop = image[y0:y1, x0:x1]
        if cfg.vt_colour:
            channels = np.moveaxis(crop.astype(float) / 255.0, 2, 0)  # (3, h, w)
            out = (self._rows @ channels @ self._cols_t).reshape(cfg.rows, cfg.template_x_size)
        else:
            out = self._rows @ grey(crop) @ self._cols_t
        if cfg.vt_normalisation > 0:
            mean = float(out.mean())
            if mean > 0:
                out = np.clip(out * (cfg.vt_normalisation / mean), 0.0, 1.0)
        return out

    def match(self, view: np.ndarray) -> tuple[int | None, float]:
        """The best stored template for ``view`` and its error (None, inf if none can match)."""
        cfg = self.config
        if self.n == 0:
            return None, math.inf
        near = np.flatnonzero(np.abs(self.means[: self.n] - float(view.mean()))
                              <= cfg.vt_match_threshold + _MEAN_SLACK)
        if near.size == 0:
            return None, math.inf
        return best_template(self.templates, self.keys, view, cfg.vt_shift_match, cfg.vt_step_match,
                             self.wrap, among=near)

    def observe(self, image: np.ndarray, cell: np.ndarray) -> tuple[int, float, bool]:
        """Match the image's template, or learn it at pose cell ``cell``: ``(id, error, new)``."""
        v = self.view(image)
        vt, err = self.match(v)
        if vt is not None and err <= self.config.vt_match_threshold:
            return vt, err, False
        return self._add(v, cell), err, True

    def _add(self, view: np.ndarray, cell: np.ndarray) -> int:
        if self.n == self._cap:
            self._cap *= 2
            self.templates = np.resize(self.templates, (self._cap,) + self.templates.shape[1:])
            self.means = np.resize(self.means, self._cap)
            self.cells = np.resize(self.cells, (self._cap, 3))
            self.decay = np.resize(self.decay, self._cap)
            self.keys = np.resize(self.keys, (self._cap,) + self.keys.shape[1:])
        k = self.n
        self.templates[k] = view
        self.means[k] = float(view.mean())
        self.cells[k] = cell
        self.decay[k] = self._floor
        cfg = self.config
        self.keys[k] = template_keys(view[None], cfg.vt_shift_match, cfg.vt_step_match, self.wrap)[0]
        self.n += 1
        return k

    def energy(self, vt: int, previous: int | None, inject: float, recent: int) -> float:
        """Energy the re-seen template ``vt`` injects (0 for one of the ``recent`` newest).

        A template that stays the active one (``vt == previous``) gains ``decay_floor`` decay
        first; the energy is ``inject (30 - exp(1.2 decay)) / 30``, floored at 0.
        """
        if vt >= self.n - recent:
            return 0.0
        if vt == previous:
            self.decay[vt] += self._floor
        return max(0.0, inject * (_ENERGY_CAP - math.exp(_ENERGY_RATE * self.decay[vt])) / _ENERGY_CAP)

    def restore(self, amount: float) -> None:
        """Every template recovers ``amount`` of decay, down to the floor (once per view)."""
        d = self.decay[: self.n]
        np.maximum(d - amount, self._floor, out=d)
