"""Robustness counts of a run, the same for every estimator: false jumps, false relocalisations,
divergences.

Robustness counts (:func:`robustness`) judge each step against the odometry and the recorded
kidnaps only, so they apply to every estimator: a *false jump* is a step whose estimate lands more
than :data:`JUMP_M` away from where the previous estimate moved by the measured odometry would be,
with no kidnap in the last :data:`KIDNAP_WINDOW_STEPS` steps, and that leaves the estimate farther
from the truth than that odometry prediction (a jump that corrects drift, a loop closure, is not
false); a *false
relocalisation* is a step an estimator flags ``relocalised`` that no kidnap explains: neither in
that window after a kidnap nor the first flag after one (before the next), which is the
estimator's answer to it however late it comes (whether it was right is what
:func:`analysis.evaluate.kidnaps.kidnap_recovery` scores); a
*divergence* begins with :data:`DIVERGENCE_STEPS` consecutive steps of position error above
:data:`DIVERGENCE_M` and ends only when the error stays at or below it for as many steps (so an
error hovering about the threshold is one divergence, not several); one that begins within the
window after a kidnap is not counted (failing to recover from a kidnap is what
:func:`analysis.evaluate.kidnaps.kidnap_recovery` scores).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from analysis.evaluate.metrics import as_pair, as_trajectory, position_errors
from ratslam2.core import se2

__all__ = [
    "JUMP_M",
    "KIDNAP_WINDOW_STEPS",
    "DIVERGENCE_M",
    "DIVERGENCE_STEPS",
    "Robustness",
    "unexplained_motion",
    "worsening_jumps",
    "after_kidnap",
    "first_after_kidnap",
    "robustness",
]

#: A step's estimate that lands farther than this from the previous estimate composed with the
#: step's odometry has jumped (m).
JUMP_M = 0.5
#: Steps after a kidnap (the kidnap step included) in which a jump or a relocalisation flag is
#: explained by the kidnap (steps).
KIDNAP_WINDOW_STEPS = 25
#: Position error above which an estimate counts as lost (m).
DIVERGENCE_M = 2.0
#: Consecutive lost steps that begin a divergence, and consecutive steps under the threshold that
#: end one (steps).
DIVERGENCE_STEPS = 20


def unexplained_motion(estimate, odometry, initial_pose) -> np.ndarray:
    """Per step, how far (m) the estimate landed from where the odometry alone would have put it.

    Step ``i``'s predicted pose is the previous estimate (the initial pose for step 0) composed
    with the step's measured odometry increment (:func:`ratslam2.core.se2.compose`); the value is the
    translation of :func:`ratslam2.core.se2.between` (predicted, estimate), i.e. the estimate's
    increment compared with the odometry's in SE(2).

    Parameters
    ----------
    estimate : array_like, shape (n, 3)
        The estimate after each step (m, m, rad).
    odometry : array_like, shape (n, 3) or (n, 4)
        Each step's measured robot-frame increment ``dx, dy, dtheta`` (m, m, rad); a fourth
        column (``dt``) is ignored.
    initial_pose : array_like, shape (3,)
        The pose the estimator was reset to.

    Returns
    -------
    numpy.ndarray, shape (n,)
    """
    est = as_trajectory("estimate", estimate)
    residual = se2.between(_predicted(est, odometry, initial_pose), est)
    return np.hypot(residual[:, 0], residual[:, 1])


def _predicted(est: np.ndarray, odometry, initial_pose) -> np.ndarray:
    """The previous estimate (the initial pose for step 0) composed with each step's odometry."""
    odo = np.asarray(odometry, dtype=float)
    if odo.ndim != 2 or odo.shape[0] != len(est) or odo.shape[1] not in (3, 4):
        raise ValueError(f"odometry must have shape ({len(est)}, 3) or ({len(est)}, 4), got {odo.shape}")
    start = np.asarray(initial_pose, dtype=float).reshape(1, 3)
    previous = np.concatenate([start, est[:-1]], axis=0)
    return se2.compose(previous, odo[:, :3])


def worsening_jumps(estimate, truth, odometry, initial_pose, jump_m: float = JUMP_M) -> np.ndarray:
    """Steps whose estimate jumped: landed more than ``jump_m`` (m) from the odometry's
    prediction (:func:`unexplained_motion`) and farther from the truth than that prediction
    (a jump that corrects drift is not one); boolean, shape ``(n,)``. Kidnaps are not looked at
    (:func:`robustness` leaves out the steps a kidnap explains)."""
    est, tru = as_pair(estimate, truth)
    if not (jump_m > 0 and math.isfinite(jump_m)):
        raise ValueError(f"jump_m must be > 0 m, got {jump_m!r}")
    predicted = _predicted(est, odometry, initial_pose)
    jumped = unexplained_motion(est, odometry, initial_pose) > jump_m
    return jumped & (position_errors(est, tru) > position_errors(predicted, tru))


def after_kidnap(n: int, kidnap_steps, window: int = KIDNAP_WINDOW_STEPS) -> np.ndarray:
    """Boolean mask of the steps ``k <= i < k + window`` after any kidnap step ``k``, shape ``(n,)``."""
    if not isinstance(window, (int, np.integer)) or window < 1:
        raise ValueError(f"window must be an integer >= 1 step, got {window!r}")
    mask = np.zeros(n + 1, dtype=int)
    for k in kidnap_steps:
        k = int(k)
        if not 0 <= k < n:
            raise ValueError(f"kidnap step must be in [0, {n}), got {k}")
        mask[k] += 1
        mask[min(k + window, n)] -= 1
    return np.cumsum(mask)[:n] > 0


def first_after_kidnap(flagged: np.ndarray, kidnap_steps) -> np.ndarray:
    """Boolean mask of the first flagged step at or after each kidnap step and before the next
    kidnap, shape ``flagged.shape``: each kidnap's answer, however late it comes."""
    flagged = np.asarray(flagged, dtype=bool)
    n = len(flagged)
    ks = np.unique(np.asarray(list(kidnap_steps), dtype=np.int64))
    out = np.zeros(n, dtype=bool)
    steps = np.flatnonzero(flagged)
    if ks.size == 0 or steps.size == 0:
        return out
    ends = np.append(ks[1:], n)
    first = np.searchsorted(steps, ks)  # the first flag at or after each kidnap
    ok = first < steps.size
    hit = steps[first[ok]]
    out[hit[hit < ends[ok]]] = True
    return out


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Starts and (exclusive) ends of the runs of True in a boolean series."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)


def _divergences(lost: np.ndarray, hold: int, explained: np.ndarray) -> int:
    """Divergences in a lost/not-lost series (see :func:`robustness`)."""
    good_starts, good_ends = _runs(~lost)
    recovered = np.zeros(len(lost), dtype=int)
    recovered[good_starts[(good_ends - good_starts) >= hold]] = 1
    episode = np.cumsum(recovered)  # a new episode begins at every sustained recovery
    lost_starts, lost_ends = _runs(lost)
    sustained = lost_starts[(lost_ends - lost_starts) >= hold]
    _, first = np.unique(episode[sustained], return_index=True)
    return int(np.count_nonzero(~explained[sustained[first]]))


@dataclass(frozen=True)
class Robustness:
    """Robustness counts of one run (see the module docstring).

    Attributes
    ----------
    false_jumps : int
        Steps whose estimate jumped more than the jump threshold beyond the odometry, to a pose
        farther from the truth than the odometry's prediction, with no kidnap in the window.
    false_relocalisations : float
        Steps flagged ``relocalised`` that no kidnap explains (not in the window after one, nor
        the first flag after one); NaN when the estimator reports no such flag.
    relocalisations : float
        All steps flagged ``relocalised``; NaN when the estimator reports no such flag.
    divergences : int
        Divergences (sustained large error, ended only by a sustained recovery) not started by
        a kidnap.
    """

    false_jumps: int
    false_relocalisations: float
    relocalisations: float
    divergences: int

    def to_dict(self) -> dict:
        """The counts as plain numbers; the relocalisation counts only where they were reported."""
        out = {"false_jumps": int(self.false_jumps), "divergences": int(self.divergences)}
        if not math.isnan(self.relocalisations):
            out["false_relocalisations"] = int(self.false_relocalisations)
            out["relocalisations"] = int(self.relocalisations)
        return out


def robustness(
    estimate,
    truth,
    odometry,
    initial_pose,
    kidnap_steps,
    relocalised=None,
    *,
    jump_m: float = JUMP_M,
    window: int = KIDNAP_WINDOW_STEPS,
    divergence_m: float = DIVERGENCE_M,
    divergence_steps: int = DIVERGENCE_STEPS,
) -> Robustness:
    """Count a run's false jumps, false relocalisations and divergences.

    Parameters
    ----------
    estimate, truth : array_like, shape (n, 3)
        The estimate and the true pose after each step (m, m, rad).
    odometry : array_like, shape (n, 3) or (n, 4)
        The measured odometry of each step (see :func:`unexplained_motion`).
    initial_pose : array_like, shape (3,)
        The pose the estimator was reset to.
    kidnap_steps : sequence of int
        Steps of the kidnappings, each in ``[0, n)``.
    relocalised : array_like, shape (n,), optional
        The estimator's ``relocalised`` flag per step (nonzero = flagged; NaN = not reported that
        step); None when the estimator has no such flag.
    jump_m : float
        Jump threshold (m, > 0).
    window : int
        Steps after a kidnap that explain a jump or a flag (>= 1); the first flag after a kidnap
        is explained whenever it comes.
    divergence_m : float
        Position error of a lost estimate (m, > 0).
    divergence_steps : int
        Consecutive lost steps that begin a divergence, and steps under ``divergence_m`` that
        end one (>= 1).
    """
    est, tru = as_pair(estimate, truth)
    n = len(est)
    for name, value in (("jump_m", jump_m), ("divergence_m", divergence_m)):
        if not (value > 0 and math.isfinite(value)):
            raise ValueError(f"{name} must be > 0 m, got {value!r}")
    if not isinstance(divergence_steps, (int, np.integer)) or divergence_steps < 1:
        raise ValueError(f"divergence_steps must be an integer >= 1 step, got {divergence_steps!r}")
    explained = after_kidnap(n, kidnap_steps, window)
    err = position_errors(est, tru)
    false_jumps = int(np.count_nonzero(worsening_jumps(est, tru, odometry, initial_pose, jump_m)
                                       & ~explained))

    if relocalised is None:
        false_rel = all_rel = math.nan
    else:
        flags = np.asarray(relocalised, dtype=float).reshape(-1)
        if flags.shape != (n,):
            raise ValueError(f"relocalised must have shape ({n},), got {flags.shape}")
        flagged = np.nan_to_num(flags, nan=0.0) != 0
        all_rel = float(np.count_nonzero(flagged))
        answers = first_after_kidnap(flagged, kidnap_steps)
        false_rel = float(np.count_nonzero(flagged & ~explained & ~answers))

    divergences = _divergences(err > divergence_m, divergence_steps, explained)
    return Robustness(false_jumps, false_rel, all_rel, divergences)
