"""Pairs of views with a known answer, and how well a similarity separates them.

Pairs (:func:`label_pairs`): two views more than ``min_gap`` steps apart are the *same place*
when their true positions are within ``same_radius`` (and, for a forward camera, their headings
within ``same_heading``; a panorama sees every heading), *different* when farther apart than
``different_radius``; the pairs in between are not scored.

Measures of one world (:func:`world_measures`), from the similarity of its same-place and
different-place pairs:

- ``ap``: the area under the precision-recall curve, as average precision
  (:func:`sklearn.metrics.average_precision_score`);
- ``recall_p100``: the fraction of same-place pairs more similar than every different pair
  (recall at 100 % precision);
- ``recall_fm``: the fraction of same-place pairs more similar than the threshold that at most
  ``false_match_rate`` of the different pairs exceed (recall at 0.1 % false matches by default;
  with fewer than ``1 / false_match_rate`` different pairs it equals ``recall_p100``);
- ``threshold_fm``: that threshold, the similarity of the most similar different pair the
  false-match rate still allows above it (a recognition threshold calibrated on the world);
- ``false_at_half``: the fraction of different pairs at least as similar as the median
  same-place pair (how often a look-alike place matches where half the revisits do);
- ``precision``: the interpolated precision (the best precision at any recall at least ``r``)
  at each recall of :data:`RECALL_GRID`, for curves averaged over worlds.

Ties count against recognition: a same-place pair recognised at a threshold is strictly above it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ratslam2.core.angles import angle_diff

__all__ = ["PairRule", "RECALL_GRID", "label_pairs", "world_measures", "MEASURES"]

#: The recalls at which a world's interpolated precision is kept.
RECALL_GRID = np.linspace(0.0, 1.0, 51)

#: The scalar measures of :func:`world_measures`.
MEASURES = ("ap", "recall_p100", "recall_fm", "false_at_half")


@dataclass(frozen=True)
class PairRule:
    """Which pairs of views are the same place, which different.

    Parameters
    ----------
    same_radius : float
        Same place within this distance (m, > 0; 0.5, the issue's and ``docs/findings.md``'s).
    same_heading : float
        ... and, for a forward camera, within this heading difference (rad, > 0; 30 degrees: a
        90-degree camera overlaps itself by two thirds).
    different_radius : float
        Different places beyond this distance (m, > ``same_radius``; 2).
    min_gap : int
        Pairs of views at most this many steps apart are not scored (>= 0; 50: not the robot's
        own wake).
    false_match_rate : float
        The false-match rate of ``recall_fm`` (in (0, 1); 0.001).
    """

    same_radius: float = 0.5  # m
    same_heading: float = math.radians(30.0)  # rad
    different_radius: float = 2.0  # m
    min_gap: int = 50  # steps
    false_match_rate: float = 1e-3

    def __post_init__(self) -> None:
        for name in ("same_radius", "same_heading", "different_radius"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"PairRule.{name} must be a finite number > 0, got {v!r}")
        if self.different_radius <= self.same_radius:
            raise ValueError(f"PairRule.different_radius must be > same_radius ({self.same_radius}), "
                             f"got {self.different_radius!r}")
        if isinstance(self.min_gap, bool) or not isinstance(self.min_gap, int) or self.min_gap < 0:
            raise ValueError(f"PairRule.min_gap must be an integer >= 0, got {self.min_gap!r}")
        if not 0.0 < self.false_match_rate < 1.0:
            raise ValueError(f"PairRule.false_match_rate must be in (0, 1), got {self.false_match_rate!r}")


def label_pairs(poses: np.ndarray, steps: np.ndarray, rule: PairRule, any_heading: bool
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The scored pairs of views: ``(later, earlier, same)`` index arrays into the views.

    ``poses`` ``(n, 3)`` are the views' true poses, ``steps`` ``(n,)`` their steps;
    ``any_heading`` (a panorama) drops the heading condition of a same place. ``same`` is True
    for a same-place pair, False for a different one.
    """
    p = np.asarray(poses, dtype=float)
    t = np.asarray(steps)
    d = np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])
    later = (t[:, None] - t[None, :]) > rule.min_gap
    same = later & (d <= rule.same_radius)
    if not any_heading:
        same &= np.abs(angle_diff(p[:, None, 2], p[None, :, 2])) <= rule.same_heading
    different = later & (d > rule.different_radius)
    i, j = np.nonzero(same | different)
    return i, j, same[i, j]


def _recall_above(same: np.ndarray, threshold: float) -> float:
    return float(np.mean(same > threshold)) if same.size else math.nan


def world_measures(same: np.ndarray, different: np.ndarray, false_match_rate: float = 1e-3) -> dict:
    """The measures of the module docstring for one world's similarities (NaN where undefined)."""
    from sklearn.metrics import average_precision_score, precision_recall_curve

    same = np.asarray(same, dtype=float)
    different = np.asarray(different, dtype=float)
    out = {"n_same": int(same.size), "n_different": int(different.size)}
    if same.size == 0 or different.size == 0:
        out.update({m: math.nan for m in MEASURES}, threshold_fm=math.nan)
        out["precision"] = np.full(len(RECALL_GRID), math.nan)
        return out
    top = np.sort(different)[::-1]
    out["recall_p100"] = _recall_above(same, top[0])
    k = int(math.floor(false_match_rate * top.size))  # at most k different pairs above the threshold
    out["threshold_fm"] = float(top[min(k, top.size - 1)])
    out["recall_fm"] = _recall_above(same, out["threshold_fm"])
    out["false_at_half"] = float(np.mean(different >= np.median(same)))
    labels = np.concatenate([np.ones(same.size, bool), np.zeros(different.size, bool)])
    scores = np.concatenate([same, different])
    out["ap"] = float(average_precision_score(labels, scores))
    precision, recall, _ = precision_recall_curve(labels, scores)
    # interpolated precision: the best precision at recall >= r (recall is decreasing here)
    best = np.maximum.accumulate(precision)  # over points of ever lower recall
    idx = np.searchsorted(-recall, -RECALL_GRID, side="right") - 1  # last point with recall >= r
    out["precision"] = np.where(idx >= 0, best[np.clip(idx, 0, None)], math.nan)
    return out
